"""Initial alignment of the scan: orientation candidates, similarity ICP, silhouette refinement, bad input."""

import json
import shutil

import numpy as np
import pytest
from helpers import make_subject_dataset, random_rotation

from meshtrack.alignment.align import (
    align_scan,
    apply,
    candidate_rotations,
    check_scale,
    icp_similarity,
    overlap_errors,
    similarity_matrix,
    split_similarity,
    surface_samples,
)
from meshtrack.alignment.hull import visual_hull
from meshtrack.data.dataset import Dataset
from meshtrack.errors import MeshtrackError
from meshtrack.imaging.silhouettes import CameraSilhouettes


def test_candidate_rotations_are_the_24_proper_axis_maps():
    rng = np.random.default_rng(0)
    Es, Eh = random_rotation(rng), random_rotation(rng)
    Rs = candidate_rotations(Es, Eh)
    assert len(Rs) == 24
    for R in Rs:
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
        M = Eh.T @ R @ Es  # in principal coordinates: a signed permutation
        assert np.allclose(np.abs(M).sum(axis=0), 1.0) and np.allclose(np.abs(M).max(axis=0), 1.0)
    flat = np.array([R.ravel() for R in Rs])
    assert len(np.unique(np.round(flat, 6), axis=0)) == 24
    assert any(np.allclose(R, Eh @ Es.T) for R in Rs)


def test_icp_with_scale_recovers_a_similarity():
    from helpers import asymmetric_subject

    from meshtrack.alignment.align import rotation_from_vector

    rng = np.random.default_rng(3)
    V, F = asymmetric_subject()
    P = surface_samples(V, F, 3000, rng)
    s, R, t = 1.3, rotation_from_vector([0.1, -0.2, 0.15]), np.array([0.4, -1.0, 2.0])
    Q = apply(s, R, t, P[rng.permutation(len(P))])
    c = P.mean(axis=0)
    T0 = similarity_matrix(1.2, np.eye(3), Q.mean(axis=0) - 1.2 * c)  # 8 % scale and 15 deg off
    T, rmse = icp_similarity(P, Q, T0, [0.5, 0.1, 0.02], 60)
    s1, R1, t1 = split_similarity(T)
    assert s1 == pytest.approx(s, rel=1e-4)
    assert np.allclose(R1, R, atol=1e-4) and np.allclose(t1, t, atol=1e-4)


def test_scale_check_names_the_scan_and_the_likely_cause():
    with pytest.raises(MeshtrackError, match=r"scan\.ply.*1e\+03 times larger.*millimetres"):
        check_scale(500.0, 0.5, 3.0, "data/scan.ply")
    with pytest.raises(MeshtrackError, match=r"4 times smaller"):
        check_scale(0.125, 0.5, 3.0, "data/scan.ply")
    assert check_scale(0.45, 0.5, 3.0) == pytest.approx(0.5 / 0.45)


@pytest.fixture(scope="module", params=[0, 1], ids=["pinhole", "opencv-distortion"])
def aligned(request, tmp_path_factory):
    """The subject dataset (random scan frame per seed) through silhouettes, hull and alignment;
    the second with OPENCV lens distortion."""
    root = tmp_path_factory.mktemp("align") / f"subject{request.param}"
    lens = {"model": "OPENCV", "distortion": (-0.12, 0.03, 0.001, -0.001)} if request.param else {}
    info = make_subject_dataset(root, seed=request.param, scan_scale=0.95 + 0.05 * request.param, **lens)
    ds = Dataset(root)
    cams = [ds.cameras[c] for c in ds.camera_names]
    masks = [CameraSilhouettes(ds, c, {})(0) for c in ds.camera_names]
    hull = visual_hull(cams, masks)
    V, F = ds.scan
    a = align_scan(V, F, hull.vertices, hull.faces, cams, masks)
    return ds, info, cams, masks, hull, a


@pytest.mark.slow
def test_alignment_recovers_the_subject(aligned):
    """200x200 images (1.3 cm per pixel at the subject): mean vertex error under 3 mm (measured:
    0.1-0.4 mm), largest under 1 cm."""
    ds, info, cams, masks, hull, a = aligned
    gt = ds.gt_vertices[0]
    err = np.linalg.norm(a.vertices - gt, axis=1)
    assert err.mean() < 0.003, err.mean()
    assert err.max() < 0.01, err.max()
    assert a.scale == pytest.approx(info["similarity"][0], rel=0.01)
    assert np.allclose(apply(a.scale, a.rotation, a.translation, ds.scan[0]), a.vertices)
    errors, _ = overlap_errors(a.vertices, ds.scan[1], cams, masks)
    truth, _ = overlap_errors(gt, ds.scan[1], cams, masks)
    assert errors["total"] < truth["total"] + 0.03  # near the overlap error of the true pose
    # no refinement level made things worse
    assert all(r["error_after"] <= r["error_before"] for r in a.stats["refinement"])


@pytest.mark.slow
def test_refinement_improves_on_icp_alone(aligned):
    ds, info, cams, masks, hull, a = aligned
    V, F = ds.scan
    icp = align_scan(V, F, hull.vertices, hull.faces, cams, masks, {"refine": False})
    gt = ds.gt_vertices[0]
    e_icp = np.linalg.norm(icp.vertices - gt, axis=1).mean()
    e_ref = np.linalg.norm(a.vertices - gt, axis=1).mean()
    assert e_ref < 0.7 * e_icp, (e_icp, e_ref)


