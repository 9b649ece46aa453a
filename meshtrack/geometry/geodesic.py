"""Geodesic distances on a mesh, the marker graph (minimum spanning tree) and the marker
neighbourhoods that give each marker its local frame (paper step VI; docs/METHOD.md 6).

Geodesics are shortest paths along mesh edges (Dijkstra, scipy.sparse.csgraph). Edge paths
overestimate true surface geodesics by a few percent (zig-zag along the triangulation);
docs/METHOD.md 6 accepts that for the MST, whose structure depends only on the order of
distances between well-separated markers.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra, minimum_spanning_tree

from meshtrack.data.mesh import adjacency


def edge_graph(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """Symmetric (V, V) csr graph whose entries are the mesh's edge lengths.

    Zero-length edges (duplicate vertices) get 1e-12 so they stay edges.
    """
    G = adjacency(faces, len(vertices), vertices=vertices).tocsr()
    G.data = np.maximum(G.data, 1e-12)
    return G


def geodesic_distances(
    vertices: np.ndarray,
    faces: np.ndarray,
    sources: np.ndarray,
    targets: np.ndarray | None = None,
    graph: sp.csr_matrix | None = None,
) -> np.ndarray:
    """Edge-path geodesic distances (n_sources, n_targets) float64 (all vertices if targets
    is None); ``inf`` between different connected components."""
    G = edge_graph(vertices, faces) if graph is None else graph
    D = dijkstra(G, directed=False, indices=np.asarray(sources, dtype=np.int64))
    D = np.atleast_2d(D)
    return D if targets is None else D[:, np.asarray(targets, dtype=np.int64)]


def marker_distances(vertices: np.ndarray, faces: np.ndarray, markers: np.ndarray) -> np.ndarray:
    """Geodesic distances between the markers: (N, N) float64, symmetric, zero diagonal."""
    D = geodesic_distances(vertices, faces, markers, markers)
    return np.minimum(D, D.T)


def minimum_spanning_tree_edges(D: np.ndarray) -> np.ndarray:
    """Minimum spanning tree of the complete graph with distances D (N, N): edges (N-1, 2).

    Edges are index pairs (i < j) into the N nodes. Infinite distances (markers on
    different components) are replaced by a value larger than every finite one, so the
    result is always a single tree (N-1 edges) and never a forest.
    """
    D = np.array(D, dtype=np.float64, copy=True)
    n = len(D)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    finite = np.isfinite(D)
    big = (D[finite].max() if finite.any() else 1.0) * 10.0 + 1.0
    D[~finite] = big
    # csgraph treats 0 as "no edge": distinct markers at zero distance get a tiny length
    off = ~np.eye(n, dtype=bool)
    D[off & (D <= 0)] = 1e-12
    np.fill_diagonal(D, 0.0)
    T = minimum_spanning_tree(np.triu(D)).tocoo()
    e = np.stack([T.row, T.col], axis=1).astype(np.int64)
    e.sort(axis=1)
    return e[np.lexsort((e[:, 1], e[:, 0]))]


def tree_is_spanning(edges: np.ndarray, n: int) -> bool:
    """True if edges (E, 2) form one tree over n nodes (E = n - 1 and connected)."""
    edges = np.asarray(edges).reshape(-1, 2)
    if len(edges) != n - 1:
        return False
    if n <= 1:
        return True
    G = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return connected_components(G, directed=False)[0] == 1


def marker_neighbourhoods(
    rest_markers: np.ndarray,
    D: np.ndarray,
    tree_edges: np.ndarray,
    min_neighbours: int = 3,
    min_ratio: float = 0.05,
    max_neighbours: int = 12,
) -> np.ndarray:
    """Per marker, the other markers whose offsets define its local frame: (N, K) int64.

    Starts from the marker's MST neighbours; while there are fewer than ``min_neighbours``
    or the rest offsets are nearly collinear (second/first singular value of the offset
    matrix below ``min_ratio``), adds the MST 2-ring and then the geodesically nearest
    other markers, nearest first, up to ``max_neighbours``. Rows are padded with -1.
    Computed once per sequence on the rest positions rest_markers (N, 3) and geodesic
    distances D (N, N).
    """
    P = np.asarray(rest_markers, dtype=np.float64)
    n = len(P)
    adj: list[set[int]] = [set() for _ in range(n)]
    for a, b in np.asarray(tree_edges, dtype=np.int64).reshape(-1, 2):
        adj[a].add(int(b))
        adj[b].add(int(a))
    order = np.argsort(D, axis=1, kind="stable")
    rows = []
    for i in range(n):  # once per marker at build time (N ~ 100-300)
        chosen = sorted(adj[i], key=lambda j: D[i, j])
        ring2 = sorted({k for j in adj[i] for k in adj[j]} - set(chosen) - {i}, key=lambda j: D[i, j])
        near = [int(j) for j in order[i] if j != i and j not in chosen and j not in ring2]
        pool = ring2 + near

        def ok(sel, i=i):
            if len(sel) < min(min_neighbours, n - 1):
                return False
            if len(sel) < 2:
                return len(sel) >= n - 1
            s = np.linalg.svd(P[sel] - P[i], compute_uv=False)
            return s[1] > min_ratio * s[0]

        while not ok(chosen) and pool and len(chosen) < max_neighbours:
            chosen.append(pool.pop(0))
        rows.append(chosen)
    K = max(1, max(len(r) for r in rows)) if rows else 1
    out = -np.ones((n, K), dtype=np.int64)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out
