"""Curvature-driven segmentation of the scan into L patches and the marker candidates
(paper Section 3.3; docs/METHOD.md 3: curvature-weighted geodesic Lloyd with size balancing).

1. Per-vertex curvature (Meyer et al.): Gaussian curvature from the angle deficit
   ``K_i = (2 pi - sum theta) / A_i``, mean curvature from the Laplace-Beltrami of the
   positions ``H_i = -(M^-1 C x)_i . n_i / 2``, feature strength
   ``kappa_i = |H_i| + sqrt(max(H_i^2 - K_i, 0))`` (= max principal curvature), smoothed
   over the 1-ring and normalised by its median, clipped to [0, 10].
2. Edge costs ``c_ij = |x_i - x_j| (1 + lam (kappa_i + kappa_j) / 2)``: strong-curvature
   bands are slow, so Dijkstra fronts meet inside them and patch boundaries settle along
   the features.
3. Farthest-point seeding under c; Lloyd iterations: assignment by one multi-source
   Dijkstra, re-centring on the region vertex nearest the region's area-weighted centroid,
   and size balancing.

Balancing (deviation from docs/METHOD.md 3.4c, same intent): instead of multiplicative speeds
``s_k`` each region has an additive offset ``b_k`` (a power-diagram-like weight): a vertex
goes to the seed minimising ``b_k + d_c(seed_k, v)``. Additive offsets are exact with a
single scipy Dijkstra from a virtual super-source joined to every seed by an edge of
length b_k, and every region is a subtree of that shortest-path tree, hence connected by
construction. With the seeds fixed, oversized regions get larger offsets, a few steps
``b_k += eta * r_k * (n_k / n_mean - 1)`` per Lloyd iteration (r_k the region's mean cost
distance to its seed; a step that would let a neighbour capture a seed is halved). Creases
can fence two seeds into one small face; when the imbalance stops improving for three
iterations, the smallest region's seed is moved to the far end of the largest region.
The lowest-imbalance state met is returned (only states without an empty region count).
Typical results: 5-10 % imbalance on spheres and boxes with ~50-350 vertices per patch;
~15 % with 300 patches of ~45 vertices.

A mesh of several connected pieces is segmented piece by piece, the patches split by
surface area (:func:`patches_per_piece`; at least one per piece), so no seed can sit on
a piece too small for it and no piece is left without one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from meshtrack.data.mesh import edges as mesh_edges
from meshtrack.data.mesh import vertex_normals
from meshtrack.errors import MeshtrackError
from meshtrack.geometry import laplacian as lap

# ----------------------------------------------------------------------------- curvature


def gaussian_curvature(vertices: np.ndarray, faces: np.ndarray, area: np.ndarray | None = None) -> np.ndarray:
    """Angle-deficit Gaussian curvature K (V,) float64: (2 pi - sum of angles) / A_mixed.

    Boundary vertices get 0 (their deficit is not a Gaussian curvature).
    """
    F = np.asarray(faces, dtype=np.int64)
    nv = len(vertices)
    ang = lap.corner_angles(vertices, faces)
    s = np.bincount(F.ravel(), weights=ang.ravel(), minlength=nv)
    A = lap.mixed_voronoi_area(vertices, faces) if area is None else area
    K = (2 * np.pi - s) / np.maximum(A, 1e-300)
    K[lap.boundary_vertices(faces, nv) | (A <= 0)] = 0.0
    return K


def mean_curvature(vertices: np.ndarray, faces: np.ndarray, area: np.ndarray | None = None) -> np.ndarray:
    """Signed mean curvature H (V,) float64 from ``M^-1 C x = -2 H n`` (positive on a
    convex surface with outward normals; 1/r on a sphere of radius r). Boundary vertices 0.

    Only the normal component of the Laplacian is used, which ignores the tangential part
    irregular triangulations add.
    """
    V = np.asarray(vertices, dtype=np.float64)
    nv = len(V)
    A = lap.mixed_voronoi_area(V, faces) if area is None else area
    C = lap.stiffness(V, faces)
    lb = (C @ V) / np.maximum(A, 1e-300)[:, None]
    H = -0.5 * np.einsum("ij,ij->i", lb, vertex_normals(V, faces))
    H[lap.boundary_vertices(faces, nv) | (A <= 0)] = 0.0
    return H


def feature_strength(vertices: np.ndarray, faces: np.ndarray, smooth: int = 2, clip: float = 10.0) -> np.ndarray:
    """Normalised feature strength kappa^ (V,) float64 in [0, clip] (docs/METHOD.md 3.1).

    ``kappa = |H| + sqrt(max(H^2 - K, 0))``, averaged ``smooth`` times over the closed
    1-ring, divided by its median (by its mean when the median is 0, as on a box whose
    flat faces have zero curvature), clipped to [0, clip]. Boundary vertices take the
    median value (1) before smoothing, so hole rims are not features.
    """
    V = np.asarray(vertices, dtype=np.float64)
    nv = len(V)
    A = lap.mixed_voronoi_area(V, faces)
    K = gaussian_curvature(V, faces, A)
    H = mean_curvature(V, faces, A)
    kappa = np.abs(H) + np.sqrt(np.maximum(H * H - K, 0.0))
    kappa = np.nan_to_num(kappa, nan=0.0, posinf=0.0)
    bnd = lap.boundary_vertices(faces, nv)
    inner = kappa[~bnd] if (~bnd).any() else kappa
    kappa[bnd] = np.median(inner)
    e = mesh_edges(np.asarray(faces))
    Adj = sp.coo_matrix(
        (np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(nv, nv)
    ).tocsr()
    deg = np.asarray(Adj.sum(axis=1)).ravel()
    for _ in range(int(smooth)):
        kappa = (kappa + Adj @ kappa) / (1.0 + deg)
    scale = np.median(kappa)
    if scale <= 0:
        scale = kappa.mean()
    if scale <= 0:
        return np.zeros(nv)
    return np.clip(kappa / scale, 0.0, clip)


def cost_graph(vertices: np.ndarray, faces: np.ndarray, kappa_hat: np.ndarray, lam: float = 3.0) -> sp.csr_matrix:
    """Symmetric (V, V) csr of edge costs ``|x_i - x_j| (1 + lam (k_i + k_j) / 2)``."""
    V = np.asarray(vertices, dtype=np.float64)
    e = mesh_edges(np.asarray(faces))
    c = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    c = np.maximum(c * (1.0 + lam * 0.5 * (kappa_hat[e[:, 0]] + kappa_hat[e[:, 1]])), 1e-12)
    nv = len(V)
    return sp.coo_matrix((np.r_[c, c], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(nv, nv)).tocsr()


# ----------------------------------------------------------------------------- Lloyd


def farthest_point_seeds(graph: sp.csr_matrix, n: int, first: int = 0, penalty: np.ndarray | None = None) -> np.ndarray:
    """n seeds (n,) int64 by farthest-point sampling under the graph's edge costs.

    Starts at ``first`` and repeatedly adds the vertex farthest from all seeds so far
    (an unreachable vertex, on another component, counts as infinitely far, so every
    component gets a seed while seeds remain). With ``penalty`` (V,) >= 1 the vertex
    maximising ``distance / penalty`` is taken instead: under curvature-weighted costs the
    farthest vertices lie on the expensive feature bands themselves (corners, creases),
    where a seed would be trapped, so the segmentation passes ``1 + lam * kappa^``.
    """
    nv = graph.shape[0]
    if n > nv:
        raise MeshtrackError(f"cannot place {n} seeds on a mesh of {nv} vertices")
    pen = np.ones(nv) if penalty is None else np.asarray(penalty, dtype=np.float64)
    seeds = [int(first)]
    dist = dijkstra(graph, directed=False, indices=first)
    for _ in range(n - 1):
        s = int(np.argmax(dist / pen))
        seeds.append(s)
        dist = np.minimum(dist, dijkstra(graph, directed=False, indices=s))
    return np.asarray(seeds, dtype=np.int64)


class _Assigner:
    """Multi-source Dijkstra with additive per-seed offsets via a virtual super-source."""

    def __init__(self, graph: sp.csr_matrix):
        G = graph.tocoo()
        self.nv = graph.shape[0]
        self.row, self.col, self.val = G.row, G.col, G.data

    def __call__(self, seeds: np.ndarray, offsets: np.ndarray):
        nv = self.nv
        S = nv
        off = np.maximum(offsets, 0.0) + 1e-12
        G = sp.csr_matrix(
            (np.r_[self.val, off], (np.r_[self.row, np.full(len(seeds), S)], np.r_[self.col, seeds])),
            shape=(nv + 1, nv + 1),
        )
        dist, pred = dijkstra(G, directed=True, indices=S, return_predecessors=True)
        dist, pred = dist[:nv], pred[:nv]
        up = np.where(pred == S, np.arange(nv), pred)  # a seed (reached directly) points to itself
        up = np.where(up < 0, np.arange(nv), up)  # unreached: itself
        while True:  # pointer doubling to the seed
            nxt = up[up]
            if np.array_equal(nxt, up):
                break
            up = nxt
        seed_of = -np.ones(nv, dtype=np.int64)
        direct = pred[seeds] == S
        seed_of[seeds[direct]] = np.flatnonzero(direct)
        labels = seed_of[up]
        labels[~np.isfinite(dist)] = -1
        return labels, dist


def _centroid_vertices(vertices, area, labels, n):
    """Per region, the region vertex nearest its area-weighted centroid: (n,) (-1 if empty)."""
    ok = labels >= 0
    lab = labels[ok]
    idx = np.flatnonzero(ok)
    w = area[ok]
    wsum = np.bincount(lab, weights=w, minlength=n)
    g = np.stack([np.bincount(lab, weights=w * vertices[ok, k], minlength=n) for k in range(3)], 1)
    g = g / np.maximum(wsum, 1e-300)[:, None]
    d = np.linalg.norm(vertices[ok] - g[lab], axis=1)
    order = np.lexsort((d, lab))  # by label, then distance
    first = np.r_[True, lab[order][1:] != lab[order][:-1]]
    out = -np.ones(n, dtype=np.int64)
    out[lab[order][first]] = idx[order][first]
    return out, g


@dataclass
class Segmentation:
    """Result of :func:`segment`.

    labels (V,) int64: patch of every vertex (0..L-1); candidates (L,) int64: per patch,
    the patch vertex nearest the patch's area-weighted centroid (paper 3.3); centroids
    (L, 3); sizes (L,) vertex counts; imbalance = max_k |n_k - n_mean| / n_mean;
    iterations: Lloyd iterations run; kappa (V,) the normalised feature strength used.
    """

    labels: np.ndarray
    candidates: np.ndarray
    centroids: np.ndarray
    sizes: np.ndarray
    imbalance: float
    iterations: int
    kappa: np.ndarray


def segment(
    vertices: np.ndarray,
    faces: np.ndarray,
    n_patches: int,
    lam: float = 3.0,
    iterations: int = 50,
    balance_tol: float = 0.10,
    eta: float = 0.5,
    balance_steps: int = 5,
    smooth: int = 2,
    seed: int = 0,
) -> Segmentation:
    """Segment the mesh into ``n_patches`` connected patches of similar vertex counts whose
    boundaries follow strong curvature; one marker candidate per patch.

    vertices (V, 3), faces (T, 3). ``lam`` weighs curvature in the edge costs (0 = plain
    geodesic Voronoi), ``iterations`` caps the Lloyd iterations, ``balance_tol`` is the
    target imbalance (stops when reached and the seeds no longer move), ``eta`` the
    balancing gain, ``seed`` picks the first farthest-point seed (deterministic).
    The state of lowest imbalance met is returned.

    A mesh of several connected pieces (a body and a separate skirt or hair piece, a
    stray vertex) is segmented piece by piece: :func:`patches_per_piece` splits the
    patches by surface area (at least one per piece, never more than its vertices; a
    piece too small for a patch of the mean size gets one patch of its own) and every
    piece with more than one patch runs its own Lloyd iterations (its seeds from
    ``np.random.default_rng([seed, piece])``). Labels are numbered piece by piece;
    ``imbalance`` is then the largest imbalance of any piece against its own mean patch
    size (a one-patch piece has none). Every patch is non-empty and every candidate a
    vertex of its own patch, by construction. A connected mesh takes the unchanged path.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    nv = len(V)
    L = int(n_patches)
    if L < 1:
        raise MeshtrackError(f"segmentation needs at least one patch, got {n_patches}")
    if L > nv:
        raise MeshtrackError(f"segmentation: {L} patches asked of a mesh with only {nv} vertices")
    ncomp, comp = lap.connected_components(F, nv)
    if ncomp > L:
        raise MeshtrackError(
            f"segmentation: the mesh has {ncomp} connected components but only "
            f"{L} patches were asked; remove the small pieces or ask more patches"
        )
    kappa = feature_strength(V, F, smooth=smooth)
    G = cost_graph(V, F, kappa, lam)
    area = lap.mixed_voronoi_area(V, F)
    pen = 1.0 + lam * kappa
    opts = dict(iterations=iterations, balance_tol=balance_tol, eta=eta, balance_steps=balance_steps)
    if ncomp == 1:
        labels, cand, g, sizes, imbalance, it = _lloyd(V, G, area, kappa, pen, L, np.random.default_rng(seed), **opts)
    else:
        labels, cand, g, sizes, imbalance, it = _segment_pieces(V, G, area, kappa, pen, ncomp, comp, L, seed, opts)
    if (labels < 0).any() or (cand < 0).any() or not np.array_equal(labels[cand], np.arange(L)):
        raise MeshtrackError("segmentation: internal error, a patch is empty or a vertex unassigned")
    return Segmentation(
        labels=labels, candidates=cand, centroids=g, sizes=sizes, imbalance=imbalance, iterations=it, kappa=kappa
    )


