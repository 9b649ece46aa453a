"""Scene flow from 2D flows: translation, rotation, conditioning, NaN flows, weighting."""

import numpy as np
import pytest
from helpers import ball
from helpers import four_cameras as helpers_four_cameras

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals
from meshtrack.imaging.render import MeshScene
from meshtrack.tracking.sceneflow import project_all, scene_flow, solve_scene_flow, viewing_cosines


def rotation(axis, deg):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = np.deg2rad(deg)
    Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * Kx + (1 - np.cos(a)) * Kx @ Kx


def four_cameras(model="PINHOLE", distortion=(), width=160, height=120):
    return helpers_four_cameras(model, distortion, width, height, heights=(1.2, -0.8), focal=150.0)


def analytic_vertex_flows(cams, X0, X1):
    """Per-vertex 2D flows (K, V, 2): where each camera sees the vertex move."""
    u0, _ = project_all(cams, X0)
    u1, _ = project_all(cams, X1)
    return u1 - u0


def flow_images(cams, V0, V1, F):
    """Dense flows (H, W, 2) of a mesh moving V0 -> V1: per pixel, the projection of the
    moved surface point hit by the pixel's ray minus the pixel centre; NaN off the mesh."""
    scene = MeshScene(V0, F)
    out = []
    for cam in cams:
        r = scene.render(cam)
        moved = r.interpolate(F, V1)[r.mask]
        flow = np.full((cam.height, cam.width, 2), np.nan, np.float32)
        j, i = np.nonzero(r.mask)
        uv1, _ = cam.project(moved)
        flow[j, i] = uv1 - np.stack([i + 0.5, j + 0.5], axis=1)
        out.append(flow)
    return out


@pytest.fixture(scope="module")
def ballcase():
    V, F = ball(radius=0.5, subdivisions=3)
    return V, F, vertex_normals(V, F)


@pytest.mark.parametrize("model,dist", [("PINHOLE", ()), ("OPENCV", (-0.15, 0.03, 0.001, -0.002))])
def test_rigid_translation_recovered_exactly(ballcase, model, dist):
    V, F, n = ballcase
    cams = four_cameras(model, dist)
    d = np.array([0.02, -0.015, 0.01])
    o = analytic_vertex_flows(cams, V, V + d)
    vis = np.stack([MeshScene(V, F).visible(c, V, n) for c in cams])
    w = np.where(vis, np.clip(viewing_cosines(V, n, cams), 0, None), 0.0)
    gn = solve_scene_flow(V, cams, o, w, gauss_newton=2)
    assert gn.valid.sum() > 0.6 * len(V)
    assert (gn.valid == (gn.n_views >= 2) & (gn.condition >= 1e-2)).all()
    err = np.linalg.norm(gn.displacement[gn.valid] - d, axis=1)
    assert err.max() < 1e-9  # exact up to round-off
    assert np.nanmax(gn.residual) < 1e-6
    # One linear step is off by the linearisation error only (second order in |d| / depth).
    lin = solve_scene_flow(V, cams, o, w)
    err = np.linalg.norm(lin.displacement[lin.valid] - d, axis=1)
    assert err.mean() < 0.01 * np.linalg.norm(d) and err.max() < 0.05 * np.linalg.norm(d)
    assert (lin.displacement[~lin.valid] == 0).all()


def test_translation_from_flow_images(ballcase):
    """The full path: dense flow images sampled at the vertices' projections."""
    V, F, n = ballcase
    cams = four_cameras()
    d = np.array([0.03, 0.01, -0.02])
    flows = flow_images(cams, V, V + d, F)
    sf = scene_flow(V, F, cams, flows, gauss_newton=2)
    assert sf.valid.sum() > 0.55 * len(V)
    err = np.linalg.norm(sf.displacement[sf.valid] - d, axis=1)
    # Bilinear interpolation of a piecewise-smooth field between pixel centres.
    assert np.median(err) < 3e-3 * np.linalg.norm(d), np.median(err)
    assert err.max() < 0.1 * np.linalg.norm(d), err.max()


