"""The pipeline on a real SLURM: a private single-node cluster (tests/slurm_cluster.py)
runs whatever `rule all` builds for two sequences through `--executor slurm`
(profiles/slurm), and the outputs equal a local run's.

The two sequences are, by default, two tiny generated ball datasets
(tests/helpers.make_ball_dataset, `sequences.<name>.path`). Point the test at
another config with MESHTRACK_SLURM_TEST_CONFIG=<yaml> (e.g. two tiny synthetic
sequences and the full pipeline); it is run as given, from a fresh working
directory. Skipped, with the reason, where a cluster cannot be started (not
root, slurm-wlm/munge not installed); MESHTRACK_KEEP_SLURM=1 keeps the
cluster's directory (slurm.conf, daemon logs) for a post-mortem.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import make_ball_dataset
from slurm_cluster import SlurmCluster, SlurmStartError, why_unavailable
from workflow_utils import REPO, SNAKEMAKE, write_config

pytestmark = pytest.mark.slow

SUBMITTED = re.compile(r"Job (\S+) has been submitted with SLURM jobid (\S+) \(log: (.+?)\)\.?$", re.M)
RUN_ID = re.compile(r"SLURM run ID: (\S+)")


# ---------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def slurm():
    reason = why_unavailable()
    if reason:
        print(f"\ntest_slurm skipped: {reason}", file=sys.stderr)
        pytest.skip(reason)
    cluster = SlurmCluster()
    try:
        cluster.start()
    except SlurmStartError as exc:  # root and packages present: a real failure
        pytest.fail(f"could not start the private SLURM cluster: {exc}")
    try:
        yield cluster
    finally:
        cluster.stop()


@pytest.fixture(scope="module")
def two_sequences(tmp_path_factory) -> Path:
    """The config file of the two sequences (see the module docstring)."""
    given = os.environ.get("MESHTRACK_SLURM_TEST_CONFIG")
    if given:
        return Path(given).resolve()
    data = tmp_path_factory.mktemp("slurm-data")
    make_ball_dataset(data / "ball_a", n_cams=3, frames=2)
    make_ball_dataset(data / "ball_b", n_cams=4, frames=2, step=(0.0, 0.02, 0.0))
    return write_config(
        data / "two.yaml",
        {
            "sequences": {
                "ball_a": {"path": str(data / "ball_a")},
                # a per-sequence stage override travels to the cluster job like any parameter
                "ball_b": {"path": str(data / "ball_b"), "check": {"decode_all": False}},
            },
            "flow": {"methods": ["dis"]},
            "report": {"methods": ["dis"]},
        },
    )


@pytest.fixture(scope="module")
def local_run(two_sequences, tmp_path_factory) -> Path:
    wd = tmp_path_factory.mktemp("local")
    proc = snakemake(wd, two_sequences, "--profile", str(REPO / "profiles/default"), "--cores", "2")
    assert proc.returncode == 0, proc.stdout[-6000:]
    return wd


def snakemake(workdir: Path, configfile: Path, *args: str, env=None, timeout=900):
    cmd = [
        *SNAKEMAKE,
        "-s",
        str(REPO / "Snakefile"),
        "--directory",
        str(workdir),
        "--configfile",
        str(configfile),
        *args,
    ]
    return subprocess.run(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=timeout,
        cwd=workdir,
        env=dict(env or os.environ, PYTHONDONTWRITEBYTECODE="1"),
    )


def run_on_slurm(cluster: SlurmCluster, workdir: Path, configfile: Path, *extra: str):
    """snakemake --profile profiles/slurm, sized to the one node, checking status quickly."""
    return snakemake(
        workdir,
        configfile,
        "--profile",
        str(REPO / "profiles/slurm"),
        # the cluster is one node: no job may ask for more than it has
        "--cores",
        str(cluster.cpus),
        "--resources",
        f"mem_mb={cluster.memory_mb}",
        # tiny jobs: poll every few seconds instead of the profile's 40 s
        "--slurm-init-seconds-before-status-checks",
        "2",
        "--seconds-between-status-checks",
        "2",
        "--slurm-keep-successful-logs",
        *extra,
        env=cluster.env(),
    )


# ---------------------------------------------------------------- log parsing
def planned_jobs(log: str) -> set[tuple[str, str]]:
    """(rule, output) of every job a snakemake log announces (`rule x:` ... `output: ...`)."""
    jobs, rule = set(), None
    for line in log.splitlines():
        m = re.match(r"^\s*(local)?rule (\S+):\s*$", line)
        if m:
            rule = None if m.group(1) else m.group(2)
            continue
        m = re.match(r"^\s+output: (.+)$", line)
        if m and rule:
            jobs.add((rule, m.group(1).strip()))
            rule = None
    return jobs


def finished_rules(log: str) -> list[str]:
    return re.findall(r"Finished jobid: \S+ \(Rule: (\S+)\)", log)


def check_went_through_slurm(cluster: SlurmCluster, proc) -> list[tuple[str, str, Path]]:
    log = proc.stdout
    assert proc.returncode == 0, f"snakemake on SLURM failed:\n{log[-8000:]}\n{cluster.logs_tail()}"
    subs = [(j, s, Path(p)) for j, s, p in SUBMITTED.findall(log)]
    assert subs, f"no job was submitted to SLURM:\n{log[-4000:]}"
    assert "array job" not in log.lower(), "array jobs were submitted"
    slurm_ids = [s for _, s, _ in subs]
    assert all(s.isdigit() for s in slurm_ids) and len(set(slurm_ids)) == len(slurm_ids)
    # sacct-free evidence: slurmctld itself lists every job, done, under this run's name
    run_id = RUN_ID.search(log).group(1)
    known = cluster.jobs()
    for s in slurm_ids:
        assert s in known, f"SLURM does not know job {s}: {known}"
        assert known[s]["state"] == "COMPLETED" and known[s]["name"] == run_id, known[s]
    # every job the workflow ran, ran inside one of those SLURM jobs
    inside = set()
    for _, _s, path in subs:
        assert path.is_file(), f"SLURM log {path} missing"
        inside |= planned_jobs(path.read_text())
    planned = planned_jobs(log)
    assert planned and planned == inside, (planned, inside)
    assert len([r for r in finished_rules(log) if r != "all"]) == len(planned)
    return subs


# ---------------------------------------------------------------- result comparison
def result_files(wd: Path) -> dict[str, Path]:
    out = {}
    for top in ("results", "datasets"):
        base = wd / top
        if base.is_dir():
            out |= {str(p.relative_to(wd)): p for p in sorted(base.rglob("*")) if p.is_file()}
    return out


# Run times and memory differ from run to run (and from node to node): left out of the comparison.
def _is_timing(key: str) -> bool:
    return key == "time" or key.startswith("time_") or "seconds" in key or key.endswith("_rss_mb")


def _normalise(obj, wd: str):
    if isinstance(obj, dict):
        return {k: _normalise(v, wd) for k, v in obj.items() if not _is_timing(k)}
    if isinstance(obj, list):
        return [_normalise(v, wd) for v in obj]
    if isinstance(obj, str):
        return obj.replace(wd, "<workdir>")
    if isinstance(obj, float):
        # multi-threaded reductions (ICP, BLAS) sum in another order with another thread
        # count: the last bits of a float may differ, nothing more
        return float(f"{obj:.9g}")
    return obj


def same_content(a: Path, wa: Path, b: Path, wb: Path) -> bool:
    """Equal bytes, or equal once the working directory's own path is taken out (text);
    JSON by value; NPZ by its arrays (a zip member carries its write time)."""
    if a.suffix == ".npz":
        with np.load(a) as x, np.load(b) as y:
            return sorted(x.files) == sorted(y.files) and all(
                np.array_equal(x[k], y[k], equal_nan=x[k].dtype.kind in "fc") for k in x.files if not _is_timing(k)
            )
    if a.suffix == ".csv":  # per-frame tables: all but the run-time columns
        import csv

        ra, rb = (list(csv.DictReader(p.open())) for p in (a, b))
        return len(ra) == len(rb) and all(
            {k: v for k, v in x.items() if not _is_timing(k)} == {k: v for k, v in y.items() if not _is_timing(k)}
            for x, y in zip(ra, rb)
        )
    if a.name == "index.html":  # the report page shows the run times: its other files are compared
        return True
    ba, bb = a.read_bytes(), b.read_bytes()
    if ba == bb:
        return True
    if a.suffix == ".json":
        return _normalise(json.loads(ba), str(wa)) == _normalise(json.loads(bb), str(wb))
    try:
        return ba.decode().replace(str(wa), "<workdir>") == bb.decode().replace(str(wb), "<workdir>")
    except UnicodeDecodeError:
        return False


def assert_same_results(local: Path, remote: Path, subset: bool = False):
    """The remote run's results equal the local run's (all of them, or with ``subset``
    the ones the remote run made)."""
    la, lb = result_files(local), result_files(remote)
    assert la and lb, "a run produced nothing to compare"
    if subset:
        assert set(lb) <= set(la), sorted(set(lb) - set(la))
        la = {k: la[k] for k in lb}
    assert sorted(la) == sorted(lb), sorted(set(la) ^ set(lb))
    differ = [k for k in la if not same_content(la[k], local, lb[k], remote)]
    assert not differ, f"outputs differ between the local and the SLURM run: {differ}"


# ---------------------------------------------------------------- tests
def test_pipeline_on_slurm_equals_local_run(slurm, two_sequences, local_run, tmp_path):
    proc = run_on_slurm(slurm, tmp_path, two_sequences)
    subs = check_went_through_slurm(slurm, proc)
    print("SLURM job ids:", " ".join(f"{s} (snakemake job {j})" for j, s, _ in subs))
    assert_same_results(local_run, tmp_path)
    # the per-sequence logs and benchmarks were written by the jobs on the node
    for seq in yaml.safe_load(two_sequences.read_text())["sequences"]:
        assert any((tmp_path / "logs" / seq).rglob("*.log")), seq
        assert any((tmp_path / "benchmarks" / seq).rglob("*.tsv")), seq
    # a second run finds everything done and submits nothing
    again = run_on_slurm(slurm, tmp_path, two_sequences)
    assert again.returncode == 0 and "Nothing to be done" in again.stdout
    assert not SUBMITTED.search(again.stdout)


def test_grouped_jobs_on_slurm_equal_local_run(slurm, two_sequences, local_run, tmp_path):
    """The check jobs of both sequences bundled into SLURM group jobs (two per job), on top
    of the profile's own groups."""
    profile = yaml.safe_load((REPO / "profiles/slurm/config.yaml").read_text())
    groups = [g for g in profile.get("groups", []) if not g.startswith("check=")] + ["check=check"]
    components = [g for g in profile.get("group-components", []) if not g.startswith("check=")] + ["check=2"]
    # the stages up to the silhouettes suffice to show the grouping
    targets = [
        f"results/{seq}/{what}"
        for seq in yaml.safe_load(two_sequences.read_text())["sequences"]
        for what in ("check.json", "silhouettes/cam00.json", "silhouettes/cam01.json")
    ]
    proc = run_on_slurm(
        slurm, tmp_path, two_sequences, *targets, "--groups", *groups, "--group-components", *components
    )
    subs = check_went_through_slurm(slurm, proc)
    print("SLURM job ids:", " ".join(f"{s} (group {j})" for j, s, _ in subs))
    grouped = [
        p
        for _, _, p in subs
        if p.parent.name.startswith("group_check") or any(part.startswith("group_check") for part in p.parts)
    ]
    assert grouped, [str(p) for _, _, p in subs]
    n_check = sum(1 for r in finished_rules(proc.stdout) if r == "check")
    assert len(grouped) == (n_check + 1) // 2, (n_check, grouped)
    # the per-camera silhouette jobs went out bundled too (the rules' own group, the profile's components)
    assert any(part.startswith("group_silhouettes") for _, _, p in subs for part in p.parts), [
        str(p) for _, _, p in subs
    ]
    assert_same_results(local_run, tmp_path, subset=True)


def test_skip_reasons_say_what_is_missing(monkeypatch):
    """Where the cluster cannot start, the SLURM tests are skipped with a reason that says why."""
    import shutil

    import slurm_cluster

    real_which = shutil.which
    monkeypatch.setattr(
        slurm_cluster.shutil, "which", lambda exe, path=None: None if exe == "slurmctld" else real_which(exe, path=path)
    )
    assert "slurmctld not found" in slurm_cluster.why_unavailable()
    assert "apt-get install slurm-wlm munge" in slurm_cluster.why_unavailable()
    monkeypatch.setattr(slurm_cluster.shutil, "which", lambda exe, path=None: f"/usr/bin/{exe}")
    monkeypatch.setattr(slurm_cluster.os, "geteuid", lambda: 1000)
    assert slurm_cluster.why_unavailable().startswith("not root")
    monkeypatch.setattr(slurm_cluster.os, "geteuid", lambda: 0)
    assert slurm_cluster.why_unavailable() is None
