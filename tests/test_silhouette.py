"""Background subtraction: the colour model, adaptive thresholds, clean-up, accuracy, bad input."""

import numpy as np
import pytest
import yaml
from helpers import make_subject_dataset, studio_plate

from meshtrack.data.dataset import Dataset
from meshtrack.errors import MeshtrackError
from meshtrack.imaging.silhouettes import (
    CameraSilhouettes,
    check_mask,
    clean_mask,
    distortions,
    estimate_thresholds,
    iou,
    raw_foreground,
)


@pytest.fixture(scope="module")
def subject_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("sil") / "subject"
    make_subject_dataset(root, frames=2, noise=2.5, shadow=0.35)
    return root


def _plate(h=120, w=160, seed=0):
    from meshtrack.data.cameras import Camera

    cam = Camera.look_at("c", [3, 0, 0], [0, 0, 0], [0, 0, 1], w, h, 100.0)
    return studio_plate(cam, seed)


def test_distortions_split_brightness_from_chromaticity():
    E = np.full((1, 3, 3), [100.0, 60.0, 20.0])
    v = np.cross([100.0, 60.0, 20.0], [0.0, 0.0, 1.0])
    v = 10.0 * v / np.linalg.norm(v)  # orthogonal to E, 10 units long
    I = np.stack([0.5 * E[0, 0], E[0, 0] + v, 1.2 * E[0, 0] + v])[None]
    alpha, cd, beta = distortions(I, E)
    assert alpha[0] == pytest.approx([0.5, 1.0, 1.2], abs=1e-5)
    assert cd[0] == pytest.approx([0.0, 10.0, 10.0], abs=1e-3)
    assert beta[0] == pytest.approx(np.array([-0.5, 0.0, 0.2]) * np.linalg.norm(E[0, 0]), abs=1e-3)


@pytest.mark.parametrize("sigma", [1.5, 3.0, 6.0])
def test_thresholds_adapt_to_the_noise(sigma):
    """The estimated spreads recover the noise sigma although 25 % of the frame is subject."""
    rng = np.random.default_rng(1)
    plate = _plate(240, 320).astype(np.float64)
    img = plate + rng.normal(0, sigma, plate.shape)
    img[60:180, 100:180] = rng.uniform(0, 255, 3)  # a subject
    img = np.clip(img, 0, 255)
    thr = estimate_thresholds([img], plate, {"min_threshold": 0.0})
    assert thr.chroma_spread == pytest.approx(sigma, rel=0.15)
    assert thr.brightness_spread == pytest.approx(sigma, rel=0.15)
    assert thr.chroma == pytest.approx(thr.chroma_mode + 4.0 * thr.chroma_spread)
    # config overrides win
    fixed = estimate_thresholds([img], plate, {"threshold_chroma": 7.0, "threshold_brightness": 9.0})
    assert (fixed.chroma, fixed.brightness, fixed.estimated) == (7.0, 9.0, False)


def test_shadows_are_background_but_dark_or_coloured_subjects_are_not():
    rng = np.random.default_rng(2)
    plate = _plate().astype(np.float64)
    img = plate.copy()
    img[10:50, 10:70] *= 0.6  # soft-ish shadow: darker, same chromaticity
    img[60:100, 10:70] *= 0.2  # much darker than any shadow: a dark subject
    img[60:100, 90:150] = plate[60:100, 90:150][..., ::-1]  # same brightness, other chromaticity
    img[10:50, 90:150] = np.clip(plate[10:50, 90:150] * 1.5, 0, 255)  # brighter than the plate
    img = np.clip(img + rng.normal(0, 2.0, img.shape), 0, 255)
    thr = estimate_thresholds([img], plate)
    fg = raw_foreground(img, plate, thr)
    assert fg[12:48, 12:68].mean() < 0.01  # shadow
    assert fg[62:98, 12:68].mean() > 0.97  # dark subject
    assert fg[62:98, 92:148].mean() > 0.9  # chromaticity
    assert fg[12:48, 92:148].mean() > 0.97  # brighter
    assert fg[105:, :].mean() < 0.002  # untouched background: false positives are rare


def test_clean_mask_removes_speckle_and_small_blobs_fills_small_holes_only():
    m = np.zeros((200, 200), bool)
    m[40:160, 60:140] = True  # the subject, 9600 px
    m[60:64, 90:94] = False  # small hole: filled (16 px < 1 % of the subject)
    m[100:140, 70:90] = False  # large hole (800 px): a real gap, kept
    subject = m.copy()
    m[10:14, 10:14] = True  # small blob (16 px < 2 % of the largest): dropped
    rng = np.random.default_rng(0)
    speck = rng.random(m.shape) < 0.002
    out = clean_mask(m ^ speck)
    assert out[60:64, 90:94].all()
    assert not out[102:138, 72:88].any()
    assert not out[10:14, 10:14].any()
    assert (out & ~subject).sum() <= 16 + 8  # the filled hole, and speckle touching the outline
    assert (subject & ~out).sum() <= 8  # corners the median filter rounds
    assert not out[:30].any() and not out[170:].any()  # speckle gone


def test_iou_against_ground_truth_on_noisy_shadowed_frames(subject_dataset):
    """6 cameras, 200x200, Gaussian noise sigma 2.5, soft shadows beside the subject."""
    ds = Dataset(subject_dataset)
    scores = {}
    for cam in ds.camera_names:
        sil = CameraSilhouettes(ds, cam, {"source": "background"})
        assert not sil.from_dataset and sil.thresholds.estimated
        assert 1.5 < sil.thresholds.chroma_spread < 4.0  # the noise (2.5 plus the plate's 0.5)
        for t in range(ds.num_frames):
            scores[cam, t] = iou(sil(t), ds.gt_silhouette(cam, t))
    vals = np.array(list(scores.values()))
    assert vals.mean() >= 0.985, scores
    assert vals.min() >= 0.975, scores


