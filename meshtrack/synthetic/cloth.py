"""Secondary motion of the skirt: damped springs driven by the pelvis and the legs.

The skirt is part of the body mesh and skinned to the pelvis (body.py); on top of
that binding it lags and swings. Around the hem sit ``sectors`` particles, each
pulled by a damped spring towards a target: its point on the pelvis-bound hem,
dragged along by the thigh on its side (``leg_drag``) and pushed outwards when
the body spins (``flare``). Air drag makes the particles trail behind the
moving body. Integrated in the (inertial) body frame with small substeps, so
the result does not depend on the frame rate.

A skirt vertex moves by its sector particles' offset from the pelvis-bound hem,
interpolated around the skirt by angle and scaled by ``s ** exponent`` (s = 0
where the skirt leaves the hips, 1 at the hem), so the amplitude grows towards
the hem; the underside near the legs fades to the legs' own skinning. Swinging
out lifts the hem like a pendulum. Finally no skirt vertex may come closer to a
thigh or shin than the leg's radius plus ``margin`` (or its own rest distance):
the legs push the skirt instead of passing through it.

Everything is zero at t = 0 (the motions start at rest with zero velocity), so
frame 0 is the rest pose exactly.
"""

from __future__ import annotations

import numpy as np

from meshtrack.defaults import with_defaults

from .body import LEG_SEGMENTS, J, Template, leg_clearance, linear_blend, segment_distance, smoothstep

DEFAULTS = {
    "frequency": 1.3,  # Hz, natural frequency of the hem springs
    "damping": 0.15,  # damping ratio of the spring (relative to the target's motion)
    "drag": 5.0,  # 1/s, air drag (world frame): trailing lag ~ drag * speed / (2 pi f)^2
    "leg_drag": 0.45,  # how much of a thigh's swing the hem beside it follows
    "flare": 0.03,  # m per (rad/s)^2 of spin: outward push of the hem while turning
    "exponent": 1.6,  # amplitude ~ s ** exponent from the hips (s = 0) to the hem (s = 1)
    "sectors": 12,  # particles around the hem
    "max_offset": 0.15,  # m, clamp of a particle's offset
    "margin": 0.012,  # m, clearance kept between the skirt and the legs
    "substep": 0.002,  # s, integration step
}


