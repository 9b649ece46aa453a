"""Harmonic interpolation: basis properties, constants, maximum principle, quaternion field."""

import numpy as np
import pytest
from geom_meshes import bumpy_sphere, icosphere

from meshtrack.errors import MeshtrackError
from meshtrack.geometry import laplacian as lap
from meshtrack.geometry import quaternion as Q
from meshtrack.geometry.harmonic import HarmonicInterpolator, harmonic_basis

RNG = np.random.default_rng(11)


@pytest.fixture(scope="module")
def setup():
    V, F = bumpy_sphere(3, seed=2)
    markers = RNG.choice(len(V), 25, replace=False)
    return V, F, markers, HarmonicInterpolator(V, F, markers)


def test_basis_rows_sum_to_one_nonnegative_identity_at_markers(setup):
    V, F, markers, h = setup
    assert h.phi.shape == (len(V), len(markers))
    assert np.abs(h.phi.sum(axis=1) - 1).max() < 1e-10
    assert h.phi.min() > -1e-12
    assert np.allclose(h.phi[markers], np.eye(len(markers)))


def test_field_is_harmonic_at_free_vertices(setup):
    V, F, markers, h = setup
    vals = RNG.standard_normal((len(markers), 3))
    f = h.interpolate(vals)
    C = lap.stiffness(V, F, lap.DEFAULT_CLAMP)
    free = np.setdiff1d(np.arange(len(V)), markers)
    assert np.abs((C @ f)[free]).max() < 1e-9 * np.abs(C).max()
    assert np.allclose(f[markers], vals)


def test_reproduces_constant_field_exactly(setup):
    V, F, markers, h = setup
    c = np.array([0.3, -1.2, 4.0, 2.5])
    f = h.interpolate(np.tile(c, (len(markers), 1)))
    assert np.abs(f - c).max() < 1e-10


def test_maximum_principle(setup):
    V, F, markers, h = setup
    vals = RNG.uniform(-2, 5, len(markers))
    f = h.interpolate(vals)
    assert f.min() >= vals.min() - 1e-10 and f.max() <= vals.max() + 1e-10


def test_linear_function_reproduced_on_flat_regular_grid():
    # on a regular planar grid with the boundary as markers the cot Laplacian is exact
    # for linear functions: the harmonic interpolant is the linear function itself
    n = 12
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    V = np.c_[x.ravel(), y.ravel(), np.zeros(n * n)]
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.r_[np.c_[a, b, d], np.c_[a, d, c]]
    border = np.unique(np.r_[idx[0], idx[-1], idx[:, 0], idx[:, -1]])
    h = HarmonicInterpolator(V, F, border)
    g = 2 * V[:, 0] - 3 * V[:, 1] + 1
    assert np.abs(h.interpolate(g[border]) - g).max() < 1e-10


def test_quaternion_field_unit_and_equal_for_equal_markers(setup):
    V, F, markers, h = setup
    q = Q.from_axis_angle([0.2, 0.9, -0.1], 2.0)
    field, fb = h.quaternions(np.tile(q, (len(markers), 1)))
    assert not fb.any()
    assert np.abs(field - q).max() < 1e-10
    qm = Q.align_to(Q.normalize(Q.identity(len(markers)) + 0.3 * RNG.standard_normal((len(markers), 4))), Q.IDENTITY)
    field, _ = h.quaternions(qm)
    assert np.abs(np.linalg.norm(field, axis=1) - 1).max() < 1e-12


def test_quaternion_field_fallback_where_constraints_cancel():
    V, F = icosphere(2)
    top, bottom = int(np.argmax(V[:, 2])), int(np.argmin(V[:, 2]))
    h = HarmonicInterpolator(V, F, [top, bottom])
    qa = Q.from_axis_angle([1.0, 0, 0], np.pi * 0.98)
    qb = Q.from_axis_angle([-1.0, 0, 0], np.pi * 0.98)  # nearly antipodal components
    field, fb = h.quaternions(np.stack([qa, qb]), min_norm=0.3)
    assert fb.any()
    equator = np.abs(V[:, 2]) < 0.05
    assert fb[equator].all()
    assert np.abs(np.linalg.norm(field, axis=1) - 1).max() < 1e-12
    nearest = h.nearest_marker[fb]
    assert np.allclose(field[fb], np.stack([qa, qb])[nearest])


def test_unmarked_component_is_an_error():
    V1, F1 = icosphere(1)
    V = np.vstack([V1, V1 + 3])
    F = np.vstack([F1, F1 + len(V1)])
    with pytest.raises(MeshtrackError, match="hold no marker"):
        harmonic_basis(lap.stiffness(V, F, lap.DEFAULT_CLAMP), [0, 1])
    with pytest.raises(MeshtrackError, match="repeat"):
        harmonic_basis(lap.stiffness(V, F, lap.DEFAULT_CLAMP), [0, 0])


def test_sparse_basis_keeps_constants_and_range(setup):
    V, F, markers, h = setup
    hs = HarmonicInterpolator(V, F, markers, drop_tol=1e-3)
    import scipy.sparse as sp

    assert sp.issparse(hs.phi) and hs.phi.nnz < h.phi.size
    assert np.abs(np.asarray(hs.phi.sum(axis=1)).ravel() - 1).max() < 1e-12
    vals = RNG.uniform(-2, 5, len(markers))
    f = hs.interpolate(vals)
    assert f.min() >= vals.min() - 1e-10 and f.max() <= vals.max() + 1e-10
    assert np.abs(hs.interpolate(np.full(len(markers), 2.5)) - 2.5).max() < 1e-12
    assert np.abs(f - h.interpolate(vals)).max() < 0.05 * np.ptp(vals)
    q = Q.from_axis_angle([0.2, 0.9, -0.1], 2.0)
    field, _ = hs.quaternions(np.tile(q, (len(markers), 1)))
    assert np.abs(field - q).max() < 1e-12
