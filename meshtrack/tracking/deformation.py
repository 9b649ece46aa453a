"""Step B's deformation machinery (paper Section 3.4, steps VI-VIII; docs/METHOD.md 4b, 5, 6).

Built once per sequence from the rest mesh (the aligned scan) and the markers:

* ``L``: row-normalised cotangent Laplacian of the rest mesh (never rebuilt),
  ``delta = L p_rest`` the differential coordinates;
* the sparse LU of ``L^T L + A^T A`` with ``A^T A = diag(w^2)`` at the markers, factorised
  once; with ``A^T b = diag(w^2) c`` (docs/METHOD.md 4b pitfall: b_i = w_i c_i, not c_i);
* the harmonic basis ``Phi (NV, N)`` of the clamped cotangent stiffness;
* the marker graph: minimum spanning tree over (edge-Dijkstra) geodesic distances between
  the markers, each marker's neighbourhood augmented to >= 3 non-collinear offsets.

Per call, for marker targets c (N, 3) (``c_i = p_i + d(t-1, m_i) + d_ACCUM(m_i)``):

VI.  each marker's rotation since frame 0 by Kabsch on its neighbour offsets
     ``e_j^0 = p_j - p_i`` -> ``e_j^t = c_j - c_i`` (weights 1/|e_j^0|); optionally a global
     rotation (Kabsch over all markers) is factored out first and only the residual local
     rotations are interpolated (docs/METHOD.md 5, robustness for large global turns); the
     quaternions are kept sign-continuous over time (state between calls) and across MST
     neighbours;
VII. the harmonic quaternion field ``normalize(Phi @ q)``, nearest-marker fallback where
     |q| < min_norm;
VIII. ``(L^T L + A^T A) p = L^T (q delta q*) + A^T b``: three back-substitutions (with
     ``own_unmeasured``, the system without the soft rows of the unmeasured vertices);
     then ``local_rotations`` rounds (docs/METHOD.md 4e): every vertex's rotation re-estimated
     from its 1-ring (rest against the solution) and VIII solved again with that field.

With markers at their rest positions the result is the rest mesh; with rigidly moved
targets it is the rigidly moved mesh, because L annihilates translations and commutes with
rotations (``L (p R^T + t) = (L p) R^T``), so the rigid pose makes both terms of the energy
zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from meshtrack.data.mesh import vertex_normals
from meshtrack.errors import MeshtrackError
from meshtrack.geometry import geodesic as geo
from meshtrack.geometry import laplacian as lap
from meshtrack.geometry import quaternion as quat
from meshtrack.geometry.harmonic import HarmonicInterpolator, spd_lu


@dataclass
class DeformResult:
    """One reconstruction: vertices (NV, 3) p_REC; q_markers (N, 4) the marker rotations
    (sign-aligned, global rotation included); field (NV, 4) the per-vertex unit quaternions;
    fallback (NV,) bool where the nearest marker's rotation replaced a cancelling blend."""

    vertices: np.ndarray
    q_markers: np.ndarray
    field: np.ndarray
    fallback: np.ndarray


