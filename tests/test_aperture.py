"""The aperture filter (track.aperture, meshtrack.imaging.flow.aperture_filter): a flow keeps what
its source image can measure, and a uniform surface's filled-in flow no longer moves the model."""

import cv2
import numpy as np
import pytest

from meshtrack.imaging.flow import aperture_filter, aperture_tau, compute_flow
from meshtrack.tracking.loop import DatasetFrames, StepA, Tracker, TrackParams


def _texture(h, w, seed=0):
    """Band-limited random texture, about 60 grey levels of contrast."""
    rng = np.random.default_rng(seed)
    g = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 1.5)
    return 128 + 60 * g / g.std()


def test_tau_is_the_noise_over_the_prior_of_the_window():
    # 2 grey levels of noise, a 0.25 px prior, a window of sigma 3 px: 4 / (4 pi 9 0.0625)
    assert aperture_tau(2.0, 0.25, 3.0) == pytest.approx(4.0 / (4 * np.pi * 9 * 0.0625), rel=1e-12)
    # a prior twice as wide trusts the image four times as much
    assert aperture_tau(2.0, 0.5, 3.0) == pytest.approx(aperture_tau(2.0, 0.25, 3.0) / 4, rel=1e-12)


def test_textured_flow_is_kept_and_uniform_flow_is_dropped():
    """Left half textured, right half one grey: a constant flow is kept on the texture (within
    1 %) and becomes exactly zero on the uniform half, away from the border between them."""
    img = _texture(96, 128)
    img[:, 64:] = 100.0
    flow = np.empty((96, 128, 2), np.float32)
    flow[...] = (1.5, -0.7)
    out = aperture_filter(flow, img, aperture_tau(2.0, 0.25, 3.0))
    kept = np.linalg.norm(out[16:-16, 8:40] - flow[16:-16, 8:40], axis=2) / np.linalg.norm(flow[0, 0])
    assert kept.max() < 0.01, kept.max()  # measured: 0.1 %
    assert np.array_equal(out[:, 90:], np.zeros_like(out[:, 90:]))


def test_an_edge_keeps_only_the_flow_across_it():
    """A vertical edge measures horizontal motion and nothing of the vertical (the aperture
    problem): next to it u is kept, v is exactly zero."""
    img = np.full((64, 64), 60.0, np.float32)
    img[:, 32:] = 200.0
    flow = np.ones((64, 64, 2), np.float32)
    out = aperture_filter(flow, img, aperture_tau(2.0, 0.25, 3.0))
    assert out[10:-10, 31, 0].min() > 0.95, out[10:-10, 31, 0].min()  # measured: 0.9996
    assert np.array_equal(out[..., 1], np.zeros((64, 64), np.float32))


def test_a_uniform_disc_takes_the_motion_its_outline_measures():
    """A uniform disc on a uniform ground of another grey: only the outline has structure, and
    each piece of it measures only the motion across it. With the neighbourhood term the
    pieces together (the outline's normals point every way) give the whole motion to the
    inside of the disc; without it (spread 0) the inside keeps nothing."""
    img = np.full((120, 120), 80.0, np.float32)
    cv2.circle(img, (60, 60), 20, 170.0, -1)
    flow = np.empty((120, 120, 2), np.float32)
    flow[...] = (0.8, -0.5)
    tau = aperture_tau(2.0, 0.25, 3.0)
    inside = np.zeros((120, 120), bool)
    cv2.circle(inside.view(np.uint8), (60, 60), 3, 1, -1)  # 17 px from the outline
    spread = aperture_filter(flow, img, tau, spread_px=12.0)
    err = np.linalg.norm(spread[inside] - flow[inside], axis=1) / np.linalg.norm(flow[0, 0])
    assert err.max() < 0.02, err.max()  # measured: 0.17 %
    zero = aperture_filter(flow, img, tau)
    assert np.abs(zero[inside]).max() < 1e-3, np.abs(zero[inside]).max()  # measured: 2e-5 px
    # beside the outline, outside the disc: the ground's own flow is measured there too, so
    # nothing is lost anywhere the neighbourhood measures
    assert np.abs(spread[60, 84] - flow[60, 84]).max() < 0.01  # measured: 0.0003 px