def _segment_pieces(V, G, area, kappa, pen, ncomp, comp, L, seed, opts):
    """:func:`segment` of a mesh of ``ncomp`` pieces (``comp`` (V,) their labels): patches split by
    :func:`patches_per_piece`, Lloyd iterations per piece, labels numbered piece by piece.

    Returns (labels, candidates, centroids, sizes, imbalance, iterations) as :func:`_lloyd`.
    """
    nv = len(V)
    counts = patches_per_piece(comp, area, L)
    labels = np.empty(nv, dtype=np.int64)
    cand = np.empty(L, dtype=np.int64)
    g = np.empty((L, 3))
    sizes = np.empty(L, dtype=np.int64)
    imbalance, it, base = 0.0, 0, 0
    order = np.argsort(comp, kind="stable")
    starts = np.r_[0, np.cumsum(np.bincount(comp, minlength=ncomp))]
    for c in range(ncomp):  # once per piece (a handful)
        idx = order[starts[c] : starts[c + 1]]
        n_c = int(counts[c])
        if n_c == 1:  # the whole piece is one patch
            lab_c = np.zeros(len(idx), dtype=np.int64)
            cand_c, g_c = _centroid_vertices(V[idx], area[idx], lab_c, 1)
            sizes_c, imb_c, it_c = np.array([len(idx)]), 0.0, 0
        else:
            lab_c, cand_c, g_c, sizes_c, imb_c, it_c = _lloyd(
                V[idx],
                G[idx][:, idx],
                area[idx],
                kappa[idx],
                pen[idx],
                n_c,
                np.random.default_rng([int(seed), c]),
                **opts,
            )
        labels[idx] = lab_c + base
        cand[base : base + n_c] = idx[cand_c]
        g[base : base + n_c] = g_c
        sizes[base : base + n_c] = sizes_c
        imbalance, it = max(imbalance, imb_c), max(it, it_c)
        base += n_c
    return labels, cand, g, sizes, imbalance, it


