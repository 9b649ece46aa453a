"""Unit quaternions, vectorised over leading axes (docs/METHOD.md 4c, 5, 6).

Convention: ``q = (w, x, y, z)`` with scalar part first, Hamilton product, active
rotations: ``rotate(q, v) = q (0, v) q*`` equals ``to_matrix(q) @ v``, and
``to_matrix(multiply(a, b)) = to_matrix(a) @ to_matrix(b)``. Every function accepts
arrays of any leading shape ``(..., 4)`` / ``(..., 3)`` / ``(..., 3, 3)``.

q and -q are the same rotation: :func:`align_to` (temporal continuity) and
:func:`align_tree` (spatial consistency along a tree) choose the signs that make blending
(averaging quaternion components) meaningful.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def identity(n: int | tuple = ()) -> np.ndarray:
    """Identity quaternions: (*n, 4) float64."""
    shape = (n,) if isinstance(n, (int, np.integer)) else tuple(n)
    out = np.zeros(shape + (4,))
    out[..., 0] = 1.0
    return out


def norm(q: np.ndarray) -> np.ndarray:
    """|q|: (...,) float64 of q (..., 4)."""
    return np.linalg.norm(q, axis=-1)


def normalize(q: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """q / |q|: (..., 4). A quaternion with |q| < eps becomes the identity."""
    q = np.asarray(q, dtype=np.float64)
    n = norm(q)[..., None]
    out = q / np.maximum(n, eps)
    small = n[..., 0] < eps
    if np.any(small):
        out[small] = IDENTITY
    return out


def conjugate(q: np.ndarray) -> np.ndarray:
    """q* = (w, -x, -y, -z): (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def inverse(q: np.ndarray) -> np.ndarray:
    """q^-1 = q* / |q|^2: (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    return conjugate(q) / np.sum(q * q, axis=-1, keepdims=True)


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a b: (..., 4), broadcasting a (..., 4) and b (..., 4)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4): (..., 3).

    Equals ``q (0, v) q*``; computed as ``v + 2 w (u x v) + 2 u x (u x v)`` (u = vector
    part). q must be normalised: an unnormalised q would scale v by |q|^2 in the
    sandwich product (docs/METHOD.md 4c pitfall).
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions q (..., 4): (..., 3, 3)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation matrices R (..., 3, 3): (..., 4), with w >= 0.

    Shepperd's method: of the four algebraically equivalent formulas, the one dividing by
    the largest of (trace, R00, R11, R22) is used, so it is accurate for every angle.
    """
    R = np.asarray(R, dtype=np.float64)
    r00, r01, r02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    r10, r11, r12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    r20, r21, r22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    tr = r00 + r11 + r22
    case = np.argmax(np.stack([tr, r00, r11, r22], axis=-1), axis=-1)
    # 4 * (the component being divided by)^2 for each case
    s = np.stack([1 + tr, 1 + r00 - r11 - r22, 1 - r00 + r11 - r22, 1 - r00 - r11 + r22], axis=-1)
    s = np.sqrt(np.maximum(np.take_along_axis(s, case[..., None], axis=-1)[..., 0], 1e-300)) * 2.0
    cands = np.stack(
        [
            np.stack([s / 4, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s], axis=-1),
            np.stack([(r21 - r12) / s, s / 4, (r01 + r10) / s, (r02 + r20) / s], axis=-1),
            np.stack([(r02 - r20) / s, (r01 + r10) / s, s / 4, (r12 + r21) / s], axis=-1),
            np.stack([(r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, s / 4], axis=-1),
        ],
        axis=-2,
    )  # (..., 4 cases, 4)
    q = np.take_along_axis(cands, case[..., None, None], axis=-2)[..., 0, :]
    q = normalize(q)
    return np.where(q[..., :1] < 0, -q, q)


def from_axis_angle(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Quaternions of rotations by ``angle`` (radians, (...,)) about ``axis`` (..., 3): (..., 4)."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half) * np.ones(axis.shape[:-1] + (1,)), np.sin(half) * axis], axis=-1)


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in [0, pi] of unit quaternions q (..., 4): (...,)."""
    q = normalize(q)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def align_to(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Flip the sign of each q (..., 4) whose dot product with ``reference`` is negative.

    Temporal continuity (docs/METHOD.md 5 (1)): ``align_to(q_t, q_prev)``.
    """
    q = np.asarray(q, dtype=np.float64)
    d = np.sum(q * reference, axis=-1, keepdims=True)
    return np.where(d < 0, -q, q)


def align_tree(q: np.ndarray, edges: np.ndarray, root: int = 0) -> np.ndarray:
    """Signs of q (N, 4) made consistent along a tree (or forest) over the N nodes: (N, 4).

    ``edges`` (E, 2) int are the tree's edges. Walking breadth-first from ``root`` (and
    from the lowest-numbered node of every other component), a node is flipped when its
    dot product with its (already aligned) parent is negative, so every tree edge ends with
    a non-negative dot product. Roots keep their sign.
    """
    q = np.array(q, dtype=np.float64, copy=True)
    n = len(q)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if n == 0:
        return q
    G = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
    G = G + G.T
    parent = np.arange(n)
    done = np.zeros(n, dtype=bool)
    start = root
    while True:  # one breadth-first tree per component
        order, pred = breadth_first_order(G, start, directed=False, return_predecessors=True)
        done[order] = True
        parent[order[1:]] = pred[order[1:]]
        if done.all():
            break
        start = int(np.argmin(done))
    # flip of v = product of sign(q_u . q_parent(u)) over the path from v up to its root,
    # by pointer doubling: invariant sign[v] = product over v .. anc[v] (exclusive)
    sign = np.where(np.sum(q * q[parent], axis=1) < 0, -1.0, 1.0)  # +1 at roots
    anc = parent.copy()
    while not np.array_equal(anc, anc[anc]):
        sign, anc = sign * sign[anc], anc[anc]
    return q * sign[:, None]


def kabsch(rest: np.ndarray, current: np.ndarray, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Best rotations R with ``R a ~ b`` for batches of offset sets (no translation).

    rest (N, K, 3), current (N, K, 3): K offset vectors per batch item (padding rows may
    carry weight 0); weights (N, K) >= 0 or None. Minimises ``sum_k w_k |R a_k - b_k|^2``.
    Returns R (N, 3, 3) float64 (proper rotations: the reflection guard
    ``V diag(1, 1, det(V U^T)) U^T``) and the singular values S (N, 3) of
    ``H = sum_k w_k a_k b_k^T`` (descending; ``S[:, 1] / S[:, 0]`` small means the offsets
    are nearly collinear and the rotation about them is undetermined).
    """
    a = np.asarray(rest, dtype=np.float64)
    b = np.asarray(current, dtype=np.float64)
    if weights is None:
        weights = np.ones(a.shape[:-1])
    return rotation_of_covariance(np.einsum("nk,nki,nkj->nij", weights, a, b))


def rotation_of_covariance(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kabsch's step from the covariances ``H = sum_k w_k a_k b_k^T`` (N, 3, 3): the proper
    rotations R (N, 3, 3) maximising ``trace(R H)`` and the singular values S (N, 3) of H
    (see :func:`kabsch`)."""
    U, S, Vt = np.linalg.svd(H)
    V_ = np.swapaxes(Vt, -1, -2)
    Ut = np.swapaxes(U, -1, -2)
    d = np.sign(np.linalg.det(V_ @ Ut))
    d = np.where(d == 0, 1.0, d)
    D = np.ones((len(H), 3))
    D[:, 2] = d
    R = (V_ * D[:, None, :]) @ Ut  # V diag(1, 1, d) U^T
    return R, S


def horn(rest: np.ndarray, current: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Horn's closed-form quaternion of the same fit as :func:`kabsch`: (N, 4), w >= 0.

    The eigenvector of the largest eigenvalue of the symmetric 4x4 matrix built from
    ``H = sum_k w_k a_k b_k^T``; always a proper rotation.
    """
    a = np.asarray(rest, dtype=np.float64)
    b = np.asarray(current, dtype=np.float64)
    if weights is None:
        weights = np.ones(a.shape[:-1])
    S = np.einsum("nk,nki,nkj->nij", weights, a, b)
    sxx, sxy, sxz = S[:, 0, 0], S[:, 0, 1], S[:, 0, 2]
    syx, syy, syz = S[:, 1, 0], S[:, 1, 1], S[:, 1, 2]
    szx, szy, szz = S[:, 2, 0], S[:, 2, 1], S[:, 2, 2]
    N = np.stack(
        [
            np.stack([sxx + syy + szz, syz - szy, szx - sxz, sxy - syx], -1),
            np.stack([syz - szy, sxx - syy - szz, sxy + syx, szx + sxz], -1),
            np.stack([szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy], -1),
            np.stack([sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz], -1),
        ],
        -2,
    )
    _, vec = np.linalg.eigh(N)
    q = vec[:, :, -1]
    return np.where(q[:, :1] < 0, -q, q)
