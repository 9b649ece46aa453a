"""Edge geodesics, the marker minimum spanning tree and marker neighbourhoods."""

import numpy as np
import pytest
from geom_meshes import icosphere

from meshtrack.geometry import geodesic as G


def test_edge_geodesics_on_sphere_close_to_great_circle():
    V, F = icosphere(4)
    src = [int(np.argmax(V[:, 2]))]
    D = G.geodesic_distances(V, F, src)[0]
    true = np.arccos(np.clip(V @ V[src[0]], -1, 1))
    far = true > 0.5
    ratio = D[far] / true[far]
    assert ratio.min() > 0.995  # chords of the polyhedron: barely shorter
    assert np.median(ratio) < 1.08  # and overestimate by a few percent


def test_mst_is_a_tree_and_minimal():
    nx = pytest.importorskip("networkx")
    V, F = icosphere(3)
    rng = np.random.default_rng(4)
    markers = rng.choice(len(V), 40, replace=False)
    D = G.marker_distances(V, F, markers)
    assert np.allclose(D, D.T) and np.all(np.diag(D) == 0)
    e = G.minimum_spanning_tree_edges(D)
    assert e.shape == (39, 2) and G.tree_is_spanning(e, 40)
    g = nx.Graph()
    for i in range(40):
        for j in range(i + 1, 40):
            g.add_edge(i, j, weight=D[i, j])
    ref = nx.minimum_spanning_tree(g).size(weight="weight")
    assert D[e[:, 0], e[:, 1]].sum() == pytest.approx(ref, rel=1e-12)


def test_mst_spans_markers_on_separate_components():
    V1, F1 = icosphere(2)
    V = np.vstack([V1, V1 + [5, 0, 0]])
    F = np.vstack([F1, F1 + len(V1)])
    markers = np.array([0, 5, 9, len(V1) + 2, len(V1) + 7])
    D = G.marker_distances(V, F, markers)
    assert np.isinf(D[0, 3])
    e = G.minimum_spanning_tree_edges(D)
    assert G.tree_is_spanning(e, 5)
    assert not G.tree_is_spanning(e[:-1], 5)


def test_neighbourhoods_have_three_non_collinear_offsets():
    V, F = icosphere(3)
    rng = np.random.default_rng(5)
    markers = rng.choice(len(V), 30, replace=False)
    D = G.marker_distances(V, F, markers)
    e = G.minimum_spanning_tree_edges(D)
    nb = G.marker_neighbourhoods(V[markers], D, e, min_neighbours=3)
    deg = np.bincount(e.ravel(), minlength=30)
    for i in range(30):
        row = nb[i][nb[i] >= 0]
        assert len(row) >= 3 and i not in row and len(set(row)) == len(row)
        # every MST neighbour is used
        mst_nb = set(e[e[:, 0] == i, 1]) | set(e[e[:, 1] == i, 0])
        assert mst_nb <= set(row.tolist())
        s = np.linalg.svd(V[markers][row] - V[markers][i], compute_uv=False)
        assert s[1] > 0.05 * s[0]
    assert (deg == 1).any()  # leaves exist and were augmented


def test_collinear_markers_get_augmented():
    # markers along a line plus two off the line: the line's nodes need the off-line ones
    P = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [1.5, 2, 0], [1.5, -2, 0.5]], float)
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    e = G.minimum_spanning_tree_edges(D)
    nb = G.marker_neighbourhoods(P, D, e, min_neighbours=2)
    for i in range(4):
        row = nb[i][nb[i] >= 0]
        s = np.linalg.svd(P[row] - P[i], compute_uv=False)
        assert s[1] > 0.05 * s[0]
