"""Quaternion algebra, Shepperd conversion, rotation fitting and sign alignment."""

import numpy as np
import pytest

from meshtrack.geometry import quaternion as Q

RNG = np.random.default_rng(7)


def random_q(n):
    return Q.normalize(RNG.standard_normal((n, 4)))


def test_rotating_differential_coordinates_by_q_equals_its_matrix():
    q = random_q(500)
    delta = RNG.standard_normal((500, 3))
    pure = np.concatenate([np.zeros((500, 1)), delta], axis=1)
    sandwich = Q.multiply(Q.multiply(q, pure), Q.inverse(q))  # q (0, d) q^-1
    R = Q.to_matrix(q)
    by_matrix = np.einsum("nij,nj->ni", R, delta)
    assert np.abs(sandwich[:, 0]).max() < 1e-12  # stays a pure quaternion
    assert np.abs(sandwich[:, 1:] - by_matrix).max() < 1e-12
    assert np.abs(Q.rotate(q, delta) - by_matrix).max() < 1e-12


def test_unnormalised_sandwich_scales_by_norm_squared():
    # the pitfall of docs/METHOD.md 4c: why the field is renormalised before rotating
    q = 0.7 * random_q(1)
    d = np.array([[1.0, 2.0, 3.0]])
    s = Q.multiply(Q.multiply(q, np.c_[np.zeros(1), d]), Q.conjugate(q))[:, 1:]
    assert np.linalg.norm(s) == pytest.approx(0.49 * np.linalg.norm(d), rel=1e-12)


def test_matrix_roundtrip_all_angles_including_180():
    axes = RNG.standard_normal((400, 3))
    angles = np.r_[np.linspace(0, np.pi, 200), np.pi - 10.0 ** -np.linspace(1, 12, 200)]
    q = Q.from_axis_angle(axes, angles)
    R = Q.to_matrix(q)
    assert np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max() < 1e-13
    assert np.abs(np.linalg.det(R) - 1).max() < 1e-13
    q2 = Q.from_matrix(R)
    assert (q2[:, 0] >= 0).all()
    assert np.abs(np.abs(np.sum(q * q2, axis=1)) - 1).max() < 1e-12
    assert np.abs(Q.to_matrix(q2) - R).max() < 1e-12
    assert np.abs(Q.angle(q2) - angles).max() < 1e-6


def test_product_composes_rotations_and_conjugate_inverts():
    a, b = random_q(100), random_q(100)
    assert np.abs(Q.to_matrix(Q.multiply(a, b)) - Q.to_matrix(a) @ Q.to_matrix(b)).max() < 1e-13
    assert np.abs(Q.multiply(a, Q.conjugate(a)) - Q.identity(100)).max() < 1e-14
    assert np.abs(Q.normalize(3.0 * a) - a).max() < 1e-15


def test_kabsch_and_horn_recover_rotation_with_weights_and_noise():
    R = Q.to_matrix(random_q(50))
    a = RNG.standard_normal((50, 6, 3))
    b = np.einsum("nij,nkj->nki", R, a)
    w = RNG.uniform(0.5, 2.0, (50, 6))
    Rk, S = Q.kabsch(a, b, w)
    assert np.abs(Rk - R).max() < 1e-12
    qh = Q.horn(a, b, w)
    assert np.abs(Q.to_matrix(qh) - R).max() < 1e-10
    # padding rows with weight 0 do not matter
    a2 = np.concatenate([a, RNG.standard_normal((50, 2, 3))], axis=1)
    b2 = np.concatenate([b, RNG.standard_normal((50, 2, 3))], axis=1)
    w2 = np.concatenate([w, np.zeros((50, 2))], axis=1)
    assert np.abs(Q.kabsch(a2, b2, w2)[0] - R).max() < 1e-12
    # with noise both agree with each other
    bn = b + 0.01 * RNG.standard_normal(b.shape)
    assert np.abs(Q.kabsch(a, bn)[0] - Q.to_matrix(Q.horn(a, bn))).max() < 1e-8


def test_kabsch_reflection_guard():
    a = RNG.standard_normal((10, 5, 3))
    mirrored = a * np.array([1.0, 1.0, -1.0])  # no rotation maps a onto this
    R, _ = Q.kabsch(a, mirrored)
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max() < 1e-12


def test_collinear_offsets_are_flagged_by_singular_values():
    d = RNG.standard_normal(3)
    a = np.stack([np.outer([1.0, 2.0, -1.5], d)])  # three collinear offsets
    _, S = Q.kabsch(a, a)
    assert S[0, 1] / S[0, 0] < 1e-12


def test_temporal_alignment_and_tree_alignment():
    q = random_q(30)
    flipped = q * np.where(RNG.random(30) < 0.5, -1.0, 1.0)[:, None]
    assert np.allclose(Q.align_to(flipped, q), q)
    # a chain 0-1-2-...: small relative rotations, random signs
    axis = np.array([0.3, -0.2, 0.9])
    chain = Q.from_axis_angle(np.tile(axis, (30, 1)), np.linspace(0, 2.5, 30))
    signs = np.where(RNG.random(30) < 0.5, -1.0, 1.0)
    signs[0] = 1.0
    edges = np.stack([np.arange(29), np.arange(1, 30)], axis=1)[RNG.permutation(29)]
    out = Q.align_tree(chain * signs[:, None], edges, root=0)
    assert np.allclose(out, chain)
    assert (np.sum(out[edges[:, 0]] * out[edges[:, 1]], axis=1) >= 0).all()
    # a forest: a second component keeps consistency too
    e2 = np.r_[edges, [[30, 31]]]
    q2 = np.r_[chain * signs[:, None], -chain[:1], chain[:1]]
    out2 = Q.align_tree(q2, e2, root=0)
    assert np.dot(out2[30], out2[31]) > 0


def test_tree_alignment_on_random_trees_matches_sequential_walk():
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order

    for _trial in range(5):
        n = 60
        parent = np.r_[0, [RNG.integers(0, i) for i in range(1, n)]]  # random tree
        edges = np.stack([np.arange(1, n), parent[1:]], axis=1)
        q = random_q(n)
        out = Q.align_tree(q, edges, root=0)
        G = sp.coo_matrix((np.ones(n - 1), (edges[:, 0], edges[:, 1])), shape=(n, n))
        order, pred = breadth_first_order(G + G.T, 0, directed=False)
        ref = q.copy()
        for v in order[1:]:
            if np.dot(ref[v], ref[pred[v]]) < 0:
                ref[v] = -ref[v]
        assert np.array_equal(out, ref)
