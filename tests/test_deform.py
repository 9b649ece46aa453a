"""Step B deformation: rest pose, rigid motions (incl. large rotations in steps), twists,
the A^T b weighting, and the marker rotations' sign continuity."""

import numpy as np
import pytest
from geom_meshes import bumpy_sphere, tube

from meshtrack.errors import MeshtrackError
from meshtrack.geometry import quaternion as Q
from meshtrack.tracking.deformation import LaplacianDeformer
from meshtrack.tracking.segmentation import segment

# Rigid reconstructions are exact up to the direct solver's round-off: we require a max
# vertex error below 1e-9 (mesh about 1.6 units long), observed ~1e-12.
RIGID_TOL = 1e-9


@pytest.fixture(scope="module")
def mesh():
    V, F = tube(0.3, 1.0, 24)  # 1.6 long, 578 vertices
    # surface detail (ridges around and along), so that the differential coordinates matter
    ang = np.arctan2(V[:, 1], V[:, 0])
    V = V * (1 + 0.06 * np.cos(6 * ang) * np.cos(9 * V[:, 2]))[:, None] * [1, 1, 1]
    m = segment(V, F, 30).candidates
    return V, F, m


@pytest.fixture(params=[True, False], ids=["global-removed", "local-only"])
def deformer(request, mesh):
    V, F, m = mesh
    return LaplacianDeformer(V, F, m, weights=1.0, remove_global_rotation=request.param)


def test_rest_targets_give_rest_mesh(deformer, mesh):
    V, F, m = mesh
    r = deformer.deform(V[m])
    assert np.abs(r.vertices - V).max() < RIGID_TOL
    assert np.abs(np.abs(r.field[:, 0]) - 1).max() < 1e-12  # identity rotations
    assert np.abs(deformer.reconstruct(V[m]) - V).max() < RIGID_TOL  # and unrotated deltas


def test_rigid_motion_gives_rigidly_moved_mesh(deformer, mesh):
    V, F, m = mesh
    R = Q.to_matrix(Q.from_axis_angle([0.3, -0.5, 0.8], np.radians(40)))
    t = np.array([0.2, -1.0, 3.0])
    r = deformer.deform(V[m] @ R.T + t)
    assert np.abs(r.vertices - (V @ R.T + t)).max() < RIGID_TOL
    assert not r.fallback.any()


def test_large_rotation_in_steps_stays_rigid(deformer, mesh):
    V, F, m = mesh
    axis = np.array([0.2, 1.0, 0.1])
    prev = None
    for ang in np.radians(np.arange(15, 361, 15)):  # up to a full turn, past 180
        R = Q.to_matrix(Q.from_axis_angle(axis, ang))
        t = np.array([0.1, 0.0, -0.2]) * ang
        r = deformer.deform(V[m] @ R.T + t)
        assert np.abs(r.vertices - (V @ R.T + t)).max() < RIGID_TOL, np.degrees(ang)
        q = r.q_markers
        if prev is not None:  # continuous over time
            assert (np.sum(q * prev, axis=1) > 0).all()
        e = deformer.tree  # and across MST neighbours
        assert (np.sum(q[e[:, 0]] * q[e[:, 1]], axis=1) > 0).all()
        prev = q


def test_twist_through_180_degrees_in_steps(mesh):
    V, F, m = mesh
    d = LaplacianDeformer(V, F, m, remove_global_rotation=False)
    z = (V[:, 2] - V[:, 2].min()) / np.ptp(V[:, 2])
    axis = np.tile([0.0, 0.0, 1.0], (len(V), 1))
    for s in np.linspace(0, 1, 13)[1:]:  # 150..210 degrees along z
        q_true = Q.from_axis_angle(axis, s * np.radians(150 + 60 * z))
        target = Q.rotate(q_true, V)
        r = d.deform(target[m])
    err = np.linalg.norm(r.vertices - target, axis=1)
    # a twist is not in the span of rigid motions: the reconstruction follows it closely
    assert err.max() < 0.025 and err.mean() < 0.005  # tube radius 0.3
    # the interpolated rotations follow the true ones although their angles cross 180
    assert np.abs(np.abs(np.sum(r.field * q_true, axis=1)) - 1).max() < 0.01
    assert not r.fallback.any()
    # unrotated differential coordinates do worse
    err0 = np.linalg.norm(d.reconstruct(target[m]) - target, axis=1)
    assert err0.mean() > 5 * err.mean()


