"""meshtrack.imaging.flow: every method recovers a known smooth flow; masks, inputs, registry, scoring."""

import numpy as np
import pytest
import yaml

from meshtrack.errors import MeshtrackError
from meshtrack.imaging.flow import (
    METHODS,
    compute_flow,
    flow_error_stats,
    method_params,
    summarize_errors,
    synthetic_pair,
)

# Bounds on a 192x160 textured pair with a smooth non-rigid flow of up to 5 px,
# images rounded to uint8, scored 8 px inside the border. Measured EPE on seeds
# 0..2 (px): brox 0.05, deepflow 0.05, ba 0.03-0.06, lk 0.07-0.12,
# dis 0.08-0.09, farneback 0.07-0.12, tvl1 0.03-0.06, rlof 0.07-0.12.
# The bounds leave about 2x headroom; a wrong sign or scale gives several px.
EPE_BOUND = {
    "brox": 0.15,
    "deepflow": 0.15,
    "ba": 0.15,
    "lk": 0.25,
    "dis": 0.2,
    "farneback": 0.25,
    "tvl1": 0.15,
    "rlof": 0.25,
}
OUTLIER_BOUND = 0.002  # share of pixels with error > 3 px (measured: 0 to 0.0003)


@pytest.fixture(scope="module")
def pair():
    i0, i1, gt = synthetic_pair(160, 192, 5.0, seed=0)
    return np.rint(i0).astype(np.uint8), np.rint(i1).astype(np.uint8), gt


def interior(shape, border=8):
    r = np.zeros(shape[:2], bool)
    r[border:-border, border:-border] = True
    return r


def test_bounds_cover_every_method():
    assert set(EPE_BOUND) == set(METHODS)


def test_synthetic_pair_is_consistent():
    """The generator's flow is right: sampling img1 at p + f(p) gives img0 at p."""
    import cv2

    i0, i1, gt = synthetic_pair(120, 140, 6.0, seed=3)
    ys, xs = np.mgrid[0:120, 0:140].astype(np.float32)
    back = cv2.remap(i1, xs + gt[..., 0], ys + gt[..., 1], cv2.INTER_CUBIC)
    r = interior(gt.shape, 8)
    assert np.abs(back - i0)[r].mean() < 1.5  # intensities 0..255, bicubic resampling error only
    assert 2.0 < np.linalg.norm(gt, axis=2).max() <= 6.0 + 1e-4
    # and the flow is non-rigid: it varies across the image by more than a pixel
    assert np.ptp(gt[..., 0]) > 1.0 and np.ptp(gt[..., 1]) > 1.0


@pytest.mark.parametrize("method", sorted(METHODS))
def test_method_recovers_smooth_flow(method, pair):
    i0, i1, gt = pair
    flow = compute_flow(method, i0, i1)
    assert flow.shape == gt.shape and flow.dtype == np.float32
    s = summarize_errors([flow_error_stats(flow, gt, interior(gt.shape))])
    assert s["epe"] < EPE_BOUND[method], s
    assert s["outliers"] < OUTLIER_BOUND, s
    assert s["missing"] <= 0.01 * s["pixels"], s  # only lk may leave pixels without flow


@pytest.mark.parametrize("method", sorted(METHODS))
def test_mask_restricts_flow_without_losing_accuracy(method, pair):
    """With a mask: NaN outside, and inside it the same accuracy as on the full image.
    Float input (renderings) is accepted like uint8."""
    import cv2

    i0, i1, gt = pair
    m = np.zeros(gt.shape[:2], np.uint8)
    cv2.ellipse(m, (100, 80), (40, 30), 20, 0, 360, 1, -1)
    mask = m > 0
    flow = compute_flow(method, i0.astype(np.float32), i1.astype(np.float32), mask=mask)
    assert np.isnan(flow[~mask]).all()
    s = summarize_errors([flow_error_stats(flow, gt, mask)])
    assert s["epe"] < EPE_BOUND[method], s
    assert s["missing"] <= 0.01 * s["pixels"], s


