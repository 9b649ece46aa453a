"""Table 1 and Figs. 5 and 6: rows, the paper's figures beside ours, plots."""

import csv
import io

import numpy as np
import pytest

from meshtrack.evaluation.paper_table import (
    PAPER,
    plot_fig5,
    plot_fig6,
    render_markdown,
    row_values,
    table_csv,
    table_rows,
)


def test_rows_are_the_papers_plus_extra_methods():
    rows = table_rows("brox", ["brox", "ba", "lk", "dis", "ba"])
    assert [(r["method"], r["variant"]) for r in rows] == [
        ("brox", "rawfl"),
        ("brox", "step_a"),
        ("brox", "step_b"),
        ("ba", "step_b"),
        ("lk", "step_b"),
        ("dis", "step_b"),
    ]
    assert [r["label"] for r in rows] == [
        "RAWFL (BR)",
        "ST-A (BR)",
        "ST-AB (BR)",
        "ST-AB (BA)",
        "ST-AB (LK)",
        "ST-AB (DIS)",
    ]
    assert [r["paper"]["error_mm"] if r["paper"] else None for r in rows] == [98.66, 49.39, 26.45, 35.28, 76.24, None]
    # another reference: its ST-AB row has no paper figure, RAWFL/ST-A keep the paper's (Brox) ones
    rows = table_rows("dis", ["brox", "ba", "lk"])
    assert [(r["method"], r["variant"]) for r in rows][:4] == [
        ("dis", "rawfl"),
        ("dis", "step_a"),
        ("dis", "step_b"),
        ("brox", "step_b"),
    ]
    assert rows[0]["paper"]["error_mm"] == 98.66 and rows[2]["paper"] is None
    assert rows[3]["paper"]["time_s"] == 111.0


def test_paper_figures_are_table_1():
    got = {v["label"]: (v["time_s"], v["volchg_pct"], v["mqlt"], v["error_mm"]) for v in PAPER.values()}
    assert got == {
        "RAWFL": (109, 17.65, 0.46, 98.66),
        "ST-A": (111, 4.97, 0.30, 49.39),
        "BR / ST-AB": (111, 2.79, 0.035, 26.45),
        "BA": (426, 2.77, 0.029, 35.28),
        "LK": (89, 10.73, 1.72, 76.24),
    }


def fake_metrics(error_mm, seconds=None, has_gt=True):
    return {
        "frames": 5,
        "cameras": ["cam00", "cam01"],
        "vertices": 642,
        "faces": 1280,
        "has_ground_truth": has_gt,
        "error": {"mean_mm": error_mm if has_gt else None, "peak_mean_mm": 2 * error_mm if has_gt else None},
        "volume": {"volchg_pct": 1.25},
        "mqlt": {"mean": 0.0421, "frame0": 0.04},
        "eov": {"mean_pct": 3.5},
        "iterations": {"mean": 2.0},
        "time": {
            "seconds_per_frame_pair": seconds,
            "track_seconds_per_frame_pair": seconds and seconds - 1,
            "flow_seconds_per_frame_pair": seconds and 1.0,
        },
    }


def test_markdown_has_every_row_with_ours_and_the_papers():
    rows = table_rows("brox", ["brox", "ba", "lk", "dis"])
    metrics = {
        (r["method"], r["variant"]): fake_metrics(10.0 + i, seconds=4.0 if i else None) for i, r in enumerate(rows)
    }
    md = render_markdown(
        "walk",
        rows,
        metrics,
        {"frames": 5, "cameras": 2, "vertices": 642, "faces": 1280, "image_size": "160x120", "has_ground_truth": True},
    )
    lines = [ln for ln in md.splitlines() if ln.startswith("| ") and "alternative" not in ln]
    assert len(lines) == 6
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
    assert [c[0] for c in cells] == [r["label"] for r in rows]
    assert all(len(c) == 13 for c in cells)
    assert all(c[1] == "5" for c in cells)  # the frames column: fake_metrics covers 5 frames
    assert cells[0][2] == "n/a" and cells[0][3] == "109 s"  # no benchmark: n/a, never a made-up time
    assert cells[1][2] == "4.0 s (3.0 + 1.0)"
    assert cells[2][8:10] == ["12.00 mm", "26.45 mm"]
    assert cells[3][4:8] == ["1.25 %", "2.77 %", "0.042 (0.040)", "0.029"]
    assert cells[5][3] == "—" and cells[5][9] == "—"  # DIS: the paper has no figure
    assert "160x120" in md
    # the CSV carries the same rows, machine-readable
    table = list(csv.DictReader(io.StringIO(table_csv(rows, metrics))))
    assert [r["label"] for r in table] == [r["label"] for r in rows]
    assert float(table[4]["error_mm"]) == 14.0 and float(table[4]["paper_error_mm"]) == 76.24
    assert table[0]["time_s"] == ""