def patches_per_piece(components: np.ndarray, area: np.ndarray, n_patches: int) -> np.ndarray:
    """Patches of every connected piece: (C,) int64 summing to ``n_patches``.

    components (V,) int piece labels 0..C-1, area (V,) per-vertex area. Each piece gets
    its share of ``n_patches`` by surface area, rounded by largest remainders, at least
    one and at most its vertex count (the share a capped piece cannot take goes to the
    others, by area; vertex counts stand in for the area when the mesh has none).
    Needs C <= n_patches <= V.
    """
    comp = np.asarray(components, dtype=np.int64)
    ncomp = int(comp.max()) + 1
    L = int(n_patches)
    nvc = np.bincount(comp, minlength=ncomp)
    if ncomp > L or L > nvc.sum():
        raise MeshtrackError(f"cannot split {L} patches over {ncomp} pieces of {int(nvc.sum())} vertices")
    A = np.bincount(comp, weights=np.maximum(np.asarray(area, dtype=np.float64), 0.0), minlength=ncomp)
    if not (A.sum() > 0) or not np.isfinite(A.sum()):
        A = nvc.astype(np.float64)
    # area shares; a piece whose share exceeds its vertex count is capped there and the
    # rest shared again by area among the others (at most C rounds)
    capped = np.zeros(ncomp, dtype=bool)
    while True:
        quota = np.where(capped, nvc, 0.0).astype(np.float64)
        rest, A_free = L - nvc[capped].sum(), A[~capped].sum()
        quota[~capped] = rest * A[~capped] / A_free if A_free > 0 else rest / max((~capped).sum(), 1)
        over = ~capped & (quota > nvc)
        if not over.any():
            break
        capped |= over
    n = np.clip(np.floor(quota).astype(np.int64), 1, nvc)
    while n.sum() < L:  # at most C rounds plus the capped pieces
        room = n < nvc
        c = int(np.flatnonzero(room)[np.argmax((quota - n)[room])])
        n[c] += 1
    while n.sum() > L:  # the minimum of one lifted a piece over its share
        over = n > 1
        c = int(np.flatnonzero(over)[np.argmax((n - quota)[over])])
        n[c] -= 1
    return n


