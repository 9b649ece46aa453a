"""Shading-aware texture (meshtrack.tracking.shading, track.relight): the light estimate from
ratios of the texture of frame 0 to later frames, and the tracker's hold on a ball that turns
under a fixed light."""

import numpy as np
import pytest

from meshtrack.tracking.shading import Shading, sh_basis


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _turn(n, deg, axis=2):
    """Normals (N, 3) turned by ``deg`` about the coordinate axis ``axis``."""
    a = np.radians(deg)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = np.cos(a), -np.sin(a), np.sin(a), np.cos(a)
    return n @ R.T


def test_the_estimate_recovers_a_known_light_and_exposure():
    """Exact ratios e s(n_t) / s(n_0) of a known light (log-shading of second order) over points turned 25
    degrees about z at frame 1 and 20 degrees about x at frame 2: the coefficients and the
    exposures come back (the ridge is the only bias)."""
    rng = np.random.default_rng(0)
    m_true = np.array([0.2, -0.3, 0.35, 0.05, -0.08, 0.1, 0.04, -0.06])
    n0 = _unit(rng, 4000)
    s = Shading(ridge=1e-4)
    for t, e, n1 in ((1, 1.02, _turn(n0, 25.0, 2)), (2, 0.97, _turn(n0, 20.0, 0))):
        r = e * np.exp((sh_basis(n1) - sh_basis(n0)) @ m_true)
        s.update(t, r, n0, n1)
    assert np.abs(s.m - m_true).max() < 0.02, s.m  # measured: 0.0023
    assert abs(s.exposure[1] - 1.02) < 0.005 and abs(s.exposure[2] - 0.97) < 0.005, s.exposure  # 1e-5 off
    # the shading it predicts for turned points, relative to frame 0's, is right to 2 %
    n1 = _turn(n0, 30.0, 1)
    g = s.gain(n1, n0)
    g_true = np.exp((sh_basis(n1) - sh_basis(n0)) @ m_true)
    assert np.abs(g - g_true).max() < 0.02  # measured: 0.0025


def test_a_subject_that_has_not_turned_keeps_its_texture():
    """Normals that did not change carry no information about the light: whatever the noise in
    the ratios, the estimate stays at no shading change and every gain at the exposure."""
    rng = np.random.default_rng(1)
    n = _unit(rng, 3000)
    s = Shading()
    for t in range(1, 6):
        s.update(t, 1.0 + 0.05 * rng.normal(size=len(n)), n, n)
    assert np.abs(s.m).max() < 0.01, s.m  # measured: 0.0 (the rows are exactly zero)
    g = s.gain(_turn(n, 20.0), n)
    assert np.abs(g - 1.0).max() < 0.02  # measured: 0.0