def test_rotation_with_gauss_newton(ballcase):
    V, F, n = ballcase
    cams = four_cameras()
    R = rotation([0.3, 0.2, 1.0], 10.0)
    c = np.array([0.1, 0.0, 0.05])
    V1 = (V - c) @ R.T + c + [0.01, 0.0, 0.0]
    o = analytic_vertex_flows(cams, V, V1)
    vis = np.stack([MeshScene(V, F).visible(cam, V, n) for cam in cams])
    w = vis.astype(float)
    lin = solve_scene_flow(V, cams, o, w)
    gn = solve_scene_flow(V, cams, o, w, gauss_newton=3)
    assert np.array_equal(lin.valid, gn.valid) and gn.valid.sum() > 0.6 * len(V)
    truth = V1 - V
    e_lin = np.linalg.norm(lin.displacement - truth, axis=1)[gn.valid]
    e_gn = np.linalg.norm(gn.displacement - truth, axis=1)[gn.valid]
    # Motions up to ~9 cm: the linear step is off by up to a few mm, Gauss-Newton by < 1 um.
    assert np.linalg.norm(truth, axis=1).max() > 0.08
    assert e_lin.max() > 1e-4
    assert e_gn.max() < 1e-6


def test_nearly_parallel_cameras_invalid(ballcase):
    V, F, n = ballcase
    eye = np.array([0.0, -3.0, 0.2])
    pair = [
        Camera.look_at("a", eye, [0, 0, 0], [0, 0, 1], 160, 120, 150.0),
        Camera.look_at("b", eye + [0.005, 0, 0], [0, 0, 0], [0, 0, 1], 160, 120, 150.0),
    ]
    wide = [pair[0], Camera.look_at("c", [3.0, 0.0, 0.2], [0, 0, 0], [0, 0, 1], 160, 120, 150.0)]
    d = np.array([0.01, 0.01, 0.01])
    for cams, expect in [(pair, False), (wide, True)]:
        o = analytic_vertex_flows(cams, V, V + d)
        vis = np.stack([MeshScene(V, F).visible(c, V, n) for c in cams])
        sf = solve_scene_flow(V, cams, o, vis.astype(float))
        both = vis.all(axis=0)
        assert both.sum() > 20
        if expect:
            assert sf.valid[both].mean() > 0.9
        else:
            assert not sf.valid.any()
            assert (sf.condition[both] < 1e-2).all()
            assert (sf.displacement == 0).all()


def test_nan_flow_drops_camera(ballcase):
    V, F, n = ballcase
    cams = four_cameras()
    d = np.array([0.02, 0.0, 0.01])
    o = analytic_vertex_flows(cams, V, V + d)
    vis = np.stack([MeshScene(V, F).visible(c, V, n) for c in cams])
    w = vis.astype(float)
    ref = solve_scene_flow(V, cams, o, w, gauss_newton=2)
    # Camera 1: NaN flow where it sees the vertex, garbage elsewhere (weight 0 there anyway).
    bad = o.copy()
    bad[1] = 50.0
    bad[1, vis[1]] = np.nan
    sf = solve_scene_flow(V, cams, bad, w, gauss_newton=2)
    # Equal to the solve without camera 1.
    w_no1 = w.copy()
    w_no1[1] = 0
    alt = solve_scene_flow(V, cams, o, w_no1, gauss_newton=2)
    assert np.array_equal(sf.valid, alt.valid) and np.array_equal(sf.n_views, alt.n_views)
    assert np.allclose(sf.displacement, alt.displacement, atol=1e-12)
    assert (sf.n_views == vis.sum(0) - vis[1]).all()
    assert np.linalg.norm(sf.displacement[sf.valid] - d, axis=1).max() < 1e-9
    # Vertices seen by camera 1 and just one other become invalid.
    lost = vis[1] & (vis.sum(0) == 2)
    assert lost.any() and not sf.valid[lost].any() and ref.valid[lost].all()


def test_weighted_least_squares_matches_reference(ballcase):
    """Inconsistent (noisy) flows: the batched weighted normal equations equal per-vertex lstsq."""
    V, F, n = ballcase
    cams = four_cameras()
    rng = np.random.default_rng(3)
    o = analytic_vertex_flows(cams, V, V + [0.01, 0.02, 0.0]) + rng.normal(0, 0.3, (4, len(V), 2))
    w = rng.uniform(0.0, 1.0, (4, len(V)))
    w[rng.uniform(size=w.shape) < 0.2] = 0.0
    sf = solve_scene_flow(V, cams, o, w)
    J = np.stack([c.jacobian(V) for c in cams])
    for v in np.flatnonzero(sf.valid)[:40]:
        rows = [np.sqrt(w[k, v]) * J[k, v] for k in range(4) if w[k, v] > 0]
        rhs = [np.sqrt(w[k, v]) * o[k, v] for k in range(4) if w[k, v] > 0]
        B, U = np.vstack(rows), np.concatenate(rhs)
        f = np.linalg.lstsq(B, U, rcond=None)[0]
        s = np.linalg.svd(B, compute_uv=False)
        assert np.allclose(sf.displacement[v], f, atol=1e-12)
        assert sf.condition[v] == pytest.approx(s[-1] / s[0], rel=1e-6)
        assert sf.n_views[v] == len(rows)
        res = np.sqrt(np.sum((B @ f - U) ** 2) / w[w[:, v] > 0, v].sum())
        assert sf.residual[v] == pytest.approx(res, rel=1e-6)
    assert not sf.valid[sf.n_views < 2].any()