class LaplacianDeformer:
    """Flow-driven Laplacian reconstruction from marker targets (paper eqs. 3 and 4).

    rest_vertices (NV, 3) float64, faces (T, 3) int: the rest mesh (aligned scan);
    markers (N,) int: marker vertex indices (the set Q, fixed for the sequence);
    weights: scalar or (N,) marker weights w_i = A_ii (dimensionless with the normalised
    Laplacian; larger = markers followed more tightly);
    laplacian: 'normalized' (I - D^-1 W, default) or 'meyer' (-M^-1 C; weights then scale
    like 1/h^2);
    geodesics: optional (N, N) geodesic distances between the markers (computed by edge
    Dijkstra when omitted);
    min_neighbours: offsets per marker for its rotation (MST neighbours, augmented);
    normal_weight: weight of the marker normal as an extra offset (0 = off; needs the
    current normals in :meth:`deform`);
    remove_global_rotation: factor out the global (all-marker Kabsch) rotation before
    blending the local ones;
    min_norm: blended |q| below which a vertex takes its nearest marker's rotation;
    harmonic_drop_tol: drop harmonic weights below it (sparse basis, rows renormalised: about
    5x faster fields at 13K vertices, same result to 0.01 mm; 0 = the exact dense basis);
    dense_weight: weight of a soft positional constraint on *every* vertex (0 = the paper:
    markers only). With it, :meth:`reconstruct` takes per-vertex targets too, so the
    scene flow of vertices that are not markers also drives the mesh, weakly, while the
    Laplacian keeps its shape; the system stays constant, factorised once.
    own_unmeasured: with dense_weight > 0, :meth:`reconstruct` given a ``measured`` mask
    puts the soft rows only at the measured vertices and solves that system exactly
    (``L^T L + A^T A + dense_weight^2 diag(measured)``, refactorised when the mask differs
    from the previous call's; the constant factorisation when every vertex is measured):
    a vertex no camera measures has no target of its own and follows the Laplacian with
    its rotated differential coordinates (docs/METHOD.md 4b). The marker rows stay, so
    the system is positive definite on every component (each holds a marker).
    own_markers: with own_unmeasured, the rows of the markers that are not ``measured``
    go too, except on a connected component that would keep no row at all.
    local_rotations: after the marker-driven solve, this many local-global rounds
    (docs/METHOD.md 4e): every vertex's rotation is re-estimated from its 1-ring, rest
    against the current solution (Kabsch, cotangent weights), and the system is solved
    again with the rest differential coordinates rotated by them (the same
    factorisation). 0 = the paper's marker rotations only.
    """

    def __init__(
        self,
        rest_vertices: np.ndarray,
        faces: np.ndarray,
        markers: np.ndarray,
        weights: float | np.ndarray = 1.0,
        laplacian: str = "normalized",
        clamp: tuple[float, float] = lap.DEFAULT_CLAMP,
        geodesics: np.ndarray | None = None,
        min_neighbours: int = 3,
        normal_weight: float = 0.0,
        remove_global_rotation: bool = True,
        min_norm: float = 0.3,
        harmonic_drop_tol: float = 1e-4,
        dense_weight: float = 0.0,
        own_unmeasured: bool = False,
        own_markers: bool = False,
        local_rotations: int = 0,
    ):
        P = np.asarray(rest_vertices, dtype=np.float64)
        F = np.asarray(faces, dtype=np.int64)
        m = np.asarray(markers, dtype=np.int64).ravel()
        nv, n = len(P), len(m)
        if n < 1:
            raise MeshtrackError("Laplacian deformation needs at least one marker")
        if len(np.unique(m)) != n:
            raise MeshtrackError("Laplacian deformation: marker indices repeat")
        if m.min() < 0 or m.max() >= nv:
            raise MeshtrackError(f"Laplacian deformation: marker indices outside 0..{nv - 1}")
        w = np.broadcast_to(np.asarray(weights, dtype=np.float64), (n,)).copy()
        if not (w > 0).all():
            raise MeshtrackError("Laplacian deformation: marker weights must be positive")
        self.rest, self.faces, self.markers, self.weights = P, F, m, w
        self.min_norm = float(min_norm)
        self.normal_weight = float(normal_weight)
        self.remove_global_rotation = bool(remove_global_rotation)

        # harmonic basis first: it reports a component without a marker clearly
        self.harmonic = HarmonicInterpolator(P, F, m, clamp=clamp, drop_tol=harmonic_drop_tol)
        self.L = lap.editing_laplacian(P, F, kind=laplacian, clamp=clamp)
        self._LT = self.L.T.tocsr()
        self.delta = self.L @ P  # (NV, 3)
        self._w2 = w * w
        S = (self._LT @ self.L).tocsr()
        self._LTL = S  # L^T L, for the systems of own_unmeasured
        S = S + sp.csr_matrix((self._w2, (m, m)), shape=(nv, nv))
        self.dense_weight = float(dense_weight)
        self.own_unmeasured = bool(own_unmeasured)
        self.own_markers = bool(own_markers)
        self._own_key, self._own_lu = None, None
        if self.dense_weight > 0:
            S = S + sp.identity(nv, format="csr") * self.dense_weight**2
        self._lu = spd_lu(S)
        from scipy.sparse.csgraph import connected_components

        self._n_components, self._component = connected_components(self.L, directed=False)

        D = geo.marker_distances(P, F, m) if geodesics is None else np.asarray(geodesics, float)
        if D.shape != (n, n):
            raise MeshtrackError(f"geodesics must be ({n}, {n}), got {D.shape}")
        self.geodesics = D
        self.tree = geo.minimum_spanning_tree_edges(D)  # (N-1, 2)
        nb = geo.marker_neighbourhoods(P[m], D, self.tree, min_neighbours=min_neighbours)
        self.neighbours = nb
        self._nb = np.where(nb >= 0, nb, 0)
        self._e0 = P[m][self._nb] - P[m][:, None, :]  # (N, K, 3)
        length = np.linalg.norm(self._e0, axis=2)
        self._nbw = np.where(nb >= 0, 1.0 / np.maximum(length, 1e-12), 0.0)
        self._scale = np.sum(np.where(nb >= 0, length, 0), 1) / np.maximum((nb >= 0).sum(1), 1)  # mean |e0| per marker
        self.rest_normals = vertex_normals(P, F)[m]
        self._root = int(np.argmax(np.bincount(self.tree.ravel(), minlength=n))) if n > 1 else 0
        self.local_rotations = int(local_rotations)
        if self.local_rotations < 0:
            raise MeshtrackError("Laplacian deformation: local_rotations must be >= 0")
        self._ring = _RingRotations(P, self.L) if self.local_rotations > 0 else None
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the rotation history (sign continuity restarts from the identity)."""
        n = len(self.markers)
        self._q_prev = quat.identity(n)
        self._qg_prev = quat.IDENTITY.copy()

    # ------------------------------------------------------------------ step VI
    def marker_rotations(
        self, targets: np.ndarray, normals: np.ndarray | None = None, update_state: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rotations of the markers since frame 0: (q_local (N, 4), q_global (4,)).

        targets (N, 3): current marker positions c; normals (N, 3): current unit normals
        at the markers (used when normal_weight > 0). q_local are the residual local
        rotations (the full ones when remove_global_rotation is off; then q_global is the
        identity), sign-aligned to the previous call and along the marker MST. The full
        rotation of marker i is ``q_local[i] * q_global``.
        """
        c = np.asarray(targets, dtype=np.float64)
        n = len(self.markers)
        if c.shape != (n, 3):
            raise MeshtrackError(f"marker targets must be ({n}, 3), got {c.shape}")
        e0, w = self._e0, self._nbw
        et = c[self._nb] - c[:, None, :]
        if self.normal_weight > 0 and normals is not None:
            nt = np.asarray(normals, dtype=np.float64)
            s = self._scale[:, None, None]
            e0 = np.concatenate([e0, s * self.rest_normals[:, None, :]], axis=1)
            et = np.concatenate([et, s * nt[:, None, :]], axis=1)
            wn = self.normal_weight * np.sum(w, axis=1, keepdims=True) / np.maximum((w > 0).sum(1, keepdims=True), 1)
            w = np.concatenate([w, wn], axis=1)
        R, _ = quat.kabsch(e0, et, w)
        q = quat.from_matrix(R)
        if self.remove_global_rotation and n >= 3:
            p0 = self.rest[self.markers]
            Rg, _ = quat.kabsch((p0 - p0.mean(0))[None], (c - c.mean(0))[None])
            qg = quat.align_to(quat.from_matrix(Rg)[0], self._qg_prev)
            q = quat.multiply(q, quat.conjugate(qg))  # residual: R_i R_g^T
        else:
            qg = quat.IDENTITY.copy()
        q = quat.align_to(q, self._q_prev)  # temporal continuity
        q = quat.align_tree(q, self.tree, root=self._root)  # spatial consistency
        if update_state:
            self._q_prev, self._qg_prev = q.copy(), qg.copy()
        return q, qg

    # ------------------------------------------------------------------ step VII
    def rotation_field(self, q_local: np.ndarray, q_global: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per-vertex unit quaternions (NV, 4) and fallback mask (NV,) from the markers'."""
        field, fb = self.harmonic.quaternions(q_local, self.min_norm)
        if q_global is not None:
            field = quat.multiply(field, q_global)
        return field, fb

    # ------------------------------------------------------------------ step VIII
    def _rows(self, measured: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Which rows the system keeps: (soft rows (NV,) bool or None for all of them, marker
        rows (N,) bool or None for all). Only own_unmeasured with a ``measured`` (NV,) bool
        that leaves vertices out drops rows; with own_markers the rows of the unmeasured
        markers go too, except on a connected component that would keep no row at all."""
        if not self.own_unmeasured or self.dense_weight <= 0 or measured is None:
            return None, None
        mask = np.asarray(measured, dtype=bool)
        if mask.shape != (len(self.rest),):
            raise MeshtrackError(f"measured must be ({len(self.rest)},) bool, got shape {mask.shape}")
        if mask.all():
            return None, None
        if not self.own_markers:
            return mask, None
        keep = mask[self.markers]
        held = np.bincount(self._component[mask], minlength=self._n_components) > 0
        held |= np.bincount(self._component[self.markers[keep]], minlength=self._n_components) > 0
        keep |= ~held[self._component[self.markers]]  # a component with no row keeps its markers
        return mask, (None if keep.all() else keep)

    def _solver(self, mask: np.ndarray | None, keep: np.ndarray | None):
        """The factorisation of the system with soft rows at ``mask`` and marker rows at
        ``keep`` (None: all)."""
        if mask is None and keep is None:
            return self._lu
        key = np.packbits(mask).tobytes() + (b"" if keep is None else np.packbits(keep).tobytes())
        if key != self._own_key:
            diag = np.where(mask, self.dense_weight**2, 0.0)
            w2 = self._w2 if keep is None else np.where(keep, self._w2, 0.0)
            np.add.at(diag, self.markers, w2)
            S = self._LTL + sp.diags(diag, format="csr")
            self._own_key, self._own_lu = key, spd_lu(S)
        return self._own_lu

    def reconstruct(
        self,
        targets: np.ndarray,
        field: np.ndarray | None = None,
        dense_targets: np.ndarray | None = None,
        measured: np.ndarray | None = None,
    ) -> np.ndarray:
        """Solve eq. 4 for the marker targets c (N, 3): vertices (NV, 3).

        field (NV, 4) unit quaternions rotating the rest differential coordinates (None:
        unrotated). ``(L^T L + A^T A) p = L^T (R(q) delta) + A^T b`` with A^T b = w^2 c.
        dense_targets (NV, 3): every vertex's target, needed when dense_weight > 0.
        measured (NV,) bool: with own_unmeasured, only these vertices keep their soft row.
        """
        c = np.asarray(targets, dtype=np.float64)
        n = len(self.markers)
        if c.shape != (n, 3):
            raise MeshtrackError(f"marker targets must be ({n}, 3), got {c.shape}")
        d = self.delta if field is None else quat.rotate(field, self.delta)
        rhs = self._LT @ d
        if self.dense_weight <= 0:
            rhs[self.markers] += self._w2[:, None] * c
            return self._lu.solve(rhs)
        if dense_targets is None or np.shape(dense_targets) != self.rest.shape:
            raise MeshtrackError(f"dense_weight > 0: reconstruct needs dense_targets of shape {self.rest.shape}")
        mask, keep = self._rows(measured)
        w2 = self._w2 if keep is None else np.where(keep, self._w2, 0.0)
        rhs[self.markers] += w2[:, None] * c
        y = np.asarray(dense_targets, dtype=np.float64)
        rhs += self.dense_weight**2 * (y if mask is None else np.where(mask[:, None], y, 0.0))
        return self._solver(mask, keep).solve(rhs)

    def deform(
        self,
        targets: np.ndarray,
        normals: np.ndarray | None = None,
        update_state: bool = True,
        dense_targets: np.ndarray | None = None,
        measured: np.ndarray | None = None,
    ) -> DeformResult:
        """Steps VI-VIII for marker targets (N, 3): the reconstructed mesh and rotations."""
        q, qg = self.marker_rotations(targets, normals, update_state)
        field, fb = self.rotation_field(q, qg)
        p = self.reconstruct(targets, field, dense_targets, measured)
        for _ in range(self.local_rotations):
            field = self._ring.field(p, field)
            p = self.reconstruct(targets, field, dense_targets, measured)
        return DeformResult(vertices=p, q_markers=quat.multiply(q, qg), field=field, fallback=fb)


class _RingRotations:
    """Per-vertex best rotations from the 1-rings of the rest mesh to those of a deformed one
    (the local step of as-rigid-as-possible deformation, Sorkine and Alexa 2007).

    For vertex i, ``H_i = sum_j w_ij e0_ij e_ij^T`` over its mesh neighbours j, with the rest
    offsets e0_ij = p_j - p_i, the current ones e_ij = x_j - x_i and w_ij the Laplacian's
    (clamped cotangent) weights; R_i is Kabsch's rotation of H_i. The sums are one sparse
    product over the directed edges, the 3x3 SVDs one batched call."""

    def __init__(self, rest: np.ndarray, L: sp.csr_matrix):
        C = sp.coo_matrix(L)
        off = (C.row != C.col) & (C.data < 0)
        self._i, self._j = C.row[off], C.col[off]
        n, e = L.shape[0], int(off.sum())
        self._sum = sp.csr_matrix((-C.data[off], (self._i, np.arange(e))), shape=(n, e))  # (NV, E) weights
        self._e0 = rest[self._j] - rest[self._i]  # (E, 3)
        # a vertex whose ring spans less than a plane has no rotation of its own
        _, S = quat.rotation_of_covariance(self._covariance(rest))
        self._ok = S[:, 1] > 1e-6 * np.maximum(S[:, 0], 1e-300)

    def _covariance(self, X: np.ndarray) -> np.ndarray:
        e = X[self._j] - X[self._i]
        outer = (self._e0[:, :, None] * e[:, None, :]).reshape(-1, 9)
        return np.asarray(self._sum @ outer).reshape(-1, 3, 3)

    def field(self, X: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """Unit quaternions (NV, 4) of the 1-ring rotations rest -> X; ``fallback`` (NV, 4)
        stands in where a ring is degenerate."""
        R, _ = quat.rotation_of_covariance(self._covariance(np.asarray(X, dtype=np.float64)))
        return np.where(self._ok[:, None], quat.from_matrix(R), fallback)