def test_outliers_do_not_move_the_estimate_much():
    """A fifth of the samples in a cast shadow (ratio halved): the Huber weights keep the
    light close to the one the other samples show."""
    rng = np.random.default_rng(2)
    m_true = np.array([0.3, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    n0 = _unit(rng, 5000)
    n1 = _turn(n0, 30.0)
    r = np.exp((sh_basis(n1) - sh_basis(n0)) @ m_true)
    shadow = rng.random(len(r)) < 0.2
    clean, robust = Shading(ridge=1e-4), Shading(ridge=1e-4)
    clean.update(1, r, n0, n1)
    for t in (1, 2, 3):  # the Huber weights come from the previous estimate
        robust.update(t, np.where(shadow, 0.5 * r, r), n0, n1)
    err = np.abs(robust.m[:2] - m_true[:2]).max()
    assert err < 0.1, robust.m  # measured: 0.048
    assert np.abs(clean.m[:2] - m_true[:2]).max() < 0.01


def test_gains_are_clipped():
    s = Shading(max_gain=2.0)
    s.m[:] = [0.9, 0, 0, 0, 0, 0, 0, 0]  # bright towards +x, near black towards -x
    g = s.gain(np.array([[1.0, 0, 0]]), np.array([[-1.0, 0, 0]]))
    assert g[0] == pytest.approx(2.0)


# --------------------------------------------------------------------- a ball under a lamp
def _lit_turning_ball(root, frames=9, deg_per_frame=6.0, contrast=0.3):
    """A ball textured with the tests' solid pattern at ``contrast`` (cloth-like: 0.3 of the
    pattern's swing about mid-grey), turning about its vertical axis under a fixed directional
    light (ambient 0.35), seen by 4 cameras; returns (Dataset, cams, V, F, gt)."""
    from helpers import background_plate, ball, ring_cameras, solid_texture

    from meshtrack.alignment.align import rotation_from_vector
    from meshtrack.data.dataset import Dataset, DatasetWriter
    from meshtrack.data.mesh import vertex_normals
    from meshtrack.imaging.render import MeshScene

    cams = ring_cameras(4, 200, 160)
    V, F = ball()
    light = np.array([0.6, -0.5, 0.62])
    light /= np.linalg.norm(light)
    gt = np.stack(
        [V @ rotation_from_vector(np.radians(deg_per_frame * t) * np.array([0.0, 0.0, 1.0])).T for t in range(frames)]
    )
    with DatasetWriter(root, cams, fps=25, frames=frames, subject="lit ball") as w:
        w.write_scan(V, F)
        w.write_gt_vertices(gt.astype(np.float32))
        for k, (name, cam) in enumerate(cams.items()):
            bg = background_plate(cam, k)
            w.write_background(name, bg)
            for t in range(frames):
                r = MeshScene(gt[t], F).render(cam)
                m = r.mask
                img = bg.astype(np.float64).copy()
                n = r.interpolate(F, vertex_normals(gt[t], F))[m]
                n /= np.linalg.norm(n, axis=1, keepdims=True)
                shade = 0.35 + 0.65 * np.clip(n @ light, 0.0, 1.0)
                albedo = 128.0 + contrast * (solid_texture(r.interpolate(F, V)[m]) - 128.0)
                img[m] = albedo * shade[:, None]
                w.write_frame(name, t, np.clip(img, 0, 255).astype(np.uint8))
                w.write_gt_silhouette(name, t, m)
    ds = Dataset(root)
    return ds, [ds.cameras[c] for c in ds.camera_names], V, F, gt


@pytest.fixture(scope="module")
def lit_ball(tmp_path_factory):
    return _lit_turning_ball(tmp_path_factory.mktemp("lit") / "ball")


def test_relit_texture_of_frame_0_matches_a_later_frame_on_the_true_pose(lit_ball):
    """The ball has turned 48 degrees under the lamp by frame 8. Drawn on the true pose of
    frame 8, the texture of frame 0 carries frame 0's shading, and the flow from it to the
    image of frame 8, which should be zero, follows the shading instead. With the light
    estimated from frames 1-8 (on the true poses) and the texture relit, that flow shrinks
    and the light's estimate points the way the lamp does."""
    from meshtrack.tracking.loop import DatasetFrames, FlowProvider, IterationState, StepA, Tracker, TrackParams

    ds, cams, V, F, gt = lit_ball
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    tracker = Tracker(cams, F, frames, FlowProvider("dis"), TrackParams(cached_flow_first_iteration=False), V)
    tracker.run(gt[0], StepA(), 1)  # builds the texture of frame 0 and the light estimate
    plates = frames.backgrounds()
    for t in range(len(gt) - 1):
        tracker._update_shading(
            t, gt[t + 1], tracker.render(gt[t + 1]), frames.images(t + 1), frames.silhouettes(t + 1), plates
        )
    shading = tracker._shading
    light = np.array([0.6, -0.5, 0.62]) / np.linalg.norm([0.6, -0.5, 0.62])
    linear = shading.m[:3]
    cos = float(linear @ light / np.linalg.norm(linear))
    T = len(gt) - 1
    renders = tracker.render(gt[T])
    state = IterationState(t=T - 1, iteration=1, vertices=gt[T], renders=renders)
    images = frames.images(T)
    sil = frames.silhouettes(T)
    size = {}
    for relit in (False, True):
        tracker._shading = shading if relit else None
        flows = tracker._flows(
            tracker._tex0,
            renders,
            images,
            sil,
            plates,
            T - 1,
            state,
            textured_only=True,
            exposure=shading.exposure_of(T),
        )
        f = np.concatenate([fl[r.mask & np.isfinite(fl[..., 0])] for fl, r in zip(flows, renders)])
        size[relit] = float(np.linalg.norm(f, axis=1).mean())
    # the light's linear part (its direction, as the ball's turn about z shows it: the z
    # component of a turn about z cancels in every ratio) points towards the lamp
    assert cos > 0.6, (cos, shading.m)  # measured: 0.78
    assert size[False] > 0.8, size  # measured: 1.43 px of flow where there is no motion
    assert size[True] < 0.3 * size[False], size  # measured: 0.18 px relit


def test_relighting_keeps_a_turning_ball_from_lagging(lit_ball):
    """The ball turns 6 degrees a frame under a lamp: its silhouettes never change, so only
    its low-contrast texture says how far it turned, and the shading stays with the lamp.
    Without relighting the flow follows the shading part of the way and the tracked ball lags
    more with every frame; relit, much less."""
    from meshtrack.tracking.deformation import LaplacianDeformer
    from meshtrack.tracking.loop import DatasetFrames, FlowProvider, StepB, Tracker, TrackParams

    ds, cams, V, F, gt = lit_ball
    markers = np.unique(np.linspace(0, len(V) - 1, 24).astype(int))
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    err = {}
    for relight in (False, True):
        params = TrackParams(cached_flow_first_iteration=False, relight_enabled=relight)
        tracker = Tracker(cams, F, frames, FlowProvider("dis"), params, rest_vertices=V)
        res = tracker.run(gt[0], StepB(LaplacianDeformer(V, F, markers, dense_weight=0.1)), len(gt))
        err[relight] = np.linalg.norm(res.vertices - gt, axis=2).mean(axis=1) * 1000
    # 6 degrees a frame on a 0.5 m ball is 52 mm of surface motion at the equator
    # measured: 74.3 mm over the 9 frames (225 at frame 8); 59.0 (197) before the aperture filter
    assert err[False].mean() > 40.0, err
    # measured: 18.8 mm (27 at frame 8); 27.9 (46) before the aperture filter, 95.5 with it but
    # without its neighbourhood term (spread_m 0), which holds a moving low-contrast surface back
    assert err[True].mean() < 0.6 * err[False].mean(), err
