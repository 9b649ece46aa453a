"""Silhouette filter and the geodesic mesh Gaussian (the paper's step 5)."""

import numpy as np
import pytest
from helpers import ball, ring_cameras
from scipy.spatial import cKDTree

from meshtrack.imaging.render import MeshScene
from meshtrack.tracking.sceneflow_filter import (
    MeshGaussian,
    dilate_silhouettes,
    filter_displacements,
    inside_silhouettes,
    unfolded_edges,
)

METHODS = ["dijkstra", "diffusion"]


def grid(n=61, h=0.005, jitter=0.0, seed=0):
    """A flat triangulated n x n grid in the z = 0 plane, spacing h metres."""
    x, y = np.meshgrid(np.arange(n) * h, np.arange(n) * h)
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    if jitter:
        V[:, :2] += np.random.default_rng(seed).uniform(-jitter, jitter, (n * n, 2)) * h
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return V, np.vstack([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int32)


def u_ribbon(gap=0.01, arm=0.30, width=0.05, h=0.004):
    """A U-shaped ribbon: two parallel arms ``gap`` apart joined by a half circle at the bottom.

    Returns vertices, faces and each vertex's arc length along the U (0 at the top of arm A).
    """
    r = gap / 2
    n_arm = int(arm / h)
    n_bot = max(4, int(np.pi * r / h))
    ya = np.linspace(arm, 0, n_arm, endpoint=False)
    th = np.linspace(np.pi, 2 * np.pi, n_bot, endpoint=False)
    yb = np.linspace(0, arm, n_arm + 1)
    xs = np.concatenate([np.full(n_arm, -r), r * np.cos(th), np.full(n_arm + 1, r)])
    ys = np.concatenate([ya, r * np.sin(th), yb])
    s = np.concatenate([[0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))])
    nz = int(width / h) + 1
    zs = np.linspace(0, width, nz)
    m = len(xs)
    V = np.stack([np.repeat(xs, nz), np.repeat(ys, nz), np.tile(zs, m)], 1)
    S = np.repeat(s, nz)
    idx = np.arange(m * nz).reshape(m, nz)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.vstack([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int32)
    return V, F, S


def tube(radius=0.05, height=0.3, h=0.01):
    """An open cylinder (z axis) triangulated on a regular (angle, height) grid, spacing about h."""
    na = int(round(2 * np.pi * radius / h))
    nz = int(round(height / h)) + 1
    a = 2 * np.pi * np.arange(na) / na
    z = np.linspace(0, height, nz)
    V = np.stack([np.repeat(radius * np.cos(a), nz), np.repeat(radius * np.sin(a), nz), np.tile(z, na)], 1)
    idx = np.arange(na * nz).reshape(na, nz)
    nxt = np.roll(idx, -1, axis=0)
    a0, b0, c0, d0 = idx[:, :-1].ravel(), idx[:, 1:].ravel(), nxt[:, :-1].ravel(), nxt[:, 1:].ravel()
    return V, np.vstack([np.stack([a0, c0, d0], 1), np.stack([a0, d0, b0], 1)]).astype(np.int32)


def euclidean_gaussian(V, f, sigma):
    """Reference: the Euclidean (KD-tree) Gaussian the mesh filter must NOT be."""
    tree = cKDTree(V)
    out = np.zeros_like(f)
    for i, nb in enumerate(tree.query_ball_point(V, 3 * sigma)):
        w = np.exp(-np.sum((V[nb] - V[i]) ** 2, 1) / (2 * sigma**2))
        out[i] = w @ f[nb] / w.sum()
    return out


@pytest.mark.parametrize("method", METHODS)
def test_no_bleeding_between_sides_of_a_u(method):
    V, F, S = u_ribbon()
    total = S.max()
    arm_a = S < total / 2
    f = np.zeros((len(V), 3))
    f[arm_a, 0] = 1.0
    f[~arm_a, 0] = -1.0
    sigma = 0.02
    out = MeshGaussian(V, F, sigma, method=method).smooth(f)
    # More than 4 sigma from the bottom along the surface: untouched, although the other arm is 1 cm away.
    far = np.abs(S - total / 2) > 4 * sigma
    assert np.abs(out[far] - f[far]).max() < 1e-3
    # Control: a Euclidean Gaussian of the same sigma mixes the arms there.
    eu = euclidean_gaussian(V, f, sigma)
    assert np.abs(eu[far, 0]).max() < 0.5


@pytest.mark.parametrize("method", METHODS)
def test_no_bleeding_between_touching_cylinders(method):
    V1, F1 = tube()
    V = np.vstack([V1, V1 + [0.11, 0.0, 0.0]])  # radius 5 cm, axes 11 cm apart: 1 cm between surfaces
    F = np.vstack([F1, F1 + len(V1)]).astype(np.int32)
    first = np.arange(len(V)) < len(V1)
    f = np.where(first[:, None], [0.0, 0.0, 0.01], [0.0, 0.0, -0.01])
    assert len(V) > 1500
    for sigma in (0.02, 0.05):
        g = MeshGaussian(V, F, sigma, method=method)
        out = g.smooth(f)
        assert np.allclose(out, f, atol=1e-12)
        # The kernel does spread within each tube (the test is not vacuous).
        impulse = np.zeros(len(V))
        impulse[len(V1) // 2] = 1.0
        spread = g.smooth(impulse[:, None], np.ones(len(V), bool))[:, 0] if method == "dijkstra" else None
        assert spread is None or (spread[: len(V1)] > 0).sum() > 50
    assert np.abs(euclidean_gaussian(V, f, 0.02)[:, 2]).min() < 0.005  # control: Euclidean mixes


@pytest.mark.parametrize("method", METHODS)
def test_constant_field_stays_constant(method):
    V, F = ball(radius=0.3, subdivisions=3)
    g = MeshGaussian(V, F, 0.05, method=method)
    c = np.array([0.01, -0.02, 0.005])
    f = np.tile(c, (len(V), 1))
    assert np.allclose(g.smooth(f), c, atol=1e-12)
    # With invalid vectors (garbage values) left out by the normalised convolution.
    rng = np.random.default_rng(1)
    valid = rng.uniform(size=len(V)) < 0.6
    f[~valid] = rng.normal(0, 1, ((~valid).sum(), 3))
    out = g.smooth(f, valid)
    assert np.allclose(out, c, atol=1e-12)


@pytest.mark.parametrize(
    "method,jitter,lo,hi",
    [
        ("dijkstra", 0.0, 0.85, 0.97),
        ("dijkstra", 0.3, 0.85, 0.97),
        ("diffusion", 0.0, 0.98, 1.02),
        ("diffusion", 0.3, 0.85, 1.05),
    ],
)
def test_sigma_in_metres(method, jitter, lo, hi):
    """Smoothing x^2 with a 2D Gaussian of sigma adds sigma^2 (per-axis variance): measured in
    the interior of a flat grid, for two sigmas and two grid spacings (sigma is not in edges).
    Dijkstra: truncation at 3 sigma alone gives 0.95 sigma^2; graph distances a few % long."""
    for h, sigma in [(0.005, 0.02), (0.004, 0.012), (0.01, 0.03)]:
        extent = 8 * sigma
        V, F = grid(n=int(round(extent / h)) + 1, h=h, jitter=jitter)
        g = MeshGaussian(V, F, sigma, method=method)
        centre = np.linalg.norm(V[:, :2] - extent / 2, axis=1) < sigma
        f = np.stack([V[:, 0] ** 2, V[:, 1] ** 2], 1)
        ratio = ((g.smooth(f) - f)[centre] / sigma**2).mean(axis=0)
        assert (ratio > lo).all() and (ratio < hi).all(), (h, sigma, ratio)


def test_unfolded_edges_are_planar_distances():
    V, F = grid(n=5, h=1.0)
    pairs, length = unfolded_edges(V, F)
    assert len(pairs) > 0
    assert np.allclose(length, np.linalg.norm(V[pairs[:, 0]] - V[pairs[:, 1]], axis=1))
    # Folded: a hinge of two triangles at 90 degrees unfolds to the flat distance.
    Vh = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, 0, 1.0]])
    Fh = np.array([[0, 1, 2], [1, 0, 3]])
    pairs, length = unfolded_edges(Vh, Fh)
    assert sorted(pairs[0]) == [2, 3] and length[0] == pytest.approx(2.0)