def test_the_coarse_neighbourhood_flow_is_the_full_resolution_one():
    """o_n is computed on a grid floor(spread / 3) times coarser and interpolated back: against
    the same normalised convolution at full resolution, on a textured image with a uniform
    square, an edge and a NaN band, with a smooth flow plus noise, it differs by a small
    fraction of the flow."""
    from meshtrack.imaging.flow import _neighbourhood_flow

    h, w = 300, 340
    img = _texture(h, w, seed=3)
    img[100:200, 120:220] = 128.0
    img[200:, :60] = 40.0
    yy, xx = np.mgrid[:h, :w] / h
    rng = np.random.default_rng(4)
    flow = np.stack([2 * np.sin(3 * xx), np.cos(2 * yy)], -1).astype(np.float32)
    flow += rng.normal(0, 0.3, flow.shape).astype(np.float32)
    flow[:40] = np.nan
    tau, spread = aperture_tau(2.0, 0.25, 3.0), 17.0
    out = aperture_filter(flow, img, tau, spread_px=spread)
    ref_n = {}
    m_only = aperture_filter(flow, img, tau)  # M o, and o_n = 0
    # the full-resolution reference: M from the filter with o = e_x and o = e_y
    ex, ey = np.zeros_like(flow), np.zeros_like(flow)
    ex[..., 0], ey[..., 1] = 1.0, 1.0
    mx, my = aperture_filter(ex, img, tau), aperture_filter(ey, img, tau)
    finite = np.isfinite(flow).all(axis=2)
    m00, m01, m11 = (np.where(finite, x, 0.0).astype(np.float32) for x in (mx[..., 0], mx[..., 1], my[..., 1]))
    mu, mv = (np.where(finite, m_only[..., i], 0.0).astype(np.float32) for i in (0, 1))
    s00, s01, s11, su, sv = (
        cv2.GaussianBlur(x, (0, 0), spread, borderType=cv2.BORDER_CONSTANT) for x in (m00, m01, m11, mu, mv)
    )
    det = (s00 + 1e-3) * (s11 + 1e-3) - s01 * s01
    ref_n["u"] = ((s11 + 1e-3) * su - s01 * sv) / det
    ref_n["v"] = ((s00 + 1e-3) * sv - s01 * su) / det
    nu, nv = _neighbourhood_flow(m00, m01, m11, mu, mv, spread)
    err = np.hypot(nu - ref_n["u"], nv - ref_n["v"])[finite]
    # measured: 0.008 px (99th percentile) of a flow of up to 2.1 px; the largest, 0.13 px, at the
    # image's corner inside the uniform patch, 30 px from anything measured
    assert np.percentile(err, 99) < 0.02 and err.max() < 0.2, (np.percentile(err, 99), err.max())
    ref = m_only.copy()
    ref[..., 0] += (1 - m00) * ref_n["u"] - m01 * ref_n["v"]
    ref[..., 1] += -m01 * ref_n["u"] + (1 - m11) * ref_n["v"]
    d = np.linalg.norm(out - ref, axis=2)[finite]
    assert np.percentile(d, 99) < 0.02 and d.max() < 0.2, (np.percentile(d, 99), d.max())  # measured: 0.005 / 0.13 px
    assert np.array_equal(np.isnan(out), np.isnan(flow))


def test_nan_stays_nan_and_tau_zero_is_the_flow_itself():
    img = _texture(40, 50)
    flow = np.full((40, 50, 2), 0.5, np.float32)
    flow[5:9, 7:12] = np.nan
    out = aperture_filter(flow, img, 0.3)
    assert np.isnan(out[5:9, 7:12]).all() and np.isfinite(out[10:]).all()
    assert np.array_equal(aperture_filter(flow, img, 0.0), flow, equal_nan=True)
    with pytest.raises(ValueError, match="differ"):
        aperture_filter(flow, img[:30], 0.3)


class _Flat(DatasetFrames):
    """The ball's frames with the ball painted one grey: a subject in plain clothing."""

    def images(self, t):
        return [
            np.where(self.ds.gt_silhouette(c, t)[..., None], np.uint8(150), img)
            for c, img in zip(self.names, super().images(t))
        ]


def _fill_in(k, t, rendered, next_image, mask, state, box=None):
    """DIS, plus a guess where the ball shows no texture: 0.6 px to the right on the inside of
    the rendered ball (more than 8 px from its outline), as a flow method fills in a uniform
    region from whatever it matched last; the outline is an edge against the studio and is
    measured."""
    out = compute_flow("dis", rendered, next_image, mask=mask)
    y0, y1, x0, x1 = box
    inside = cv2.erode(state.renders[k].mask[y0:y1, x0:x1].astype(np.uint8), np.ones((17, 17), np.uint8)) > 0
    out[..., 0] += np.where(inside, np.float32(0.6), np.float32(0.0))
    return out


def test_a_still_uniform_subject_does_not_follow_the_flow_fill_in(tmp_path):
    """A still ball of one grey, and a flow that measures its outline but says 0.6 px to the
    right on its uniform inside (what a flow method fills a uniform region with is a guess, and
    a guess that does not average out moves the model at every frame pair). Without the filter
    the inside follows the guess; with it, the guess no longer moves the ball. Step A with the
    silhouette rows, every iteration kept and the silhouette test of the filter wide open."""
    from helpers import ball_case

    ds, cams, V, F, gt = ball_case(tmp_path / "still", frames=5, step=(0.0, 0.0, 0.0))
    frames = _Flat(ds, silhouette=ds.gt_silhouette)
    moved = {}
    for prior in (0.0, 0.01):
        p = TrackParams(
            cached_flow_first_iteration=False,
            coarse_iterations=0,
            reference_every=0,
            relight_enabled=False,
            max_iterations=2,
            min_improvement=-1.0,
            tr_ov=0.0,
            keep_best=False,
            filter_tolerance_px=100.0,
            aperture_prior_m=prior,
        )
        res = Tracker(cams, F, frames, _fill_in, p, rest_vertices=V).run(gt[0], StepA(), ds.num_frames)
        moved[prior] = np.linalg.norm(res.vertices[-1] - gt[-1], axis=1).mean() * 1000
    assert moved[0.0] > 8.0, moved  # measured: 20.0 mm after 4 pairs
    assert moved[0.01] < 0.5 * moved[0.0], moved  # measured: 7.5 mm (prior_m 0.002: 2.5 mm)
