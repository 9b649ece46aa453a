"""Solid textures: the subject's clothing and skin, and the studio around it.

Colours are functions of 3D points, evaluated per ray hit (never per vertex): the
subject's at its rest-pose surface point (body frame), so a point of the
surface keeps its colour in every frame; the studio's at the world point a
background ray hits. Albedos are RGB in [0, 1].

The subject wears garments (``regions``): hair, skin (face, neck, forearms and
hands, legs under a skirt), a short-sleeved top, trousers or tights, a skirt,
shoes. ``richness`` in [0, 1] goes from large uniformly coloured patches (0:
each garment one flat colour, the paper's hard case for optical flow) to rich
texture (1: stripes, plaid, denim, fine multi-scale detail down to ``detail``
metres, finer than the triangles at the paper's scale). ``detail`` band-limits
the texture so the cameras do not alias it (generate.py derives it from the
pixel footprint: an aliased texture would not move consistently with the
surface, and the ground-truth flow would not match the images). Eyes and mouth
are painted on in any case.
"""

from __future__ import annotations

import numpy as np

from .body import BodyShape, J

HAIR, SKIN, TOP, BOTTOM, SKIRT, SHOES = range(6)
REGION_NAMES = ["hair", "skin", "top", "bottom", "skirt", "shoes"]

_PALETTES = {
    SKIN: [(0.93, 0.76, 0.64), (0.80, 0.60, 0.46), (0.62, 0.44, 0.32), (0.45, 0.31, 0.22)],
    HAIR: [(0.16, 0.10, 0.06), (0.35, 0.22, 0.12), (0.08, 0.07, 0.07), (0.72, 0.58, 0.35)],
    TOP: [(0.80, 0.18, 0.16), (0.15, 0.45, 0.75), (0.95, 0.80, 0.20), (0.20, 0.60, 0.35), (0.90, 0.90, 0.88)],
    BOTTOM: [(0.17, 0.25, 0.45), (0.15, 0.15, 0.17), (0.55, 0.50, 0.38), (0.40, 0.40, 0.42)],
    SKIRT: [(0.55, 0.12, 0.30), (0.10, 0.40, 0.35), (0.85, 0.45, 0.10), (0.30, 0.25, 0.60)],
    SHOES: [(0.10, 0.09, 0.09), (0.85, 0.85, 0.85), (0.40, 0.20, 0.10)],
}


class SineNoise:
    """Band-limited solid noise: a sum of plane waves with random directions,
    log-spaced wavelengths from ``largest`` to ``smallest`` metres, amplitudes
    falling as wavelength^0.5 (pinkish). Unit variance, zero mean."""

    def __init__(self, rng: np.random.Generator, smallest: float, largest: float, waves: int = 24):
        d = rng.normal(size=(waves, 3))
        self.dirs = d / np.linalg.norm(d, axis=1, keepdims=True)
        lam = np.exp(np.linspace(np.log(largest), np.log(smallest), waves))
        self.freq = 2 * np.pi / lam
        self.phase = rng.uniform(0, 2 * np.pi, waves)
        amp = lam**0.5
        self.amp = amp / np.sqrt(0.5 * np.sum(amp**2))
        self.k = self.dirs * self.freq[:, None]  # (waves, 3)

        self._k32 = self.k.T.astype(np.float32)
        self._phase32 = self.phase.astype(np.float32)
        self._amp32 = self.amp.astype(np.float32)

    def __call__(self, p: np.ndarray) -> np.ndarray:
        """(N,) float32 noise at points ``p (N, 3)``."""
        arg = np.asarray(p, dtype=np.float32) @ self._k32
        arg += self._phase32
        np.sin(arg, out=arg)
        return arg @ self._amp32


def _smooth_square(x: np.ndarray, sharp: float = 4.0) -> np.ndarray:
    """0..1 square-ish wave of sin(x), with soft edges."""
    return 0.5 + 0.5 * np.tanh(sharp * np.sin(x))


