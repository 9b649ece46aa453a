"""A config section over a module's defaults.

Library modules that take a parameter section from the workflow config (the silhouettes,
the visual hull, the alignment, the skirt simulation) keep their defaults in a module-level
``DEFAULTS`` dict and fill a section with :func:`with_defaults`. It lives here, beside
meshtrack.errors, because it belongs to no one stage and must not pull in the workflow
(meshtrack.workflow is the Snakemake side; the library stays free of it).
"""

from __future__ import annotations

from collections.abc import Mapping


def with_defaults(defaults: Mapping, params: Mapping | None) -> dict:
    """A new dict: ``defaults`` with the keys of ``params`` (None: none) put over them.

    Shallow: a key given in ``params`` replaces the default's value whole.
    """
    p = dict(defaults)
    p.update(dict((params or {}).items()))
    return p
