"""The suite table (meshtrack.evaluation.suite_table): figures from the evaluate stage's files, failed rows, median and worst."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from meshtrack.evaluation.evaluate import write_metrics_json, write_per_frame_csv
from meshtrack.evaluation.suite_table import (
    aims,
    collect,
    error_slope,
    first_frame_above,
    render_markdown,
    summarize,
    write_suite,
)


def fake_evaluation(root: Path, seq: str, variant: str, errors_mm, eov_pct, max_mm: float) -> None:
    base = root / "results" / seq / "dis" / variant
    e = np.asarray(errors_mm, dtype=float)
    write_per_frame_csv(
        base / "per_frame.csv",
        {"frame": np.arange(len(e), dtype=float), "error_mean_mm": e, "eov_pct": np.asarray(eov_pct, dtype=float)},
    )
    write_metrics_json(
        base / "metrics.json",
        {
            "frames": len(e),
            "error": {
                "mean_mm": float(e.mean()),
                "max_mm": max_mm,
                "peak_mean_mm": float(e.max()),
                "last_frame_mean_mm": float(e[-1]),
            },
            "volume": {"volchg_pct": 1.25},
            "mqlt": {"mean": 0.05, "frame0": 0.04},
            "eov": {"mean_pct": float(np.mean(eov_pct)), "max_pct": float(np.max(eov_pct))},
            "time": {"seconds_per_frame_pair": 3.5},
        },
    )


def test_slope_and_first_frame_are_exact():
    assert error_slope(2.0 + 0.5 * np.arange(10)) == pytest.approx(0.5, abs=1e-12)
    assert error_slope([5.0, np.nan, 5.0, 5.0]) == pytest.approx(0.0, abs=1e-12)
    assert error_slope([np.nan, 3.0]) is None
    assert first_frame_above([1, 5, 12, 30], 10.0) == 2
    assert first_frame_above([1, np.nan, 3], 10.0) is None


def test_rows_failed_rows_median_and_worst(tmp_path):
    # three sequences: a steady one, a drifting one, one whose evaluation is missing (its log says why)
    fake_evaluation(tmp_path, "steady", "step_b", [5.0] * 8, [2.0] * 8, max_mm=20.0)
    fake_evaluation(tmp_path, "drift", "step_b", 5.0 + 2.0 * np.arange(8), [2, 4, 8, 11, 15, 20, 25, 30], 900.0)
    log = tmp_path / "logs" / "broken" / "check.log"
    log.parent.mkdir(parents=True)
    log.write_text(
        "12:00 INFO check: start, overlap error: 0.1\n"  # a figure named error is no error
        "12:01 ERROR check failed: datasets/broken/scan.ply: not a PLY file\n"
    )
    crash = tmp_path / "logs" / "crashed" / "dis" / "step_b" / "track.log"
    crash.parent.mkdir(parents=True)
    crash.write_text(
        "12:00 ERROR track failed with an internal error\nTraceback (most recent call last):\n"
        '  File "x.py", line 1, in <module>\nnumpy.linalg.LinAlgError: Singular matrix\n'
    )
    rows = collect(tmp_path / "results", tmp_path / "logs", ["steady", "drift", "broken"], "dis", ["step_b"])
    by = {r["sequence"]: r for r in rows}
    assert by["steady"]["slope_mm_per_frame"] == pytest.approx(0.0, abs=1e-9)
    assert by["drift"]["slope_mm_per_frame"] == pytest.approx(2.0, abs=1e-9)
    assert by["drift"]["mean_mm"] == pytest.approx(12.0)
    assert by["drift"]["max_over_mean"] == pytest.approx(75.0)
    assert by["drift"]["first_eov_over_10"] == 3
    assert by["steady"]["first_eov_over_10"] is None
    assert by["drift"]["mqlt_delta"] == pytest.approx(0.01)
    assert by["broken"]["status"] == "failed" and "scan.ply: not a PLY file" in by["broken"]["reason"]
    crashed = collect(tmp_path / "results", tmp_path / "logs", ["crashed"], "dis", ["step_b"])[0]
    assert crashed["status"] == "failed" and crashed["reason"].endswith(
        "internal error (numpy.linalg.LinAlgError: Singular matrix)"
    ), crashed
    quiet = collect(tmp_path / "results", tmp_path / "logs", ["nothing_yet"], "dis", ["step_b"])[0]
    assert quiet["status"] == "not run" and "no evaluation" in quiet["reason"]  # no log, no error
    s = summarize(rows, "step_b")
    assert (s["ok"], s["failed"]) == (2, 1)
    assert s["median"]["mean_mm"] == pytest.approx((5.0 + 12.0) / 2)
    assert s["worst"]["sequence"] == "broken"  # a failed sequence is the worst row
    md = render_markdown(rows)
    assert "| broken | ST-AB | **failed** |" in md and "not a PLY file" in md
    assert "| ST-AB median | 2 ok, 1 failed or not run |" in md
    # the aims: steady holds all three (E_ov 2 %, slope 0, 20 mm = 4 x 5 mm), drift none; broken never
    a = aims(rows, "step_b")
    assert [(e["held"], e["missed"]) for e in a["per_sequence"]] == [(["steady"], ["drift", "broken"])] * 3
    assert a["median_held"] and not a["worst_held"]  # median 8.5 mm; the worst row failed
    assert "- ST-AB, E_ov <= 5 % on every frame: 1 of 3 (not: drift, broken)" in md
    assert "- ST-AB, median mean error <= 12 mm: yes; worst <= 25 mm: no" in md
    ok_rows = [r for r in rows if r["sequence"] != "broken"]
    assert aims(ok_rows, "step_b")["worst_held"]  # drift's 12 mm is the worst, within 25

    write_suite(rows, tmp_path / "results" / "suite")
    with open(tmp_path / "results" / "suite.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["sequence"] for r in table] == ["steady", "drift", "broken"]
    assert [r["status"] for r in table] == ["ok", "ok", "failed"]
    assert float(table[1]["slope_mm_per_frame"]) == pytest.approx(2.0)
    png = (tmp_path / "results" / "suite.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    assert not list((tmp_path / "results").glob(".*tmp*"))  # atomic writers left nothing behind
    json.dumps(rows, allow_nan=False)  # rows are JSON-ready (None, not NaN)


@pytest.mark.slow
def test_tiny_suite_runs_every_sequence_and_a_broken_one_is_a_failed_row(tmp_path, repo):
    """bench/bench_suite.py on config/suite_tiny.yaml plus a dataset whose scan is broken: the two
    synthetic sequences are tracked and evaluated (their multi-piece and quad templates through
    segmentation, markers and refine), the broken one is a failed row naming its file."""
    import subprocess
    import sys

    import yaml
    from helpers import make_ball_dataset

    broken = tmp_path / "broken_data"
    make_ball_dataset(broken)
    (broken / "scan.ply").write_text("not a mesh\n")
    extra = tmp_path / "broken.yaml"
    extra.write_text(yaml.safe_dump({"sequences": {"broken": {"path": str(broken)}}}))
    before = sorted((p.relative_to(broken), p.stat().st_mtime_ns) for p in broken.rglob("*"))
    work = tmp_path / "work"
    proc = subprocess.run(
        [
            sys.executable,
            str(repo / "bench" / "bench_suite.py"),
            "--configfile",
            str(repo / "config" / "suite_tiny.yaml"),
            str(extra),
            "--workdir",
            str(work),
        ],
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    with open(work / "results" / "suite.csv", newline="") as f:
        rows = {(r["sequence"], r["variant"]): r for r in csv.DictReader(f)}
    assert set(rows) == {(s, v) for s in ("brisk_quad", "crouch_hair", "broken") for v in ("rawfl", "step_a", "step_b")}
    for seq in ("brisk_quad", "crouch_hair"):
        for v in ("rawfl", "step_a", "step_b"):
            r = rows[(seq, v)]
            assert r["status"] == "ok", r
            m = json.loads((work / "results" / seq / "dis" / v / "metrics.json").read_text())
            assert float(r["mean_mm"]) == pytest.approx(m["error"]["mean_mm"], rel=1e-9)
            assert float(r["max_vertex_mm"]) >= float(r["peak_mm"]) >= float(r["mean_mm"]) > 0
    for v in ("rawfl", "step_a", "step_b"):
        assert rows[("broken", v)]["status"] == "failed"
        assert "scan.ply" in rows[("broken", v)]["reason"], rows[("broken", v)]
    # the template's two pieces (body, hair cap) each hold a marker
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from meshtrack.data.dataset import Dataset

    V, F = Dataset(work / "datasets" / "crouch_hair", check_frames=False).scan
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]]])
    _, piece = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(V),) * 2))
    markers = json.loads((work / "results" / "crouch_hair" / "dis" / "markers" / "markers.json").read_text())
    assert piece.max() == 1 and set(piece[np.asarray(markers["markers"])]) == {0, 1}
    md = (work / "results" / "suite.md").read_text()
    assert "| broken | ST-AB | **failed** |" in md and "ST-AB median | 2 ok, 1 failed or not run" in md
    assert sorted((p.relative_to(broken), p.stat().st_mtime_ns) for p in broken.rglob("*")) == before