def test_markdown_without_ground_truth_says_so():
    rows = table_rows("brox", ["brox"])
    metrics = {(r["method"], r["variant"]): fake_metrics(0.0, has_gt=False) for r in rows}
    md = render_markdown("take1", rows, metrics, {"frames": 5, "cameras": 2, "has_ground_truth": False})
    assert "no ground truth" in md
    assert row_values(metrics[("brox", "step_b")])["error_mm"] is None


def test_figures_are_written(tmp_path):
    F = 6
    cols = {"frame": np.arange(F, dtype=float), "error_mean_mm": np.linspace(5, 20, F), "eov_pct": np.linspace(1, 2, F)}
    plot_fig5({"brox": cols, "ba": cols, "lk": cols}, tmp_path / "fig5.png", "walk", "brox")
    no_gt = {"frame": cols["frame"], "error_mean_mm": np.full(F, np.nan), "eov_pct": cols["eov_pct"]}
    plot_fig6({"rawfl": no_gt, "step_a": no_gt, "step_b": no_gt}, tmp_path / "fig6.png", "walk", "brox")
    import cv2

    for name in ("fig5.png", "fig6.png"):
        img = cv2.imread(str(tmp_path / name))
        assert img is not None and img.shape[0] > 300 and img.shape[1] > 600


@pytest.mark.slow
def test_table1_and_report_targets_run_through_snakemake(tmp_path):
    """One run of the real workflow: `results/ball/table1.md` and `results/ball/brox/report` on a tiny
    dataset, with constructed motions named in evaluate.motions (so the test stands whether or not a
    track rule exists: configured motions replace the tracker's) and GT silhouettes for E_ov."""
    import json

    from helpers import make_ball_dataset
    from workflow_utils import run_snakemake, write_config

    root = tmp_path / "data" / "ball"
    make_ball_dataset(root, n_cams=3, frames=4, width=96, height=72)
    gt = np.load(root / "ground_truth" / "vertices.npy")
    faces = __import__("meshtrack.data.mesh", fromlist=["read_mesh"]).read_mesh(root / "scan.ply")[1]
    rows = table_rows("brox", ["brox", "ba", "lk", "dis"])
    shifts = {}
    motions = {}
    for i, r in enumerate(rows):
        d = 0.002 * i  # row i: the ground truth shifted by i * 2 mm
        shifts[(r["method"], r["variant"])] = d
        p = tmp_path / "motions" / f"{r['method']}_{r['variant']}.npz"
        p.parent.mkdir(parents=True, exist_ok=True)
        np.savez(
            p,
            vertices=(gt + np.float32(d) * np.array([1, 0, 0], np.float32)),
            faces=faces,
            overlap_error=np.zeros(4),
            iterations=np.full(4, 2.0),
        )
        motions[f"{r['method']}/{r['variant']}"] = str(p.relative_to(tmp_path))

    # benchmarks the track and flow stages would have written for brox/step_b
    def write_bench(path, s):
        return (
            path.parent.mkdir(parents=True, exist_ok=True),
            path.write_text(f"s\tmax_rss\n{s}\t50\n"),
        )

    write_bench(tmp_path / "benchmarks/ball/brox/step_b/track.tsv", 6.0)
    for k in range(3):
        write_bench(tmp_path / f"benchmarks/ball/flow/brox/cam{k:02d}.tsv", 1.0)
    cfg = write_config(
        tmp_path / "cfg.yaml",
        {
            "sequences": {"ball": {"path": str(root), "evaluate": {"silhouettes": "ground_truth", "motions": motions}}},
            "table1": {"methods": ["brox", "ba", "lk", "dis"]},
            "report": {"frames": [2], "cameras": ["cam01"], "preview_width": 48},
        },
    )
    run_snakemake(tmp_path, cfg, "results/ball/table1.md", "results/ball/brox/report")
    res = tmp_path / "results" / "ball"
    md = (res / "table1.md").read_text()
    for r in rows:
        m = json.loads((res / r["method"] / r["variant"] / "metrics.json").read_text())
        d_mm = 1000 * shifts[(r["method"], r["variant"])]
        assert m["error"]["mean_mm"] == pytest.approx(d_mm, abs=1e-3)
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| {r['label']} |"))
        assert f"{d_mm:.2f} mm" in line
    assert "98.66 mm" in md and "426 s" in md
    t = json.loads((res / "brox/step_b/metrics.json").read_text())["time"]
    assert t["seconds_per_frame_pair"] == pytest.approx((6.0 + 3.0) / 3)
    assert "| ST-AB (BR) | 4 | 3.0 s (2.0 + 1.0) | 111 s |" in md
    for fig in ("fig5.png", "fig6.png"):
        assert (res / fig).stat().st_size > 10000
    rep = res / "brox" / "report"
    assert (rep / "index.html").is_file() and (rep / "panels" / "000002_cam01.png").is_file()
    assert sorted(p.name for p in (rep / "video").glob("*.mp4")) == ["cam00.mp4", "cam01.mp4", "cam02.mp4"]
    assert (tmp_path / "logs/ball/brox/step_b/evaluate.log").read_text().count("frame 4 of 4") == 1
    # nothing left to do; a report-only parameter re-runs the report and nothing else
    dry = run_snakemake(tmp_path, cfg, "-n", "results/ball/table1.md", "results/ball/brox/report")
    assert "Nothing to be done" in dry.stdout + dry.stderr
    cfg2 = write_config(
        tmp_path / "cfg2.yaml",
        {
            **__import__("yaml").safe_load(cfg.read_text()),
            "report": {"frames": [1], "cameras": ["cam01"], "preview_width": 48},
        },
    )
    dry = run_snakemake(tmp_path, cfg2, "-n", "results/ball/table1.md", "results/ball/brox/report")
    out = dry.stdout + dry.stderr
    assert "rule report:" in out and "rule evaluate:" not in out and "rule table1:" not in out


