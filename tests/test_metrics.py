"""Evaluation measures against hand-computed values."""

import numpy as np
import pytest
import trimesh
from geom_meshes import box, icosphere

from meshtrack.errors import MeshtrackError
from meshtrack.evaluation import metrics as M


def unit_cube():
    b = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return np.asarray(b.vertices, float) + 0.5, np.asarray(b.faces, np.int64)  # [0, 1]^3


def test_unit_cube_volume_is_one():
    V, F = unit_cube()
    assert M.signed_volume(V, F) == pytest.approx(1.0, abs=1e-12)
    assert M.CappedVolume(F, len(V))(V) == pytest.approx(1.0, abs=1e-12)
    assert M.CappedVolume(F, len(V)).loops == []


def test_unit_cube_with_hole_capped_is_one_and_origin_free():
    V, F = box((1.0, 1.0, 1.0), 0.25)
    top = V[F].mean(axis=1)[:, 2] > 0.5 - 1e-9
    Fo = F[~top]  # remove the whole top face
    cv = M.CappedVolume(Fo, len(V))
    assert len(cv.loops) == 1 and len(cv.loops[0]) == 16
    assert cv(V) == pytest.approx(1.0, abs=1e-12)
    assert cv(V + [3.0, -7.0, 11.0]) == pytest.approx(1.0, abs=1e-12)
    # the open mesh alone is not: its plain volume depends on the origin
    assert abs(M.signed_volume(V + [0, 0, 5.0], Fo) - M.signed_volume(V, Fo)) > 0.5


def test_two_holes_and_moving_caps():
    V, F = box((2.0, 1.0, 1.0), 0.25)
    c = V[F].mean(axis=1)
    Fo = F[(c[:, 0] < 1 - 1e-9) & (c[:, 0] > -1 + 1e-9)]  # both end faces removed
    cv = M.CappedVolume(Fo, len(V))
    assert len(cv.loops) == 2
    assert cv(V) == pytest.approx(2.0, abs=1e-12)
    # stretch along x: the caps move with the loop vertices
    motion = np.stack([V, V * [1.5, 1.0, 1.0], V * [1.0, 2.0, 1.0]])
    assert np.allclose(cv(motion), [2.0, 3.0, 4.0], atol=1e-12)
    vc = M.volume_change(motion, Fo)
    assert np.allclose(vc["change_pct"], [0.0, 50.0, 100.0])
    assert vc["volchg"] == pytest.approx(50.0) and vc["holes"] == 2 and not vc["flipped"]


def test_orientation_check_flips_inward_meshes():
    V, F = unit_cube()
    vc = M.volume_change(np.stack([V, 2 * V]), F[:, ::-1])
    assert vc["flipped"]
    assert np.allclose(vc["volume"], [1.0, 8.0])


def test_sphere_volume_converges():
    V, F = icosphere(5, radius=1.0)
    assert M.CappedVolume(F, len(V))(V) == pytest.approx(4 / 3 * np.pi, rel=2e-3)


def test_equilateral_triangle_quality_is_zero():
    V = np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]], float)
    F = np.array([[0, 1, 2]])
    assert M.triangle_quality(V, F)[0] == pytest.approx(0.0, abs=1e-12)
    R = np.linalg.qr(np.random.default_rng(0).standard_normal((3, 3)))[0]
    assert M.triangle_quality(7 * V @ R.T + 2, F)[0] == pytest.approx(0.0, abs=1e-12)