def test_dark_shadows_with_the_weak_darkness_cue_off(tmp_path):
    """Shadows darker (0.55) than the default shadow_weak_brightness (0.6): switching the cue off
    keeps the silhouettes out of the shadows; with it on they would leak (in the cameras where the
    shadow's core is too close to the subject for the estimate to see it)."""
    root = tmp_path / "dark"
    make_subject_dataset(root, n_cams=4, frames=1, noise=2.5, shadow=0.45, seed=5)
    ds = Dataset(root)
    off = [
        iou(CameraSilhouettes(ds, c, {"shadow_weak_brightness": None})(0), ds.gt_silhouette(c, 0))
        for c in ds.camera_names
    ]
    assert np.mean(off) >= 0.985 and min(off) >= 0.975, off


def test_hysteresis_recovers_subject_pixels_close_to_the_plate():
    """A subject patch whose colour differs from the plate by only ~4 sigma, attached to a clearly
    different part, is recovered by hysteresis; without it most of the patch is lost. Noise alone
    is not grown into foreground."""
    rng = np.random.default_rng(4)
    plate = _plate(120, 160).astype(np.float64)
    img = plate.copy()
    img[20:100, 20:50] = (230, 20, 20)  # clearly different
    v = np.cross(plate[20:100, 50:80], [0.0, 0.0, 1.0])
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-6)
    img[20:100, 50:80] += 10.0 * v  # chromaticity off by 10 (4 sigma), attached
    img = np.clip(img + rng.normal(0, 2.5, img.shape), 0, 255)
    thr = estimate_thresholds([img], plate)
    assert thr.chroma_weak < 10.0 < thr.chroma
    fg = raw_foreground(img, plate, thr)
    assert fg[22:98, 52:78].mean() > 0.85
    assert fg[:, 90:].mean() < 0.002  # background
    assert clean_mask(fg)[22:98, 52:78].mean() > 0.97  # pinholes filled
    off = raw_foreground(img, plate, estimate_thresholds([img], plate, {"k_chroma_weak": None}))
    assert off[22:98, 52:78].mean() < 0.3


def test_shipped_silhouettes_are_used_when_present(tmp_path):
    root = tmp_path / "shipped"
    make_subject_dataset(root, n_cams=3, silhouettes=True, width=120, height=120, focal=150)
    ds = Dataset(root)
    sil = CameraSilhouettes(ds, "cam01", {})
    assert sil.from_dataset and sil.thresholds is None
    assert np.array_equal(sil(0), ds.silhouette("cam01", 0))
    forced = CameraSilhouettes(ds, "cam01", {"source": "background"})
    assert not forced.from_dataset and iou(forced(0), ds.silhouette("cam01", 0)) > 0.95


def test_dataset_source_without_silhouettes_is_an_error(subject_dataset):
    with pytest.raises(MeshtrackError, match="ships no silhouettes"):
        CameraSilhouettes(Dataset(subject_dataset), "cam00", {"source": "dataset"})


def test_empty_silhouette_names_the_camera(subject_dataset):
    ds = Dataset(subject_dataset)
    sil = CameraSilhouettes(ds, "cam03", {})
    plate = ds.background("cam03")
    from meshtrack.imaging.silhouettes import silhouette

    m = silhouette(plate, plate, sil.thresholds)  # a frame that is its own plate: no subject
    with pytest.raises(MeshtrackError, match=r"camera cam03, frame 000004 .*is empty"):
        check_mask(m, "cam03", 4)


def test_a_plate_from_another_camera_is_an_error_naming_the_camera(subject_dataset, tmp_path):
    import shutil

    bad = tmp_path / "swapped"
    shutil.copytree(subject_dataset, bad)
    shutil.copy(bad / "background/cam00.png", bad / "background/cam02.png")
    with pytest.raises(MeshtrackError, match=r"camera cam02: its frames differ from its background plate"):
        CameraSilhouettes(Dataset(bad), "cam02", {})


def test_whole_image_silhouette_names_the_camera_and_the_likely_cause(subject_dataset):
    """With fixed thresholds a wrong plate gives a silhouette over the whole frame."""
    from meshtrack.imaging.silhouettes import silhouette

    ds = Dataset(subject_dataset)
    img, wrong_plate = ds.frame("cam02", 0), ds.background("cam00")
    thr = estimate_thresholds([img], wrong_plate, {"threshold_chroma": 8.0, "threshold_brightness": 8.0})
    with pytest.raises(MeshtrackError, match=r"camera cam02, frame 000000 covers .*plate likely does not belong"):
        check_mask(silhouette(img, wrong_plate, thr), "cam02", 0)


def test_schema_defaults_match_the_library(repo):
    from meshtrack.alignment import align, hull
    from meshtrack.imaging import silhouettes as silhouette

    schema = yaml.safe_load((repo / "config/schema.yaml").read_text())["properties"]
    for name, mod in (("silhouettes", silhouette), ("hull", hull), ("align", align)):
        props = schema[name]["properties"]
        assert {k: v["default"] for k, v in props.items()} == mod.DEFAULTS, name
        assert all("description" in v for v in props.values())
        assert name in schema["sequences"]["additionalProperties"]["properties"]
