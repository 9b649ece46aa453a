import numpy as np
import pytest
import trimesh

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals
from meshtrack.imaging.render import MeshScene, render_all

R_SPHERE = 0.5
DIST = 3.0


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=5, radius=R_SPHERE)  # 20480 faces
    return np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int32)


def cam_on_axis(model="PINHOLE", distortion=(), size=400, focal=500.0):
    return Camera.look_at(
        "c", [0, -DIST, 0], [0, 0, 0], [0, 0, 1], size, size, focal, model=model, distortion=distortion
    )


def analytic_depth(cam, d):
    """Depth of the exact sphere along rays d (z_cam = 1), inf where missed."""
    c = cam.center
    a = np.einsum("ij,ij->i", d, d)
    b = 2 * d @ c
    cc = c @ c - R_SPHERE**2
    disc = b * b - 4 * a * cc
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / (2 * a)
    return np.where(disc >= 0, t, np.inf)


def test_sphere_silhouette_area_and_depth(sphere):
    V, F = sphere
    cam = cam_on_axis()
    r = MeshScene(V, F).render(cam)
    f = cam.focal[0]
    radius_px = f * R_SPHERE / np.sqrt(DIST**2 - R_SPHERE**2)
    area = np.pi * radius_px**2
    # the polygonal sphere is inscribed in the true one: slightly smaller, within 1 %
    assert r.mask.sum() == pytest.approx(area, rel=0.01)
    assert r.mask.sum() < area
    # depth at the image centre: the near pole, DIST - R
    assert r.depth[200, 200] == pytest.approx(DIST - R_SPHERE, abs=1e-3)
    d = cam.pixel_directions.reshape(-1, 3).astype(np.float64)
    exact = analytic_depth(cam, d).reshape(r.depth.shape)
    jj, ii = np.mgrid[:400, :400] + 0.5
    inner = r.mask & (np.hypot(ii - 200, jj - 200) < 0.8 * radius_px)  # away from grazing rays
    assert np.abs(r.depth[inner] - exact[inner]).max() < 1e-3  # polygon sagitta
    assert np.isinf(r.depth[~r.mask]).all() and (r.tri[~r.mask] == -1).all()


def test_barycentrics_reproduce_hit_points(sphere):
    V, F = sphere
    cam = cam_on_axis()
    r = MeshScene(V, F).render(cam)
    pts = r.interpolate(F, V)
    hit = cam.center + cam.pixel_directions * r.depth[..., None]
    m = r.mask
    assert np.abs(pts[m] - hit[m]).max() < 1e-5
    assert np.all(r.bary[m] >= -1e-6) and np.allclose(r.bary[m].sum(-1), 1, atol=1e-6)


def test_distorted_camera_casts_its_true_rays(sphere):
    V, F = sphere
    cam = cam_on_axis("OPENCV", [-0.25, 0.08, 0.002, -0.001])
    scene = MeshScene(V, F)
    r = scene.render(cam)
    n = vertex_normals(V, F)
    vis = scene.visible(cam, V, n)
    view = cam.center - V
    frontal = np.einsum("ij,ij->i", n, view / np.linalg.norm(view, axis=1, keepdims=True)) > 0.3
    assert frontal[vis].mean() > 0.5
    uv, depth = cam.project(V[vis & frontal])
    ij = np.floor(uv).astype(int)
    # every visible vertex lands on a rendered pixel whose depth is its own
    assert r.mask[ij[:, 1], ij[:, 0]].all()
    assert np.abs(r.depth[ij[:, 1], ij[:, 0]] - depth).max() < 0.02
    # barrel distortion shrinks the silhouette compared to the pinhole camera
    assert r.mask.sum() < MeshScene(V, F).render(cam.undistorted()).mask.sum()


def test_vertex_visibility_front_and_occluded(sphere):
    V, F = sphere
    cam = cam_on_axis()
    n = vertex_normals(V, F)
    vis = MeshScene(V, F).visible(cam, V, n)
    # convex: visible exactly where the vertex faces the camera
    facing = np.einsum("ij,ij->i", n, cam.center - V) > 0
    assert (vis == facing).mean() > 0.995
    # an occluding plate between camera and sphere hides what lies behind it
    plate = trimesh.creation.box(extents=[0.2, 0.02, 0.2])
    plate.apply_translation([0.0, -1.5, 0.0])
    Vb = np.vstack([V, plate.vertices])
    Fb = np.vstack([F, plate.faces + len(V)])
    vis2 = MeshScene(Vb, Fb).visible(cam, V, n)
    assert vis2.sum() < vis.sum()
    # the hidden vertices are exactly those whose ray to the camera crosses the plate
    d = V - cam.center
    t = (-1.5 - 0.01 - cam.center[1]) / d[:, 1]
    p = cam.center + t[:, None] * d
    through = (np.abs(p[:, 0]) < 0.1) & (np.abs(p[:, 2]) < 0.1)
    assert not (vis2 & through).any()
    assert (vis2 == (vis & ~through)).mean() > 0.995


def test_window_matches_full_render(sphere):
    """Casting only the bounding box gives the same image as casting every pixel."""
    V, F = sphere
    cam = cam_on_axis(size=200, focal=250.0)
    scene = MeshScene(V + [0.3, 0, 0.2], F)
    r = scene.render(cam)
    d = cam.pixel_directions.reshape(-1, 3)
    t, tri, _ = scene.cast(cam.center.astype(np.float32), d)
    np.testing.assert_array_equal(r.tri.ravel(), tri)
    x0, y0, x1, y1 = scene.window(cam)
    assert (x1 - x0) * (y1 - y0) < 0.5 * cam.width * cam.height


