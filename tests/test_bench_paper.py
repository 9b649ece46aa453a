"""bench/bench_paper.py (`make paper`) at a tiny scale: the frame limit of one flow method through
every stage (flows, tracking, markers, evaluation, Table 1), a failed row that does not take
down the rest, results/paper.md, and a changed limit re-running only that method's jobs."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml
from workflow_utils import SNAKEMAKE_ENV, snakemake_command


@pytest.mark.slow
def test_paper_bench_at_a_tiny_scale(tmp_path, repo):
    """config/tiny.yaml cut to 4 frames, brox limited to 3 (flow.max_frames), Table 1 with DIS as
    the reference and ST-AB rows for brox and lk, lk's motion a broken file (evaluate.motions).
    Measured: 2.7 min on 2 busy cores (load 5)."""
    work = tmp_path / "work"
    broken = work / "broken.npz"
    broken.parent.mkdir(parents=True)
    broken.write_text("not a motion\n")
    extra = tmp_path / "extra.yaml"
    extra.write_text(yaml.safe_dump({"evaluate": {"motions": {"lk/step_b": str(broken)}}}))
    cmd = [sys.executable, str(repo / "bench" / "bench_paper.py"), "--configfile", str(repo / "config/tiny.yaml")]
    cmd += [str(extra), "--frames", "4", "--max-frames", "brox=3", "--table1-reference", "dis"]
    cmd += ["--table1-methods", "dis", "brox", "lk", "--workdir", str(work), "--sample-seconds", "0.5"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1500, env=SNAKEMAKE_ENV)
    assert proc.returncode == 1, proc.stdout[-3000:] + proc.stderr[-3000:]  # lk's row failed, the rest ran
    res = work / "results" / "tiny"
    # brox: flow pairs 0-1 only, 3 frames tracked and evaluated; dis: all 4
    for cam in ("cam00", "cam03"):
        assert sorted(p.name for p in (res / "flow/brox" / cam).glob("*.exr")) == ["000000.exr", "000001.exr"]
        assert len(list((res / "flow/dis" / cam).glob("*.exr"))) == 3
    for method, variant, n in [("brox", "step_a", 3), ("brox", "step_b", 3), ("dis", "step_b", 4), ("dis", "rawfl", 4)]:
        with np.load(res / method / variant / "motion.npz") as z:
            assert z["vertices"].shape[0] == n, (method, variant)
        if (method, variant) == ("brox", "step_a"):
            continue  # tracked for the markers, not a row of Table 1: not evaluated
        m = json.loads((res / method / variant / "metrics.json").read_text())
        assert m["frames"] == n and m["error"]["mean_mm"] > 0
        with open(res / method / variant / "per_frame.csv", newline="") as f:
            assert len(list(csv.DictReader(f))) == n
    assert len(list((res / "brox/step_b/meshes").glob("*.ply"))) == 3
    assert json.loads((res / "brox/markers/markers.json").read_text())["frames_judged"] <= 3
    assert not (res / "brox/rawfl").exists()  # DIS is the reference: brox needs ST-A (markers) and ST-AB only
    # paper.md: Table 1 with the frames column and the failed row, stage times, memory, machine
    md = (work / "results" / "paper.md").read_text()
    assert re.search(r"^\| ST-AB \(BR\) \| 3 \| \d", md, re.M) and re.search(r"^\| ST-AB \(DIS\) \| 4 \| \d", md, re.M)
    assert re.search(r"^\| RAWFL \(DIS\) \| 4 \|", md, re.M)
    lk = next(ln for ln in md.splitlines() if ln.startswith("| ST-AB (LK) |"))
    assert "failed: " in lk and "evaluate" in lk, lk
    assert "brox tracks frames 0-2 of 4" in md
    # snakemake's table1 waits for lk's row: the script drew the table and figures of the rows that stand
    assert not (res / "table1.md").exists()
    assert "`results/paper/tiny/fig5.png`" in md and (work / "results/paper/tiny/fig5.png").stat().st_size > 10000
    with open(work / "results/paper/tiny/table1.csv", newline="") as f:
        status = {r["label"]: r["status"] for r in csv.DictReader(f)}
    assert status["ST-AB (BR)"] == "ok" and status["ST-AB (LK)"].startswith("failed")
    assert re.search(r"^\| flow \(brox\) \| 4 \| \d+ \|", md, re.M) and re.search(r"^\| synthesize \| 1 \|", md, re.M)
    peak = float(re.search(r"whole run, sampled: (\d+) MB", md).group(1))
    largest = float(re.search(r"largest job: (\d+) MB", md).group(1))
    assert 100 < largest <= peak < 8000  # the tree holds at least the largest job (measured: 464 of 864 MB)
    assert re.search(r"Machine: .+, \d+ cores, [\d.]+ GB RAM", md) and re.search(r"Wall time: \d+ s", md)
    # a changed limit re-runs brox's tracking and what follows it, nothing of dis, no flow
    cfg = work / "results" / "paper.config.yaml"
    doc = yaml.safe_load(cfg.read_text())
    doc["flow"]["max_frames"]["brox"] = 2
    doc["evaluate"]["motions"] = {}  # lk's row now tracked instead: its jobs are expected too
    cfg.write_text(yaml.safe_dump(doc, sort_keys=False))  # key order too: snakemake compares params as written
    dry = subprocess.run(
        snakemake_command(work, cfg, "-n", "results/tiny/table1.md"), capture_output=True, text=True, env=SNAKEMAKE_ENV
    )
    assert dry.returncode == 0, dry.stdout[-3000:] + dry.stderr[-3000:]
    jobs = re.findall(r"^rule (\w+):\n(?:    .*\n)*?    wildcards: (.*)$", dry.stdout, re.M)
    assert jobs, dry.stdout[-3000:]
    methods = {w.split("method=")[1].split(",")[0] for _, w in jobs if "method=" in w}
    assert methods == {"brox", "lk"}, jobs
    brox = {r for r, w in jobs if "method=brox" in w}
    assert brox == {"track", "markers", "track_step_b", "evaluate"}, jobs  # flows of pair 0 exist already
