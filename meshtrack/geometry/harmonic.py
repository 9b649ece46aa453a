"""Harmonic interpolation of per-marker values over a mesh (docs/METHOD.md 5; paper step VII).

A harmonic field f solves the Laplace equation ``C f = 0`` at every free vertex with the
marker values as Dirichlet constraints. Splitting the vertices into free (f) and marker
(c) ones, ``C_ff f_f = -C_fc f_c``. The solution is linear in the marker values, so with
the markers fixed for the whole sequence the basis

    Phi = [I ; (-C_ff)^-1 C_fc]          (NV, N)

is computed once (one sparse LU of -C_ff and N back-substitutions, about a second for
13K vertices and 150 markers) and every field is a dense product ``Phi @ values``. With
positive edge weights (clamped cotangents) -C_ff is an M-matrix, so Phi >= 0 and its rows
sum to 1: harmonic interpolation is a convex combination of the marker values (maximum
principle).

The quaternion field of step VII is ``normalize(Phi @ Q_markers)``; where |q| is small
(nearly cancelling marker rotations) the nearest marker's quaternion is used instead.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from meshtrack.errors import MeshtrackError
from meshtrack.geometry import laplacian as lap
from meshtrack.geometry import quaternion as quat


def spd_lu(A: sp.spmatrix):
    """Sparse LU (scipy SuperLU) of a symmetric positive definite matrix A (n, n).

    Symmetric minimum-degree ordering on A + A^T and no pivoting (an SPD matrix needs
    none): about half the fill and a third of the time of the default column ordering
    for mesh Laplacians. Returns the SuperLU object (``.solve(b)``).
    """
    return splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))


def harmonic_basis(C: sp.spmatrix, markers: np.ndarray) -> np.ndarray:
    """Harmonic basis Phi (NV, N) float64 of the stiffness C (NV, NV) and markers (N,) int.

    Column m is the harmonic function that is 1 at marker m and 0 at the other markers.
    Raises MeshtrackError if a connected component holds no marker (its field would be
    undetermined) or if markers repeat.
    """
    markers = np.asarray(markers, dtype=np.int64)
    nv = C.shape[0]
    if len(np.unique(markers)) != len(markers):
        raise MeshtrackError("harmonic interpolation: the marker indices repeat")
    if len(markers) == 0:
        raise MeshtrackError("harmonic interpolation needs at least one marker")
    if markers.min() < 0 or markers.max() >= nv:
        raise MeshtrackError(f"harmonic interpolation: marker indices outside 0..{nv - 1}")
    C = sp.csr_matrix(C)
    # every connected component of the graph of C needs a marker
    from scipy.sparse.csgraph import connected_components

    G = C - sp.diags(C.diagonal())
    G.eliminate_zeros()
    ncomp, comp = connected_components(G, directed=False)
    unmarked = np.setdiff1d(np.arange(ncomp), comp[markers])
    if len(unmarked):
        nbad = int(np.isin(comp, unmarked).sum())
        raise MeshtrackError(
            f"harmonic interpolation: {len(unmarked)} of the mesh's {ncomp} connected components "
            f"({nbad} vertices) hold no marker; remove small disconnected pieces from the scan "
            f"or place a marker on each component"
        )
    free = np.ones(nv, dtype=bool)
    free[markers] = False
    fidx = np.flatnonzero(free)
    Phi = np.zeros((nv, len(markers)))
    Phi[markers, np.arange(len(markers))] = 1.0
    if len(fidx):
        Cff = (-C[fidx][:, fidx]).tocsc()
        Cfc = C[fidx][:, markers].toarray()
        lu = spd_lu(Cff)
        # one back-substitution per marker: SuperLU's multi-column solve is several
        # times slower than a loop over the columns (measured, scipy 1.17)
        out = np.empty_like(Cfc)
        for k in range(Cfc.shape[1]):
            out[:, k] = lu.solve(Cfc[:, k])
        Phi[fidx] = out
    return Phi


class HarmonicInterpolator:
    """Harmonic interpolation over a fixed mesh and fixed markers.

    Built once: ``HarmonicInterpolator(vertices (NV, 3), faces (T, 3), markers (N,))``
    computes the clamped (positive) cotangent stiffness and the basis ``phi (NV, N)``.
    ``interpolate(values (N, D)) -> (NV, D)`` is then one dense product, and
    ``quaternions(q (N, 4)) -> (NV, 4)`` the renormalised quaternion field.
    ``drop_tol > 0`` keeps only basis weights >= drop_tol (rows renormalised; sparse).
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        markers: np.ndarray,
        clamp: tuple[float, float] = lap.DEFAULT_CLAMP,
        C: sp.spmatrix | None = None,
        drop_tol: float = 0.0,
    ):
        if clamp is None or clamp[0] <= 0:
            raise ValueError("harmonic interpolation needs positive edge weights: clamp=(lo>0, hi)")
        self.markers = np.asarray(markers, dtype=np.int64)
        if C is None:
            C = lap.stiffness(vertices, faces, clamp)
        phi = harmonic_basis(C, self.markers)
        #: the marker of largest harmonic weight at each vertex (NV,): the fallback
        self.nearest_marker = np.argmax(phi, axis=1)
        if drop_tol > 0:
            # weights below drop_tol set to 0 and every row renormalised to sum 1: still a
            # convex combination (constants and the maximum principle stay exact), sparse
            # csr, several times faster per field (13K x 150: ~70 of 150 weights kept at 1e-4)
            phi = np.where(phi >= drop_tol, phi, 0.0)
            phi /= phi.sum(axis=1, keepdims=True)
            phi = sp.csr_matrix(phi)
        #: (NV, N) harmonic basis: dense ndarray, or csr when drop_tol > 0
        self.phi = phi

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Harmonic field of per-marker values (N,) or (N, D): (NV,) or (NV, D)."""
        return np.asarray(self.phi @ np.asarray(values, dtype=np.float64))

    def quaternions(self, q_markers: np.ndarray, min_norm: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
        """Harmonic quaternion field of marker quaternions (N, 4): (unit (NV, 4), fallback (NV,) bool).

        The marker quaternions must be sign-aligned beforehand (quaternion.align_tree /
        align_to). Each component is interpolated, then normalised; where the blended
        |q| < min_norm the constraints nearly cancel and the nearest marker's quaternion
        (largest harmonic weight) is used; ``fallback`` marks those vertices.
        """
        q_markers = np.asarray(q_markers, dtype=np.float64)
        Q = np.asarray(self.phi @ q_markers)
        n = np.linalg.norm(Q, axis=1)
        fallback = n < min_norm
        Q = Q / np.maximum(n, 1e-300)[:, None]
        if np.any(fallback):
            Q[fallback] = quat.normalize(q_markers[self.nearest_marker[fallback]])
        return Q, fallback