def test_reconstruction_is_the_least_squares_minimiser(mesh):
    V, F, m = mesh
    w = np.linspace(0.5, 4.0, len(m))
    d = LaplacianDeformer(V, F, m, weights=w)
    rng = np.random.default_rng(2)
    c = V[m] + 0.05 * rng.standard_normal((len(m), 3))  # non-rigid targets
    field = Q.identity(len(V))
    p = d.reconstruct(c, field)

    def energy(x):
        return np.sum((d.L @ x - d.delta) ** 2) + np.sum((w[:, None] * (x[m] - c)) ** 2)

    # the gradient of the energy vanishes: (L^T L + A^T A) p = L^T delta + A^T b, b = w c
    grad = d.L.T @ (d.L @ p - d.delta)
    grad[m] += (w**2)[:, None] * (p[m] - c)
    assert np.abs(grad).max() < 1e-10
    e0 = energy(p)
    for _ in range(5):
        assert energy(p + 1e-3 * rng.standard_normal(p.shape)) > e0
    # heavier weights pull the markers closer to their targets
    p_heavy = LaplacianDeformer(V, F, m, weights=100.0).reconstruct(c, field)
    p_light = LaplacianDeformer(V, F, m, weights=0.1).reconstruct(c, field)
    assert np.abs(p_heavy[m] - c).max() < np.abs(p_light[m] - c).max()


def test_meyer_laplacian_also_exact_for_rigid_motion(mesh):
    V, F, m = mesh
    d = LaplacianDeformer(V, F, m, laplacian="meyer", weights=100.0)
    R = Q.to_matrix(Q.from_axis_angle([1.0, 0.0, 0.0], 0.7))
    r = d.deform(V[m] @ R.T + 1.0)
    assert np.abs(r.vertices - (V @ R.T + 1.0)).max() < 1e-7


def test_normal_offsets_and_state_reset(mesh):
    V, F, m = mesh
    from meshtrack.data.mesh import vertex_normals

    d = LaplacianDeformer(V, F, m, normal_weight=1.0)
    R = Q.to_matrix(Q.from_axis_angle([0.0, 1.0, 1.0], 2.5))
    Vt = V @ R.T
    r = d.deform(Vt[m], normals=vertex_normals(Vt, F)[m])
    assert np.abs(r.vertices - Vt).max() < RIGID_TOL
    q_before = d._q_prev.copy()
    d.deform(Vt[m], update_state=False)
    assert np.array_equal(d._q_prev, q_before)
    d.reset()
    assert np.allclose(d._q_prev, Q.identity(len(m)))


def test_bad_inputs():
    V, F = bumpy_sphere(2)
    with pytest.raises(MeshtrackError, match="repeat"):
        LaplacianDeformer(V, F, [1, 1, 2])
    with pytest.raises(MeshtrackError, match="positive"):
        LaplacianDeformer(V, F, [1, 2, 3], weights=[1.0, 0.0, 1.0])
    with pytest.raises(MeshtrackError, match="local_rotations"):
        LaplacianDeformer(V, F, [1, 2, 3], local_rotations=-1)
    d = LaplacianDeformer(V, F, [1, 2, 3, 40])
    with pytest.raises(MeshtrackError, match=r"\(4, 3\)"):
        d.deform(V[:3])


