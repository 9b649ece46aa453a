"""Projective texturing: re-rendering reproduces the images, rigid motion, weights, background."""

import numpy as np
import pytest
import trimesh
from helpers import background_plate, four_cameras, ring_cameras

from meshtrack.data.mesh import vertex_normals
from meshtrack.imaging.render import MeshScene
from meshtrack.imaging.sampling import sample_bilinear, sample_image
from meshtrack.tracking.projective_texture import (
    ProjectiveTexture,
    blending_weights,
    mask_image,
    silhouette_band,
)


def smooth_texture(p):
    """Band-limited RGB solid texture (wavelengths of a few pixels at the test resolution)."""
    r = 128 + 70 * np.sin(p[..., 0] * 14 + 1) * np.cos(p[..., 1] * 11) + 40 * np.sin(p[..., 2] * 17)
    g = 128 + 80 * np.sin(p[..., 1] * 13 + p[..., 2] * 9)
    b = 128 + 80 * np.cos(p[..., 0] * 10 - p[..., 2] * 15)
    return np.stack([r, g, b], -1)


def two_balls():
    """A big and a small ball side by side: each occludes the other in some cameras."""
    a = trimesh.creation.icosphere(subdivisions=4, radius=0.45)
    b = trimesh.creation.icosphere(subdivisions=3, radius=0.22)
    V = np.vstack([a.vertices - [0.0, 0.35, 0.0], b.vertices + [0.25, 0.45, 0.1]])
    F = np.vstack([a.faces, b.faces + len(a.vertices)])
    return V.astype(np.float64), F.astype(np.int32)


def shoot(rest, V, F, cam, bg, noise=0.0, seed=0):
    """Image of the mesh state V whose surface carries smooth_texture of the rest positions."""
    r = MeshScene(V, F).render(cam)
    img = bg.astype(np.float64).copy()
    img[r.mask] = smooth_texture(r.interpolate(F, rest)[r.mask])
    if noise:
        img += np.random.default_rng(seed).normal(0, noise, img.shape)
    return img.clip(0, 255).astype(np.float32), r.mask


def rigid(V, deg, shift):
    a = np.deg2rad(deg)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return V @ R.T + np.asarray(shift)


@pytest.fixture(scope="module", params=["PINHOLE", "OPENCV"])
def setup(request):
    dist = (-0.12, 0.02, 0.001, -0.001) if request.param == "OPENCV" else ()
    cams = four_cameras(request.param, dist)
    V, F = two_balls()
    bgs = [background_plate(c, k) for k, c in enumerate(cams)]
    imgs = [shoot(V, V, F, c, b)[0] for c, b in zip(cams, bgs)]
    return cams, V, F, bgs, imgs


def test_sampling_convention():
    rng = np.random.default_rng(0)
    img = rng.uniform(0, 255, (7, 9, 3)).astype(np.float32)
    j, i = 3, 5
    assert np.allclose(sample_bilinear(img, np.array([[i + 0.5, j + 0.5]])), img[j, i])
    assert np.allclose(sample_image(img, np.array([[i + 0.5, j + 0.5]])), img[j, i])
    # A linear ramp is reproduced exactly between pixel centres.
    ramp = (np.arange(9)[None, :] * 2.0 + np.arange(7)[:, None] * 3.0).astype(np.float32)
    uv = rng.uniform([0.5, 0.5], [8.5, 6.5], (50, 2))
    expect = (uv[:, 0] - 0.5) * 2.0 + (uv[:, 1] - 0.5) * 3.0
    assert np.allclose(sample_bilinear(ramp, uv), expect, atol=1e-9)
    assert np.allclose(sample_image(ramp[..., None].repeat(3, 2), uv)[:, 0], expect, atol=5 * 1 / 32)
    # Outside the image and NaN neighbours give NaN.
    flow = np.zeros((7, 9, 2), np.float32)
    flow[2, 2] = np.nan
    out = sample_bilinear(flow, np.array([[-0.1, 3.0], [9.2, 3.0], [2.9, 2.9], [6.0, 5.0]]))
    assert np.isnan(out[:3]).all() and np.isfinite(out[3]).all()


