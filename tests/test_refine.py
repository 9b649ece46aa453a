"""The flow-driven Laplacian correction of the aligned scan at frame 0 (paper 3.1)."""

import json

import numpy as np
import pytest
from workflow_utils import run_snakemake, write_config

pytestmark = pytest.mark.slow  # runs snakemake


@pytest.fixture(scope="module")
def jittered(tmp_path_factory):
    """A tiny synthetic walk whose scan pose differs from frame 0 by a few degrees per joint."""
    work = tmp_path_factory.mktemp("refine")
    cfg = write_config(
        work / "cfg.yaml",
        {
            "sequences": {
                "jit": {
                    "synthetic": {"motion": "walk", "clothing": "none", "seed": 3, "scan": {"pose_jitter_deg": 6.0}}
                }
            },
            "synthetic": {"frames": 2, "template": {"faces": 3000}, "cameras": {"count": 6, "resolution": [200, 200]}},
        },
    )
    run_snakemake(work, cfg, "results/jit/align/refine.json")
    return work


def test_refine_corrects_subtle_pose_differences(jittered):
    rep = json.loads((jittered / "results/jit/align/refine.json").read_text())
    assert rep["error_before_mean_mm"] > 8.0  # the jitter leaves the aligned scan off
    assert rep["error_after_mean_mm"] < 0.75 * rep["error_before_mean_mm"]
    assert rep["overlap_error_after"] < 0.6 * rep["overlap_error_before"]
    assert rep["history"][0] == rep["overlap_error_before"] and rep["iterations"] >= 1


def test_refined_mesh_keeps_the_scans_vertices(jittered):
    from meshtrack.data.mesh import read_mesh

    Va, Fa = read_mesh(jittered / "results/jit/align/scan_aligned.ply")
    Vr, Fr = read_mesh(jittered / "results/jit/align/scan_refined.ply")
    assert Vr.shape == Va.shape and np.array_equal(Fr, Fa)
    assert 0 < np.linalg.norm(Vr - Va, axis=1).mean() < 0.05