def _measure(labels: np.ndarray, L: int):
    """Region sizes (L,), the mean size over reached vertices and the imbalance max |size - mean| / mean."""
    sizes = np.bincount(labels[labels >= 0], minlength=L)
    n_mean = (labels >= 0).sum() / L
    return sizes, n_mean, float(np.max(np.abs(sizes - n_mean)) / n_mean)


class _Best:
    """The state of lowest imbalance met so far: (imbalance, labels, candidates, centroids, sizes, iteration)."""

    def __init__(self):
        self.state = None

    def beaten_by(self, imbalance: float) -> bool:
        return self.state is None or imbalance < self.state[0] - 1e-12

    def keep(self, imbalance, labels, cand, g, sizes, it) -> None:
        self.state = (imbalance, labels.copy(), cand.copy(), g.copy(), sizes.copy(), it)


def _balance(assign, seeds, offsets, labels, dist, sizes, n_mean, imbalance, *, V, area, L, eta, opts, best, it):
    """Balancing with the seeds fixed: oversized regions get a larger additive offset.

    Up to ``balance_steps`` steps while the imbalance is above ``balance_tol``; a step that
    would leave a region empty (a seed captured by a neighbour) is halved up to 6 times, and
    balancing stops when it still does. Each better state is offered to ``best``.
    Returns (offsets, labels, dist, sizes, imbalance) after the last accepted step.
    """
    for _ in range(int(opts["balance_steps"])):
        if imbalance < opts["balance_tol"]:
            break
        reached = labels >= 0
        lab = labels[reached]
        r = np.bincount(lab, weights=dist[reached] - offsets[lab], minlength=L)
        r = np.where(sizes > 0, r / np.maximum(sizes, 1), np.mean(dist[reached] - offsets[lab]))
        step = eta * r * (sizes / n_mean - 1.0)
        for _halve in range(6):  # a seed captured by a neighbour: halve its step
            trial = offsets + step
            trial -= trial.min()
            tl, td = assign(seeds, trial)
            ts, _, ti = _measure(tl, L)
            lost = ts == 0
            if not lost.any():
                break
            step[lost] *= 0.5
        if lost.any():
            break
        offsets, labels, dist, sizes, imbalance = trial, tl, td, ts, ti
        if best.beaten_by(imbalance):
            cand, g = _centroid_vertices(V, area, labels, L)
            best.keep(imbalance, labels, cand, g, sizes, it)
    return offsets, labels, dist, sizes, imbalance


