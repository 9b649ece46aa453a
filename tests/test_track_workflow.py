"""RAWFL, Step A, markers and Step B through Snakemake on the tiny synthetic sequence."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from workflow_utils import run_snakemake

from meshtrack.data.dataset import Dataset
from meshtrack.data.mesh import read_mesh

REPO = Path(__file__).resolve().parents[1]
VARIANTS = ("rawfl", "step_a", "step_b")


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    work = tmp_path_factory.mktemp("trackwf")
    cfg = work / "tiny.yaml"
    shutil.copy(REPO / "config" / "tiny.yaml", cfg)
    run_snakemake(work, cfg, *[f"results/tiny/dis/{v}/metrics.json" for v in VARIANTS])
    return work


def mean_errors_mm(work: Path, variant: str) -> np.ndarray:
    ds = Dataset(work / "datasets/tiny", check_frames=False)
    with np.load(work / f"results/tiny/dis/{variant}/motion.npz") as z:
        return np.linalg.norm(z["vertices"] - np.asarray(ds.gt_vertices), axis=2).mean(axis=1) * 1000


@pytest.mark.slow
def test_step_b_beats_step_a_beats_rawfl(tracked):
    """The paper's ordering (Fig. 6) on tiny data: 4 cameras of 160x160, 6 frames. Each
    filtering stage has to pay off by a margin, at the last frame and on average (measured:
    RAWFL 125 mm, Step A 66 mm, Step B 47 mm on average; the last frame 276, 130, 102 mm).
    Tiny images make every tracker drift; at the default scale Step B stays under 10 mm."""
    err = {v: mean_errors_mm(tracked, v) for v in VARIANTS}
    assert err["step_b"][-1] < 0.9 * err["step_a"][-1], err
    assert err["step_b"].mean() < 0.8 * err["step_a"].mean(), err
    assert err["step_a"].mean() < err["rawfl"].mean(), err
    for v in VARIANTS:  # the metrics agree with the motions
        m = json.loads((tracked / f"results/tiny/dis/{v}/metrics.json").read_text())
        assert m["error"]["mean_mm"] == pytest.approx(err[v].mean(), rel=1e-4)


@pytest.mark.slow
def test_step_b_outputs(tracked):
    ds = Dataset(tracked / "datasets/tiny", check_frames=False)
    V, F = ds.scan
    res = tracked / "results/tiny/dis"
    with np.load(res / "step_b/motion.npz") as z:
        assert z["vertices"].shape == (ds.num_frames, len(V), 3) and z["vertices"].dtype == np.float32
        assert np.array_equal(z["faces"], F)
        assert z["overlap_error"].shape == z["iterations"].shape == (ds.num_frames,)
        assert all(f"time_{p}" in z.files for p in ("render", "flow", "sceneflow", "filter"))
        plys = sorted((res / "step_b/meshes").glob("*.ply"))  # beside snakemake's timestamp
        assert [p.name for p in plys] == [f"{t:06d}.ply" for t in range(ds.num_frames)]
        Vt, Ft = read_mesh(plys[-1])
        assert np.array_equal(Ft, F) and np.allclose(Vt, z["vertices"][-1], atol=1e-6)  # scan order
    doc = json.loads((res / "markers/markers.json").read_text())
    assert doc["n_markers"] == len(doc["markers"]) >= 20
    assert len(doc["candidates"]) == doc["n_candidates"]
    assert {c["verdict"] for c in doc["candidates"]} <= {
        "marker",
        "rejected: tsc",
        "rejected: mov",
        "rejected: tsc+mov",
        "marker: best of its component",
    }
    log = (tracked / "logs/tiny/dis/step_b/track.log").read_text()
    assert f"frame pair {ds.num_frames - 1} of {ds.num_frames - 1}" in log and "Traceback" not in log