def test_blending_weights_form():
    cams = list(ring_cameras(4, 64, 64).values())
    # One vertex at the origin facing camera 0 exactly, visible in cameras 0, 1, 3.
    x = np.zeros((1, 3))
    n = (cams[0].center / np.linalg.norm(cams[0].center))[None]
    vis = np.array([[True], [True], [False], [True]])
    w = blending_weights(x, n, cams, vis, alpha=2.0)[:, 0]
    assert w.sum() == pytest.approx(1.0, abs=1e-6)
    assert w[2] == 0.0
    assert w[0] > 0.99  # theta_0 ~ 0 (clamped to 1e-3): the others are negligible
    # Carranza's form for a generic normal.
    n = np.array([[0.6, 0.5, 0.2]])
    n /= np.linalg.norm(n)
    alpha = 3.0
    w = blending_weights(x, n, cams, vis, alpha)[:, 0]
    th = np.array([np.arccos(n[0] @ (c.center / np.linalg.norm(c.center))) for c in cams])
    inv = 1 / th
    om = np.where(vis[:, 0], 1.0 / (1.0 + inv[vis[:, 0]].max() - inv) ** alpha, 0.0)
    assert np.allclose(w, om / om.sum(), atol=1e-6)
    assert w.argmax() == np.argmin(np.where(vis[:, 0], th, np.inf))


def test_rerender_reproduces_images(setup):
    cams, V, F, bgs, imgs = setup
    tex = ProjectiveTexture(V, F, cams, imgs)
    assert tex.uv.shape == (4, len(V), 2)
    scene = MeshScene(V, F)
    for k, cam in enumerate(cams):
        out = tex.render(k, scene.render(cam), background=bgs[k])
        assert np.array_equal(out.textured, out.mask)  # every fragment was seen at t
        err = np.abs(out.image - imgs[k]).max(axis=2)[out.textured]
        # Interpolation only (the test texture is band-limited): well below one grey level on average.
        assert err.mean() < 0.5, err.mean()
        assert np.percentile(err, 98) < 4.0
        assert np.array_equal(out.mask, scene.render(cam).mask)


def test_rerender_with_image_noise(setup):
    cams, V, F, bgs, _ = setup
    sigma = 3.0
    noisy = [shoot(V, V, F, c, b, noise=sigma, seed=k)[0] for k, (c, b) in enumerate(zip(cams, bgs))]
    clean = [shoot(V, V, F, c, b)[0] for c, b in zip(cams, bgs)]
    tex = ProjectiveTexture(V, F, cams, noisy)
    outs = tex.render_all(V, bgs)
    for k in range(len(cams)):
        m = outs[k].textured
        err = outs[k].image[m] - clean[k][m]
        # Blending several views does not amplify the noise: rms error within the noise level.
        assert np.sqrt(np.mean(err**2)) < sigma * 1.1
        assert abs(err.mean()) < 0.5


def test_rigid_motion_matches_next_frame(setup):
    cams, V, F, bgs, imgs = setup
    tex = ProjectiveTexture(V, F, cams, imgs)
    V1 = rigid(V, 8.0, [0.04, -0.02, 0.03])
    nxt = [shoot(V, V1, F, c, b) for c, b in zip(cams, bgs)]
    outs = tex.render_all(V1, bgs)
    for k in range(len(cams)):
        o = outs[k]
        img1, mask1 = nxt[k]
        assert np.array_equal(o.mask, mask1)
        m = o.textured
        err = np.abs(o.image - img1).max(axis=2)
        before = np.abs(imgs[k] - img1).max(axis=2)
        assert before[m].mean() > 20  # the motion changes the image a lot ...
        assert err[m].mean() < 1.5, err[m].mean()  # ... and T_k of the moved model follows it
        # Away from the rim (where I_t mixes model and background colours) nearly everywhere.
        inner = m & ~silhouette_band(mask1, 3.0)
        assert np.percentile(err[inner], 99) < 5.0, np.percentile(err[inner], 99)
        assert (o.mask & ~o.textured).sum() < 0.02 * o.mask.sum()  # newly revealed, unseen at t
        assert np.array_equal(o.image[~o.mask], img1[~o.mask])  # background = I_{t+1}'s


