"""Visual hull by voxel carving: a sphere's hull against its exact shape, containment, bad input."""

import numpy as np
import open3d as o3d
import pytest
from helpers import ring_cameras, subject_world

from meshtrack.alignment.hull import bounding_box, silhouette_consistency, visual_hull
from meshtrack.errors import MeshtrackError
from meshtrack.evaluation.metrics import signed_volume
from meshtrack.imaging.render import MeshScene

CENTER = np.array([0.3, -0.2, 0.5])
UP = (0.1, 0.2, 0.97)  # the world frame is arbitrary: tilted up axis, offset centre
R_SPHERE = 0.4
W, FOCAL, DIST = 320, 400.0, 3.0


def sphere_masks(cams, center=CENTER, radius=R_SPHERE):
    """Exact silhouettes: pixel centres whose ray passes within ``radius`` of the centre."""
    out = []
    for c in cams:
        d = c.pixel_directions.reshape(-1, 3).astype(np.float64)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        v = center - c.center
        out.append(((v @ v) - (d @ v) ** 2 < radius**2).reshape(c.height, c.width))
    return out


def signed_distance(vertices, faces, points):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    return scene.compute_signed_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()


@pytest.fixture(scope="module")
def sphere_setup():
    cams = list(ring_cameras(8, W, W, radius=DIST, focal=FOCAL, center=CENTER, up=UP).values())
    return cams, sphere_masks(cams)


def exact_hull_volume(cams, margin_px, n=600_000, seed=0):
    """Monte Carlo volume of the intersection of the sphere's viewing cones, each widened by margin_px."""
    rng = np.random.default_rng(seed)
    half = 1.3 * R_SPHERE
    P = CENTER + rng.uniform(-half, half, (n, 3))
    inside = np.ones(n, bool)
    for c in cams:
        s = CENTER - c.center
        v = P - c.center
        cosang = (v @ s) / np.linalg.norm(v, axis=1) / np.linalg.norm(s)
        ang = np.arcsin(R_SPHERE / np.linalg.norm(s)) + margin_px / FOCAL
        inside &= cosang >= np.cos(ang)
    return inside.mean() * (2 * half) ** 3


def test_sphere_hull_contains_the_sphere_and_matches_the_exact_visual_hull(sphere_setup):
    """Bound: the hull's volume is within 1.5 % of the exact intersection of the 8 (half-pixel-widened)
    viewing cones, which itself exceeds the sphere by ~5 % here (octagonal cross-section, cusps,
    and the half pixel of margin), so V_sphere <= V_hull <= 1.07 V_sphere."""
    cams, masks = sphere_setup
    hull = visual_hull(cams, masks, {"resolution": 0.01, "tolerance": 0})
    v_sphere = 4 / 3 * np.pi * R_SPHERE**3
    v_exact = exact_hull_volume(cams, margin_px=0.5)
    assert hull.stats["volume_m3"] == pytest.approx(v_exact, rel=0.015)
    assert v_sphere <= hull.stats["volume_m3"] <= 1.07 * v_sphere
    assert signed_volume(hull.vertices, hull.faces) > 0  # outward-facing triangles
    assert_watertight(hull.faces)
    rng = np.random.default_rng(1)
    u = rng.normal(size=(20000, 3))
    pts = CENTER + R_SPHERE * u / np.linalg.norm(u, axis=1, keepdims=True)
    assert signed_distance(hull.vertices, hull.faces, pts).max() <= 1e-3  # contained (to 1 mm)
    assert hull.stats["components_kept"] == 1


def test_coarse_to_fine_carving_gives_the_same_hull(sphere_setup):
    cams, masks = sphere_setup
    a = visual_hull(cams, masks, {"resolution": 0.02, "coarse_factor": 1, "tolerance": 0})
    b = visual_hull(cams, masks, {"resolution": 0.02, "coarse_factor": 4, "tolerance": 0})
    assert b.stats["volume_m3"] == pytest.approx(a.stats["volume_m3"], rel=1e-6)
    assert len(a.faces) == len(b.faces)


def test_bounding_box_is_tight_around_the_sphere(sphere_setup):
    cams, masks = sphere_setup
    lo, hi = bounding_box(cams, masks)
    assert (lo <= CENTER - R_SPHERE).all() and (hi >= CENTER + R_SPHERE).all()
    assert ((hi - lo) < 2 * R_SPHERE * 1.6).all()


