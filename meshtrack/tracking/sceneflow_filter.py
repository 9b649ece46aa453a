"""Filtering of the scene flow (the paper's Step A 5; docs/METHOD.md end of section 2).

1. Silhouette consistency: a displacement f(v) is valid iff the displaced vertex
   x + f projects inside the silhouette at t+1 in *every* camera. A projection
   outside an image counts as outside. With ``tolerance_px`` > 0 the silhouettes
   are dilated by a disc of that radius first, so a vertex on the rim that lands
   a pixel or two outside (silhouette noise, rendering vs segmentation) survives.
2. A Gaussian low-pass over the mesh with sigma in metres. Neighbourhoods are
   geodesic (over the mesh's edge graph), never Euclidean: limbs that touch in
   space, or the two sides of a U, are far apart on the surface and must not
   exchange motion. The filter is a normalised convolution over the valid
   vectors only: ``f_i <- sum_j g_ij m_j f_j / sum_j g_ij m_j`` with m the
   validity mask, so invalid vectors neither enter nor drag the average to zero.
3. Invalid displacements are then set to zero (the paper), or (``fill_invalid``,
   meshtrack's default in tracking) take the smoothed displacement of their valid
   neighbourhood, like unmeasured ones.

Two kernels (:class:`MeshGaussian`), both precomputed once for the rest mesh and
reused for the whole sequence:

* ``"dijkstra"`` (default): g_ij = exp(-d_ij^2 / (2 sigma^2)) A_j for the
  graph (Dijkstra) distance d_ij <= truncate * sigma, A_j the vertex area
  (a third of the incident triangles' area, so irregular sampling does not bias
  the average), as a sparse (V, V) matrix. The graph holds the mesh edges plus,
  for every pair of adjacent triangles, the straight link between their
  opposite corners in the unfolded pair (:func:`unfolded_edges`): Dijkstra along
  edges alone overestimates geodesic distance (up to 41 % across a regular
  grid's diagonals), the extra links bring that down to a few per cent. Measured
  on flat grids (tests/test_filter.py): the kernel's per-axis variance is
  0.89-0.92 sigma^2, of which 0.95 is the truncation at 3 sigma.
* ``"diffusion"``: n steps of random-walk (umbrella) smoothing
  x <- (1 - lam) x + lam * mean(neighbours); after n steps the per-axis variance
  is n * lam * <|e|^2> / 2 (<|e|^2> the mean squared edge length), which is set
  to sigma^2. Cheaper for large sigma; accurate for fairly regular meshes.

The RAWFL baseline uses none of this.

    gauss = MeshGaussian(rest_vertices, faces, sigma=0.03)     # once per sequence
    res = filter_displacements(vertices, sf.displacement, sf.valid, cameras,
                               silhouettes_t1, gauss, tolerance_px=1.0)
    vertices = vertices + res.displacement                     # res.valid: which moved
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import adjacency, edges, face_normals


# ---------------------------------------------------------------------------- silhouettes
def dilate_silhouettes(silhouettes: Sequence[np.ndarray], tolerance_px: float) -> list[np.ndarray]:
    """Each (H, W) bool silhouette dilated by a disc of radius ``tolerance_px`` pixels."""
    out = []
    for s in silhouettes:
        s = np.asarray(s, dtype=bool)
        if tolerance_px > 0:
            r = int(np.ceil(tolerance_px))
            y, x = np.mgrid[-r : r + 1, -r : r + 1]
            disc = ((x * x + y * y) <= tolerance_px * tolerance_px).astype(np.uint8)
            s = cv2.dilate(s.astype(np.uint8), disc).astype(bool)
        out.append(s)
    return out


def inside_silhouettes(
    points: np.ndarray,
    cameras: Sequence[Camera],
    silhouettes: Sequence[np.ndarray],
    tolerance_px: float = 0.0,
    camera_tolerance: int = 0,
) -> np.ndarray:
    """(N,) bool: ``points`` (N, 3) project inside the silhouette (H, W) bool of every camera.

    The pixel a point falls in is (floor(u), floor(v)) in DATASET.md pixel
    coordinates. Outside the image, behind the camera or NaN counts as outside.
    ``tolerance_px``: dilate the silhouettes by this many pixels first.
    ``camera_tolerance``: a point may fall outside this many cameras' silhouettes
    and still count as inside (background subtraction misses a thin limb now and
    then in one view; the visual hull has the same tolerance).
    """
    points = np.asarray(points, dtype=np.float64)
    if len(silhouettes) != len(cameras):
        raise ValueError(f"{len(cameras)} cameras but {len(silhouettes)} silhouettes")
    for cam, s in zip(cameras, silhouettes):
        if np.shape(s) != (cam.height, cam.width):
            raise ValueError(
                f"camera {cam.name}: silhouette of shape {np.shape(s)}, expected ({cam.height}, {cam.width})"
            )
    masks = dilate_silhouettes(silhouettes, tolerance_px)
    misses = np.zeros(len(points), dtype=np.int32)
    for cam, mask in zip(cameras, masks):
        uv, z = cam.project(points)
        with np.errstate(invalid="ignore"):
            inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
        idx = np.flatnonzero(inside & (misses <= camera_tolerance))
        px = np.floor(uv[idx]).astype(np.int64)
        inside[idx] = mask[px[:, 1], px[:, 0]]
        misses += ~inside
    return misses <= camera_tolerance


def outside_excess(
    points: np.ndarray, cameras: Sequence[Camera], sdfs: Sequence[np.ndarray], tolerance_px: float = 0.0
) -> np.ndarray:
    """(N,) pixels by which ``points`` (N, 3) lie outside the silhouettes, summed over the
    cameras: max(0, sdf_k(pi_k(p)) - tolerance_px) with ``sdfs`` K (H, W) signed distances
    (positive outside; meshtrack.imaging.sampling.signed_distance). Outside an image or
    behind a camera counts the image's diagonal."""
    from meshtrack.imaging.sampling import sample_bilinear

    points = np.asarray(points, dtype=np.float64)
    total = np.zeros(len(points))
    for cam, sdf in zip(cameras, sdfs):
        uv, z = cam.project(points)
        s = sample_bilinear(np.asarray(sdf, dtype=np.float32), uv).reshape(-1)
        s = np.where((z > 0) & np.isfinite(s), s, float(np.hypot(cam.width, cam.height)))
        total += np.maximum(s - tolerance_px, 0.0)
    return total


