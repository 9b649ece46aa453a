"""Plausibility (issue 16): an alignment that says when its best fit is poor and names the
cameras that disagree, a coarse search that does not take a back-to-front pose fitting worse
than the front one, and a sequence.yaml listing fewer cameras than its calibration."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from helpers import make_subject_dataset

from meshtrack.alignment.align import align_scan, fit_verdict, overlap_errors, rotation_angle, rotation_from_vector
from meshtrack.alignment.hull import camera_outliers, visual_hull
from meshtrack.data.cameras import Camera, scene_center
from meshtrack.data.dataset import Dataset
from meshtrack.data.dataset_check import summarize
from meshtrack.errors import MeshtrackError

pytestmark = pytest.mark.slow  # the alignment stage end to end on synthetic captures


def digest(root: Path) -> dict:
    return {
        str(p.relative_to(root)): hashlib.md5(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def pose_error_degrees(V, gt) -> float:
    """The rotation (degrees) between an aligned scan and the truth, about their centroids."""
    A, B = gt - gt.mean(axis=0), V - V.mean(axis=0)
    U, _, Vt = np.linalg.svd(B.T @ A)
    return rotation_angle(U @ Vt, np.eye(3))


def aligned(ds, masks, cams=None, **params):
    cams = cams or [ds.cameras[c] for c in ds.camera_names]
    hull = visual_hull(cams, masks)
    V, F = ds.scan
    a = align_scan(V, F, hull.vertices, hull.faces, cams, masks, params)
    return a, overlap_errors(a.vertices, F, cams, masks)[0]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny synthetic sequence of config/tiny.yaml (a person, 4 cameras, 160 x 160)."""
    from meshtrack.synthetic import synthesize

    cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "tiny.yaml").read_text())
    p = {**cfg["synthetic"], **cfg["sequences"]["tiny"]["synthetic"], "frames": 2}
    root = tmp_path_factory.mktemp("plaus") / "tiny"
    synthesize(root, p, report=False)
    return root


def test_a_jpeg_camera_no_longer_turns_the_scan_back_to_front(tiny, tmp_path):
    """The issue's case: cam00's frames in JPEG (quality 95) grow its silhouettes by 69 %. ICP
    against the hull ends the front pose (3.8 deg off) at overlap 0.459, the pose turned 180 deg
    at 0.451, and the old search took the latter (finalists: 1: 177.7 deg, 342 mm mean error);
    refined, the front one fits at 0.227, the turned one at 0.305."""
    from meshtrack.imaging.silhouettes import CameraSilhouettes

    root = tmp_path / "tiny_jpeg"
    shutil.copytree(tiny, root)
    for p in sorted((root / "frames" / "cam00").glob("*.png")):
        cv2.imwrite(str(p.with_suffix(".jpg")), cv2.imread(str(p)), [cv2.IMWRITE_JPEG_QUALITY, 95])
        p.unlink()
    before = digest(root)
    ds = Dataset(root)
    # the silhouettes as they were before they learned JPEG (match_jpeg, see test_silhouette_robust):
    # this test is about the alignment's choice when one camera's silhouettes are degraded
    masks = [CameraSilhouettes(ds, c, {"match_jpeg": False})(0) for c in ds.camera_names]
    grown = masks[0].sum() / ds.gt_silhouette("cam00", 0).sum()
    assert grown > 1.3, grown  # measured 1.69: the case still degrades cam00
    a, errors = aligned(ds, masks)
    assert pose_error_degrees(a.vertices, ds.gt_vertices[0]) < 3.0  # measured 0.3 (old: 177.7)
    err = np.linalg.norm(a.vertices - ds.gt_vertices[0], axis=1).mean()
    assert err < 0.005, err  # measured 1.4 mm (old: 342 mm)
    f = a.stats["finalists"]
    assert f[0]["degrees_from_chosen"] == 0 and f[1]["degrees_from_chosen"] > 170  # 179.8
    assert f[0]["refined_overlap_error"] < f[1]["refined_overlap_error"]  # 0.227 < 0.305
    # the fit is right but the camera's silhouettes are not: the verdict names it, in one line
    with pytest.raises(MeshtrackError) as exc:
        fit_verdict(errors, ds.camera_names, {"poor_fit": "error"})
    msg = str(exc.value)
    assert "\n" not in msg and "camera(s) cam00 (0." in msg and "align.max_overlap_error 0.15" in msg, msg
    assert "cam01" not in msg.split("disagree most")[0]
    assert digest(root) == before


