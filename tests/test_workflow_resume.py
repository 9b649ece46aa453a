"""Interrupted and repeated runs (issue 16): a run SIGKILLed in the middle of a long stage,
unlocked and rerun as a user would, ends with the same outputs as a clean run; two clean runs
are the same bits. Timing figures (keys naming seconds or time) are left out of the comparison.

The target is Step B's motion of the tiny ball dataset (check, silhouettes, hull, align,
refine, DIS flows, Step A, markers, Step B: 15 jobs, about 45 s a run on 2 cores)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from workflow_utils import SNAKEMAKE_ENV, run_snakemake, snakemake_command, write_config

pytestmark = pytest.mark.slow  # runs snakemake

TARGET = "results/ball/dis/step_b/motion.npz"


def is_timing(key: str) -> bool:
    return "seconds" in key or key == "time" or key.startswith("time_")


LAST_BIT = {"icp_rmse_m"}  # Open3D's ICP inlier RMSE (a threaded sum): measured 0.019365783694901332
# against ...325 in two clean runs, the only figure apart from timing; compared to 12 digits


def without_timing(x):
    if isinstance(x, dict):
        return {
            k: (float(f"{v:.12g}") if k in LAST_BIT else without_timing(v)) for k, v in x.items() if not is_timing(k)
        }
    if isinstance(x, list):
        return [without_timing(v) for v in x]
    return x


def fingerprint(results: Path) -> dict:
    """Every file under results/ by relative path: JSON and NPZ without timing keys, other
    files by their bytes (Snakemake's own timestamp files left out)."""
    out = {}
    for p in sorted(results.rglob("*")):
        if not p.is_file() or p.name == ".snakemake_timestamp":
            continue
        rel = str(p.relative_to(results))
        if p.suffix == ".json":
            out[rel] = json.dumps(without_timing(json.loads(p.read_text())), sort_keys=True)
        elif p.suffix == ".npz":
            with np.load(p) as z:
                out[rel] = {
                    k: hashlib.md5(z[k].tobytes()).hexdigest() + str(z[k].dtype) + str(z[k].shape)
                    for k in z.files
                    if not is_timing(k)
                }
        else:
            out[rel] = hashlib.md5(p.read_bytes()).hexdigest()
    return out


def differences(a: dict, b: dict) -> list[str]:
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    from helpers import make_ball_dataset

    root = tmp_path_factory.mktemp("resume") / "ball"
    make_ball_dataset(root)
    return root


def workdir(base: Path, ball: Path) -> tuple[Path, Path]:
    base.mkdir()
    return base, write_config(base / "cfg.yaml", {"sequences": {"ball": {"path": str(ball)}}})


@pytest.fixture(scope="module")
def clean(ball, tmp_path_factory):
    w, cfg = workdir(tmp_path_factory.mktemp("clean") / "w", ball)
    run_snakemake(w, cfg, TARGET)
    return fingerprint(w / "results")


def test_two_clean_runs_are_the_same_bits(ball, clean, tmp_path):
    w, cfg = workdir(tmp_path / "again", ball)
    run_snakemake(w, cfg, TARGET)
    again = fingerprint(w / "results")
    assert len(clean) > 30  # measured 38 files: masks, hull, align, flows, motions, markers
    assert differences(clean, again) == []


def test_a_run_killed_in_the_alignment_resumes_to_the_clean_result(ball, clean, tmp_path):
    w, cfg = workdir(tmp_path / "killed", ball)
    proc = subprocess.Popen(
        snakemake_command(w, cfg, TARGET, lock=True),
        env=SNAKEMAKE_ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    align_log = w / "logs/ball/align.log"

    def logged(text: str) -> bool:
        return align_log.exists() and text in align_log.read_text()

    # killed the moment the alignment logs its start: the kill lands inside the stage however fast
    # the machine (no fixed sleep; the ball's alignment measured 1.7 s from start to done here)
    deadline = time.monotonic() + 300
    while not logged("align: start") and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before the alignment started"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert not logged("align: done"), "the kill came after the alignment had finished"
    res = w / "results/ball"
    assert (res / "hull/000000.ply").is_file()
    # nothing half-written under a final name (Snakemake made the folder before the job)
    assert [p.name for p in (res / "align").rglob("*") if not p.name.startswith(".")] == []
    # as a user would: the same command says the directory is locked; --unlock; the same command
    locked = run_snakemake(w, cfg, TARGET, lock=True, check=False)
    assert locked.returncode != 0 and "--unlock" in locked.stdout + locked.stderr
    run_snakemake(w, cfg, "--unlock", lock=True)
    rerun = run_snakemake(w, cfg, TARGET, lock=True)
    assert "silhouettes_ball" not in rerun.stdout + rerun.stderr  # finished jobs are not redone
    assert differences(clean, fingerprint(w / "results")) == []
    leftovers = [str(p) for p in w.rglob("*.tmp*")]
    assert leftovers == [], leftovers
