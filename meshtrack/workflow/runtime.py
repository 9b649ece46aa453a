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
import threading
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


REEVALUATION = "_schedule_reevalutation"  # (sic) snakemake's name, checked by tests/test_runtime.py


def daemon_reevaluation(scheduler_cls) -> bool:
    """Make the scheduler's re-look timer a daemon thread; the Snakefile passes
    snakemake's ``JobScheduler`` (this module does not import snakemake).

    While a job waits for a free core, snakemake's scheduler looks at the waiting jobs
    again after each timespan of ``max-jobs-per-timespan``, on a ``threading.Timer``
    that is not a daemon, so the process waits for it before it exits: every run ended
    up to one timespan after its last job, and a short timespan, the way out of that,
    has the master stat every input of every waiting job that often (42 % of a core
    during ``make paper`` at 5 s). A daemon timer does the same while snakemake runs and
    is dropped when it ends, so the profile's timespan can be long. The timer only
    releases the scheduler's semaphore; a job that ends releases it at once anyway.

    Returns False, changing nothing, if the scheduler has no such method or is None (another
    snakemake): runs then end up to one timespan late again, nothing worse.
    """
    if not callable(getattr(scheduler_cls, REEVALUATION, None)):
        return False

    def reevaluate(self, delay) -> None:
        timer = threading.Timer(delay, self._open_jobs.release)
        timer.daemon = True
        timer.start()

    setattr(scheduler_cls, REEVALUATION, reevaluate)
    return True