@pytest.fixture(scope="module")
def silhouette_case():
    cams = list(ring_cameras(4, 120, 100, focal=120.0).values())
    V, F = ball(radius=0.4, subdivisions=3)
    d = np.array([0.03, 0.0, 0.0])
    sil = [MeshScene(V + d, F).render(c).mask for c in cams]
    return cams, V, F, d, sil


def test_displacement_leaving_silhouette_rejected(silhouette_case):
    cams, V, F, d, sil = silhouette_case
    good = d - 0.1 * V  # to 0.9 V + d: 4 cm (1.6 px) inside the ball at t+1, in every camera
    disp = good.copy()
    out_of = np.zeros(len(V), bool)
    out_of[:20] = True
    disp[out_of] = V[out_of] * 0.5  # pushed 20 cm outwards: outside in some camera
    g = MeshGaussian(V, F, 0.05)
    res = filter_displacements(V, disp, np.ones(len(V), bool), cams, sil, g)
    assert not res.valid[out_of].any() and not res.inside[out_of].any()
    assert res.valid[~out_of].all()
    assert (res.displacement[~res.valid] == 0).all()
    # The rejected vectors do not leak into their neighbours: the result is what the
    # good field alone gives, and close to it (the low-pass of a linear field on a sphere).
    ref = g.smooth(good, res.valid)
    assert np.allclose(res.displacement[res.valid], ref[res.valid], atol=1e-12)
    assert np.abs(res.displacement[res.valid] - good[res.valid]).max() < 2e-3
    # Scene-flow-invalid vectors stay invalid.
    sf_valid = np.ones(len(V), bool)
    sf_valid[100:110] = False
    res2 = filter_displacements(V, disp, sf_valid, cams, sil, None)
    assert not res2.valid[100:110].any() and (res2.displacement[100:110] == 0).all()