@pytest.mark.parametrize("method", ["brox", "dis", "lk", "rlof"])
def test_translation_sign_and_convention(method):
    """Content at pixel (x, y) of img0 shown at (x + 2, y - 1) in img1 is flow (2, -1)."""
    from meshtrack.imaging.flow import synthetic_texture

    i0 = synthetic_texture(120, 140, seed=5)
    i1 = np.roll(i0, shift=(-1, 2), axis=(0, 1))
    flow = compute_flow(method, i0, i1)
    med = np.nanmedian(flow[10:-10, 10:-10].reshape(-1, 2), axis=0)
    np.testing.assert_allclose(med, [2.0, -1.0], atol=0.05)


def test_brox_defaults_reproduce_deepflow(pair):
    """brox is DeepFlow's scheme with its weights exposed: same defaults, same flow."""
    i0, i1, _ = pair
    d = np.abs(compute_flow("brox", i0, i1) - compute_flow("deepflow", i0, i1))
    assert d.max() < 0.05 and d.mean() < 0.005


def test_parameters_change_the_result(pair):
    i0, i1, _ = pair
    a = compute_flow("brox", i0, i1)
    b = compute_flow("brox", i0, i1, {"alpha": 40.0})
    assert np.abs(a - b).mean() > 0.01
    np.testing.assert_array_equal(a, compute_flow("brox", i0, i1, {"alpha": 4.0}))


def test_empty_mask_gives_all_nan(pair):
    i0, i1, _ = pair
    assert np.isnan(compute_flow("dis", i0, i1, mask=np.zeros(i0.shape[:2], bool))).all()


def test_bad_input_is_a_clear_error(pair):
    i0, i1, _ = pair
    with pytest.raises(MeshtrackError, match="unknown optical flow method 'nope'"):
        compute_flow("nope", i0, i1)
    with pytest.raises(MeshtrackError, match="unknown parameter"):
        compute_flow("dis", i0, i1, {"alpha": 1})
    with pytest.raises(MeshtrackError, match="preset must be one of"):
        compute_flow("dis", i0, i1, {"preset": "slow"})
    with pytest.raises(MeshtrackError, match="differ in shape"):
        compute_flow("dis", i0, i1[:-1])
    bad = i0.astype(np.float32)
    bad[3, 3, 0] = np.nan
    with pytest.raises(MeshtrackError, match="NaN"):
        compute_flow("dis", bad, i1)
    with pytest.raises(MeshtrackError, match="uint8 or float"):
        compute_flow("dis", i0.astype(np.int32), i1)
    with pytest.raises(MeshtrackError, match="mask is"):
        compute_flow("dis", i0, i1, mask=np.ones((3, 3), bool))


def test_registry_matches_config_schema(repo):
    """Every method's defaults are the schema's defaults, and flow.methods lists them all."""
    schema = yaml.safe_load((repo / "config" / "schema.yaml").read_text())["properties"]["flow"]
    assert set(schema["properties"]["methods"]["items"]["enum"]) == set(METHODS)
    for name, m in METHODS.items():
        props = schema["properties"][name]["properties"]
        assert {k: v["default"] for k, v in props.items()} == m.defaults, name
        assert all(v.get("description") for v in props.values()), name
        assert method_params(name) == m.defaults
    assert set(schema["properties"]["methods"]["default"]) <= set(METHODS)


def test_error_scoring_known_answer():
    gt = np.zeros((4, 5, 2), np.float32)
    gt[0, 0] = np.nan  # no ground truth: not scored
    est = gt.copy()
    est[1, :, 0] = 4.0  # 5 pixels with error 4 (outliers)
    est[2, 0] = (3.0, 4.0)  # error 5
    est[3, 0] = np.nan  # missing estimate: outlier, not in the mean
    region = np.ones((4, 5), bool)
    region[3, 4] = False
    s = flow_error_stats(est, gt, region)
    assert s["pixels"] == 18 and s["missing"] == 1
    assert s["epe_sum"] == pytest.approx(25.0) and s["outliers"] == 7
    tot = summarize_errors([s, s])
    assert tot["epe"] == pytest.approx(50.0 / 34) and tot["outliers"] == pytest.approx(14 / 36)
    assert np.isnan(summarize_errors([])["epe"])