def test_occluded_cameras_not_used():
    """Default visibility on the current geometry: a vertex hidden behind another object
    does not take the occluder's flow."""
    a, Fa = ball(radius=0.3, subdivisions=3)
    b, Fb = ball(radius=0.15, subdivisions=2)
    V = np.vstack([a, b + [0.0, -0.6, 0.0]])  # small ball in front of the big one for camera 0
    F = np.vstack([Fa, Fb + len(a)])
    cams = [
        Camera.look_at("front", [0, -3, 0.0], [0, 0, 0], [0, 0, 1], 160, 120, 150.0),
        Camera.look_at("side", [3, -0.5, 0.3], [0, -0.3, 0], [0, 0, 1], 160, 120, 150.0),
        Camera.look_at("top", [0.3, -1.0, 3.0], [0, -0.3, 0], [0, 1, 0], 160, 120, 150.0),
    ]
    d = np.zeros_like(V)
    d[: len(a)] = [0.02, 0.0, 0.0]  # the big ball moves, the small one does not
    flows = flow_images(cams, V, V + d, F)
    sf = scene_flow(V, F, cams, flows, gauss_newton=2)
    big = np.arange(len(V)) < len(a)
    # Big-ball vertices facing the front camera behind the small ball: recovered from the others.
    n = vertex_normals(V, F)
    hidden = big & ~MeshScene(V, F).visible(cams[0], V, n) & (n @ [0, -1, 0] > 0.5)
    assert hidden.sum() > 5
    ok = sf.valid & hidden
    assert ok.sum() > 3
    assert np.linalg.norm(sf.displacement[ok] - [0.02, 0, 0], axis=1).max() < 1e-3


def test_bad_shapes(ballcase):
    V, F, _ = ballcase
    cams = four_cameras()
    with pytest.raises(ValueError, match="4 cameras but 3 flows"):
        scene_flow(V, F, cams, [np.zeros((120, 160, 2))] * 3)
    with pytest.raises(ValueError, match="cam02"):
        scene_flow(V, F, cams, [np.zeros((120, 160, 2))] * 2 + [np.zeros((10, 10, 2))] * 2)


def test_depth_aware_flow_sampling_at_occlusion_edges():
    """Flow pixels next to a vertex that show another surface (an occluder moving differently)
    are left out when the renderings of the current state are passed."""
    a, Fa = ball(radius=0.3, subdivisions=4)
    b, Fb = ball(radius=0.15, subdivisions=3)
    V = np.vstack([a, b + [0.0, -0.6, 0.0]])
    F = np.vstack([Fa, Fb + len(a)])
    cams = four_cameras()
    cams[0] = Camera.look_at("front", [0.2, -3, 0.1], [0, 0, 0], [0, 0, 1], 160, 120, 150.0)
    d = np.zeros_like(V)
    d[: len(a)] = [0.02, 0.0, 0.01]
    d[len(a) :] = [-0.03, 0.0, 0.0]  # the occluder moves the other way
    flows = flow_images(cams, V, V + d, F)
    renders = [MeshScene(V, F).render(c) for c in cams]
    plain = scene_flow(V, F, cams, flows, gauss_newton=2)
    aware = scene_flow(V, F, cams, flows, gauss_newton=2, renders=renders)
    e_plain = np.linalg.norm(plain.displacement - d, axis=1)[plain.valid]
    e_aware = np.linalg.norm(aware.displacement - d, axis=1)[aware.valid]
    assert aware.valid.sum() > 0.9 * plain.valid.sum()
    assert e_plain.max() > 5e-3  # mixing in the other surface's flow ...
    assert e_aware.max() < 2e-3 and np.percentile(e_aware, 99) < 1e-3  # ... is gone