def test_sparse_harmonic_basis_keeps_rigid_motion_exact(mesh):
    V, F, m = mesh
    d = LaplacianDeformer(V, F, m, harmonic_drop_tol=1e-3)
    for ang in np.radians([60, 120, 180, 240]):
        R = Q.to_matrix(Q.from_axis_angle([0.0, 0.6, 0.8], ang))
        r = d.deform(V[m] @ R.T - 0.5)
    assert np.abs(r.vertices - (V @ R.T - 0.5)).max() < RIGID_TOL


def test_dense_weight_keeps_rigid_motion_and_follows_dense_targets(mesh):
    V, F, m = mesh
    d = LaplacianDeformer(V, F, m, weights=1.0, dense_weight=0.3)
    R = Q.to_matrix(Q.from_axis_angle([0.1, 0.9, -0.2], np.radians(25)))
    t = np.array([0.5, 0.1, -0.2])
    moved = V @ R.T + t
    r = d.deform(moved[m], dense_targets=moved)
    assert np.abs(r.vertices - moved).max() < RIGID_TOL
    # a dense target field that bends one end pulls the mesh there (markers alone would not)
    d.reset()
    bent = V.copy()
    bent[V[:, 2] > 0.6] += [0.05, 0.0, 0.0]
    free = d.deform(V[m], dense_targets=bent).vertices
    tip = V[:, 2] > 0.7
    assert 0.002 < (free[tip, 0] - V[tip, 0]).mean() < 0.05
    with pytest.raises(MeshtrackError, match="dense_targets"):
        d.deform(V[m])


def _dense_reference(d, c, field, y, mask, keep=None):
    """Dense normal equations of the soft rows at ``mask`` and the marker rows at ``keep``
    (None: all): np.linalg.solve."""
    L = d.L.toarray()
    S = L.T @ L
    w2 = d._w2 if keep is None else np.where(keep, d._w2, 0.0)
    S[d.markers, d.markers] += w2
    S[np.flatnonzero(mask), np.flatnonzero(mask)] += d.dense_weight**2
    rhs = L.T @ Q.rotate(field, d.delta)
    rhs[d.markers] += w2[:, None] * c
    rhs += d.dense_weight**2 * np.where(mask[:, None], y, 0.0)
    return np.linalg.solve(S, rhs)


def test_own_unmeasured_solves_the_system_without_their_rows(mesh):
    V, F, m = mesh
    rng = np.random.default_rng(3)
    d = LaplacianDeformer(V, F, m, weights=1.0, dense_weight=0.1, own_unmeasured=True)
    c = V[m] + 0.02 * rng.standard_normal((len(m), 3))
    y = V + 0.02 * rng.standard_normal(V.shape)
    q, qg = d.marker_rotations(c)
    field, _ = d.rotation_field(q, qg)
    mask = rng.random(len(V)) > 0.3
    p = d.reconstruct(c, field, y, measured=mask)
    # the sparse refactorisation against the dense solve: measured 1.0e-14 of a 1.6-long mesh
    assert np.abs(p - _dense_reference(d, c, field, y, mask)).max() < 1e-10
    assert np.abs(d.reconstruct(c, field, y, measured=mask) - p).max() == 0  # cached factorisation
    # every vertex measured: today's constant factorisation, bit for bit
    off = LaplacianDeformer(V, F, m, weights=1.0, dense_weight=0.1)
    every = np.ones(len(V), dtype=bool)
    assert np.array_equal(d.reconstruct(c, field, y, measured=every), off.reconstruct(c, field, y))
    assert np.array_equal(off.reconstruct(c, field, y, measured=mask), off.reconstruct(c, field, y))  # off: ignored
    with pytest.raises(MeshtrackError, match="measured"):
        d.reconstruct(c, field, y, measured=mask[:-1])
    # own_markers: the rows of the 10 unmeasured markers of 30 go too (6.6e-15 against the dense solve)
    dm = LaplacianDeformer(V, F, m, weights=1.0, dense_weight=0.1, own_unmeasured=True, own_markers=True)
    keep = mask[m]
    assert 0 < keep.sum() < len(m)
    pm = dm.reconstruct(c, field, y, measured=mask)
    assert np.abs(pm - _dense_reference(dm, c, field, y, mask, keep)).max() < 1e-10
    assert np.abs(pm - p).max() > 0.01  # another solution: measured 0.036 from the one with their rows