def _render_per_block(tex, k, render, background, leave_out, fill=(128.0, 128.0, 128.0)):
    """T_k as ProjectiveTexture.render computed it before its lookups were batched: one
    bilinear lookup per camera and per block of fragments (the reference of the next test)."""
    from meshtrack.tracking.projective_texture import _FRAGMENT_BLOCK

    image = np.array(background, dtype=np.float32)
    pix = np.flatnonzero(render.mask.ravel())
    tri, bary = render.tri.ravel()[pix], render.bary.reshape(-1, 3)[pix]
    N, K = len(pix), len(tex.cameras)
    color = np.zeros((N, 3), np.float32)
    textured = np.zeros(N, bool)
    for s in range(0, N, _FRAGMENT_BLOCK):
        e = min(s + _FRAGMENT_BLOCK, N)
        w, u, v = tex._fragment_block(tri[s:e], bary[s:e], k if leave_out else None)
        block = color[s:e]
        for j in range(K):
            sel = np.flatnonzero(w[:, j] > 0)
            if len(sel):
                block[sel] += w[sel, j, None] * sample_image(tex.images[j], np.stack([u[sel, j], v[sel, j]], 1))
        textured[s:e] = w.sum(axis=1) > 0
    color[~textured] = fill
    image.reshape(-1, 3)[pix] = color
    return image


@pytest.mark.parametrize("leave_out", [False, True])
def test_batched_lookups_match_per_block(setup, leave_out):
    """One lookup per camera over all fragments gives T_k bit for bit as one per camera and
    block did (the same samples, summed over the cameras in the same order)."""
    import meshtrack.tracking.projective_texture as T

    cams, V, F, bgs, imgs = setup
    tex = ProjectiveTexture(V, F, cams, imgs)
    V1 = rigid(V, 8.0, [0.04, -0.02, 0.03])
    scene = MeshScene(V1, F)
    old_block = T._FRAGMENT_BLOCK
    try:
        T._FRAGMENT_BLOCK = 500  # several blocks per camera at this size (2,700 fragments or more)
        for k, cam in enumerate(cams):
            r = scene.render(cam)
            assert r.mask.sum() > 4 * T._FRAGMENT_BLOCK
            out = tex.render(k, r, background=bgs[k], leave_out=leave_out, return_weights=True)
            ref = _render_per_block(tex, k, r, bgs[k], leave_out)
            assert np.array_equal(out.image, ref)  # measured: identical (max difference 0)
            assert np.allclose(out.weight.sum(axis=2)[out.textured], 1.0, atol=1e-5)
    finally:
        T._FRAGMENT_BLOCK = old_block


def test_threaded_blocks_give_the_same_texture(setup):
    """The fragment blocks textured on 3 threads give T_k, its weights and the textured mask bit
    for bit as on one thread (each block writes only its own rows)."""
    import meshtrack.tracking.projective_texture as T

    cams, V, F, bgs, imgs = setup
    one = ProjectiveTexture(V, F, cams, imgs, nthreads=1)
    three = ProjectiveTexture(V, F, cams, imgs, nthreads=3)
    scene = MeshScene(rigid(V, 8.0, [0.04, -0.02, 0.03]), F)
    old_block = T._FRAGMENT_BLOCK
    try:
        T._FRAGMENT_BLOCK = 200  # 12 or more blocks per camera at this size (2,462 fragments or more)
        for k, cam in enumerate(cams):
            r = scene.render(cam)
            assert r.mask.sum() > 12 * T._FRAGMENT_BLOCK
            a = one.render(k, r, background=bgs[k], return_weights=True)
            b = three.render(k, r, background=bgs[k], return_weights=True)
            assert np.array_equal(a.image, b.image)  # measured: identical
            assert np.array_equal(a.weight, b.weight) and np.array_equal(a.textured, b.textured)
            assert np.array_equal(one.fragment_weights(r)[1], three.fragment_weights(r)[1])
    finally:
        T._FRAGMENT_BLOCK = old_block


def test_weights_sum_to_one(setup):
    cams, V, F, bgs, imgs = setup
    tex = ProjectiveTexture(V, F, cams, imgs)
    has = tex.n_views > 0
    assert np.allclose(tex.weights[:, has].sum(axis=0), 1.0, atol=1e-5)
    assert (tex.weights[:, ~has] == 0).all()
    assert (tex.weights[~tex.visible] == 0).all()
    scene = MeshScene(rigid(V, 3.0, [0.01, 0, 0]), F)
    for k, cam in enumerate(cams):
        out = tex.render(k, scene.render(cam), return_weights=True)
        s = out.weight.sum(axis=2)
        assert np.allclose(s[out.textured], 1.0, atol=1e-5)
        assert (s[~out.textured] == 0).all()
        assert (out.weight >= 0).all()