def test_dis_auto_finest_scale_known_answers():
    """finest_scale auto: the coarsest level, capped by the preset's, keeping the subject >= min_px."""
    from meshtrack.imaging.flow import dis_auto_finest_scale

    assert dis_auto_finest_scale(320, 1, 200.0) == 0  # the suite's 320 px: full resolution
    assert dis_auto_finest_scale(399, 1, 200.0) == 0
    assert dis_auto_finest_scale(400, 1, 200.0) == 1
    assert dis_auto_finest_scale(680, 1, 200.0) == 1  # the paper's 1004 px (subjects 580-760 px): medium's level
    assert dis_auto_finest_scale(850, 2, 200.0) == 2  # fast preset: 850 / 4 = 212 px
    assert dis_auto_finest_scale(700, 2, 200.0) == 1
    assert dis_auto_finest_scale(5000, 0, 200.0) == 0  # never coarser than the preset


def test_dis_default_measures_a_subpixel_shift_of_a_weak_texture():
    """The tracker's later iterations measure what is left of a pair's motion: fractions of a
    pixel, on clothing that may have 2 grey levels of texture. A 560 px subject (the paper's
    1004 px images) with such a texture, shifted 0.3 and 2.5 px over grey: DIS's default
    (finest_scale 0) measures 0.256 and 2.503 px, the preset's level 1 (what auto chooses
    for this subject) 0.213 and 2.429 px: a lag the tracker adds up pair after pair."""
    import cv2

    yy, xx = np.mgrid[:640, :640].astype(np.float64)
    rng = np.random.default_rng(0)
    waves = [(rng.uniform(12, 48), rng.uniform(0, np.pi), rng.uniform(0, 2 * np.pi)) for _ in range(12)]

    def frame(dx):  # the texture is evaluated at the shifted coordinates: the shift is exact
        t = sum(np.cos(2 * np.pi * ((xx - dx) * np.cos(a) + yy * np.sin(a)) / per + ph) for per, a, ph in waves)
        inside = ((xx - 320 - dx) / 150) ** 2 + ((yy - 320) / 280) ** 2 < 1
        return np.where(inside, 128 + 3.0 * t / 3.5, 128.0), inside

    a, s0 = frame(0.0)
    core = cv2.erode(s0.astype(np.uint8), np.ones((25, 25), np.uint8)) > 0
    assert a[s0].std() < 2.5  # a weak texture (2.1 grey levels)
    for shift, default_tol, level1_error in ((0.3, 0.2, 0.25), (2.5, 0.01, 0.02)):
        b, s1 = frame(shift)
        mask = cv2.dilate((s0 | s1).astype(np.uint8), np.ones((49, 49), np.uint8)) > 0
        got = {
            fs: float(compute_flow("dis", a, b, p, mask=mask)[..., 0][core].mean())
            for fs, p in (("default", {}), ("auto", {"finest_scale": "auto"}))
        }
        # measured: 0.3 px -> 0.256 (-15 %) and 0.213 (-29 %); 2.5 px -> 2.503 (+0.1 %) and 2.429 (-2.8 %)
        assert abs(got["default"] / shift - 1) < default_tol, got
        assert got["auto"] / shift - 1 < -level1_error, got  # the coarser level falls short


def test_dis_auto_follows_a_thin_bar_the_preset_level_blurs():
    """A 3 px textured bar moving 8 px over a grey background in a 320 px image: auto (level 0
    here, the mask's box is 249 px) follows it; medium's level 1 (patches of 16 px of the
    image) lets the background drag it. Measured mean |u - 8| on the bar: auto 0.00 px,
    level 1 0.12 px."""
    import cv2

    from meshtrack.imaging.flow import synthetic_texture

    tex = synthetic_texture(320, 320, seed=3)[..., 0]

    def frame(dx):
        img = np.full((320, 320), 128, np.float32)
        bar = np.zeros((320, 320), bool)
        bar[60:260, 150 + dx : 153 + dx] = True
        img[bar] = np.roll(tex, dx, axis=1)[bar]
        return img, bar

    (a, bar0), (b, bar1) = frame(0), frame(8)
    mask = cv2.dilate((bar0 | bar1).astype(np.uint8), np.ones((49, 49), np.uint8)) > 0
    err = {}
    for key, fs in (("auto", "auto"), ("preset", None)):
        f = compute_flow("dis", a, b, {"finest_scale": fs}, mask=mask)
        err[key] = float(np.abs(f[bar0][:, 0] - 8.0).mean())
    assert err["auto"] < 0.03, err
    assert err["auto"] < err["preset"] / 2, err