# ---------------------------------------------------------------------------- mesh Gaussian
def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) barycentric vertex areas: a third of the area of every incident triangle."""
    a = 0.5 * np.linalg.norm(face_normals(vertices, faces, normalize=False), axis=1)
    out = np.zeros(len(vertices))
    for k in range(3):
        np.add.at(out, faces[:, k], a / 3.0)
    return out


def _graph(pairs: np.ndarray, weights: np.ndarray, n: int) -> sp.csr_matrix:
    """Symmetric (n, n) CSR graph of undirected ``pairs`` (M, 2); duplicates keep the smallest weight."""
    p = np.sort(pairs, axis=1)
    keep = p[:, 0] != p[:, 1]
    p, w = p[keep], weights[keep]
    key = p[:, 0] * n + p[:, 1]
    order = np.lexsort((w, key))
    key, p, w = key[order], p[order], w[order]
    first = np.ones(len(key), dtype=bool)
    first[1:] = key[1:] != key[:-1]
    p, w = p[first], w[first]
    G = sp.coo_matrix((w, (p[:, 0], p[:, 1])), shape=(n, n))
    return (G + G.T).tocsr()


def unfolded_edges(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extra graph edges that make edge-graph (Dijkstra) distances closer to geodesics.

    For every pair of triangles (a, b, c), (b, a, d) sharing an edge (a, b), the
    two are unfolded into a plane and, when the straight segment c-d crosses the
    shared edge, c and d are linked by that segment's length (a shortest path on
    the surface of the pair). Returns pairs (M, 2) int64 and lengths (M,) float64.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    # Directed half-edges (a -> b) with the opposite corner c.
    he = np.concatenate([F[:, [0, 1, 2]], F[:, [1, 2, 0]], F[:, [2, 0, 1]]])
    key_fwd = he[:, 0] * len(V) + he[:, 1]
    key_rev = he[:, 1] * len(V) + he[:, 0]
    order = np.argsort(key_fwd)
    pos = np.searchsorted(key_fwd[order], key_rev)
    pos = np.minimum(pos, len(order) - 1)
    twin = order[pos]
    has = (key_fwd[twin] == key_rev) & (he[:, 0] < he[:, 1])  # each interior edge once
    a, b, c = he[has, 0], he[has, 1], he[has, 2]
    d = he[twin[has], 2]
    ab = V[b] - V[a]
    L = np.linalg.norm(ab, axis=1)
    ok = L > 1e-15
    a, b, c, d, ab, L = a[ok], b[ok], c[ok], d[ok], ab[ok], L[ok]
    ex = ab / L[:, None]
    ac, ad = V[c] - V[a], V[d] - V[a]
    cx, dx = np.einsum("ij,ij->i", ac, ex), np.einsum("ij,ij->i", ad, ex)
    cy = np.linalg.norm(ac - cx[:, None] * ex, axis=1)
    dy = np.linalg.norm(ad - dx[:, None] * ex, axis=1)  # d unfolded to the other side (y = -dy)
    denom = cy + dy
    t = np.divide(cy, denom, out=np.full_like(cy, -1.0), where=denom > 0)
    xcross = cx + t * (dx - cx)  # where the segment c-d crosses the line of a-b
    cross = (denom > 0) & (xcross > 0) & (xcross < L) & (c != d)
    length = np.hypot(cx - dx, cy + dy)
    return np.stack([c[cross], d[cross]], axis=1), length[cross]


class MeshGaussian:
    """Gaussian low-pass over a mesh with geodesic (edge-graph) neighbourhoods.

    vertices (V, 3) float64, faces (T, 3) int32: the rest mesh (the kernel is
    built once and reused for every frame); sigma in metres; method "dijkstra"
    or "diffusion" (module docstring); truncate: the Dijkstra kernel's radius in
    sigmas; area_weighted: weight neighbours by their vertex area (Dijkstra);
    lam: step size of the diffusion (<= 0.5).

    Attributes: ``matrix`` (V, V) sparse CSR float64 (Dijkstra kernel, or the
    diffusion step P), ``iterations`` (diffusion steps; 1 for Dijkstra).
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        sigma: float,
        method: str = "dijkstra",
        truncate: float = 3.0,
        area_weighted: bool = True,
        lam: float = 0.5,
        chunk_entries: int = 4_000_000,
    ):
        V = np.asarray(vertices, dtype=np.float64)
        F = np.asarray(faces, dtype=np.int64)
        if not sigma > 0:
            raise ValueError(f"sigma must be positive (metres), got {sigma}")
        self.sigma = float(sigma)
        self.method = method
        n = len(V)
        e = edges(F)
        length = np.maximum(np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1), 1e-12)
        if method == "dijkstra":
            pairs, extra = unfolded_edges(V, F)
            allp = np.vstack([e, pairs])
            allw = np.concatenate([length, np.maximum(extra, 1e-12)])
            graph = _graph(allp, allw, n)
            radius = float(truncate) * self.sigma
            area = vertex_areas(V, F) if area_weighted else np.ones(n)
            blocks = []
            step = max(1, int(chunk_entries // max(n, 1)))
            for start in range(0, n, step):
                src = np.arange(start, min(start + step, n))
                D = dijkstra(graph, directed=True, indices=src, limit=radius).ravel()  # graph is symmetric
                hit = np.flatnonzero(D <= radius)
                c = (hit % n).astype(np.int32)
                r = hit // n
                w = np.exp(-0.5 * (D[hit] / self.sigma) ** 2) * area[c]
                indptr = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=len(src)))])
                blocks.append(sp.csr_matrix((w, c, indptr), shape=(len(src), n)))
            self.matrix = sp.vstack(blocks, format="csr")
            self.iterations = 1
        elif method == "diffusion":
            if not 0 < lam <= 0.5:
                raise ValueError(f"lam must be in (0, 0.5], got {lam}")
            A = adjacency(F, n)  # umbrella weights
            deg = np.asarray(A.sum(axis=1)).ravel()
            mean_sq = float(np.mean(length**2))
            self.iterations = max(1, int(np.ceil(2.0 * self.sigma**2 / (lam * mean_sq))))
            lam = 2.0 * self.sigma**2 / (self.iterations * mean_sq)  # hit sigma exactly
            inv = np.divide(1.0, deg, out=np.zeros(n), where=deg > 0)
            P = sp.diags(np.where(deg > 0, 1.0 - lam, 1.0)) + lam * sp.diags(inv) @ A
            self.matrix = P.tocsr()
            self.lam = lam
        else:
            raise ValueError(f"unknown method {method!r}: use 'dijkstra' or 'diffusion'")

    def _apply(self, x: np.ndarray) -> np.ndarray:
        for _ in range(self.iterations):
            x = self.matrix @ x
        return x

    def _sums(self, f: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The kernel sums of the weighted field f (V, C) and of the weights w (V,): the numerator
        (V, C) and denominator (V,) of the normalised convolution, in one pass."""
        both = self._apply(np.hstack([f * w[:, None], w[:, None]]))
        return both[:, :-1], both[:, -1]

    def robust_weights(self, field: np.ndarray, valid: np.ndarray, huber: float, rounds: int = 2) -> np.ndarray:
        """(V,) weights in [0, 1] for the normalised convolution: 1 on ``valid`` vectors that
        agree with their neighbourhood, ``huber s / r`` on those that differ from it by r more
        than ``huber s``, 0 off ``valid``. r is the leave-one-out residual (the vector against
        the weighted kernel mean of the other valid vectors around it; the plain residual for
        a diffusion kernel of several steps), s the robust spread of r over the mesh (1.4826
        times its median), no less than a 20th of the kernel's sigma (a smooth field's
        residuals are near zero, and a few millimetres of disagreement are the flow's noise,
        not an outlier); ``rounds`` reweighted passes, so that an outlier does not inflate
        its neighbours' residuals. One vector's pull on the smoothed field is so bounded by
        what the rest of the mesh does, whatever its own flow says."""
        f = np.asarray(field, dtype=np.float64).reshape(len(field), -1)
        m = np.asarray(valid, dtype=np.float64)
        diag = self.matrix.diagonal() if self.iterations == 1 else None
        w = m.copy()
        for _ in range(max(int(rounds), 1)):
            num, den = self._sums(f, w)
            if diag is not None:
                d = diag * w  # the vector's own share of its mean
                num, den = num - d[:, None] * f, den - d
            has = den > 1e-12 * max(float(den.max(initial=0)), 1e-300)
            mean = np.divide(num, den[:, None], out=np.zeros_like(f), where=has[:, None])
            r = np.linalg.norm(f - mean, axis=1)
            use = (m > 0) & has
            if not use.any():
                return m
            s = max(1.4826 * float(np.median(r[use])), self.sigma / 20.0)
            w = np.where(use, np.where(r > huber * s, huber * s / np.maximum(r, 1e-300), 1.0), m)
        return w

    def smooth(self, field: np.ndarray, valid: np.ndarray | None = None, return_support: bool = False):
        """Normalised convolution of ``field`` (V, ...) over the ``valid`` (V,) bool entries.

        Returns the smoothed field (same shape, float64); entries whose
        neighbourhood holds no valid vector are 0. With ``return_support`` also
        the (V,) kernel mass of valid neighbours (0: no support).
        """
        f = np.asarray(field, dtype=np.float64)
        shape = f.shape
        f = f.reshape(len(f), -1)
        m = np.ones(len(f)) if valid is None else np.asarray(valid, dtype=np.float64)
        num, den = self._sums(f, m)
        has = den > 1e-12 * den.max(initial=0)
        out = np.divide(num, den[:, None], out=np.zeros_like(f), where=has[:, None])
        if return_support:
            return out.reshape(shape), np.where(has, den, 0.0)
        return out.reshape(shape)


# ---------------------------------------------------------------------------- step 5
@dataclass
class FilteredFlow:
    """Result of :func:`filter_displacements`.

    displacement (V, 3) float64: smoothed displacements, 0 where invalid
    valid (V,) bool: valid scene flow whose displaced vertex is inside every silhouette
    inside (V,) bool: the silhouette test alone
    moved (V,) bool: vertices with a non-zero displacement: valid ones and the
          unmeasured ones filled from their neighbourhood
    """

    displacement: np.ndarray
    valid: np.ndarray
    inside: np.ndarray
    moved: np.ndarray | None = None


def filter_displacements(
    vertices: np.ndarray,
    displacement: np.ndarray,
    valid: np.ndarray | None,
    cameras: Sequence[Camera],
    silhouettes: Sequence[np.ndarray],
    smoother: MeshGaussian | None,
    tolerance_px: float = 0.0,
    fill_unmeasured: bool = True,
    camera_tolerance: int = 0,
    max_step_m: float = 0.0,
    fill_invalid: bool = False,
    robust: float = 0.0,
    closer_sdf: Sequence[np.ndarray] | None = None,
) -> FilteredFlow:
    """The paper's step 5 on the scene flow of the mesh state ``vertices`` (V, 3).

    displacement (V, 3): the scene flow; valid (V,) bool: where it could be measured
    (seen by >= 2 cameras, well conditioned; None: all); silhouettes: K (H, W) bool
    silhouettes at t+1; smoother: the mesh Gaussian (None: no low-pass);
    tolerance_px: silhouette dilation in pixels; camera_tolerance: cameras whose
    silhouette a displaced vertex may miss (see :func:`inside_silhouettes`);
    max_step_m: a measured displacement longer than this (metres) is invalid too
    (a flow outlier that would tear a limb off; 0 = no bound).

    A measured displacement whose displaced vertex leaves a silhouette is invalid
    and set to zero (the paper). The low-pass runs "over the entire flow field":
    with ``fill_unmeasured`` a vertex without a measurement (hidden from all but
    one camera) takes the smoothed displacement of its valid neighbourhood, so
    an occluded patch moves with the surface around it instead of tearing off;
    it stays still where no valid vector lies within the kernel's reach.

    ``robust`` (an addition to the paper; 0 = off): the low-pass weighs each valid vector by
    :meth:`MeshGaussian.robust_weights` with this Huber factor, so that one vector that
    disagrees with its neighbourhood (a flow outlier at an occluding edge) cannot drag its
    vertex, or a marker, away from the surface around it.

    ``fill_invalid`` (an addition to the paper): a measured displacement found invalid
    is replaced by the smoothed displacement of its valid neighbourhood too, instead of
    zero. Zeroed, such a vertex stays where it was while the body moves on, falls
    further behind at every frame pair (it is then outside the silhouettes, so its
    flow is invalid again) and ends metres away; filled, it moves with the surface
    around it. With ``fill_invalid`` an unmeasured or invalid vertex beyond the
    kernel's reach of every valid vector takes the filled displacement of the nearest
    vertex that has one (by position): no vertex is left behind.

    ``closer_sdf`` (K (H, W) signed distances of the silhouettes at t+1, positive
    outside; an addition to the paper): a vertex that already lies outside the
    silhouettes may also move by a displacement that brings it closer to them (its
    total distance outside, :func:`outside_excess`, drops by more than half a
    pixel) though not yet inside: the test rejects displacements that leave the
    subject, not the ones that return to it.
    """
    X = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(displacement, dtype=np.float64)
    measured = np.ones(len(X), dtype=bool) if valid is None else np.asarray(valid, dtype=bool).copy()
    inside = inside_silhouettes(X + f, cameras, silhouettes, tolerance_px, camera_tolerance)
    ok = measured & inside
    if closer_sdf is not None:
        cand = np.flatnonzero(measured & ~inside)
        if len(cand):
            before = outside_excess(X[cand], cameras, closer_sdf, tolerance_px)
            after = outside_excess(X[cand] + f[cand], cameras, closer_sdf, tolerance_px)
            ok[cand[after < before - 0.5]] = True
    if max_step_m > 0:
        ok &= np.einsum("ij,ij->i", f, f) <= max_step_m**2
    if smoother is not None:
        weights = smoother.robust_weights(f, ok, robust) if robust > 0 else ok
        out, support = smoother.smooth(f, weights, return_support=True)
    else:
        out, support = f.copy(), ok.astype(float)
    if fill_invalid:
        keep = ok | (support > 0)
        far = np.flatnonzero(~keep)
        if len(far) and keep.any():
            # beyond the kernel's reach of any valid vector (a patch no camera sees, a limb
            # that left the silhouettes): the displacement of the nearest vertex that has one,
            # so that nothing stands still while the surface around it moves on
            from scipy.spatial import cKDTree

            have = np.flatnonzero(keep)
            _, j = cKDTree(X[have]).query(X[far])
            out[far] = out[have[j]]
            keep[far] = True
    else:
        keep = ok | (fill_unmeasured & ~measured & (support > 0))
    if fill_unmeasured and smoother is not None and not fill_invalid:
        # an unmeasured vertex is filled only if its smoothed position stays consistent
        keep &= ok | inside_silhouettes(X + out, cameras, silhouettes, tolerance_px, camera_tolerance)
    out[~keep] = 0.0
    return FilteredFlow(displacement=out, valid=ok, inside=inside, moved=keep)