@pytest.mark.slow
def test_a_scan_in_millimetres_is_refused(aligned):
    ds, info, cams, masks, hull, a = aligned
    V, F = ds.scan
    # a scan given in millimetres is refused, naming the file
    with pytest.raises(MeshtrackError, match=r"scan\.ply.*millimetres"):
        align_scan(
            V * 1000.0, F, hull.vertices, hull.faces, cams, masks, {"refine": False}, scan_path=ds.root / "scan.ply"
        )


# ------------------------------------------------------------------ the workflow, end to end
@pytest.fixture(scope="module")
def workflow_run(tmp_path_factory):
    from workflow_utils import run_snakemake, write_config

    work = tmp_path_factory.mktemp("wf_align")
    info = make_subject_dataset(work / "data", frames=2, seed=2)
    cfg = write_config(work / "cfg.yaml", {"sequences": {"subj": {"path": str(work / "data")}}})
    run_snakemake(work, cfg)
    return work, cfg, info


@pytest.mark.slow
def test_workflow_writes_silhouettes_hull_alignment_and_overlays(workflow_run):
    from meshtrack.data.dataset import read_mask
    from meshtrack.data.mesh import read_mesh
    from meshtrack.imaging.silhouettes import iou

    work, cfg, info = workflow_run
    ds = Dataset(work / "data")
    res = work / "results/subj"
    for cam in ds.camera_names:
        for t in range(2):
            m = read_mask(res / f"silhouettes/{cam}/{t:06d}.png")
            assert iou(m, ds.gt_silhouette(cam, t)) > 0.98
        stats = json.loads((res / f"silhouettes/{cam}.json").read_text())
        assert stats["source"] == "background subtraction" and len(stats["area_fraction"]["per_frame"]) == 2
    HV, HF = read_mesh(res / "hull/000000.ply")
    hull_stats = json.loads((res / "hull/000000.json").read_text())
    assert hull_stats["faces"] == len(HF) and hull_stats["volume_m3"] > 0
    V, F = read_mesh(res / "align/scan_aligned.ply")
    assert V.shape == ds.scan[0].shape and np.array_equal(F, ds.scan[1])  # scan order kept
    assert np.linalg.norm(V - ds.gt_vertices[0], axis=1).mean() < 0.005
    tr = json.loads((res / "align/transform.json").read_text())
    assert tr["scale"] == pytest.approx(info["similarity"][0], rel=0.01)
    assert np.allclose(
        apply(tr["scale"], np.array(tr["rotation"]), np.array(tr["translation"]), ds.scan[0]), V, atol=1e-5
    )  # float32 PLY
    assert tr["overlap_error"] < 0.05 and set(tr["per_camera"]) == set(ds.camera_names)
    assert tr["hull"]["volume_m3"] == pytest.approx(hull_stats["volume_m3"])
    import cv2

    for cam in ds.camera_names:
        ov = cv2.imread(str(res / f"align/overlay/{cam}.png"))
        assert ov.shape == (200, 200, 3)
        frame = cv2.cvtColor(ds.frame(cam, 0), cv2.COLOR_RGB2BGR)
        drawn = np.abs(ov.astype(int) - frame).sum(axis=2) > 0
        assert 0.01 < drawn.mean() < 0.3  # contours and label, not the whole image
    for name in ("hull", "align"):
        assert (work / f"logs/subj/{name}.log").is_file() and (work / f"benchmarks/subj/{name}.tsv").is_file()


@pytest.mark.slow
def test_workflow_reruns_only_align_when_its_parameters_change(workflow_run):
    from workflow_utils import run_snakemake, write_config

    work, cfg, info = workflow_run
    dry = run_snakemake(work, cfg, "-n")
    assert "Nothing to be done" in dry.stdout + dry.stderr
    cfg2 = write_config(
        work / "cfg2.yaml", {"sequences": {"subj": {"path": str(work / "data"), "align": {"refine_levels": [64, 128]}}}}
    )
    out = run_snakemake(work, cfg2, "-n")
    text = out.stdout + out.stderr
    assert "rule align:" in text and "rule align_overlay:" in text
    assert "rule hull:" not in text and "silhouettes_subj" not in text


@pytest.mark.slow
def test_workflow_stops_clearly_on_an_empty_view(tmp_path):
    from workflow_utils import run_snakemake, write_config

    data = tmp_path / "data"
    make_subject_dataset(data, n_cams=4, frames=1, width=120, height=120, focal=150)
    shutil.copy(data / "background/cam02.png", data / "frames/cam02/000000.png")  # nobody in the view
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"bad": {"path": str(data)}}})
    proc = run_snakemake(tmp_path, cfg, "--keep-going", check=False)
    assert proc.returncode != 0
    log = (tmp_path / "logs/bad/silhouettes/cam02.log").read_text()
    assert "camera cam02, frame 000000" in log and "is empty" in log and "Traceback" not in log
    assert not (tmp_path / "results/bad/silhouettes/cam02/000000.png").exists()
    assert not (tmp_path / "results/bad/silhouettes/cam02.json").exists()
    assert (tmp_path / "results/bad/silhouettes/cam01/000000.png").exists()  # the others ran
    assert not (tmp_path / "results/bad/hull/000000.ply").exists()