def test_silhouette_tolerance_and_image_border(silhouette_case):
    cams, V, F, d, sil = silhouette_case
    cam = cams[0]
    # Points just outside the silhouette by about 1.5 px in camera 0 (direction of the image x axis).
    uv, z = cam.project(V + d)
    rim = np.flatnonzero(MeshScene(V + d, F).visible(cam, V + d))
    i = rim[np.argmax(uv[rim, 0])]  # right-most visible vertex in camera 0
    metres_per_px = z[i] / cam.focal[0]
    X = V[i] + d + cam.R[0] * 2.0 * metres_per_px
    only = [cam]
    assert not inside_silhouettes(X[None], only, [sil[0]])[0]
    assert inside_silhouettes(X[None], only, [sil[0]], tolerance_px=3.0)[0]
    assert not inside_silhouettes(X[None], only, [sil[0]], tolerance_px=0.5)[0]
    # Outside the image counts as outside, even with a silhouette that fills the image.
    full = np.ones_like(sil[0])
    far = cam.center + cam.R[2] * 3.0 + cam.R[0] * 10.0  # in front of the camera, out of view
    assert not inside_silhouettes(far[None], only, [full], tolerance_px=5.0)[0]
    behind = cam.center - cam.R[2]
    assert not inside_silhouettes(behind[None], only, [full])[0]
    # Dilation by a disc of the given radius.
    m = np.zeros((21, 21), bool)
    m[10, 10] = True
    dm = dilate_silhouettes([m], 3.0)[0]
    assert dm.sum() == 29 and dm[10, 13] and not dm[12, 13]


def test_bad_inputs(silhouette_case):
    cams, V, F, d, sil = silhouette_case
    with pytest.raises(ValueError, match="sigma"):
        MeshGaussian(V, F, 0.0)
    with pytest.raises(ValueError, match="method"):
        MeshGaussian(V, F, 0.01, method="kdtree")
    with pytest.raises(ValueError, match="cam01"):
        inside_silhouettes(V, cams, [sil[0], sil[1][:, :-1], sil[2], sil[3]])