@pytest.fixture(scope="module")
def subject_setup():
    V, F, up, center = subject_world()
    cams = list(ring_cameras(6, 200, 200, radius=3.2, focal=240.0, height_offset=0.4, center=center, up=up).values())
    scene = MeshScene(V, F)
    masks = [scene.render(c).mask for c in cams]
    return V, F, cams, masks


def test_hull_contains_the_subject(subject_setup):
    V, F, cams, masks = subject_setup
    hull = visual_hull(cams, masks, {"tolerance": 0})
    rng = np.random.default_rng(0)
    from meshtrack.alignment.align import surface_samples

    pts = surface_samples(V, F, 20000, rng)
    sd = signed_distance(hull.vertices, hull.faces, pts)
    assert sd.max() <= 2e-3, sd.max()
    assert_watertight(hull.faces)
    cons = silhouette_consistency(hull, cams, masks)
    assert all(c["coverage"] > 0.995 for c in cons.values())
    assert hull.stats["components_kept"] == 1


def assert_watertight(faces):
    """Every edge is shared by exactly two triangles."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert (counts == 2).all(), np.bincount(counts)


def test_tolerance_keeps_what_one_bad_mask_carves_away(subject_setup):
    V, F, cams, masks = subject_setup
    bad = [m.copy() for m in masks]
    bad[2][:, : bad[2].shape[1] // 2 + 10] = False  # cam02 loses the left part of the subject
    rng = np.random.default_rng(0)
    from meshtrack.alignment.align import surface_samples

    pts = surface_samples(V, F, 5000, rng)
    strict = visual_hull(cams, bad, {"tolerance": 0})
    tolerant = visual_hull(cams, bad, {"tolerance": 1})
    assert (signed_distance(strict.vertices, strict.faces, pts) > 0.01).mean() > 0.1
    assert signed_distance(tolerant.vertices, tolerant.faces, pts).max() <= 2e-3
    assert tolerant.stats["volume_m3"] > strict.stats["volume_m3"]


def test_silhouettes_that_do_not_intersect_name_the_camera(subject_setup):
    V, F, cams, masks = subject_setup
    bad = [m.copy() for m in masks]
    # cam04's mask moved to the image's corner: its cone misses the others (a wrong pose looks the same)
    m = np.zeros_like(bad[4])
    m[5:30, 5:30] = True
    bad[4] = m
    with pytest.raises(MeshtrackError, match=r"do not intersect in 3D.*cam04.*calibration is likely wrong"):
        visual_hull(cams, bad, {"tolerance": 0})
    # tolerating one camera, the others still carve a hull that cam04 is left out of
    assert visual_hull(cams, bad, {"tolerance": 1, "resolution": 0.03}).stats["volume_m3"] > 0.05
    bad[5] = np.zeros_like(m)
    bad[5][170:195, 170:195] = True  # a second camera off: even tolerating one, no intersection
    with pytest.raises(MeshtrackError, match=r"do not intersect in 3D \(even leaving out 1 camera"):
        visual_hull(cams, bad, {"tolerance": 1, "resolution": 0.03})


def test_empty_mask_is_an_error(subject_setup):
    V, F, cams, masks = subject_setup
    bad = [m.copy() for m in masks]
    bad[1][:] = False
    with pytest.raises(MeshtrackError, match="camera cam01: the silhouette of frame 0 is empty"):
        visual_hull(cams, bad)


def test_resolution_too_fine_for_the_volume_is_an_error(subject_setup):
    V, F, cams, masks = subject_setup
    with pytest.raises(MeshtrackError, match="max_voxels"):
        visual_hull(cams, masks, {"resolution": 0.002, "max_voxels": 1_000_000})


def test_speckled_silhouettes_that_open_the_cones_are_named(sphere_setup):
    """Speckle on the image border (a lossy video against its plates) opens a camera's cone on
    that side: the oversized bounding volume's error names the cameras and what is wrong."""
    cams, masks = sphere_setup
    bad = [m.copy() for m in masks]
    for m in bad:
        m[0, :3] = True  # a speck on the top-left corner of every view
    with pytest.raises(
        MeshtrackError,
        match=r"max_voxels = 1,000,000: the silhouettes' cones barely constrain "
        r"it; the silhouettes of frame 0 are at fault: cam00 touches the "
        r"top/left border and is in 2 pieces, cam01 ",
    ) as exc:
        visual_hull(cams, bad, {"max_voxels": 1_000_000})
    assert "\n" not in str(exc.value)
    with pytest.raises(MeshtrackError, match=r"max_voxels = 10,000: .*it; the calibration is likely wrong"):
        visual_hull(cams, masks, {"max_voxels": 10_000})  # clean silhouettes: the other causes
