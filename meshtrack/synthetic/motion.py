"""Procedural motions of the synthetic subject: walk, kick, turn.

A motion is a function of time: :func:`pose` returns, for times ``t (N,)`` in
seconds, the local joint rotations ``(N, J, 3, 3)`` and the root (pelvis)
displacement ``(N, 3)`` in the body frame of :mod:`.body` (x right, y forward,
z up). Every motion starts in the rest pose (the scan pose) with zero velocity
and blends into its movement with a C2 ramp (``blend`` seconds), so frame 0 is
the rest pose exactly and nothing jerks. Poses are analytic in t, so the cloth
simulation can sample them between frames.

- walk: a gait cycle (hip, knee, ankle flexion, pelvis bob, sway and rotation,
  counter-rotating chest, arm swing with elbow flexion) along a circle of
  ``radius`` at ``speed``; with the defaults the path stays within about
  1.5 m x 1.5 m however long the sequence.
- kick: soccer kicks, alternating legs: weight shift, back-swing, kick,
  follow-through, recovery, with arms raised for balance and trunk lean.
- turn: a turn on the spot at ``rate`` degrees per second, stepping.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from .body import J, JOINT_NAMES

MOTIONS = ("walk", "kick", "turn")

DEFAULTS = {
    "blend": 0.5,
    "walk": {"speed": 0.7, "radius": 0.6, "step_length": 0.55, "arm_swing": 22.0, "arm_angle": None},
    "kick": {"period": 2.2, "first": "right", "arm_angle": None},
    "turn": {"rate": 90.0, "direction": "left", "step_rate": 1.6, "arm_angle": None},
}
# arm angle from the vertical (degrees) when not given: wider in a skirt, so the hands clear it
ARM_ANGLE = {"walk": (12.0, 22.0), "kick": (30.0, 32.0), "turn": (20.0, 27.0)}


# --------------------------------------------------------------------------- rotations
def _rot(axis: int, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angle`` (N,) radians about coordinate axis 0, 1 or 2."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rx(a):
    return _rot(0, a)


def ry(a):
    return _rot(1, a)


def rz(a):
    return _rot(2, a)


def axis_angle(axis, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about a unit ``axis`` (3,) by ``angle`` (N,) (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    a = np.asarray(angle, dtype=np.float64)[..., None, None]
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * (K @ K)


def ramp(t: np.ndarray, T: float) -> np.ndarray:
    """C2 ramp from 0 (t <= 0) to 1 (t >= T): 6x^5 - 15x^4 + 10x^3."""
    if T <= 0:
        return np.ones_like(np.asarray(t, dtype=np.float64))
    x = np.clip(np.asarray(t, dtype=np.float64) / T, 0.0, 1.0)
    return x * x * x * (x * (6 * x - 15) + 10)


def ramp_integral(t: np.ndarray, T: float) -> np.ndarray:
    """The integral of :func:`ramp` from 0 to t (seconds of "full motion")."""
    t = np.maximum(np.asarray(t, dtype=np.float64), 0.0)
    if T <= 0:
        return t
    x = np.clip(t / T, 0.0, 1.0)
    inside = T * x ** 4 * (x * x - 3 * x + 2.5)
    return np.where(t <= T, inside, 0.5 * T + (t - T))


class _Pose:
    """Accumulates joint angles (radians) for N times, then builds rotations."""

    def __init__(self, n: int, shape):
        self.n = n
        self.shape = shape
        self.flex = {}   # about x (forward for hanging limbs)
        self.abd = {}    # about y
        self.yaw = {}    # about z
        self.roll = {}   # about the limb's own direction (unused for most)
        self.root = np.zeros((n, 3))

    def add(self, table: dict, joint: str, value):
        table[joint] = table.get(joint, 0.0) + np.broadcast_to(np.asarray(value, dtype=np.float64), (self.n,))

    def rotations(self, weight: np.ndarray) -> np.ndarray:
        """Local rotations (N, J, 3, 3) of the angles scaled by ``weight`` (N,)."""
        R = np.broadcast_to(np.eye(3), (self.n, len(JOINT_NAMES), 3, 3)).copy()
        zero = np.zeros(self.n)
        for name in JOINT_NAMES:
            j = J[name]
            fl = self.flex.get(name, zero) * weight
            ab = self.abd.get(name, zero) * weight
            yw = self.yaw.get(name, zero) * weight
            if name.endswith("_elbow"):
                side = name[0]
                d = self.shape.landmarks[f"{side}_arm_dir"]
                R[:, j] = axis_angle(np.cross(d, [0.0, 1.0, 0.0]), fl)
                continue
            R[:, j] = rz(yw) @ rx(fl) @ ry(ab)
        return R


def _side_sign(side: str) -> float:
    return -1.0 if side == "l" else 1.0


def _arm_down(p: _Pose, side: str, target_deg: float, rest_deg: float) -> None:
    """Lower (or raise) an arm from its rest angle to ``target_deg`` from the vertical."""
    p.add(p.abd, f"{side}_shoulder", _side_sign(side) * np.deg2rad(rest_deg - target_deg))


# --------------------------------------------------------------------------- motions
def _walk(t: np.ndarray, prm: dict, shape, blend: float):
    n = len(t)
    p = _Pose(n, shape)
    v, R, step = prm["speed"], prm["radius"], prm["step_length"]
    s = v * ramp_integral(t, blend)                         # distance walked
    phi = 2 * np.pi * s / (2 * step)                         # gait phase (left leg)
    deg = np.deg2rad
    for side, ph in (("l", phi), ("r", phi + np.pi)):
        sgn = _side_sign(side)
        p.add(p.flex, f"{side}_hip", deg(4.0) + deg(18.0) * np.sin(ph))
        swing = np.maximum(0.0, np.cos(ph + 0.25)) ** 1.5
        p.add(p.flex, f"{side}_knee", -(deg(6.0) + deg(46.0) * swing))
        p.add(p.flex, f"{side}_ankle", deg(8.0) * np.cos(ph) - deg(2.0))
        p.add(p.abd, f"{side}_hip", sgn * deg(1.5) * np.cos(ph))
        # arms: lowered from the scan pose, swinging against the legs
        _arm_down(p, side, prm["arm_angle"], shape.arm_angle)
        arm = -np.sin(ph)  # left arm forward when the right leg is
        p.add(p.flex, f"{side}_shoulder", deg(prm["arm_swing"]) * arm + deg(3.0))
        p.add(p.flex, f"{side}_elbow", deg(18.0) + deg(12.0) * np.maximum(arm, 0.0))
    heading = s / R if R > 0 else np.zeros(n)
    p.add(p.yaw, "pelvis", heading - deg(5.0) * np.sin(phi))
    p.add(p.flex, "pelvis", np.full(n, deg(2.0)))
    p.add(p.yaw, "spine2", deg(7.0) * np.sin(phi))
    p.add(p.yaw, "neck", -deg(2.0) * np.sin(phi))
    w = ramp(t, blend)
    local = p.rotations(w)
    # the path: a circle of radius R turning left, starting at the origin heading +y
    if R > 0:
        pos = np.stack([-R + R * np.cos(heading), R * np.sin(heading), np.zeros(n)], axis=1)
    else:
        pos = np.stack([np.zeros(n), s, np.zeros(n)], axis=1)
    bob = -0.022 * np.sin(phi) ** 2
    sway = 0.018 * np.cos(phi)
    lateral = np.stack([np.cos(heading), np.sin(heading), np.zeros(n)], axis=1)  # body x after the yaw
    root = pos + (sway * w)[:, None] * lateral
    root[:, 2] += bob * w
    return local, root


def _kick_keys(first: str):
    """Keyframes (time in cycles, {angle name: degrees}) of two kicks, first leg then the other."""
    def kick(leg):
        o = "l" if leg == "r" else "r"
        sgn = _side_sign(o)  # shift the weight towards the stance leg
        ks = _side_sign(leg)  # positive yaw turns the right hip forward
        base = {}
        return [
            (0.00, dict(base)),
            (0.10, {"root_x": 0.05 * sgn, "pelvis_roll": 3.0 * sgn, f"{o}_knee": -8.0}),
            (0.20, {"root_x": 0.07 * sgn, f"{leg}_hip": -28.0, f"{leg}_knee": -95.0, f"{o}_knee": -12.0,
                    "spine1": 6.0, f"{o}_arm_abd": 35.0, f"{leg}_arm_abd": 25.0, f"{o}_arm_flex": 25.0,
                    f"{leg}_arm_flex": -20.0, "pelvis_yaw": -10.0 * ks}),
            (0.28, {"root_x": 0.07 * sgn, "root_y": 0.03, f"{leg}_hip": 52.0, f"{leg}_knee": -20.0,
                    f"{o}_knee": -15.0, "spine1": -8.0, f"{o}_arm_abd": 40.0, f"{leg}_arm_abd": 30.0,
                    f"{o}_arm_flex": -15.0, f"{leg}_arm_flex": 25.0, f"{leg}_ankle": -25.0,
                    "pelvis_yaw": 14.0 * ks}),
            (0.36, {"root_x": 0.06 * sgn, "root_y": 0.05, f"{leg}_hip": 60.0, f"{leg}_knee": -8.0,
                    f"{o}_knee": -10.0, "spine1": -10.0, f"{o}_arm_abd": 30.0, f"{leg}_arm_abd": 25.0,
                    f"{o}_arm_flex": -20.0, f"{leg}_arm_flex": 20.0, f"{leg}_ankle": -20.0}),
            (0.46, {"root_x": 0.03 * sgn, "root_y": 0.05, f"{leg}_hip": 22.0, f"{leg}_knee": -55.0,
                    "spine1": -2.0, f"{o}_arm_abd": 12.0, f"{leg}_arm_abd": 10.0}),
        ]

    other = "l" if first == "r" else "r"
    keys = []
    for k, leg in enumerate((first, other)):
        for u, d in kick(leg):
            keys.append((0.5 * k + u, d))
    keys.append((1.0, {}))
    return keys


def _kick(t: np.ndarray, prm: dict, shape, blend: float):
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    period = 2 * prm["period"]  # a cycle = two kicks
    first = "r" if prm["first"] == "right" else "l"
    keys = _kick_keys(first)
    names = sorted({k for _, d in keys for k in d})
    u = np.array([k for k, _ in keys])
    # the kicks start after the blend into the ready stance
    tc = np.mod(np.maximum(t - 0.6 * blend, 0.0) / period, 1.0)
    val = {}
    for name in names:
        y = np.array([d.get(name, 0.0) for _, d in keys])
        val[name] = CubicSpline(u, y, bc_type="periodic")(tc)
    g = lambda k: val.get(k, np.zeros(n))  # noqa: E731
    for side in ("l", "r"):
        sgn = _side_sign(side)
        _arm_down(p, side, prm["arm_angle"], shape.arm_angle)
        p.add(p.abd, f"{side}_shoulder", -sgn * deg(g(f"{side}_arm_abd")))  # raise
        p.add(p.flex, f"{side}_shoulder", deg(g(f"{side}_arm_flex")))
        p.add(p.flex, f"{side}_elbow", deg(25.0) + 0 * t)
        p.add(p.flex, f"{side}_hip", deg(g(f"{side}_hip")))
        p.add(p.flex, f"{side}_knee", deg(g(f"{side}_knee")))
        p.add(p.flex, f"{side}_ankle", deg(g(f"{side}_ankle")))
    p.add(p.flex, "spine1", deg(g("spine1")))
    p.add(p.yaw, "pelvis", deg(g("pelvis_yaw")))
    p.add(p.abd, "pelvis", deg(g("pelvis_roll")))
    w = ramp(t, blend)
    local = p.rotations(w)
    root = np.stack([g("root_x"), g("root_y"), -0.01 * np.abs(g("root_x")) / 0.07], axis=1) * w[:, None]
    return local, root


def _turn(t: np.ndarray, prm: dict, shape, blend: float):
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    sign = 1.0 if prm["direction"] == "left" else -1.0
    yaw = sign * deg(prm["rate"]) * ramp_integral(t, blend)
    ph = 2 * np.pi * prm["step_rate"] * ramp_integral(t, blend) / 2
    for side, phase in (("l", ph), ("r", ph + np.pi)):
        lift = np.maximum(0.0, np.sin(phase)) ** 2
        p.add(p.flex, f"{side}_hip", deg(18.0) * lift)
        p.add(p.flex, f"{side}_knee", -deg(38.0) * lift - deg(4.0))
        p.add(p.flex, f"{side}_ankle", deg(8.0) * lift)
        _arm_down(p, side, prm["arm_angle"], shape.arm_angle)
        p.add(p.flex, f"{side}_elbow", deg(20.0) + 0 * t)
        p.add(p.flex, f"{side}_shoulder", deg(6.0) * np.sin(phase + np.pi))
    p.add(p.yaw, "pelvis", yaw)
    p.add(p.yaw, "neck", sign * deg(8.0) + 0 * t)   # looking into the turn
    p.add(p.yaw, "spine2", sign * deg(4.0) + 0 * t)
    w = ramp(t, blend)
    local = p.rotations(w)
    root = np.zeros((n, 3))
    root[:, 0] = 0.012 * np.sin(ph) * w
    root[:, 2] = -0.01 * np.abs(np.sin(ph)) * w
    return local, root


def motion_params(params: dict | None) -> dict:
    """The motion settings with defaults filled in (``blend``, ``walk``, ``kick``, ``turn``)."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DEFAULTS.items()}
    for k, v in (params or {}).items():
        if isinstance(v, dict) and k in out:
            out[k].update(v)
        elif k in out:
            out[k] = v
    return out


def pose(motion: str, t: np.ndarray, shape, params: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations (N, J, 3, 3) and root displacement (N, 3) of ``motion`` at times ``t (N,)``."""
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
    prm = motion_params(params)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    fn = {"walk": _walk, "kick": _kick, "turn": _turn}[motion]
    mp = dict(prm[motion])
    if mp.get("arm_angle") is None:
        mp["arm_angle"] = ARM_ANGLE[motion][1 if shape.clothing == "skirt" else 0]
    return fn(t, mp, shape, float(prm["blend"]))