def test_rows_of_different_frame_counts_and_a_failed_row():
    """A method flow.max_frames limits covers fewer frames: its row says how many, the table says
    rows differ; a row without an evaluation is a failed row (its reason shown), not a crash;
    the CSV carries frames and status; Fig. 5 draws the short curve where it ends."""
    rows = table_rows("dis", ["dis", "brox", "lk"])
    metrics = {(r["method"], r["variant"]): fake_metrics(10.0) for r in rows}
    metrics[("brox", "step_b")] = {**fake_metrics(8.0), "frames": 3}
    del metrics[("lk", "step_b")]
    rows[-1]["failed"] = "logs/w/lk/step_b/track.log: ERROR track step_b failed: boom"
    md = render_markdown("w", rows, metrics, {"frames": 5, "cameras": 2, "has_ground_truth": True})
    line = {r["label"]: next(ln for ln in md.splitlines() if ln.startswith(f"| {r['label']} |")) for r in rows}
    assert line["ST-AB (BR)"].split("|")[2].strip() == "3" and line["ST-AB (DIS)"].split("|")[2].strip() == "5"
    assert "failed: logs/w/lk/step_b/track.log: ERROR track step_b failed: boom" in line["ST-AB (LK)"]
    assert "76.24 mm" in line["ST-AB (LK)"]  # the paper's figure stays beside the failed row
    assert "Rows cover different frames" in md
    table = {r["label"]: r for r in csv.DictReader(io.StringIO(table_csv(rows, metrics)))}
    assert table["ST-AB (BR)"]["frames"] == "3" and table["ST-AB (BR)"]["status"] == "ok"
    assert table["ST-AB (LK)"]["status"].startswith("failed") and table["ST-AB (LK)"]["error_mm"] == ""
    # every row over the same frames: no such note
    same = {k: v for k, v in metrics.items() if k != ("brox", "step_b")}
    assert "Rows cover different frames" not in render_markdown("w", rows[:3], same, {"frames": 5})


def test_a_short_curve_is_labelled_with_its_frames(tmp_path, monkeypatch):
    import matplotlib.axes

    labels = []
    orig = matplotlib.axes.Axes.plot
    monkeypatch.setattr(
        matplotlib.axes.Axes, "plot", lambda self, *a, **k: labels.append(k.get("label")) or orig(self, *a, **k)
    )
    long = {"frame": np.arange(6.0), "error_mean_mm": np.linspace(5, 20, 6)}
    short = {"frame": np.arange(3.0), "error_mean_mm": np.linspace(5, 9, 3)}
    plot_fig5({"dis": long, "brox": short}, tmp_path / "fig5.png", "w", "dis")
    assert labels == ["DIS", "BR (frames 0-2 only)"]


def test_log_axis_only_when_one_curve_dwarfs_the_others_over_their_common_frames():
    from meshtrack.evaluation.paper_table import _log_axis

    walk = np.linspace(0.4, 20.0, 100)  # ST-AB of the paper walk: 0.4 -> 20 mm
    assert not _log_axis([walk, 2.0 * walk])  # ST-A twice ST-AB: a linear axis shows both
    assert _log_axis([walk, np.linspace(0.4, 1200.0, 100)])  # RAWFL 60x ST-AB's peak (1,200 vs 20 mm)
    # brox on frames 0-2 only (0.3 -> 0.4 mm) beside DIS over 100 frames: compared where both are
    assert not _log_axis([walk, np.array([0.3, 0.25, 0.4])])
    assert not _log_axis([walk, np.full(100, np.nan)])  # a curve without figures does not count
