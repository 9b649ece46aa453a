"""Evaluation of constructed motions against hand-computed values."""

import json
import math

import numpy as np
import pytest

from meshtrack.data.dataset import Dataset, silhouette_reader
from meshtrack.data.motion import Motion
from meshtrack.errors import DatasetError, MeshtrackError
from meshtrack.evaluation.evaluate import (
    evaluate_motion,
    json_clean,
    read_benchmark_seconds,
    read_per_frame_csv,
    timing,
    write_metrics_json,
    write_per_frame_csv,
)
from meshtrack.imaging.render import MeshScene


@pytest.fixture(scope="module")
def ds(ball_dataset):
    return Dataset(ball_dataset)


def motion_of(vertices, faces, iterations=None):
    n_frames = len(vertices)
    return Motion(
        vertices=np.asarray(vertices, dtype=np.float32),
        faces=faces,
        overlap_error=np.linspace(0.01, 0.03, n_frames),
        iterations=np.arange(n_frames, dtype=float) if iterations is None else iterations,
    )


def gt_silhouettes(ds):
    return silhouette_reader(ds.root / "ground_truth" / "silhouettes", ds.cameras)


def test_ground_truth_motion_has_zero_error_and_zero_overlap_error(ds):
    gt = np.asarray(ds.gt_vertices)
    cams = list(ds.cameras.values())
    summary, cols = evaluate_motion(motion_of(gt, ds.scan[1]), cams, gt_silhouettes(ds), gt=gt)
    assert summary["has_ground_truth"]
    assert summary["error"]["mean_mm"] == 0.0 and summary["error"]["max_mm"] == 0.0
    np.testing.assert_array_equal(cols["eov_pct"], 0.0)  # same mesh, same renderer as the GT masks
    # a translating ball keeps its volume and its triangles
    np.testing.assert_allclose(cols["volume_change_pct"], 0.0, atol=1e-5)  # float32 positions
    np.testing.assert_allclose(cols["mqlt"], cols["mqlt"][0], atol=1e-6)
    assert summary["mqlt"]["frame0"] == pytest.approx(summary["mqlt"]["mean"]) and summary["mqlt"]["mean"] > 0
    assert summary["volume"]["capped_holes"] == 0
    # frame 0 is excluded from the mean iteration count (it is the aligned scan)
    assert summary["iterations"]["mean"] == pytest.approx(np.mean(np.arange(1, len(gt))))


@pytest.mark.parametrize("d", [0.004, 0.025])
def test_a_mesh_shifted_by_d_has_error_d(ds, d):
    gt = np.asarray(ds.gt_vertices, dtype=np.float64)
    direction = np.array([2.0, -1.0, 2.0]) / 3.0  # unit length
    moved = gt + d * direction
    summary, cols = evaluate_motion(
        motion_of(moved, ds.scan[1]), list(ds.cameras.values()), gt_silhouettes(ds), gt=gt.astype(np.float32)
    )
    np.testing.assert_allclose(cols["error_mean_mm"], 1000 * d, rtol=1e-5)
    np.testing.assert_allclose(cols["error_max_mm"], 1000 * d, rtol=1e-5)
    assert summary["error"]["mean_mm"] == pytest.approx(1000 * d, rel=1e-5)
    # over a sphere |cos| averages 1/2 and |sin| pi/4: a shift is half along the normal, mostly along the surface
    np.testing.assert_allclose(cols["error_normal_mm"], 1000 * d / 2, rtol=0.005)  # measured: 0.02 %
    np.testing.assert_allclose(cols["error_tangential_mm"], 1000 * d * np.pi / 4, rtol=0.005)  # 0.01 %
    assert summary["error"]["tangential_mean_mm"] == pytest.approx(np.mean(cols["error_tangential_mm"]))
    assert summary["eov"]["mean_pct"] > 0  # the shifted ball no longer covers its silhouettes
    # the true mesh against its own silhouettes: no disagreement, whatever the motion's
    np.testing.assert_array_equal(cols["truth_eov_pct"], 0.0)
    assert summary["eov"]["truth_max_pct"] == 0.0 and summary["eov"]["truth_mean_pct"] == 0.0


def test_scaled_mesh_volume_change_and_per_vertex_error(ds):
    gt = np.asarray(ds.gt_vertices, dtype=np.float64)
    scales = np.array([1.0, 1.1, 0.9])
    c = gt.mean(axis=1, keepdims=True)
    scaled = c + (gt - c) * scales[:, None, None]
    _, cols = evaluate_motion(
        motion_of(scaled, ds.scan[1]), list(ds.cameras.values()), gt_silhouettes(ds), gt=gt.astype(np.float32)
    )
    np.testing.assert_allclose(cols["volume_change_pct"], 100 * np.abs(scales**3 - 1), rtol=1e-4, atol=1e-6)
    # the ball (radius 0.5, centred) scaled by s: every vertex moves by 0.5 |s - 1|
    r = np.linalg.norm(gt[0] - c[0], axis=1)
    np.testing.assert_allclose(cols["error_mean_mm"], 1000 * r.mean() * np.abs(scales - 1), rtol=1e-4)
    np.testing.assert_allclose(cols["error_max_mm"], 1000 * r.max() * np.abs(scales - 1), rtol=1e-4)
    # the ball's volume, close to the analytic sphere's (an icosphere is slightly smaller)
    assert cols["volume_l"][0] == pytest.approx(1000 * 4 / 3 * np.pi * 0.5**3, rel=0.03)
    # uniform scaling keeps the triangles' shapes
    np.testing.assert_allclose(cols["mqlt"], cols["mqlt"][0], rtol=1e-6)


