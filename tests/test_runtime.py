"""The scheduler's re-look timer made a daemon (meshtrack.workflow.runtime.daemon_reevaluation),
so that a snakemake run ends with its last job whatever the profile's max-jobs-per-timespan."""

from __future__ import annotations

import subprocess
import sys
import threading

from snakemake.scheduling.job_scheduler import JobScheduler
from workflow_utils import REPO, SNAKEMAKE, SNAKEMAKE_ENV, snakemake_command

from meshtrack.workflow.runtime import REEVALUATION, daemon_reevaluation


def test_snakemakes_scheduler_has_the_timer_the_patch_replaces():
    # the pinned snakemake schedules its re-look on a threading.Timer that is not a daemon;
    # an upgrade that renames or rewrites it fails here, not silently
    import inspect

    method = getattr(JobScheduler, REEVALUATION)
    src = inspect.getsource(method)
    assert "threading.Timer(" in src and "_open_jobs.release" in src and "daemon" not in src


def test_the_timer_is_a_daemon_and_still_releases_the_scheduler():
    class Scheduler(JobScheduler):  # a subclass: the real class stays as snakemake made it
        pass

    assert daemon_reevaluation(Scheduler)
    assert getattr(JobScheduler, REEVALUATION) is not getattr(Scheduler, REEVALUATION)
    sched = Scheduler.__new__(Scheduler)  # only what the timer touches
    sched._open_jobs = threading.Semaphore(0)
    before = set(threading.enumerate())
    getattr(sched, REEVALUATION)(0.05)
    new = [t for t in threading.enumerate() if t not in before]
    assert len(new) == 1 and isinstance(new[0], threading.Timer) and new[0].daemon
    assert sched._open_jobs.acquire(timeout=10)  # released after the delay, as snakemake's own
    new[0].join(timeout=10)
    assert not new[0].is_alive()


def test_a_scheduler_without_the_method_is_left_alone():
    class Other:
        pass

    assert not daemon_reevaluation(Other)
    assert not hasattr(Other, REEVALUATION)
    assert not daemon_reevaluation(None)  # the Snakefile's value when snakemake has no such module


def test_the_snakefile_applies_it(tmp_path):
    # a dry run parses the Snakefile in snakemake's own process; at exit the process reports
    # whether the scheduler's method is still snakemake's
    argv = snakemake_command(tmp_path, REPO / "config/tiny.yaml", "-n", "-q", cores=1)[len(SNAKEMAKE) :]
    probe = (
        "import atexit, sys\n"
        "import snakemake.scheduling.job_scheduler as js\n"
        f"orig = js.JobScheduler.{REEVALUATION}\n"
        "atexit.register(lambda: print('REEVALUATION', "
        f"'replaced' if js.JobScheduler.{REEVALUATION} is not orig else 'original', file=sys.stderr))\n"
        "from snakemake.cli import main\n"
        f"sys.argv = ['snakemake'] + {argv!r}\n"
        "main()\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=600, env=SNAKEMAKE_ENV, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "REEVALUATION replaced" in proc.stderr, proc.stderr[-3000:]