def test_render_all_cameras(sphere):
    V, F = sphere
    cams = [
        Camera.look_at(f"c{k}", [3 * np.cos(a), 3 * np.sin(a), 0.5], [0, 0, 0], [0, 0, 1], 120, 100, 150.0)
        for k, a in enumerate(np.linspace(0, 2 * np.pi, 5)[:-1])
    ]
    renders = render_all(V, F, cams)
    areas = [r.mask.sum() for r in renders]
    assert len(renders) == 4 and max(areas) - min(areas) <= 0.01 * max(areas)
    vis = MeshScene(V, F).vertex_visibility(cams)
    assert vis.shape == (4, len(V))
    # cameras above the equator see every vertex of the upper half, none of the bottom pole
    upper = (V[:, 2] > 0) & (V[:, 2] < 0.49)  # the top pole is seen edge-on: not front-facing
    assert (vis[:, upper].sum(0) >= 1).all()
    assert not vis[:, np.argmin(V[:, 2])].any()


def test_batched_casts_match_one_camera_at_a_time(sphere):
    """render_all and visible_all cast every camera's rays in one batch: the same hits as
    casting camera by camera (what render and visible did before), bit for bit."""
    V, F = sphere
    V = V * [1.0, 0.6, 1.4] + [0.1, 0.0, 0.05]  # not symmetric: every camera sees another view
    cams = [
        Camera.look_at(
            f"c{k}",
            [DIST * np.cos(a), DIST * np.sin(a), 0.4 * (k % 2)],
            [0, 0, 0],
            [0, 0, 1],
            160 + 40 * k,
            120 + 20 * k,
            200.0,
        )
        for k, a in enumerate(np.linspace(0, 5, 4))
    ]
    cams.append(Camera.look_at("away", [0, -DIST, 0], [0, -2 * DIST, 0], [0, 0, 1], 100, 80, 200.0))
    scene = MeshScene(V, F)
    normals = vertex_normals(V, F)
    renders = scene.render_all(cams)
    vis = scene.visible_all(cams, V, normals)
    assert vis.shape == (len(cams), len(V))
    for k, cam in enumerate(cams):
        x0, y0, x1, y1 = scene.window(cam)
        tri = np.full((cam.height, cam.width), -1, np.int32)
        depth = np.full((cam.height, cam.width), np.inf, np.float32)
        if x1 > x0 and y1 > y0:
            t_hit, t_id, _ = scene.cast(
                cam.center.astype(np.float32), cam.pixel_directions[y0:y1, x0:x1].reshape(-1, 3)
            )
            tri[y0:y1, x0:x1] = t_id.reshape(y1 - y0, x1 - x0)
            depth[y0:y1, x0:x1] = t_hit.reshape(y1 - y0, x1 - x0)
        assert np.array_equal(renders[k].tri, tri)
        assert np.array_equal(renders[k].depth, depth)
        # per-camera visibility as MeshScene.visible computed it
        d = V - cam.center
        uv, z = cam.project(V)
        ok = (z > 0) & cam.in_image(uv) & (np.einsum("ij,ij->i", normals, -d) > 0)
        idx = np.flatnonzero(ok)
        if len(idx):
            t_hit, _, _ = scene.cast(cam.center.astype(np.float32), d[idx].astype(np.float32))
            ok[idx] = t_hit >= 1.0 - 1e-3 / np.linalg.norm(d[idx], axis=1)
        assert np.array_equal(vis[k], ok)
        assert np.array_equal(scene.visible(cam, V, normals), ok)
    assert vis[:-1].sum(axis=1).min() > 0.3 * len(V)  # measured: 41 to 45 % of the vertices per camera
    assert not vis[-1].any() and not renders[-1].mask.any()  # the camera looking away sees nothing


@pytest.mark.parametrize("model,distortion", [("PINHOLE", ()), ("OPENCV", (-0.3, 0.1, 0.001, -0.002))])
def test_footprint_rendering_equals_window_rendering(sphere, model, distortion, monkeypatch):
    """Casting only the rays of MeshScene.footprint gives exactly the rendering of every ray of
    the window (two balls, one seen off-centre close to the camera, where lens distortion
    bends the edges most)."""
    V, F = sphere
    cams = [
        Camera.look_at(
            "a", [0.3, -2.0, 0.2], [0, 0, 0], [0, 0, 1], 320, 240, 300.0, model=model, distortion=distortion
        ),
        cam_on_axis(model, distortion, size=300, focal=400.0),
    ]
    small = 0.4 * V
    scene = MeshScene(np.vstack([small - [0.5, 0, 0.3], small + [0.5, 0, 0.3]]), np.vstack([F, F + len(V)]))
    fast = scene.render_all(cams)
    feet = [scene.footprint(c) for c in cams]
    assert all(m is not None for _, m in feet)
    for ((x0, y0, x1, y1), m), r in zip(feet, fast):
        # the mask leaves out most of the window (it keeps 26 % of it, measured) and no hit
        assert m.mean() < 0.4 and not r.mask[y0:y1, x0:x1][~m].any()
    monkeypatch.setattr(MeshScene, "footprint", lambda self, cam: (self.window(cam), None))
    for a, b in zip(fast, scene.render_all(cams)):
        assert b.mask.any()
        np.testing.assert_array_equal(a.tri, b.tri)
        np.testing.assert_array_equal(a.bary, b.bary)
        np.testing.assert_array_equal(a.depth, b.depth)
