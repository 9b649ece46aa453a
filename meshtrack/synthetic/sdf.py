"""Signed distance functions of the primitives the synthetic body is blended from.

Every function takes points ``p (N, 3)`` and returns ``(N,)`` signed distances
(negative inside). The ellipsoid distance is the usual first-order bound, exact
on the surface, which is all marching cubes and the blends need.
"""

from __future__ import annotations

import numpy as np


def round_cone(p: np.ndarray, a, b, r1: float, r2: float) -> np.ndarray:
    """A capsule from ``a`` (radius r1) to ``b`` (radius r2) with tangent spherical ends.

    Exact distance (I. Quilez's "round cone").
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ba = b - a
    l2 = float(ba @ ba)
    rr = r1 - r2
    a2 = l2 - rr * rr
    il2 = 1.0 / l2
    pa = p - a
    y = pa @ ba
    z = y - l2
    q = pa * l2 - y[:, None] * ba
    x2 = np.einsum("ij,ij->i", q, q)
    y2 = y * y * l2
    z2 = z * z * l2
    k = np.sign(rr) * rr * rr * x2
    d_mid = (np.sqrt(np.maximum(x2 * a2 * il2, 0.0)) + y * rr) * il2 - r1
    d_b = np.sqrt(x2 + z2) * il2 - r2
    d_a = np.sqrt(x2 + y2) * il2 - r1
    return np.where(np.sign(z) * a2 * z2 > k, d_b, np.where(np.sign(y) * a2 * y2 < k, d_a, d_mid))


def ellipsoid(p: np.ndarray, center, radii, axes=None) -> np.ndarray:
    """Ellipsoid with semi-axes ``radii`` along the columns of ``axes`` (3, 3) (default: x, y, z)."""
    q = p - np.asarray(center, dtype=np.float64)
    if axes is not None:
        q = q @ np.asarray(axes, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    k0 = np.linalg.norm(q / r, axis=1)
    k1 = np.linalg.norm(q / (r * r), axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum (blend radius ``k``); the plain min where |a - b| >= k."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k * 0.25


def elliptic_frustum(
    p: np.ndarray,
    center_top,
    z_top: float,
    z_bottom: float,
    top_radii,
    bottom_radii,
    rounding: float = 0.0,
    folds: int = 0,
    fold_amplitude: float = 0.0,
) -> np.ndarray:
    """A solid, vertical frustum with elliptic cross-sections (a skirt's bell).

    Semi-axes (x, y) go linearly from ``top_radii`` at ``z_top`` to
    ``bottom_radii`` at ``z_bottom``; ``folds`` radial waves of relative
    ``fold_amplitude`` grow towards the bottom; the bottom rim is rounded by
    ``rounding`` metres. Approximate distance (exact on the surface).
    """
    c = np.asarray(center_top, dtype=np.float64)
    x, y, z = p[:, 0] - c[0], p[:, 1] - c[1], p[:, 2]
    s = np.clip((z_top - z) / (z_top - z_bottom), 0.0, 1.0)
    ra = top_radii[0] + s * (bottom_radii[0] - top_radii[0])
    rb = top_radii[1] + s * (bottom_radii[1] - top_radii[1])
    if folds and fold_amplitude:
        theta = np.arctan2(y, x)
        wave = 1.0 + fold_amplitude * s * s * np.sin(folds * theta)
        ra, rb = ra * wave, rb * wave
    rho = np.sqrt((x / ra) ** 2 + (y / rb) ** 2)
    d_side = (rho - 1.0) * np.minimum(ra, rb)
    d_bottom = z_bottom - z
    d_top = z - z_top
    if rounding > 0:
        # rounded edge between side and bottom (2D rounded-box trick)
        qa, qb = d_side + rounding, d_bottom + rounding
        outside = np.sqrt(np.maximum(qa, 0) ** 2 + np.maximum(qb, 0) ** 2)
        inside = np.minimum(np.maximum(qa, qb), 0.0)
        d = outside + inside - rounding
    else:
        d = np.maximum(d_side, d_bottom)
    return np.maximum(d, d_top)