def test_overlap_error_counts_disagreeing_pixels(ds):
    """E_ov = sum_k |S_mesh xor S_video| / sum_k |S_video|, checked on masks built by hand."""
    gt = np.asarray(ds.gt_vertices)
    cams = list(ds.cameras.values())
    faces = ds.scan[1]
    rendered = {(c.name, t): MeshScene(gt[t], faces).render(c).mask for c in cams for t in range(len(gt))}
    extra = np.zeros((cams[0].height, cams[0].width), bool)
    extra[2:7, 3:13] = True  # 50 pixels in a corner, away from the ball
    assert not (extra & rendered[(cams[0].name, 1)]).any()

    def silhouette(cam, t):
        m = rendered[(cam, t)].copy()
        if cam == cams[0].name and t == 1:
            m |= extra
        return m

    summary, cols = evaluate_motion(motion_of(gt, faces), cams, silhouette, gt=None)
    area = sum(int(rendered[(c.name, 1)].sum()) for c in cams) + 50
    assert cols["eov_pct"][1] == pytest.approx(100 * 50 / area)
    assert np.isnan(cols["truth_eov_pct"]).all() and summary["eov"]["truth_max_pct"] is None  # no ground truth
    assert cols["eov_pct"][0] == 0 and cols["eov_pct"][2] == 0
    a0 = int(rendered[(cams[0].name, 1)].sum()) + 50
    assert cols[f"eov_{cams[0].name}_pct"][1] == pytest.approx(100 * 50 / a0)
    assert cols[f"eov_{cams[1].name}_pct"][1] == 0
    assert np.isnan(cols["error_mean_mm"]).all()


def test_without_ground_truth_errors_are_null_in_strict_json(ds, tmp_path):
    gt = np.asarray(ds.gt_vertices)
    summary, cols = evaluate_motion(motion_of(gt, ds.scan[1]), list(ds.cameras.values()), gt_silhouettes(ds))
    summary["time"] = timing(len(gt), tmp_path / "missing.tsv", [])
    write_metrics_json(tmp_path / "m.json", summary)

    def no_nan(c):
        raise AssertionError(f"{c} in metrics.json")

    data = json.loads((tmp_path / "m.json").read_text(), parse_constant=no_nan)
    assert data["has_ground_truth"] is False and data["error"]["mean_mm"] is None
    assert data["time"]["seconds_per_frame_pair"] is None and data["time"]["track_seconds"] is None
    write_per_frame_csv(tmp_path / "pf.csv", cols)
    back = read_per_frame_csv(tmp_path / "pf.csv")
    assert list(back) == list(cols) and np.isnan(back["error_mean_mm"]).all()
    np.testing.assert_allclose(back["mqlt"], cols["mqlt"], rtol=1e-5)
    assert (tmp_path / "pf.csv").read_text().splitlines()[1].startswith("0,,")


def write_tsv(path, seconds, rss=100.0):
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time"]
    for s in np.atleast_1d(seconds):
        lines.append(f"{s}\t0:00:01\t{rss}\t1\t1\t1\t0\t0\t50\t1")
    path.write_text("\n".join(lines) + "\n")


def test_timing_from_benchmarks(tmp_path):
    write_tsv(tmp_path / "track.tsv", 10.0, rss=321.0)
    for k in range(4):
        write_tsv(tmp_path / "flow" / f"cam{k:02d}.tsv", 2.0)
    write_tsv(tmp_path / "flow" / "cam04.tsv", [1.0, 3.0])  # --benchmark-repeats: the mean, 2
    flows = [tmp_path / "flow" / f"cam{k:02d}.tsv" for k in range(5)]
    t = timing(6, tmp_path / "track.tsv", flows)
    assert t["track_seconds"] == 10.0 and t["flow_seconds"] == 10.0 and t["frame_pairs"] == 5
    assert t["seconds_per_frame_pair"] == pytest.approx(4.0)
    assert t["track_seconds_per_frame_pair"] == 2.0 and t["flow_seconds_per_frame_pair"] == 2.0
    assert t["track_source"] == "benchmark" and t["track_max_rss_mb"] == 321.0
    # missing benchmarks: NaN, never a guess; the tracker's own seconds stand in for its benchmark
    t = timing(6, tmp_path / "none.tsv", [tmp_path / "nowhere.tsv"], np.array([0, 1, 1, 1, 1, 1.0]))
    assert t["track_seconds"] == 5.0 and t["track_source"] == "motion.npz seconds"
    assert math.isnan(t["flow_seconds"]) and math.isnan(t["seconds_per_frame_pair"])
    assert t["flow_benchmarks_found"] == 0 and t["flow_benchmarks_expected"] == 1
    assert math.isnan(read_benchmark_seconds(tmp_path / "none.tsv")[0])
    partial = timing(6, tmp_path / "track.tsv", flows + [tmp_path / "flow" / "cam09.tsv"])
    assert partial["flow_benchmarks_found"] == 5 and math.isnan(partial["flow_seconds"])
    assert math.isnan(partial["seconds_per_frame_pair"]) and partial["track_seconds_per_frame_pair"] == 2.0
    assert math.isnan(timing(1, tmp_path / "track.tsv", flows)["seconds_per_frame_pair"])


