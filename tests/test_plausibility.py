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
from meshtrack.align import align_scan, fit_verdict, overlap_errors, rotation_angle, rotation_from_vector
from meshtrack.cameras import Camera, scene_center
from meshtrack.check import summarize
from meshtrack.dataset import Dataset
from meshtrack.errors import MeshtrackError
from meshtrack.hull import visual_hull


def digest(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.md5(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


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
    from meshtrack.silhouette import CameraSilhouettes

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
    return Camera(cam.name, cam.model, cam.width, cam.height, cam.params, cam.R @ Rw.T,
                  cam.t + cam.R @ (about - Rw.T @ about))


def test_a_camera_pose_30_degrees_off_stops_the_alignment(tiny):
    """cam01's pose turned 30 degrees about the vertical through the scene centre: the fit is
    poor and the stage says so in one line (overall 0.568; per camera cam00 0.192, cam01 0.513,
    cam02 0.191, cam03 1.084). With 4 cameras the joint fit is dragged by the bad one, so the
    camera named first (cam03) is not yet the culprit: naming it needs a leave-one-out fit."""
    ds = Dataset(tiny)
    cams = [ds.cameras[c] for c in ds.camera_names]
    c = scene_center(cams)
    up = -np.mean([k.R[1] for k in cams], axis=0)  # image y points down
    cams[1] = turned(cams[1], 30.0, c, up)
    masks = [ds.gt_silhouette(n, 0) for n in ds.camera_names]
    a, errors = aligned(ds, masks, cams)
    rel = {n: round(errors[n]["relative"], 3) for n in ds.camera_names}
    with pytest.raises(MeshtrackError) as exc:
        fit_verdict(errors, ds.camera_names, {"poor_fit": "error"})
    msg = str(exc.value)
    assert "\n" not in msg and "overlap error of 0.5" in msg and "disagree most" in msg, (msg, rel)
    assert errors["total"] > 0.3  # measured 0.568 (the same rig with the right pose: 0.049)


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
