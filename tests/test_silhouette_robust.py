"""Background subtraction under a lighting change over the take and with JPEG frames.

Tiny synthetic walks (config/tiny.yaml: 4 cameras 160x160, 6 frames) whose light drifts
(synthetic lighting.change; the plates keep frame 0's light), and one camera's frames stored
as JPEG: silhouette IoU against the ground truth, before (compensation off, JPEG treated as
lossless) and after. The measured figures are beside each bound.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from meshtrack.data.dataset import Dataset
from meshtrack.imaging.silhouettes import CameraSilhouettes, compensate_plate, iou, jpeg_like
from meshtrack.synthetic import synthesize
from meshtrack.workflow.config import deep_merge

REPO = Path(__file__).resolve().parents[1]
OFF = {"lighting_compensation": "none", "match_jpeg": False}  # the subtraction before this change


def _tiny_params(**over) -> dict:
    cfg = yaml.safe_load((REPO / "config" / "tiny.yaml").read_text())
    return deep_merge(deep_merge(cfg.get("synthetic", {}), cfg["sequences"]["tiny"]["synthetic"]), over)


@pytest.fixture(scope="module")
def walks(tmp_path_factory):
    base = tmp_path_factory.mktemp("robust")
    cases = {"still": {}, "brighter": {"exposure": 0.1}, "darker": {"exposure": -0.1}, "turned": {"azimuth": 40.0}}
    out = {}
    for name, change in cases.items():
        synthesize(base / name, _tiny_params(lighting={"change": change}), report=False)
        out[name] = base / name
    return out


def _jpeg_copy(src: Path, dst: Path, quality: int, camera: str = "cam00") -> Path:
    """``src`` with ``camera``'s frames re-stored as JPEG of ``quality`` (OpenCV: 4:2:0 chroma)."""
    shutil.copytree(src, dst)
    for f in sorted((dst / "frames" / camera).glob("*.png")):
        cv2.imwrite(str(f.with_suffix(".jpg")), cv2.imread(str(f)), [cv2.IMWRITE_JPEG_QUALITY, quality])
        f.unlink()
    return dst


def _ious(root: Path, params: dict, cameras=None) -> np.ndarray:
    """(cameras, frames) IoU of the subtracted silhouettes against the ground truth."""
    ds = Dataset(root)
    out = []
    for c in cameras or ds.camera_names:
        sil = CameraSilhouettes(ds, c, dict(params, source="background"))
        out.append([iou(sil(t), ds.gt_silhouette(c, t)) for t in range(ds.num_frames)])
    return np.array(out)


def test_no_lighting_change_gives_the_same_silhouettes(walks):
    before, after = _ious(walks["still"], OFF), _ious(walks["still"], {})
    # measured: mean 0.9528 before, 0.9531 after; per camera and frame within 0.0045
    assert abs(after.mean() - before.mean()) < 0.002, (before.mean(), after.mean())
    assert np.abs(after - before).max() < 0.01
    assert after.min() > 0.91  # measured 0.918


@pytest.mark.parametrize(
    "case, mean_before, mean_after, min_after",
    [
        # measured: before mean 0.733 (last frame 0.14-0.38), after mean 0.957, min 0.929
        ("brighter", 0.80, 0.94, 0.91),
        # measured: before mean 0.947 (a darker frame is a shadow: explained), after 0.948, min 0.897
        ("darker", 1.0, 0.935, 0.88),
        # measured: before mean 0.785 (min 0.235), after mean 0.931, min 0.769 (the field is smooth
        # across the wall's foot, where the turned light brightens the wall and not the floor)
        ("turned", 0.82, 0.91, 0.72),
    ],
)
def test_lighting_drift_is_compensated(walks, case, mean_before, mean_after, min_after):
    before, after = _ious(walks[case], OFF), _ious(walks[case], {})
    assert before.mean() < mean_before, before.mean()
    assert after.mean() > mean_after and after.min() > min_after, after
    assert after.mean() > before.mean() - 0.002