@pytest.mark.parametrize("bad", [0, 2])
def test_asymmetric_subject_with_one_degraded_camera_keeps_its_pose(tmp_path, bad):
    """The asymmetric subject in 4 cameras, one camera's silhouettes grown by 62 % (a 3 px
    dilation): the chosen pose is within a few degrees of the truth (measured 1.1, 1.2 deg)."""
    root = tmp_path / "subject"
    make_subject_dataset(root, n_cams=4, seed=3, width=120, height=120, focal=144.0)
    before = digest(root)
    ds = Dataset(root)
    masks = [ds.gt_silhouette(c, 0) for c in ds.camera_names]
    masks[bad] = cv2.dilate(masks[bad].astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))) > 0
    a, errors = aligned(ds, masks)
    assert pose_error_degrees(a.vertices, ds.gt_vertices[0]) < 3.0
    verdict = fit_verdict(errors, ds.camera_names)  # 0.10 overall: under the bound, cam named
    assert verdict["poor_fit"] is None and verdict["disagreeing_cameras"] == [ds.camera_names[bad]]
    assert digest(root) == before


def turned(cam: Camera, degrees: float, about: np.ndarray, up: np.ndarray) -> Camera:
    """``cam`` turned by ``degrees`` about the axis ``up`` through ``about`` (a pose that is off)."""
    Rw = rotation_from_vector(np.radians(degrees) * up / np.linalg.norm(up))
    return Camera(
        cam.name, cam.model, cam.width, cam.height, cam.params, cam.R @ Rw.T, cam.t + cam.R @ (about - Rw.T @ about)
    )


def test_a_camera_pose_30_degrees_off_stops_the_alignment_naming_it(tiny):
    """cam01's pose turned 30 degrees about the vertical through the scene centre: the fit is
    poor and the stage says so in one line (overall 0.568; per camera cam00 0.192, cam01 0.513,
    cam02 0.191, cam03 1.084). The joint fit is dragged by the bad camera, so its worst camera
    (cam03, opposite) is not the culprit; the leave-one-out hulls name cam01: 42 % of its
    silhouette lies outside the hull of all (the others 17..19 %), and without it the others
    agree (0 % outside their hull, against 26 % with it; without cam03: 2 %)."""
    ds = Dataset(tiny)
    cams = [ds.cameras[c] for c in ds.camera_names]
    c = scene_center(cams)
    up = -np.mean([k.R[1] for k in cams], axis=0)  # image y points down
    cams[1] = turned(cams[1], 30.0, c, up)
    masks = [ds.gt_silhouette(n, 0) for n in ds.camera_names]
    a, errors = aligned(ds, masks, cams)
    rel = {n: round(errors[n]["relative"], 3) for n in ds.camera_names}
    assert max(rel, key=rel.get) != "cam01"  # the joint fit alone would blame another camera
    out = camera_outliers(cams, masks)
    assert out["outliers"] == ["cam01"], out
    assert out["without"]["cam01"] < 0.01 and out["total"] > 0.2  # measured 0.000, 0.26
    assert out["uncovered"]["cam01"] > 2 * max(v for n, v in out["uncovered"].items() if n != "cam01")  # 0.42, 0.19
    with pytest.raises(MeshtrackError) as exc:
        fit_verdict(errors, ds.camera_names, {"poor_fit": "error"}, outliers=out)
    msg = str(exc.value)
    assert "\n" not in msg and "overlap error of 0.5" in msg, (msg, rel)
    assert msg.index("camera cam01 disagrees with the others") < msg.index("align.poor_fit"), msg
    assert "see align/overlay/cam01.png" in msg, msg
    assert errors["total"] > 0.3  # measured 0.568 (the same rig with the right pose: 0.049)


def test_consistent_silhouettes_and_swapped_poses_name_no_single_camera(tiny):
    """The right rig: nothing outside the common hull (measured 0 %). Two poses swapped
    (cam01 <-> cam02): 99 % outside, and no single camera's removal helps (at least 95 %)."""
    ds = Dataset(tiny)
    cams = [ds.cameras[c] for c in ds.camera_names]
    masks = [ds.gt_silhouette(n, 0) for n in ds.camera_names]
    good = camera_outliers(cams, masks)
    assert good["outliers"] == [] and good["total"] < 0.01 and good["without"] == {}  # measured 0.0
    a, b = cams[1], cams[2]
    cams[1] = Camera(a.name, a.model, a.width, a.height, a.params, b.R, b.t)
    cams[2] = Camera(b.name, b.model, b.width, b.height, b.params, a.R, a.t)
    bad = camera_outliers(cams, masks)
    assert bad["outliers"] == [] and bad["total"] > 0.5, bad  # measured 0.99
    assert "no single camera explains" in bad["line"] and "swapped" in bad["line"]


