"""Shading-aware texture: the studio's light, estimated from the tracked model, relights the
texture for the model's new pose (a meshtrack addition; docs/METHOD.md 1d).

A projective texture is taken from the images of one frame, so it carries that frame's
shading. The lights of a studio stay where they are while the subject turns, so the shading
does not move with the surface: drawn on the model of the next frame, the texture shows the
old shading turned along with the body, and the optical flow, which matches appearance,
follows that shading part of the way. The tracked surface then turns too little, a little at
every frame pair, and the error adds up (on the suite's walk on a circle the torso lagged 8
degrees behind a turn of 130 degrees); against the texture of frame 0 (the reference pass)
the old shading is so far off that the flow measures it instead of the misplacement.

The shading here is a function of the surface normal alone, as the irradiance of distant
light on a Lambertian surface is; its logarithm is a second-order polynomial in the normal's
components (the three linear and five quadratic real spherical harmonics; the second order holds
most of that irradiance for any distant light, Ramamoorthi and Hanrahan 2001):
``s(n) = exp(m . Y(n))`` with eight coefficients m, positive by construction, and each frame
has an exposure ``e`` against frame 0's.

The estimate: the texture of frame 0, drawn on the tracked model of frame t, and the image of
frame t see the same surface points, under the light at normals ``n_0`` (frame 0) and ``n_t``;
their ratio, low-passed to forget the texture, is ``r = e s(n_t) / s(n_0)``, so
``log r = m . (Y(n_t) - Y(n_0)) + log e``: one linear row per sampled pixel. A point whose
normal did not change gives a zero row whatever the noise in its ratio, so a subject that has
not turned relative to the light says nothing about it and keeps its texture as it is. Each
frame's rows are solved for its exposure (eliminated in closed form) and added to normal
equations that accumulate over the frames with a forgetting factor, so the estimate sharpens as
the subject shows the light more of its sides, and follows a light that changes. A ridge holds
m at 0 (no shading change) until the rows say otherwise. Pixels whose ratio the model does not
explain (cast shadows, a misplaced limb) are down-weighted (Huber, in log units).

Relighting multiplies a texture drawn on a model state Y by ``e_Y s(n_Y) / (e_src s(n_src))``
per fragment: n_src is the normal of the same surface point on the state the texture was taken
from. The light is assumed white (one gain for the three channels).
"""

from __future__ import annotations

import numpy as np

N_COEF = 8  # the second-order real spherical harmonics but the constant


def sh_basis(n: np.ndarray) -> np.ndarray:
    """(N, 8) the non-constant second-order spherical-harmonic polynomials of unit normals (N, 3)."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    return np.stack([x, y, z, x * y, x * z, y * z, x * x - y * y, 3.0 * z * z - 1.0], axis=1)


def pixel_normals(tri: np.ndarray, bary: np.ndarray, faces: np.ndarray, vertex_normals: np.ndarray, mask=None):
    """(N, 3) unit normals at the pixels ``mask`` (default: every hit) of a rendering's
    triangle ids ``tri`` and barycentrics ``bary``, interpolated from ``vertex_normals``."""
    m = tri >= 0 if mask is None else mask
    n = np.einsum("nk,nkd->nd", bary[m].astype(np.float64), vertex_normals[faces[tri[m]]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


class Shading:
    """The light estimate of a sequence (module docstring): coefficients ``m`` (8,) of
    ``s(n) = exp(m . Y(n))`` and the exposure of every frame it has seen against frame 0's.

    ridge: weight of the prior m = 0 per unit of sample weight; forget: the factor the
    accumulated rows of earlier frames keep at each new frame; huber: the residual of log r
    beyond which a pixel is down-weighted; max_gain: a relighting gain is clipped to
    [1 / max_gain, max_gain].
    """

    def __init__(self, ridge: float = 0.001, forget: float = 0.95, huber: float = 0.05, max_gain: float = 2.0):
        self.ridge = float(ridge)
        self.forget = float(forget)
        self.huber = float(huber)
        self.max_gain = float(max_gain)
        self.m = np.zeros(N_COEF)
        self.exposure: dict[int, float] = {0: 1.0}
        self._N = np.zeros((N_COEF, N_COEF))
        self._b = np.zeros(N_COEF)
        self._w = 0.0

    def exposure_of(self, t: int) -> float:
        """The exposure of frame t, or of the latest frame before it that has one."""
        if t in self.exposure:
            return self.exposure[t]
        earlier = [s for s in self.exposure if s <= t]
        return self.exposure[max(earlier)] if earlier else 1.0

    def gain(self, n_cur: np.ndarray, n_src: np.ndarray, e_ratio: float = 1.0) -> np.ndarray:
        """(N,) float32 relighting gain e_ratio s(n_cur) / s(n_src) of fragments whose normal is
        n_src where the texture was taken and n_cur on the state drawn, clipped to max_gain."""
        g = e_ratio * np.exp((sh_basis(n_cur) - sh_basis(n_src)) @ self.m)
        return np.clip(g, 1.0 / self.max_gain, self.max_gain).astype(np.float32)

    def update(self, t: int, ratio: np.ndarray, n_ref: np.ndarray, n_cur: np.ndarray, weight=None) -> None:
        """Add frame t's samples: ``ratio`` (N,) image over texture of frame 0 (both low-passed),
        ``n_ref`` (N, 3) the normals at frame 0 and ``n_cur`` (N, 3) at frame t of the same
        surface points, ``weight`` (N,) optional; then solve for m and frame t's exposure."""
        r = np.asarray(ratio, dtype=np.float64)
        w0 = np.ones_like(r) if weight is None else np.asarray(weight, dtype=np.float64)
        keep = np.isfinite(r) & (r > 0) & (w0 > 0)
        if keep.sum() < 4 * N_COEF:
            return
        r, w0 = r[keep], w0[keep]
        A = sh_basis(n_cur[keep]) - sh_basis(n_ref[keep])  # rows for m; log e has 1
        b = np.log(r)
        # robust weights from the current estimate's residual (its exposure solved first)
        res0 = b - A @ self.m
        res = res0 - np.average(res0, weights=w0)
        a = np.abs(res)
        w = w0 * np.where(a <= self.huber, 1.0, self.huber / np.maximum(a, 1e-12))
        # eliminate this frame's log exposure (its column is 1): Schur complement
        sw = w.sum()
        Aw = A * w[:, None]
        Amm = A.T @ Aw
        Ame = Aw.sum(0)
        bm = Aw.T @ b
        be = (w * b).sum()
        N_f = Amm - np.outer(Ame, Ame) / sw
        b_f = bm - Ame * be / sw
        self._N = self.forget * self._N + N_f
        self._b = self.forget * self._b + b_f
        self._w = self.forget * self._w + sw
        self.m = np.linalg.solve(self._N + self.ridge * self._w * np.eye(N_COEF), self._b)
        log_e = (be - Ame @ self.m) / sw
        self.exposure[int(t)] = float(np.exp(log_e))