def test_a_global_gain_is_enough_for_exposure_not_for_a_turned_light(walks):
    gain = {"lighting_compensation": "gain"}
    # measured: +10 % exposure mean 0.955 with one gain per channel; azimuth 0.801 (field: 0.931)
    assert _ious(walks["brighter"], gain).mean() > 0.94
    assert _ious(walks["turned"], gain).mean() < 0.85


def test_gain_recovers_an_exposure_and_white_balance_change():
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:120, 0:160]
    plate = np.stack([80 + 0.5 * xx, 120 + 0.3 * yy, 60 + 40 * np.sin(xx / 9.0)], axis=2)
    g = np.array([1.12, 1.05, 0.93])
    img = plate * g + rng.normal(0, 2.0, plate.shape)
    img[30:90, 60:100] = (230, 30, 200)  # a subject, 12 % of the frame
    img = np.clip(img, 0, 255)
    out = compensate_plate(img, plate, {"lighting_compensation": "gain"})
    ratio = np.median(out / plate, axis=(0, 1))
    assert ratio == pytest.approx(g, abs=0.003)  # measured within 0.001
    assert np.array_equal(compensate_plate(img, plate, {"lighting_compensation": "none"}), plate.astype(np.float32))


@pytest.fixture(scope="module")
def jpeg_walks(walks, tmp_path_factory):
    base = tmp_path_factory.mktemp("jpeg")
    return {q: _jpeg_copy(walks["still"], base / f"q{q}", q) for q in (95, 80)}


@pytest.mark.parametrize(
    "quality, before_max, after_min, after_mean",
    [
        (95, 0.65, 0.90, 0.91),  # measured: before 0.54-0.61, after 0.91-0.93 (mean 0.92)
        (80, 0.55, 0.64, 0.72),  # measured: before 0.45-0.52, after 0.68-0.79 (mean 0.74)
    ],
)
def test_jpeg_frames_of_one_camera(jpeg_walks, walks, quality, before_max, after_min, after_mean):
    root = jpeg_walks[quality]
    before, after = _ious(root, OFF, ["cam00"])[0], _ious(root, {}, ["cam00"])[0]
    assert before.max() < before_max, before
    assert after.min() > after_min and after.mean() > after_mean, after
    # the PNG cameras of the same dataset are unchanged
    png = ["cam01", "cam02", "cam03"]
    assert np.array_equal(_ious(root, {}, png), _ious(walks["still"], {}, png))


def test_the_plate_is_encoded_like_the_jpeg_frames(jpeg_walks):
    ds = Dataset(jpeg_walks[95])
    frame, plate = ds.frame("cam00", 0).astype(np.float32), ds.background("cam00")
    like = jpeg_like(plate, ds.frame_path("cam00", 0)).astype(np.float32)
    bg = ~cv2.dilate(ds.gt_silhouette("cam00", 0).astype(np.uint8), np.ones((17, 17), np.uint8)).astype(bool)
    raw_err = np.abs(frame - plate)[bg].mean()
    like_err = np.abs(frame - like)[bg].mean()
    assert like_err < 0.9 * raw_err, (raw_err, like_err)  # measured 2.67 against 3.37


def test_gain_field_on_an_image_not_a_multiple_of_its_grid():
    """The field's coarse grid (5 px here) does not divide 301x413; a brightening ramp is followed."""
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:301, 0:413]
    plate = np.stack([90 + 0.2 * xx, 110 + 0.2 * yy, 70 + 30 * np.sin(xx / 11.0)], axis=2)
    ramp = (1.0 + 0.2 * xx / 412.0)[..., None]  # the light brightens to the right
    img = np.clip(plate * ramp + rng.normal(0, 2.0, plate.shape), 0, 255)
    out = compensate_plate(img, plate, {})
    err = np.abs(out / plate - ramp)[:, 20:-20]
    assert np.median(err) < 0.005 and err.max() < 0.03, (np.median(err), err.max())  # measured 0.0011, 0.0084
