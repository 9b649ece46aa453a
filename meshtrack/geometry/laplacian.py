"""Cotangent Laplacians of a triangle mesh (Meyer et al. 2003; docs/METHOD.md 4a/4b).

Conventions (libigl's):

* ``W`` (V, V): symmetric cotangent weights, ``W_ij = (cot a_ij + cot b_ij) / 2`` for an
  edge (i, j) with opposite angles a_ij, b_ij (a boundary edge has one term), zero diagonal.
* ``C = W - diag(W 1)``: the symmetric "stiffness" matrix, negative semi-definite, equal to
  ``igl.cotmatrix`` when unclamped.
* ``M = diag(A)``: Meyer's mixed Voronoi areas; ``M^-1 C`` is the discrete Laplace-Beltrami
  operator (``M^-1 C x = -2 H n``).
* ``L = I - D^-1 W`` with ``D = diag(W 1)``: the row-normalised cotangent Laplacian used for
  Laplacian editing; ``(L x)_i = x_i - (weighted mean of its neighbours)`` is in length units,
  so marker weights are dimensionless (docs/METHOD.md 4b).

Laser scans hold slivers whose cotangents blow up or turn negative: ``clamp=(lo, hi)``
clips every summed edge weight into [lo, hi] (positive weights give the discrete maximum
principle the harmonic interpolation relies on, and an M-matrix). ``clamp=None`` gives the
plain (libigl) weights.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components as _cc

#: Default clip range of the cotangent edge weights (dimensionless), docs/METHOD.md 4b.
DEFAULT_CLAMP = (1e-3, 1e3)


def _corners(vertices: np.ndarray, faces: np.ndarray):
    """Edge vectors at each corner: e1 (T, 3, 3), e2 (T, 3, 3) from corner k to k+1, k+2."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    P = V[F]  # (T, 3, 3): corner k position
    e1 = np.roll(P, -1, axis=1) - P  # to the next corner
    e2 = np.roll(P, -2, axis=1) - P  # to the one after
    return e1, e2