def test_silhouette_size_mismatch_names_the_file(tmp_path, ds):
    from meshtrack.data.atomic import write_mask

    write_mask(tmp_path / "cam00" / "000000.png", np.zeros((10, 10), bool))
    read = silhouette_reader(tmp_path, ds.cameras)
    with pytest.raises(DatasetError, match=r"cam00/000000.png: silhouette is 10x10"):
        read("cam00", 0)
    with pytest.raises(DatasetError, match="silhouette is missing"):
        read("cam01", 0)


def test_ground_truth_shape_mismatch_is_an_error(ds):
    gt = np.asarray(ds.gt_vertices)
    with pytest.raises(MeshtrackError, match="ground truth is"):
        evaluate_motion(motion_of(gt, ds.scan[1]), list(ds.cameras.values()), gt_silhouettes(ds), gt=gt[:2])


def test_json_clean():
    assert json_clean({"a": [np.float64("nan"), 1.5, np.int64(3)], "b": float("inf")}) == {
        "a": [None, 1.5, 3],
        "b": None,
    }


@pytest.mark.slow
def test_workflow_rejects_a_bad_motion_clearly_and_plans_the_default_target(ball_dataset, tmp_path):
    """evaluate on a motion.npz for another mesh: one clear line in the log, no output; and the
    default target (rule all) asks for the evaluation and report of a configured motion."""
    from workflow_utils import run_snakemake, write_config

    gt = np.load(ball_dataset / "ground_truth" / "vertices.npy")
    np.savez(tmp_path / "bad.npz", vertices=gt[:, :10], faces=np.array([[0, 1, 2]], np.int32))
    cfg = write_config(
        tmp_path / "cfg.yaml",
        {
            "sequences": {
                "ball": {
                    "path": str(ball_dataset),
                    "evaluate": {"silhouettes": "ground_truth", "motions": {"brox/step_b": "bad.npz"}},
                }
            },
            "report": {"methods": ["brox"]},
        },
    )
    dry = run_snakemake(tmp_path, cfg, "-n")
    out = dry.stdout + dry.stderr
    assert "results/ball/brox/step_b/metrics.json" in out and "results/ball/brox/report" in out
    proc = run_snakemake(tmp_path, cfg, "results/ball/brox/step_b/metrics.json", check=False)
    assert proc.returncode != 0
    log = (tmp_path / "logs/ball/brox/step_b/evaluate.log").read_text()
    assert "bad.npz: has 10 vertices per frame but the scan has 642" in log and "Traceback" not in log
    assert not (tmp_path / "results/ball/brox/step_b").exists() or not any(
        (tmp_path / "results/ball/brox/step_b").iterdir()
    )


def test_the_truths_overlap_error_is_what_the_silhouettes_account_for(ds):
    """Silhouettes with a 50-pixel blob the subject does not have (a shadow, say): the true
    mesh's E_ov is then the blob's share, frame by frame, and a motion that follows the truth
    has exactly that E_ov, not less."""
    gt = np.asarray(ds.gt_vertices)
    cams = list(ds.cameras.values())
    faces = ds.scan[1]
    true_sil = gt_silhouettes(ds)
    blob = np.zeros((cams[0].height, cams[0].width), bool)
    blob[2:7, 3:13] = True  # 50 pixels in a corner, away from the ball
    assert not any((blob & true_sil(cams[0].name, t)).any() for t in range(len(gt)))

    def silhouette(cam, t):
        return true_sil(cam, t) | blob if cam == cams[0].name and t == 2 else true_sil(cam, t)

    summary, cols = evaluate_motion(motion_of(gt, faces), cams, silhouette, gt=gt)
    area = sum(int(true_sil(c.name, 2).sum()) for c in cams) + 50
    assert cols["truth_eov_pct"][2] == pytest.approx(100 * 50 / area)
    np.testing.assert_array_equal(np.delete(cols["truth_eov_pct"], 2), 0.0)
    np.testing.assert_array_equal(cols["eov_pct"], cols["truth_eov_pct"])
    assert summary["eov"]["truth_max_pct"] == pytest.approx(100 * 50 / area)
