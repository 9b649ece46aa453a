"""What the benchmarks share: the repository root and a config as the workflow sees it."""
from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def merged_config(configfiles: list[str]) -> dict:
    """The configfiles deep-merged in order (as snakemake --configfile A B does), validated
    against config/schema.yaml with its defaults filled in."""
    import yaml
    from snakemake.utils import validate

    from meshtrack.workflow_config import deep_merge

    cfg: dict = {}
    for c in configfiles:
        cfg = deep_merge(cfg, yaml.safe_load(Path(c).read_text()) or {})
    validate(cfg, str(REPO / "config/schema.yaml"))  # fills in the defaults
    return cfg