def corner_cotangents(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """cot of the interior angle at every corner: (T, 3) float64.

    Column k is the angle at vertex ``faces[:, k]``, opposite the edge
    (faces[:, k+1], faces[:, k+2]). Degenerate triangles give large finite values
    (the cross product is floored at 1e-300), never inf or NaN.
    """
    e1, e2 = _corners(vertices, faces)
    dot = np.einsum("tki,tki->tk", e1, e2)
    cross = np.linalg.norm(np.cross(e1, e2), axis=2)
    return dot / np.maximum(cross, 1e-300)


def corner_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Interior angle (radians) at every corner: (T, 3) float64, column k at faces[:, k]."""
    e1, e2 = _corners(vertices, faces)
    dot = np.einsum("tki,tki->tk", e1, e2)
    cross = np.linalg.norm(np.cross(e1, e2), axis=2)
    return np.arctan2(cross, dot)


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas: (T,) float64."""
    e1, e2 = _corners(vertices, faces)
    return 0.5 * np.linalg.norm(np.cross(e1[:, 0], e2[:, 0]), axis=1)


def cotangent_weights(
    vertices: np.ndarray, faces: np.ndarray, clamp: tuple[float, float] | None = None
) -> sp.csr_matrix:
    """Symmetric cotangent weights W (V, V) csr float64, zero diagonal.

    ``W_ij = (cot a_ij + cot b_ij) / 2`` summed over the faces sharing edge (i, j);
    ``clamp=(lo, hi)`` clips every summed weight to [lo, hi] (every mesh edge keeps an
    entry, even one whose weight sums to zero).
    """
    F = np.asarray(faces, dtype=np.int64)
    nv = len(vertices)
    cot = corner_cotangents(vertices, faces)
    # corner k's cotangent weighs the opposite edge (k+1, k+2)
    i = np.roll(F, -1, axis=1).ravel()
    j = np.roll(F, -2, axis=1).ravel()
    w = 0.5 * cot.ravel()
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    key = lo * nv + hi
    uniq, inv = np.unique(key, return_inverse=True)
    ws = np.bincount(inv, weights=w, minlength=len(uniq))
    a, b = uniq // nv, uniq % nv
    if clamp is not None:
        ws = np.clip(ws, clamp[0], clamp[1])
    W = sp.coo_matrix(
        (np.concatenate([ws, ws]), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(nv, nv)
    ).tocsr()
    return W


def stiffness(vertices: np.ndarray, faces: np.ndarray, clamp: tuple[float, float] | None = None) -> sp.csr_matrix:
    """Cotangent stiffness C = W - diag(W 1): (V, V) csr float64, symmetric, rows sum to 0.

    Same sign convention as ``igl.cotmatrix`` (off-diagonal >= 0 for positive weights,
    negative semi-definite); unclamped it equals it.
    """
    W = cotangent_weights(vertices, faces, clamp)
    d = np.asarray(W.sum(axis=1)).ravel()
    return (W - sp.diags(d)).tocsr()


def mixed_voronoi_area(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Meyer's mixed Voronoi area per vertex: (V,) float64 (sums to the surface area).

    For a triangle non-obtuse everywhere, vertex i gets its Voronoi part
    ``(|x_i-x_j|^2 cot(k) + |x_i-x_k|^2 cot(j)) / 8``; an obtuse triangle gives half its
    area to the obtuse corner and a quarter to each other corner.
    """
    F = np.asarray(faces, dtype=np.int64)
    cot = corner_cotangents(vertices, faces)  # (T, 3)
    e1, e2 = _corners(vertices, faces)
    # squared edge lengths from corner k to k+1 and to k+2
    l1 = np.einsum("tki,tki->tk", e1, e1)
    l2 = np.einsum("tki,tki->tk", e2, e2)
    area = face_areas(vertices, faces)  # (T,)
    # Voronoi part at corner k: |e(k,k+1)|^2 cot(k+2) + |e(k,k+2)|^2 cot(k+1), / 8
    vor = (l1 * np.roll(cot, -2, axis=1) + l2 * np.roll(cot, -1, axis=1)) / 8.0
    obtuse = cot < 0  # angle > 90 degrees
    any_obtuse = obtuse.any(axis=1)
    part = np.where(any_obtuse[:, None], np.where(obtuse, area[:, None] / 2.0, area[:, None] / 4.0), vor)
    return np.bincount(F.ravel(), weights=part.ravel(), minlength=len(vertices))


def mass_matrix(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """M = diag(mixed Voronoi area): (V, V) csr float64 (``igl.massmatrix`` VORONOI)."""
    return sp.diags(mixed_voronoi_area(vertices, faces)).tocsr()


def _safe_inverse(d: np.ndarray) -> np.ndarray:
    out = np.zeros_like(d, dtype=np.float64)
    nz = np.abs(d) > 0
    out[nz] = 1.0 / d[nz]
    return out


def normalized_laplacian(
    vertices: np.ndarray, faces: np.ndarray, clamp: tuple[float, float] | None = DEFAULT_CLAMP
) -> sp.csr_matrix:
    """Row-normalised cotangent Laplacian L = I - D^-1 W: (V, V) csr float64.

    Rows sum to 0 (translations are in the null space), ``(L x)_i`` is ``x_i`` minus the
    cot-weighted mean of its neighbours (length units). An isolated vertex gets an identity
    row. Use positive weights (the default clamp) so that D > 0.
    """
    W = cotangent_weights(vertices, faces, clamp)
    dinv = _safe_inverse(np.asarray(W.sum(axis=1)).ravel())
    return (sp.identity(len(vertices), format="csr") - sp.diags(dinv) @ W).tocsr()


def laplace_beltrami(
    vertices: np.ndarray, faces: np.ndarray, clamp: tuple[float, float] | None = None
) -> sp.csr_matrix:
    """Meyer's Laplace-Beltrami M^-1 C: (V, V) csr float64; ``(M^-1 C) x = -2 H n``."""
    C = stiffness(vertices, faces, clamp)
    ainv = _safe_inverse(mixed_voronoi_area(vertices, faces))
    return (sp.diags(ainv) @ C).tocsr()


def editing_laplacian(
    vertices: np.ndarray, faces: np.ndarray, kind: str = "normalized", clamp: tuple[float, float] | None = DEFAULT_CLAMP
) -> sp.csr_matrix:
    """The fixed linear operator of the editing energy (de Aguiar eq. 3): (V, V) csr.

    ``kind="normalized"``: ``I - D^-1 W`` (delta in length units; marker weights O(1)).
    ``kind="meyer"``: ``-M^-1 C`` (delta = 2 H n, units 1/length; marker weights must then
    scale like 1/h^2 with the mean edge length h). Both have the constants in their null
    space, so a translation of every marker moves the reconstruction rigidly.
    """
    if kind == "normalized":
        return normalized_laplacian(vertices, faces, clamp)
    if kind == "meyer":
        return (-laplace_beltrami(vertices, faces, clamp)).tocsr()
    raise ValueError(f"unknown Laplacian kind {kind!r}: use 'normalized' or 'meyer'")


def connected_components(faces: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components through the faces: (count, labels (V,) int32).

    A vertex no face uses forms its own component.
    """
    F = np.asarray(faces, dtype=np.int64)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n_vertices, n_vertices)).tocsr()
    n, labels = _cc(A, directed=False)
    return int(n), labels.astype(np.int32)


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Directed boundary half-edges (B, 2) int64: (a, b) as they run in their one face."""
    F = np.asarray(faces, dtype=np.int64)
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)  # (3T, 2) a -> b
    und = np.sort(he, axis=1)
    _, inv, count = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    return he[count[inv.ravel()] == 1]


def boundary_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V,) bool: the vertex lies on a boundary edge (an edge used by one face)."""
    out = np.zeros(n_vertices, dtype=bool)
    out[boundary_edges(faces).ravel()] = True
    return out
