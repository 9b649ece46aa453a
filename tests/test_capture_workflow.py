"""A capture through the whole pipeline (snakemake): the tiny walk written out as a capture
(tests/capture_utils.py: one lossless FFV1 .mkv per camera, no clean plates), tracked with
its scan from an Anipose TOML in mm, and without a scan from EasyMocap's intri/extri.yml (the
template is then the visual hull of frame 0). Errors are bounded against the ground truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from capture_utils import surface_distances_mm, tree_state, write_capture
from workflow_utils import run_snakemake, write_config

from meshtrack.data.dataset import Dataset
from meshtrack.data.mesh import read_mesh
from meshtrack.evaluation.metrics import signed_volume

REPO = Path(__file__).resolve().parents[1]
TAKE, TRACKED = 24, 6  # the plates are estimated from the whole take, the first 6 frames tracked


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from meshtrack.synthetic import synthesize
    from meshtrack.workflow.config import deep_merge

    work = tmp_path_factory.mktemp("capturewf")
    tiny = yaml.safe_load((REPO / "config" / "tiny.yaml").read_text())
    synthesize(
        work / "take",
        deep_merge(deep_merge(tiny["synthetic"], tiny["sequences"]["tiny"]["synthetic"]), {"frames": TAKE}),
        report=False,
    )
    take = Dataset(work / "take")
    cap = write_capture(take, work / "capture", "FFV1")
    before = tree_state(cap)
    part = {"stop": TRACKED}
    seqs = {
        "capture": {
            "capture": {
                "videos": str(cap / "videos"),
                "frames": part,
                "scan": str(cap / "scan.ply"),
                "calibration": {"file": str(cap / "calibration.toml"), "units": "mm"},
            }
        },
        "capture_hull": {
            "capture": {
                "videos": str(cap / "videos"),
                "frames": part,
                "calibration": {"file": str(cap / "easymocap")},
                "template": {"faces": 3000},
            }
        },
    }
    cfg = write_config(work / "capture.yaml", {"sequences": seqs, "check": {"decode_all": True}})
    # the "to a report": the capture with neither plates nor scan goes all the way
    run_snakemake(work, cfg, *[f"results/{s}/dis/step_b/motion.npz" for s in seqs], "results/capture_hull/dis/report")
    return work, take, cap, before


def motion(work: Path, seq: str):
    with np.load(work / f"results/{seq}/dis/step_b/motion.npz") as z:
        return np.asarray(z["vertices"], float), z["faces"]


@pytest.mark.slow
def test_capture_without_plates_tracks(run):
    """Scan given, plates estimated: the same vertex order as the truth, so per-vertex errors
    (measured: aligned frame 0 0.1 mm, tracked mean 27.3 mm, last frame 48.1 mm; the dataset
    folder itself tracks to 24.9 / 40.5 mm, tests/test_track_workflow.py's scale of drift)."""
    work, take, cap, before = run
    gt = np.asarray(take.gt_vertices[:TRACKED], float)
    V, F = motion(work, "capture")
    assert V.shape == gt.shape and np.array_equal(F, take.scan[1])
    err = np.linalg.norm(V - gt, axis=2).mean(axis=1) * 1000
    V0, _ = read_mesh(work / "results/capture/align/scan_aligned.ply")
    assert np.linalg.norm(V0 - gt[0], axis=1).mean() * 1000 < 5.0  # measured 0.1
    assert err.mean() < 40.0, err  # measured 27.3
    assert err[-1] < 70.0, err  # measured 48.1
    ds = Dataset(work / "datasets/capture", check_frames=False)
    assert ds.num_frames == TRACKED and ds.camera_names == take.camera_names
    assert tree_state(cap) == before  # the capture folder is read, never written


@pytest.mark.slow
def test_capture_without_scan_tracks(run):
    """No scan, no plates: the template is frame 0's visual hull from 4 cameras of 160x160,
    its largest piece (the others are ghosts beside the body). Its vertices are not the scan's,
    so errors are mean surface distances, tracked to true and true to tracked (measured: mean
    40.3 / 29.1 mm, last frame 54.6 / 42.6 mm; the tracked frame 0 held still is 183 / 213 mm
    off by the last frame, so the tracking follows the walk)."""
    from meshtrack.synthetic.body import mesh_topology

    work, take, cap, before = run
    gt = np.asarray(take.gt_vertices[:TRACKED], float)
    Ft = take.scan[1]
    ds = Dataset(work / "datasets/capture_hull", check_frames=False)
    Vh, Fh = ds.scan
    topo = mesh_topology(Fh, len(Vh))
    assert topo["components"] == 1 and topo["boundary_edges"] == topo["nonmanifold_edges"] == 0
    assert topo["misoriented_edges"] == 0 and signed_volume(Vh, Fh) > 0
    # the hull of 4 cameras fills what none sees (between the legs, the arms against the body)
    ratio = signed_volume(Vh, Fh) / signed_volume(gt[0], Ft)
    assert 1.5 < ratio < 3.0, ratio  # measured 2.30 x the true body
    log = (work / "logs/capture_hull/ingest.log").read_text()
    assert "kept the largest of 3 pieces, dropped 2 holding 10.8 % of the volume" in log  # measured
    V, F = motion(work, "capture_hull")
    assert np.array_equal(F, Fh) and V.shape == (TRACKED, len(Vh), 3)
    acc, comp = surface_distances_mm(V, F, gt, Ft)
    assert acc.mean() < 55.0 and comp.mean() < 40.0, (acc, comp)  # measured 40.3, 29.1
    assert acc[-1] < 80.0 and comp[-1] < 65.0, (acc, comp)  # measured 54.6, 42.6
    still, _ = surface_distances_mm(np.repeat(V[:1], TRACKED, axis=0), F, gt, Ft)
    assert acc[-1] < 0.5 * still[-1], (acc, still)  # measured 54.6 vs 182.6 (tracked frame 0 held still)
    assert tree_state(cap) == before


@pytest.mark.slow
def test_capture_without_plates_or_scan_reaches_a_report(run):
    """The report of the capture with neither plates nor scan: its page, and a manifest that
    lists the tracked motion's overlays (a capture has no ground truth: the report shows the
    model over the videos)."""
    work, take, cap, before = run
    rep = work / "results/capture_hull/dis/report"
    page = (rep / "index.html").read_text()
    assert "step_b" in page.lower() or "st-ab" in page.lower()
    assert len(list(rep.rglob("*.png"))) > 0
    assert tree_state(cap) == before