def test_known_triangle_qualities_and_clamp():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [3, 0, 0]], float)
    F = np.array([[0, 1, 2], [0, 1, 3], [0, 3, 4]])
    q = M.triangle_quality(V, F)
    assert q[0] == pytest.approx(2 / np.sqrt(3) - 1, abs=1e-12)  # right isosceles
    assert q[1] == M.Q_MAX and q[2] == M.Q_MAX  # degenerate
    mq = M.mesh_quality(np.stack([V[:3], V[:3] * [1, 2, 1]]), F[:1])
    # right triangle with legs 1, 2: (1 + 4 + 5) / (4 sqrt(3) * 1) - 1
    assert mq["mqlt"] == pytest.approx([2 / np.sqrt(3) - 1, 10 / (4 * np.sqrt(3)) - 1])
    assert mq["baseline"] == pytest.approx(2 / np.sqrt(3) - 1)
    assert mq["delta"] == pytest.approx(mq["mean"] - mq["baseline"])


def test_shifted_mesh_has_error_exactly_d():
    V, F = icosphere(2)
    d = np.array([0.003, -0.004, 0.012])  # |d| = 0.013
    motion = np.stack([V, V + d, V + 2 * d])
    truth = np.stack([V, V, V])
    mean, mx = M.position_error(motion, truth)
    assert np.allclose(mean, [0.0, 0.013, 0.026], atol=1e-15)
    assert np.allclose(mx, mean, atol=1e-15)
    out = M.motion_metrics(motion, F, truth)
    assert out["error"] == pytest.approx(0.013) and out["error_peak"] == pytest.approx(0.026)
    assert out["volchg"] == pytest.approx(0.0, abs=1e-9)  # a shift keeps volume
    assert out["mqlt_delta"] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(MeshtrackError, match="shape"):
        M.position_error(motion, truth[:2])


def test_overlap_error():
    a = np.zeros((20, 30), bool)
    a[5:15, 5:15] = True  # 100 px
    b = np.zeros((20, 30), bool)
    b[5:15, 18:28] = True  # disjoint 100 px
    assert M.overlap_error([a, b], [a, b]) == 0.0
    assert M.overlap_error([a], [b]) == pytest.approx(2.0)
    half = a.copy()
    half[5:10] = False  # 50 px inside a
    assert M.overlap_error([half, b], [a, b]) == pytest.approx(50 / 200)
    # different camera sizes are fine; sums run over all cameras
    c = np.ones((4, 5), bool)
    assert M.overlap_error([a, np.zeros((4, 5), bool)], [a, c]) == pytest.approx(20 / 120)
    with pytest.raises(MeshtrackError, match="differ in size"):
        M.overlap_error([a], [c])
    with pytest.raises(MeshtrackError, match="empty"):
        M.overlap_error([a], [np.zeros_like(a)])


def test_error_split_is_normal_for_a_growing_ball_and_tangential_for_a_turning_one():
    """On a sphere the vertex normal is the radius: scaling it about its centre moves every
    vertex along its normal, turning it about an axis through its centre moves every vertex
    along the surface; and the two parts always make up the whole error."""
    V, F = icosphere(3)
    V = np.asarray(V, float) * 0.5 + np.array([0.2, -0.1, 1.0])
    c = V.mean(axis=0)
    grown = c + 1.04 * (V - c)  # 2 cm out everywhere
    normal, tangential = M.error_split(grown, V, F)
    np.testing.assert_allclose(normal, 0.02, rtol=1e-3)  # measured: within 7e-5 relative
    # the icosphere's vertex normals tilt by up to 0.7 degrees from the radius
    assert tangential.max() < 0.02 * 0.02 and tangential.mean() < 0.01 * 0.02  # measured 1.2 %, 0.6 %
    a = np.radians(3.0)
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    turned = c + (V - c) @ R.T
    d = np.linalg.norm(turned - V, axis=1)
    normal, tangential = M.error_split(turned, V, F)
    # a chord, not an arc: the normal part is the sagitta (0.03 of the chord at 3 degrees) and the tilt
    assert normal.max() < 0.05 * d.max() and tangential.mean() > 0.999 * d.mean()  # measured 0.038, 0.9997
    np.testing.assert_allclose(normal**2 + tangential**2, d**2, rtol=1e-9)
    with pytest.raises(MeshtrackError):
        M.error_split(V[:-1], V, F)