def test_own_markers_keeps_a_row_on_every_component(mesh):
    """Two tubes, the second unmeasured everywhere: its markers keep their rows (without
    them its system would be singular), the first tube's unmeasured markers lose theirs."""
    V, F, m = mesh
    V2, F2 = np.vstack([V, V + [2.0, 0, 0]]), np.vstack([F, F + len(V)])
    m2 = np.concatenate([m, m + len(V)])
    d = LaplacianDeformer(V2, F2, m2, weights=1.0, dense_weight=0.1, own_unmeasured=True, own_markers=True)
    measured = np.zeros(len(V2), dtype=bool)
    measured[: len(V)] = np.random.default_rng(5).random(len(V)) > 0.3
    mask, keep = d._rows(measured)
    assert np.array_equal(keep, np.concatenate([measured[m], np.ones(len(m), dtype=bool)]))
    R = Q.to_matrix(Q.from_axis_angle([0.0, 0.0, 1.0], np.radians(10)))
    moved = V2 @ R.T + [0.1, 0.0, 0.0]
    p = d.deform(moved[m2], dense_targets=moved, measured=measured).vertices
    assert np.abs(p - moved).max() < 1e-9  # rigid motion is still reproduced exactly


def test_unmeasured_patch_follows_the_laplacian(mesh):
    """A rigidly moved tube whose top quarter no camera measures: its targets stay where
    it was (the filter's fill of 0). Owned by the Laplacian, the patch moves rigidly with
    the rest; with a soft row at every vertex it lags behind."""
    V, F, m = mesh
    R = Q.to_matrix(Q.from_axis_angle([0.2, 0.3, 0.9], np.radians(20)))
    moved = V @ R.T + [0.05, -0.03, 0.02]
    patch = V[:, 2] > 0.7
    patch[m] = False  # the markers keep their (measured) targets
    y = np.where(patch[:, None], V, moved)
    err = {}
    for own in (False, True):
        d = LaplacianDeformer(V, F, m, weights=1.0, dense_weight=0.1, own_unmeasured=own)
        p = d.deform(moved[m], dense_targets=y, measured=~patch).vertices
        err[own] = np.linalg.norm(p - moved, axis=1)[patch].max()
    assert err[True] < 1e-9  # measured 1.6e-14: the rigid pose zeroes every term left
    assert err[False] > 0.05  # measured 0.140 (59 of 578 vertices): the soft rows hold the patch back


def test_step_b_hands_the_measured_mask_to_the_deformer(mesh):
    """StepB.apply passes the filter's measured mask (not the moved one, which the filter's
    fill makes every vertex) to the deformer: the unmeasured patch moves rigidly."""
    from meshtrack.tracking.loop import StepB

    V, F, m = mesh
    R = Q.to_matrix(Q.from_axis_angle([0.2, 0.3, 0.9], np.radians(20)))
    moved = V @ R.T + [0.05, -0.03, 0.02]
    patch = V[:, 2] > 0.7
    patch[m] = False
    disp = np.where(patch[:, None], 0.0, moved - V)  # the patch's fill: 0
    every = np.ones(len(V), dtype=bool)
    step = StepB(LaplacianDeformer(V, F, m, weights=1.0, dense_weight=0.1, own_unmeasured=True))
    assert np.abs(step.apply(V, disp, every, ~patch) - moved).max() < 1e-9  # measured 1.6e-14
    step.deformer.reset()
    assert np.abs(step.apply(V, disp, every) - moved)[patch].max() > 0.05  # no mask: every row, 0.14 behind