def _respawn(new_seeds, offsets, labels, dist, sizes, pen, stuck: bool) -> None:
    """Give every region whose centroid vertex was lost (seed < 0) a new seed, in place.

    ``stuck`` (no improvement for 3 iterations above the target, e.g. two seeds sharing a
    face fenced by creases) also moves the smallest region's seed (never the only region
    of the piece). Each respawned region starts in one of the largest regions, at its
    farthest vertex (preferring flat ones), with that region's offset.
    """
    L = len(sizes)
    respawn = list(np.flatnonzero(new_seeds < 0))
    if not respawn and stuck:
        movable = np.arange(L) if L > 1 else np.zeros(0, dtype=np.int64)
        if len(movable):
            respawn = [int(movable[np.argmin(sizes[movable])])]
    room = sizes.astype(np.float64)
    room[respawn] = -1
    for k in respawn:  # respawn a region in the largest
        big = int(np.argmax(room))  # region, at its farthest vertex
        room[big] = -1  # (preferring flat ones)
        members = np.flatnonzero(labels == big)
        new_seeds[k] = members[np.argmax((dist[members] - offsets[big]) / pen[members])]
        offsets[k] = offsets[big]


def _lloyd(V, G, area, kappa, pen, L, rng, iterations, balance_tol, eta, balance_steps):
    """The Lloyd iterations of :func:`segment` on one connected piece.

    V (n, 3), G (n, n) the piece's cost graph, area, kappa, pen (n,), L patches (<= n),
    rng for the first seed. Returns labels (n,), candidates (L,), centroids (L, 3),
    sizes (L,), imbalance, iterations. Only states without an empty region are kept as
    the best, so every returned patch is non-empty and every candidate lies in it (the
    farthest-point state of the first iteration is always such a state: with equal
    offsets every seed is nearest to itself).
    """
    flat = np.flatnonzero(kappa <= np.median(kappa))
    seeds = farthest_point_seeds(G, L, first=int(flat[rng.integers(len(flat))]), penalty=pen)
    assign = _Assigner(G)
    offsets = np.zeros(L)
    best = _Best()
    best_before, stall = np.inf, 0
    it = 0
    opts = {"balance_steps": balance_steps, "balance_tol": balance_tol}
    for it in range(1, int(iterations) + 1):
        labels, dist = assign(seeds, offsets)
        sizes, n_mean, imbalance = _measure(labels, L)
        offsets, labels, dist, sizes, imbalance = _balance(
            assign,
            seeds,
            offsets,
            labels,
            dist,
            sizes,
            n_mean,
            imbalance,
            V=V,
            area=area,
            L=L,
            eta=eta,
            opts=opts,
            best=best,
            it=it,
        )
        cand, g = _centroid_vertices(V, area, labels, L)
        if sizes.min() > 0 and best.beaten_by(imbalance):
            best.keep(imbalance, labels, cand, g, sizes, it)
        new_seeds = cand.copy()
        stall = stall + 1 if imbalance >= best_before - 1e-12 else 0
        best_before = min(best_before, imbalance)
        stuck = not (new_seeds < 0).any() and stall >= 3 and imbalance >= balance_tol
        _respawn(new_seeds, offsets, labels, dist, sizes, pen, stuck)
        if stuck:
            stall = 0
        moved = not np.array_equal(new_seeds, seeds)
        seeds = new_seeds
        if imbalance < balance_tol and not moved:
            break
    imbalance, labels, cand, g, sizes, _ = best.state
    return labels, cand, g, sizes, imbalance, it


def patch_boundary_vertices(faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(V,) bool: the vertex has a mesh neighbour in another patch."""
    e = mesh_edges(np.asarray(faces))
    cut = labels[e[:, 0]] != labels[e[:, 1]]
    out = np.zeros(len(labels), dtype=bool)
    out[e[cut].ravel()] = True
    return out


def patches_connected(faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(L,) bool: patch k is one connected piece of the mesh."""
    from scipy.sparse.csgraph import connected_components

    e = mesh_edges(np.asarray(faces))
    same = labels[e[:, 0]] == labels[e[:, 1]]
    nv = len(labels)
    G = sp.coo_matrix((np.ones(same.sum()), (e[same, 0], e[same, 1])), shape=(nv, nv))
    _, cc = connected_components(G, directed=False)
    L = labels.max() + 1
    ncc = np.array([len(np.unique(cc[labels == k])) for k in range(L)])
    return ncc == 1
