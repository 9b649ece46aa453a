"""Running a stage: logging to the rule's log and the console, clear user errors.

Workflow scripts wrap their body in :func:`stage`::

    with stage(snakemake.log[0], "check") as log:
        ...

Messages go to the log file and to stderr. A :class:`MeshtrackError` (bad
input, bad config) is reported as one clear line, without a traceback, and the
script exits with status 1 so Snakemake marks the job failed and removes its
outputs. Other exceptions keep their traceback (they are bugs).
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time

from meshtrack.errors import MeshtrackError


def setup_logging(logfile: str | None = None, name: str = "meshtrack") -> logging.Logger:
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(message)s", "%H:%M:%S")
    root = logging.getLogger("meshtrack")
    root.setLevel(logging.INFO)
    root.handlers.clear()
    console = logging.StreamHandler(sys.stderr)
    console.setFormatter(fmt)
    root.addHandler(console)
    if logfile:
        fh = logging.FileHandler(logfile, mode="w")
        fh.setFormatter(fmt)
        root.addHandler(fh)
    root.propagate = False
    return logging.getLogger(name if name.startswith("meshtrack") else f"meshtrack.{name}")


@contextlib.contextmanager
def stage(logfile: str | None, name: str):
    log = setup_logging(logfile, f"meshtrack.{name}")
    t0 = time.perf_counter()
    log.info("%s: start", name)
    try:
        yield log
    except MeshtrackError as exc:
        log.error("%s failed: %s", name, exc)
        sys.exit(1)
    except Exception:
        log.exception("%s failed with an internal error", name)
        raise
    log.info("%s: done in %.1f s", name, time.perf_counter() - t0)


class Progress:
    """Progress a person can follow: 'frame i of F, elapsed, time left'."""

    def __init__(self, log: logging.Logger, total: int, what: str = "frame"):
        self.log, self.total, self.what = log, int(total), what
        self.t0 = time.perf_counter()
        self.done = 0

    def step(self, message: str = "", n: int = 1) -> None:
        self.done += n
        el = time.perf_counter() - self.t0
        left = el / self.done * (self.total - self.done) if self.done else float("nan")
        self.log.info(
            "%s %d of %d%s (%.1f s elapsed, about %.0f s left)",
            self.what,
            self.done,
            self.total,
            f": {message}" if message else "",
            el,
            left,
        )