def test_a_grown_camera_is_named_by_the_hulls(tiny):
    """One camera's silhouette grown by a 3 px dilation (as JPEG chroma blur does): 18 % of it
    lies outside the hull of all (the others 0 %); without it, 0 % against 6 %."""
    ds = Dataset(tiny)
    cams = [ds.cameras[c] for c in ds.camera_names]
    masks = [ds.gt_silhouette(n, 0) for n in ds.camera_names]
    masks[2] = cv2.dilate(masks[2].astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))) > 0
    out = camera_outliers(cams, masks)
    assert out["outliers"] == ["cam02"], out
    assert out["uncovered"]["cam02"] > 0.1 and out["without"]["cam02"] < 0.01, out


def test_a_sequence_listing_fewer_cameras_than_its_calibration_is_named(tiny, tmp_path):
    root = tmp_path / "three"
    shutil.copytree(tiny, root)
    p = root / "sequence.yaml"
    d = yaml.safe_load(p.read_text())
    d["cameras"] = [c for c in d["cameras"] if c != "cam02"]
    p.write_text(yaml.safe_dump(d))
    before = digest(root)
    s = summarize(Dataset(root), decode_all=False)
    assert s["unlisted_cameras"] == ["cam02"]
    w = [w for w in s["warnings"] if "calibration/" in w]
    assert len(w) == 1 and "\n" not in w[0] and "lists 3 of the 4 cameras" in w[0] and "cam02 not listed" in w[0]
    assert digest(root) == before


def test_a_marker_shortfall_names_the_camera_30_degrees_off(tiny, tmp_path):
    """The marker stage on the true motion of the tiny sequence, with cam01's pose turned 30
    degrees in calibration/: the candidates fall outside cam01's silhouette, tsc rejects 115 of
    150 (35 pass, short of a min_markers of 60), and the message names cam01 (leave-one-out
    hulls) before the thresholds' advice."""
    from snakemake.utils import validate

    from meshtrack.data.atomic import write_mask
    from meshtrack.data.dataset import write_calibration
    from meshtrack.data.mesh import write_ply
    from meshtrack.workflow.stages import run_markers

    root = tmp_path / "turned"
    shutil.copytree(tiny, root)
    ds = Dataset(root)
    cams = ds.cameras
    allc = [cams[n] for n in ds.camera_names]
    cams["cam01"] = turned(cams["cam01"], 30.0, scene_center(allc), -np.mean([k.R[1] for k in allc], axis=0))
    shutil.rmtree(root / "calibration")
    write_calibration(root / "calibration", cams)
    ds = Dataset(root)
    V, F = ds.scan
    write_ply(tmp_path / "aligned.ply", ds.gt_vertices[0], F)
    np.savez(tmp_path / "motion.npz", vertices=ds.gt_vertices, faces=F)
    for n in ds.camera_names:
        for t in range(ds.num_frames):
            write_mask(tmp_path / "sil" / n / f"{t:06d}.png", ds.gt_silhouette(n, t))
    cfg = {"sequences": {"s": {"path": str(root)}}}
    validate(cfg, str(Path(__file__).parents[1] / "config" / "schema.yaml"))
    params = {**cfg["markers"], "min_markers": 60}
    with pytest.raises(MeshtrackError) as exc:
        run_markers(
            root, tmp_path / "aligned.ply", tmp_path / "motion.npz", tmp_path / "sil", {**params, "too_few": "error"}
        )
    msg = str(exc.value)
    assert "\n" not in msg, msg
    assert msg.startswith(
        "markers: the selection falls short of markers.min_markers 60; camera cam01 disagrees with the others"
    ), msg
    assert msg.index("cam01") < msg.index("raise markers.tr_tsc"), msg
    assert "Fix camera cam01's calibration or silhouettes before changing thresholds" in msg
    # with too_few: best the run goes on, markers.json says the same
    out = run_markers(root, tmp_path / "aligned.ply", tmp_path / "motion.npz", tmp_path / "sil", params)["json"]
    c = out["cameras"]
    assert c["named"][0] == "cam01" and c["hull"]["outliers"] == ["cam01"], c
    others = [c["outside_silhouette"][n] for n in ds.camera_names if n != "cam01"]
    # measured 0.61 against 0.06..0.15 (vertices on the outline fall on either side of it)
    assert c["outside_silhouette"]["cam01"] > 3 * max(others), c
    assert (
        c["overlap_error"]["cam01"] > 1.0 and max(c["overlap_error"][n] for n in ds.camera_names if n != "cam01") < 0.01
    ), c  # measured 1.12, 0.0