def test_unmeasured_markers_own_rows_would_hold_the_patch_back(mesh):
    """The same rigid motion with the markers inside the unmeasured patch held at their fill
    (0): their rows keep the patch behind even when the soft rows are gone; owned too
    (own_markers), the patch moves rigidly with the rest."""
    V, F, m = mesh
    R = Q.to_matrix(Q.from_axis_angle([0.2, 0.3, 0.9], np.radians(20)))
    moved = V @ R.T + [0.05, -0.03, 0.02]
    patch = V[:, 2] > 0.7
    assert 0 < patch[m].sum() < len(m)
    y = np.where(patch[:, None], V, moved)  # targets: the fill (0) in the patch
    err = {}
    for own_markers in (False, True):
        d = LaplacianDeformer(V, F, m, weights=1.0, dense_weight=0.1, own_unmeasured=True, own_markers=own_markers)
        p = d.deform(y[m], dense_targets=y, measured=~patch).vertices
        err[own_markers] = np.linalg.norm(p - moved, axis=1)[patch].max()
    # 2 of the 30 markers in the 61-vertex patch; the displacement there is about 0.14
    assert err[False] > 0.15  # measured 0.214: the two marker rows drag the patch back
    assert err[True] < 0.05  # measured 0.036: what is left comes from their targets' share in the rotations


def test_local_rotations_keep_rest_and_rigid_motion_exact(mesh):
    """The 1-ring rotations of the rest mesh are the identity and of a rigidly moved mesh the
    motion's rotation, so the local-global rounds leave both reconstructions exact."""
    V, F, m = mesh
    d = LaplacianDeformer(V, F, m, weights=1.0, dense_weight=0.1, local_rotations=2)
    assert np.abs(d.deform(V[m], dense_targets=V).vertices - V).max() < RIGID_TOL
    R = Q.to_matrix(Q.from_axis_angle([0.3, -0.5, 0.8], np.radians(70)))
    moved = V @ R.T + [0.2, -1.0, 3.0]
    assert np.abs(d.deform(moved[m], dense_targets=moved).vertices - moved).max() < RIGID_TOL


def bent(X: np.ndarray, radius: float) -> np.ndarray:
    """The tube (axis z) bent isometrically about a circle of this radius in the y-z plane."""
    y, z = X[:, 1], X[:, 2]
    out = X.copy()
    out[:, 1] = radius - (radius - y) * np.cos(z / radius)
    out[:, 2] = (radius - y) * np.sin(z / radius)
    return out


def test_local_rotations_follow_a_bend_the_markers_do_not_resolve():
    """A tube of radius 0.15 and length 1.3 bent by 124 degrees (radius 0.6), its 6 markers
    and every vertex (soft rows, as Step B's scene flow) at the bent positions: the markers'
    blended rotations turn the differential coordinates too little, so the reconstruction
    cuts the bend short and loses volume; re-estimating every vertex's rotation from its
    1-ring (2 rounds) follows it."""
    from meshtrack.evaluation.metrics import signed_volume

    V, F = tube(0.15, 1.0, 24)
    m = segment(V, F, 6).candidates
    G = bent(V, 0.6)
    err, vol = {}, {}
    for k in (0, 2):
        p = LaplacianDeformer(V, F, m, dense_weight=0.1, local_rotations=k).deform(G[m], dense_targets=G).vertices
        err[k] = np.linalg.norm(p - G, axis=1).mean()
        vol[k] = abs(signed_volume(p, F) / signed_volume(G, F) - 1)
    assert err[0] > 2.5e-3  # measured 3.04 mm
    assert err[2] < 0.5 * err[0]  # measured 1.12 mm
    assert vol[2] < 0.5 * vol[0]  # measured 0.37 % against 0.98 % of the bent tube's volume
