"""Curvature, curvature-weighted geodesic Lloyd segmentation, candidates."""

import numpy as np
import pytest
from geom_meshes import box, icosphere, tube

from meshtrack.errors import MeshtrackError
from meshtrack.tracking import segmentation as S


def test_curvatures_on_sphere():
    r = 2.0
    V, F = icosphere(4, radius=r)
    K = S.gaussian_curvature(V, F)
    H = S.mean_curvature(V, F)
    assert np.median(K) == pytest.approx(1 / r**2, rel=0.02)
    assert np.median(H) == pytest.approx(1 / r, rel=0.02)
    # total Gaussian curvature of a closed genus-0 surface is 4 pi (Gauss-Bonnet), exactly
    from meshtrack.geometry.laplacian import mixed_voronoi_area

    assert np.sum(K * mixed_voronoi_area(V, F)) == pytest.approx(4 * np.pi, rel=1e-10)
    k = S.feature_strength(V, F)
    assert np.allclose(np.median(k), 1.0) and k.max() < 1.2  # a sphere has no features


def test_feature_strength_marks_box_creases():
    V, F = box((2.0, 1.0, 1.0), 0.1)
    half = np.array([1.0, 0.5, 0.5])
    on_edge = np.isclose(np.abs(V), half).sum(axis=1) >= 2
    interior = (np.abs(np.abs(V) - half) > 0.25).sum(axis=1) >= 2  # far from every crease
    k = S.feature_strength(V, F)
    assert k[on_edge].min() > 5 * max(k[interior].max(), 1e-3)


@pytest.mark.parametrize(
    "mesh,L,tol",
    [
        (icosphere(3), 12, 0.10),
        (icosphere(4), 40, 0.12),
        (box((2.0, 1.0, 1.0), 0.1), 10, 0.12),
        (box((3.0, 1.0, 1.0), 0.1), 14, 0.12),
        (tube(0.3, 1.0, 32), 20, 0.12),
    ],
    ids=["sphere642", "sphere2562", "box2", "box3", "tube"],
)
def test_patches_balanced_connected_with_candidates_inside(mesh, L, tol):
    V, F = mesh
    seg = S.segment(V, F, L, lam=3.0)
    assert seg.labels.shape == (len(V),) and seg.labels.min() == 0 and seg.labels.max() == L - 1
    assert seg.sizes.sum() == len(V)
    n_mean = len(V) / L
    # the stated balance: every patch within tol of the mean vertex count
    assert np.abs(seg.sizes - n_mean).max() / n_mean <= tol
    assert seg.imbalance <= tol
    assert S.patches_connected(F, seg.labels).all()
    # one candidate per patch, inside its patch, nearest to the patch's area centroid
    assert len(np.unique(seg.candidates)) == L
    assert np.array_equal(seg.labels[seg.candidates], np.arange(L))
    for k in range(L):
        members = np.flatnonzero(seg.labels == k)
        d = np.linalg.norm(V[members] - seg.centroids[k], axis=1)
        assert np.linalg.norm(V[seg.candidates[k]] - seg.centroids[k]) == pytest.approx(d.min())


def test_boundaries_prefer_the_crease():
    V, F = box((2.0, 1.0, 1.0), 0.1)
    h = 0.1
    half = np.array([1.0, 0.5, 0.5])
    band = (np.abs(np.abs(V) - half) < 1.01 * h).sum(axis=1) >= 2  # within a row of a crease
    frac = {}
    for lam in (0.0, 3.0):
        seg = S.segment(V, F, 10, lam=lam)
        bnd = S.patch_boundary_vertices(F, seg.labels)
        frac[lam] = band[bnd].mean()
    chance = band.mean()  # about 0.30 of the vertices
    assert frac[0.0] < chance + 0.1  # plain geodesic Voronoi ignores creases
    assert frac[3.0] > 2.0 * chance  # curvature weighting follows them
    assert frac[3.0] > frac[0.0] + 0.3


def test_same_seed_same_segmentation():
    V, F = icosphere(3)
    a = S.segment(V, F, 12, seed=1)
    b = S.segment(V, F, 12, seed=1)
    assert np.array_equal(a.labels, b.labels)


def test_disconnected_mesh_gets_patches_on_every_component():
    V1, F1 = icosphere(2)
    V = np.vstack([V1, V1 * 0.5 + [4, 0, 0]])
    F = np.vstack([F1, F1 + len(V1)])
    seg = S.segment(V, F, 6)
    assert (seg.labels >= 0).all()
    assert S.patches_connected(F, seg.labels).all()
    with pytest.raises(MeshtrackError, match="connected components"):
        S.segment(V, F, 1)
