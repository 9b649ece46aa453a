"""Cotangent Laplacian against libigl and against known identities."""

import numpy as np
import pytest
import scipy.sparse as sp
from geom_meshes import box, bumpy_sphere, icosphere

from meshtrack.geometry import laplacian as lap

igl = pytest.importorskip("igl")


def _open_mesh():
    V, F = bumpy_sphere(2, seed=3)
    keep = V[F].mean(axis=1)[:, 2] < 0.6  # cut a hole: boundary edges
    return V, F[keep]


@pytest.mark.parametrize("mesh", [bumpy_sphere(2), _open_mesh()], ids=["closed", "open"])
def test_stiffness_matches_igl_cotmatrix(mesh):
    V, F = mesh
    C = lap.stiffness(V, F)
    Ci = igl.cotmatrix(V, F.astype(np.int64))
    assert C.shape == Ci.shape
    assert abs(C - Ci).max() < 1e-12 * max(1.0, abs(Ci).max())
    assert abs(C - C.T).max() < 1e-14
    assert np.abs(np.asarray(C.sum(axis=1))).max() < 1e-12


@pytest.mark.parametrize("mesh", [bumpy_sphere(2), _open_mesh()], ids=["closed", "open"])
def test_mixed_area_matches_igl_voronoi_massmatrix(mesh):
    V, F = mesh
    A = lap.mixed_voronoi_area(V, F)
    Ai = igl.massmatrix(V, F.astype(np.int64), igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    assert np.abs(A - Ai).max() < 1e-12
    assert A.sum() == pytest.approx(lap.face_areas(V, F).sum(), rel=1e-12)
    used = np.unique(F)
    assert (A[used] > 0).all() and (np.delete(A, used) == 0).all()


def test_clamping_keeps_weights_in_range_and_symmetric():
    V, F = bumpy_sphere(2, seed=1)
    V = V.copy()
    V[0] += 0.4 * V[0]  # make obtuse triangles (negative cot)
    W0 = lap.cotangent_weights(V, F)
    assert W0.data.min() < 0
    W = lap.cotangent_weights(V, F, clamp=(1e-3, 1e3))
    assert W.data.min() >= 1e-3 and W.data.max() <= 1e3
    assert W.nnz == W0.nnz and abs(W - W.T).max() == 0


def test_normalized_laplacian_rows_and_units():
    V, F = icosphere(3, radius=2.0)
    L = lap.normalized_laplacian(V, F)
    assert np.abs(L @ np.ones(len(V))).max() < 1e-12  # translations in the null space
    assert np.allclose(L.diagonal(), 1.0)
    d = L @ V
    # delta_i = x_i - weighted mean of neighbours: on a sphere it points outwards, and it
    # scales with the mesh (length units)
    n = V / np.linalg.norm(V, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", d, n) > 0).all()
    d2 = lap.normalized_laplacian(3 * V, F) @ (3 * V)
    assert np.allclose(d2, 3 * d)


def test_laplace_beltrami_gives_mean_curvature_on_sphere():
    r = 1.5
    V, F = icosphere(4, radius=r)
    hn = lap.laplace_beltrami(V, F) @ V  # = -2 H n
    n = V / r
    H = -0.5 * np.einsum("ij,ij->i", hn, n)
    assert np.median(H) == pytest.approx(1.0 / r, rel=0.01)
    Lm = lap.editing_laplacian(V, F, kind="meyer", clamp=None)
    assert abs(Lm + lap.laplace_beltrami(V, F)).max() < 1e-12


def test_components_and_boundary():
    V1, F1 = icosphere(1)
    V2, F2 = box(h=0.5)
    V = np.vstack([V1, V2 + 5])
    F = np.vstack([F1, F2 + len(V1)])
    n, labels = lap.connected_components(F, len(V))
    assert n == 2 and (labels[: len(V1)] == labels[0]).all() and labels[-1] != labels[0]
    assert not lap.boundary_vertices(F, len(V)).any()
    Vo, Fo = _open_mesh()
    be = lap.boundary_edges(Fo)
    # every boundary vertex has exactly one outgoing and one incoming boundary half-edge
    assert len(be) > 0
    assert np.array_equal(np.sort(be[:, 0]), np.sort(be[:, 1]))


def test_editing_laplacian_kind_checked():
    V, F = icosphere(1)
    with pytest.raises(ValueError):
        lap.editing_laplacian(V, F, kind="uniform")
    assert sp.issparse(lap.editing_laplacian(V, F))