class BodyTexture:
    """The subject's albedo at rest-pose points (see module docstring)."""

    def __init__(self, shape: BodyShape, seed: int, richness: float = 0.75, detail: float = 0.012):
        self.shape = shape
        self.richness = float(np.clip(richness, 0.0, 1.0))
        self.detail = float(detail)
        rng = np.random.default_rng([int(seed), 101])
        self.base = np.zeros((6, 3))
        self.second = np.zeros((6, 3))
        for r, pal in _PALETTES.items():
            i = rng.integers(len(pal))
            self.base[r] = pal[i]
            # a second colour for the pattern: another palette entry, or a darker/lighter shade
            j = (i + 1 + rng.integers(len(pal) - 1)) % len(pal)
            self.second[r] = 0.5 * np.asarray(pal[j]) + 0.5 * (np.asarray(pal[i]) * (0.55 if r != SHOES else 1.4))
        self.second = np.clip(self.second, 0, 1)
        self.base[TOP] = _PALETTES[TOP][rng.integers(len(_PALETTES[TOP]))]
        self.noise = SineNoise(rng, smallest=self.detail, largest=0.35, waves=16)
        self.coarse = SineNoise(rng, smallest=0.06, largest=0.5, waves=6)
        s = shape.height / 1.68
        self.s = s
        L = shape.landmarks
        self.head_center = L["head_center"]
        self.bun = np.array([0.0, -0.095, 1.615]) * s
        self.eyes = L["eyes"]
        self.mouth = L["mouth"]

    def _period(self, nominal: float) -> float:
        """A pattern's period (m): ``nominal`` at the reference height, never under 4 x detail."""
        return max(nominal * self.s, 4.0 * self.detail)

    def _sharp(self, period: float) -> float:
        """Edge sharpness of a square-ish pattern: edges about ``detail`` wide."""
        return float(np.clip(period / (2.0 * self.detail), 1.0, 4.0))

    # -------------------------------------------------------------- garments
    def regions(self, p: np.ndarray) -> np.ndarray:
        """Garment index (N,) int8 of rest-pose points ``p (N, 3)``."""
        sh, s, L = self.shape, self.s, self.shape.landmarks
        x, _y, z = p[:, 0], p[:, 1], p[:, 2]
        out = np.full(len(p), TOP, dtype=np.int8)
        below_waist = z < L["waist_z"]
        if sh.skirt_geometry is not None:
            hem = sh.skirt_geometry["z_bottom"]
            out[below_waist] = SKIRT
            out[below_waist & (z < hem + 0.004 * s)] = BOTTOM  # tights under the skirt
        else:
            out[below_waist] = BOTTOM
        out[z < L["shoe_z"]] = SHOES
        # neck and head
        out[z > L["neck_base_z"]] = SKIN
        hc = self.head_center
        q = p - hc
        r = np.linalg.norm(q, axis=1)
        head = (z > L["neck_base_z"] + 0.05 * s) & (r < 0.16 * s)
        back_top = (q @ (np.array([0.0, -0.62, 0.78]))) / np.maximum(r, 1e-9) > -0.12
        hair = head & (back_top | (np.linalg.norm(p - self.bun, axis=1) < 0.06 * s))
        hair &= ~((q[:, 1] > 0.05 * s) & (q[:, 2] < 0.045 * s))  # keep the face free
        out[hair] = HAIR
        # arms: sleeves, then skin
        for side in ("l", "r"):
            shoulder = sh.joints[J[f"{side}_shoulder"]]
            d = L[f"{side}_arm_dir"]
            u = (p - shoulder) @ d
            radial = np.linalg.norm((p - shoulder) - u[:, None] * d, axis=1)
            arm = (u > 0.0) & (radial < 0.1 * s) & (np.abs(x) > 0.16 * s)
            out[arm & (u > L["sleeve"])] = SKIN
            out[arm & (u <= L["sleeve"])] = TOP
        return out

    def albedo(self, p: np.ndarray) -> np.ndarray:
        """RGB albedo (N, 3) float32 in [0, 1] at rest-pose points ``p (N, 3)``."""
        p = np.asarray(p, dtype=np.float64)
        reg = self.regions(p)
        col = self.base[reg].astype(np.float32)
        rich = self.richness
        if rich > 0:
            s = self.s
            x, y, z = p[:, 0], p[:, 1], p[:, 2]
            pat = np.zeros(len(p), dtype=np.float32)
            wob = self.coarse(p)
            m = reg == TOP
            if m.any():
                period = self._period(0.05)
                pat[m] = _smooth_square(2 * np.pi * z[m] / period + 0.6 * wob[m], self._sharp(period))
            m = reg == SKIRT
            if m.any():
                period = self._period(0.07)
                th = np.arctan2(y[m], x[m]) * 0.22 * s
                a = _smooth_square(2 * np.pi * th / period, self._sharp(period))
                b = _smooth_square(2 * np.pi * z[m] / period, self._sharp(period))
                pat[m] = np.clip(0.6 * a + 0.6 * b - 0.2, 0, 1)
            m = reg == BOTTOM
            if m.any():
                diag = 2 * np.pi * (x[m] + z[m]) / self._period(0.045) + 2.0 * wob[m]
                pat[m] = 0.5 + 0.35 * np.sin(diag) * np.sin(2 * np.pi * z[m] / self._period(0.12))
            m = reg == HAIR
            if m.any():
                pat[m] = 0.5 + 0.5 * np.sin((np.arctan2(y[m] - self.head_center[1], x[m]) * 9.0) + 1.5 * wob[m])
            m = (reg == SKIN) | (reg == SHOES)
            if m.any():
                pat[m] = 0.5 + 0.2 * wob[m]
            strength = np.array([0.6, 0.25, 1.0, 0.8, 1.0, 0.3], dtype=np.float32)[reg] * rich
            col = col + (strength * (pat - 0.5))[:, None] * 2.0 * (self.second[reg] - self.base[reg]).astype(np.float32)
            fine = self.noise(p)
            col = col * (1.0 + 0.16 * rich * fine)[:, None]
        col = self._face(p, col)
        return np.clip(col, 0.0, 1.0).astype(np.float32)

    def _face(self, p: np.ndarray, col: np.ndarray) -> np.ndarray:
        """Paint eyes and mouth (only points near the face are looked at)."""
        s = self.s
        near = np.flatnonzero((p[:, 2] > self.mouth[2] - 0.03 * s) & (p[:, 1] > self.head_center[1] + 0.03 * s))
        if not len(near):
            return col
        q = p[near]
        c = col[near]
        for e in self.eyes:
            d = np.linalg.norm((q - e) * [1.0, 1.6, 1.6], axis=1)
            w = np.clip((0.013 * s - d) / (0.004 * s), 0, 1)[:, None].astype(np.float32)
            c = c * (1 - w) + w * np.array([0.12, 0.10, 0.10], dtype=np.float32)
        m = (q - self.mouth) / (np.array([0.024, 0.02, 0.007]) * s)
        w = np.clip((1.0 - np.linalg.norm(m, axis=1)) / 0.3, 0, 1)[:, None].astype(np.float32)
        c = c * (1 - w) + w * np.array([0.62, 0.22, 0.25], dtype=np.float32)
        col[near] = c
        return col