class SkirtModel:
    """Per-vertex fields of the skirt and the hem particles' rest layout."""

    def __init__(self, tpl: Template, params: dict):
        g = tpl.shape.skirt_geometry
        if g is None:
            raise ValueError("the template has no skirt")
        self.tpl = tpl
        self.p = params
        s = tpl.shape.height / 1.68
        self.scale = s
        V = tpl.vertices
        c = np.asarray(g["center_top"])
        self.center = c
        z_attach = tpl.skeleton.rest[J["l_hip"], 2] + 0.03 * s  # where the skirt leaves the hips
        z_hem = g["z_bottom"]
        self.length = z_attach - z_hem
        hem = np.clip((z_attach - V[:, 2]) / self.length, 0.0, 1.0)
        # underside: fade towards the legs, which carry it with their own skinning
        rest_clear, _ = leg_clearance(tpl.shape, V)
        fade = smoothstep(rest_clear / (0.08 * s))
        self.amplitude = tpl.skirt * fade * hem ** params["exponent"]
        self.theta = np.arctan2(V[:, 1] - c[1], V[:, 0] - c[0])
        n = int(params["sectors"])
        self.sector_theta = 2 * np.pi * np.arange(n) / n
        ra, rb = g["bottom_radii"]
        self.hem_points = np.stack(
            [c[0] + ra * np.cos(self.sector_theta), c[1] + rb * np.sin(self.sector_theta), np.full(n, z_hem)], axis=1
        )
        kappa = 2.0 * (n / (2 * np.pi)) ** 2  # kernel width about 0.7 sector spacings
        k = np.exp(kappa * (np.cos(self.theta[:, None] - self.sector_theta[None, :]) - 1.0))
        self.interp = k / k.sum(axis=1, keepdims=True)  # (V, n)
        # which leg drags which sector: 1 beside the leg, 0.5 in front and behind, 0 on the far side
        leg_theta = {"l": np.pi, "r": 0.0}
        self.leg_weight = {side: 0.5 + 0.5 * np.cos(self.sector_theta - th) for side, th in leg_theta.items()}
        self.active = np.flatnonzero(self.amplitude > 1e-4)
        # clearance per active vertex and leg segment: the leg radius plus margin, never more than at rest
        self.segments = []
        Va = V[self.active]
        for side in ("l", "r"):
            for up, lo, r1, r2 in LEG_SEGMENTS:
                ja, jb = J[f"{side}_{up}"], J[f"{side}_{lo}"]
                a, b = tpl.skeleton.rest[ja], tpl.skeleton.rest[jb]
                d, u, _ = segment_distance(Va, a[None], b[None])
                clear = np.minimum((r1 + u * (r2 - r1)) * s + params["margin"], d)
                self.segments.append((ja, jb, r1 * s, r2 * s, clear))

    # ------------------------------------------------------------------ dynamics
    def particles(self, times: np.ndarray, joints_at) -> np.ndarray:
        """Offsets (N, sectors, 3) of the hem particles from the pelvis-bound hem at ``times``.

        ``joints_at(t (M,))`` returns global joint transforms (M, J, 4, 4).
        """
        p = self.p
        times = np.asarray(times, dtype=np.float64)
        t_end = float(np.max(times))
        if t_end <= 0:
            return np.zeros((len(times), len(self.hem_points), 3))
        nsub = max(1, int(np.ceil(t_end / p["substep"])))
        ts = np.linspace(0.0, t_end, nsub + 1)
        dt = ts[1] - ts[0] if nsub else 1.0
        G = joints_at(ts)
        M = self.tpl.skeleton.skinning_matrices(G)  # (S, J, 3, 4)
        Mp = M[:, J["pelvis"]]
        X = np.einsum("sab,nb->sna", Mp[..., :3], self.hem_points) + Mp[:, None, :, 3]
        T = X.copy()
        rest = self.tpl.skeleton.rest
        for side in ("l", "r"):
            knee = G[:, J[f"{side}_knee"], :3, 3]
            rigid_knee = Mp[..., :3] @ rest[J[f"{side}_knee"]] + Mp[..., 3]
            T += p["leg_drag"] * self.leg_weight[side][None, :, None] * (knee - rigid_knee)[:, None, :]
        if p["flare"]:
            fwd = G[:, J["pelvis"], :3, 1]
            heading = np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0]))
            rate = np.gradient(heading, dt) if nsub > 1 else np.zeros_like(heading)
            dirs = np.stack(
                [np.cos(self.sector_theta), np.sin(self.sector_theta), np.zeros_like(self.sector_theta)], axis=1
            )
            radial = np.einsum("sab,nb->sna", Mp[..., :3], dirs)
            radial[..., 2] = 0.0
            radial /= np.maximum(np.linalg.norm(radial, axis=-1, keepdims=True), 1e-9)
            T += np.minimum(p["flare"] * rate**2, p["max_offset"])[:, None, None] * radial
        w = 2 * np.pi * p["frequency"]
        k, c, drag = w * w, 2 * p["damping"] * w, p["drag"]
        Tdot = np.gradient(T, dt, axis=0) if nsub > 1 else np.zeros_like(T)
        P = T[0].copy()
        Pdot = np.zeros_like(P)
        out = np.empty_like(T)
        out[0] = P
        for i in range(1, nsub + 1):  # semi-implicit Euler
            acc = k * (T[i] - P) - c * (Pdot - Tdot[i]) - drag * Pdot
            Pdot = Pdot + dt * acc
            P = P + dt * Pdot
            off = P - T[i]
            n = np.linalg.norm(off, axis=1, keepdims=True)
            lim = p["max_offset"]
            if (n > lim).any():
                P = T[i] + off * np.minimum(1.0, lim / np.maximum(n, 1e-12))
            out[i] = P
        d = out - X
        # pendulum: swinging out lifts the hem
        horiz = np.linalg.norm(d[..., :2], axis=-1)
        d[..., 2] += horiz**2 / (2 * self.length)
        idx = np.clip(np.searchsorted(ts, times - 1e-9), 0, nsub)
        # interpolate linearly between substeps to the requested times
        i0 = np.clip(idx - 1, 0, nsub)
        f = np.where(idx > i0, (times - ts[i0]) / np.maximum(ts[idx] - ts[i0], 1e-12), 0.0)
        res = d[i0] * (1 - f)[:, None, None] + d[idx] * f[:, None, None]
        res[np.asarray(times) <= 0] = 0.0
        return res

    def displace(self, posed: np.ndarray, offsets: np.ndarray, G: np.ndarray) -> np.ndarray:
        """Skirt vertices of LBS-posed ``posed (N, V, 3)`` moved by the particles and kept off the legs."""
        out = posed.copy()
        a = self.active
        amp = self.amplitude[a]
        disp = np.einsum("vs,nsk->nvk", self.interp[a], offsets) * amp[None, :, None]
        pts = posed[:, a] + disp
        for ja, jb, _, _, clear in self.segments:
            A = G[:, ja, :3, 3][:, None, :]
            B = G[:, jb, :3, 3][:, None, :]
            d, _, foot = segment_distance(pts, A, B)
            push = np.maximum(clear[None, :] - d, 0.0)
            if push.any():
                dirn = (pts - foot) / np.maximum(d, 1e-9)[..., None]
                pts = pts + (push * np.minimum(1.0, amp / 0.3)[None, :])[..., None] * dirn
        out[:, a] = pts
        return out


def skirt_vertices(
    tpl: Template, times: np.ndarray, joints_at, params: dict | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Posed vertices (N, V, 3) with the skirt's secondary motion, and the rigid LBS ones."""
    prm = with_defaults(DEFAULTS, params)
    G = joints_at(times)
    M = tpl.skeleton.skinning_matrices(G)
    rigid = linear_blend(tpl.vertices, tpl.weights, M)
    if not tpl.has_skirt:
        return rigid, rigid
    model = SkirtModel(tpl, prm)
    off = model.particles(np.asarray(times, dtype=np.float64), joints_at)
    return model.displace(rigid, off, G), rigid