def test_visibility_and_band(setup):
    cams, V, F, bgs, imgs = setup
    n = vertex_normals(V, F)
    no_band = ProjectiveTexture(V, F, cams, imgs, band_px=0)
    scene = MeshScene(V, F)
    for k, cam in enumerate(cams):
        assert np.array_equal(no_band.visible[k], scene.visible(cam, V, n))
    band = ProjectiveTexture(V, F, cams, imgs, band_px=3)
    assert (band.visible <= no_band.visible).all()
    # Vertices near the silhouette rim of a camera (normal nearly perpendicular to the view) drop out.
    for k, cam in enumerate(cams):
        d = cam.center - V
        cos = np.einsum("ij,ij->i", n, d / np.linalg.norm(d, axis=1, keepdims=True))
        rim = no_band.visible[k] & (cos < 0.1)
        assert rim.sum() > 0 and band.visible[k][rim].mean() < 0.2
        facing = no_band.visible[k] & (cos > 0.7)
        assert band.visible[k][facing].mean() > 0.97


def test_background_compositing(setup):
    cams, V, F, bgs, imgs = setup
    tex = ProjectiveTexture(V, F, cams, imgs)
    V1 = rigid(V, -5.0, [0.0, 0.03, -0.02])
    scene = MeshScene(V1, F)
    color = (10.0, 200.0, 30.0)
    for k, cam in enumerate(cams):
        r = scene.render(cam)
        plate = tex.render(k, r, background=bgs[k])
        assert np.array_equal(plate.image[~plate.mask], bgs[k][~plate.mask].astype(np.float32))
        flat = tex.render(k, r, background=color)
        assert (flat.image[~flat.mask] == np.float32(color)).all()
        assert np.array_equal(flat.image[flat.mask], plate.image[flat.mask])
        # Masking I_{t+1} with its silhouette and the same colour gives identical backgrounds.
        img1, mask1 = shoot(V, V1, F, cam, bgs[k])
        masked = mask_image(img1, mask1, color)
        assert np.array_equal(masked[~mask1], flat.image[~mask1])
        assert np.array_equal(masked[mask1], img1[mask1])


def test_bad_inputs():
    cams = list(ring_cameras(2, 32, 24).values())
    V, F = two_balls()
    with pytest.raises(ValueError, match="2 cameras but 1 images"):
        ProjectiveTexture(V, F, cams, [np.zeros((24, 32, 3))])
    with pytest.raises(ValueError, match="cam01"):
        ProjectiveTexture(V, F, cams, [np.zeros((24, 32, 3)), np.zeros((24, 30, 3))])


def test_baked_texture_matches_exact_texturing(setup):
    """bake_px: the first drawing of a camera is the exact one, later ones come from the
    baked lattice, within a fraction of a grey level of the exact texturing of the moved model."""
    cams, V, F, bgs, imgs = setup
    exact = ProjectiveTexture(V, F, cams, imgs)
    baked = ProjectiveTexture(V, F, cams, imgs, bake_px=1.0)
    scene = MeshScene(rigid(V, 4.0, [0.01, -0.02, 0.0]), F)
    diffs, flags = [], []
    for k, cam in enumerate(cams):
        r = scene.render(cam)
        want = exact.render(k, r, background=bgs[k])
        first = baked.render(k, r, background=bgs[k])
        assert np.array_equal(first.image, want.image) and np.array_equal(first.textured, want.textured)
        got = baked.render(k, r, background=bgs[k])
        assert np.array_equal(got.mask, want.mask)
        both = got.textured & want.textured
        diffs.append(np.abs(got.image - want.image).mean(axis=2)[both])
        flags.append((got.textured != want.textured)[want.mask])
        assert np.array_equal(got.image[~want.mask], want.image[~want.mask])  # the background
    d = np.concatenate(diffs)
    # measured: mean 0.22 (pinhole) / 0.22 (OpenCV) grey levels, 99th percentile 1.3 / 1.3
    # measured: mean 0.27 grey levels (pinhole and OpenCV), 95th percentile 0.67 / 0.68, 99th
    # 4.7 (where the lattice spans an edge of visibility, between the balls); the textured
    # flag differs on 0.03 % of the fragments
    assert d.mean() < 0.4, d.mean()
    assert np.percentile(d, 95) < 1.0 and np.percentile(d, 99) < 6.0
    assert np.concatenate(flags).mean() < 0.001
    # leave_out and return_weights always texture every fragment exactly
    r = scene.render(cams[0])
    for kw in ({"leave_out": True}, {"return_weights": True}):
        assert np.array_equal(baked.render(0, r, **kw).image, exact.render(0, r, **kw).image)