def test_camera_tolerance_and_filling_unmeasured(silhouette_case):
    cams, V, F, d, sil = silhouette_case
    # a camera whose silhouette lost the subject (a bad mask): with tolerance 1 the
    # other three decide, with 0 nothing is valid
    bad = [np.zeros_like(sil[0])] + sil[1:]
    inner = 0.9 * V + d  # 4 cm inside the ball at t+1
    assert not inside_silhouettes(inner, cams, bad).any()
    assert inside_silhouettes(inner, cams, bad, camera_tolerance=1).all()
    assert not inside_silhouettes(inner, cams, [np.zeros_like(s) for s in sil[:2]] + sil[2:], camera_tolerance=1).any()
    # vertices without a measurement take their neighbourhood's motion; measured
    # vertices that leave the silhouettes are zeroed
    g = MeshGaussian(V, F, 0.05)
    measured = np.ones(len(V), bool)
    measured[:30] = False
    res = filter_displacements(V, np.tile(d, (len(V), 1)), measured, cams, sil, g, tolerance_px=1.0)
    assert np.allclose(res.displacement[:30], d, atol=1e-9) and res.moved[:30].all()
    assert not res.valid[:30].any()
    off = filter_displacements(
        V, np.tile(d, (len(V), 1)), measured, cams, sil, g, tolerance_px=1.0, fill_unmeasured=False
    )
    assert (off.displacement[:30] == 0).all()


def test_invalid_displacements_zeroed_by_the_paper_filled_by_default(silhouette_case):
    """A measured vertex whose displaced position leaves the silhouettes is zeroed in the
    paper's filter (it is left behind while the body moves on); with fill_invalid it takes
    its valid neighbourhood's smoothed displacement, exactly d for a translation."""
    cams, V, F, d, sil = silhouette_case
    g = MeshGaussian(V, F, 0.05)
    disp = np.tile(d, (len(V), 1))
    wild = np.zeros(len(V), bool)
    wild[:25] = True
    disp[wild] = d + 0.5 * V[wild]  # flow outliers: 20 cm outwards, outside the silhouettes
    paper = filter_displacements(V, disp, np.ones(len(V), bool), cams, sil, g, tolerance_px=1.0)
    assert not paper.valid[wild].any() and (paper.displacement[wild] == 0).all()
    filled = filter_displacements(V, disp, np.ones(len(V), bool), cams, sil, g, tolerance_px=1.0, fill_invalid=True)
    assert not filled.valid[wild].any() and filled.moved[wild].all()
    assert np.allclose(filled.displacement[wild], d, atol=1e-9)  # the neighbourhood's motion
    assert np.allclose(filled.displacement[~wild], paper.displacement[~wild], atol=1e-12)
    # no valid vector within reach: nothing to fill from, the vertex stays
    none = filter_displacements(V, disp, np.zeros(len(V), bool), cams, sil, g, fill_invalid=True)
    assert (none.displacement == 0).all() and not none.moved.any()


@pytest.mark.parametrize("method", METHODS)
def test_robust_weights_keep_one_outlier_from_dragging_its_vertex(method):
    """filter.robust: a smooth field (a slow rotation of the ball, a few mm) with one vector
    0.2 m off at a vertex. The plain normalised convolution keeps much of that outlier at its
    vertex, whose own vector weighs most in its own mean; with the robust weights the vertex
    takes what its neighbourhood does, and a field without outliers is left as it was."""
    V, F = ball(radius=0.5, subdivisions=3)
    g = MeshGaussian(V, F, 0.03, method=method)
    f = 0.01 * np.cross([0.0, 0.0, 1.0], V)  # a rigid turn: up to 5 mm
    ok = np.ones(len(V), bool)
    plain_clean = g.smooth(f, ok)
    robust_clean = g.smooth(f, g.robust_weights(f, ok, 3.0))
    # measured: 0.0 mm (dijkstra), 0.0 mm (diffusion): a smooth field has no outlier
    assert np.abs(robust_clean - plain_clean).max() < 1e-4
    bad = f.copy()
    i = 321
    bad[i] += [0.0, 0.2, 0.0]
    plain = np.linalg.norm(g.smooth(bad, ok)[i] - plain_clean[i])
    w = g.robust_weights(bad, ok, 3.0)
    robust = np.linalg.norm(g.smooth(bad, w)[i] - plain_clean[i])
    # measured: plain 174 mm (dijkstra) / 137 mm (diffusion) of the outlier's 200 mm stays at
    # its vertex (its own weight is most of its kernel's on this coarse ball); robust 27 / 9 mm
    assert plain > 0.1, plain
    assert robust < 0.2 * plain, (plain, robust)
    assert w[i] < 0.05 and (np.delete(w, i) > 0.99).all()  # only the outlier: 0.022 against 1