class StudioTexture:
    """Albedo of the studio (floor tiles, panelled wall with posters) at studio-frame points."""

    def __init__(self, seed: int):
        rng = np.random.default_rng([int(seed), 202])
        self.floor_a = rng.uniform(0.35, 0.65, 3)
        self.floor_b = np.clip(self.floor_a * rng.uniform(0.6, 0.85) + rng.uniform(-0.05, 0.05, 3), 0, 1)
        self.tile = rng.uniform(0.45, 0.65)
        self.panels = rng.uniform(0.2, 0.85, (40, 3))
        n = 28
        self.posters = np.stack(
            [
                rng.uniform(-np.pi, np.pi, n),
                rng.uniform(0.12, 0.35, n),
                rng.uniform(0.6, 2.6, n),
                rng.uniform(0.3, 0.9, n),
            ],
            axis=1,
        )
        self.poster_col = rng.uniform(0.05, 0.95, (n, 3))
        self.noise = SineNoise(rng, smallest=0.02, largest=1.5, waves=20)

    def floor(self, p: np.ndarray) -> np.ndarray:
        x, y = p[:, 0], p[:, 1]
        t = self.tile
        chk = (np.floor(x / t) + np.floor(y / t)) % 2
        col = np.where(chk[:, None] > 0, self.floor_a, self.floor_b)
        gx = np.abs(x / t - np.round(x / t)) * t
        gy = np.abs(y / t - np.round(y / t)) * t
        grout = (np.minimum(gx, gy) < 0.006)[:, None]
        col = np.where(grout, 0.25, col)
        return np.clip(col * (1 + 0.18 * self.noise(p))[:, None], 0, 1)

    def wall(self, p: np.ndarray, radius: float) -> np.ndarray:
        theta = np.arctan2(p[:, 1], p[:, 0])
        k = np.floor((theta + np.pi) / (2 * np.pi) * len(self.panels)).astype(int) % len(self.panels)
        col = self.panels[k].copy()
        z = p[:, 2]
        for (th, w, zc, h), c in zip(self.posters, self.poster_col):
            dth = np.angle(np.exp(1j * (theta - th))) * radius
            m = (np.abs(dth) < w * radius / 4) & (np.abs(z - zc) < h / 2)
            if m.any():
                stripe = 0.75 + 0.25 * np.sign(np.sin(dth[m] * 40 + z[m] * 25))
                col[m] = c * stripe[:, None]
        return np.clip(col * (1 + 0.22 * self.noise(p))[:, None], 0, 1)
