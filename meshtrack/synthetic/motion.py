"""Procedural motions of the synthetic subject: walk, kick, turn, run, jump, wave, reach, crouch.

A motion is a function of time: :func:`pose` returns, for times ``t (N,)`` in
seconds, the local joint rotations ``(N, J, 3, 3)`` and the root (pelvis)
displacement ``(N, 3)`` in the body frame of :mod:`.body` (x right, y forward,
z up). By default every motion starts in the rest pose (the scan pose) with
zero velocity and blends into its movement with a C2 ramp (``blend`` seconds),
so frame 0 is the rest pose exactly and nothing jerks. ``blend: 0`` starts the
motion abruptly: t = 0 is then the motion's own pose, already at full speed
(the scan is frame 0 whatever it is, see generate.Sequence). ``blend_scope:
arms`` ramps only the arm joints (shoulders, elbows, wrists) over ``blend``
seconds: the body moves at full speed from t = 0 (root path, gait phase, legs,
trunk unramped) while the arms lower from the scan's A pose. Poses are
analytic in t, so the cloth simulation can sample them between frames.

- walk: a gait cycle (hip, knee, ankle flexion, pelvis bob, sway and rotation,
  counter-rotating chest, arm swing with elbow flexion) along a circle of
  ``radius`` at ``speed``; with the defaults the path stays within about
  1.5 m x 1.5 m however long the sequence.
- kick: soccer kicks, alternating legs: weight shift, back-swing, kick,
  follow-through, recovery, with arms raised for balance and trunk lean.
- turn: a turn on the spot at ``rate`` degrees per second, stepping.
- run: a run at ``speed`` (3 m/s) along a straight line with a flight phase
  (each foot on the floor ``duty`` of the stride), forward lean, strong arm
  swing with bent elbows. The feet are planted by leg IK (below).
- jump: jumps on the spot, repeated every ``period``: crouch, push-off,
  a ballistic flight of ``height`` with the whole body off the floor, landing
  that absorbs, recovery; the arms swing back, then up.
- wave: one or both arms waving overhead, sideways, at ``rate`` Hz, the
  elbow bending.
- reach: both arms reaching overhead, to the sides, one up and the other out,
  at ``rate`` cycles per second.
- crouch: squats down and up at ``rate`` per second, the pelvis ``depth``
  down and ``hips_back`` back, knees to about 100 degrees, trunk forward.

Planted gait (run, and walk with ``gait: planted``): the ankles follow
targets in the path frame: fixed on the floor in stance (the foot flat, or
rolled on its heel / toe where the leg cannot reach), a smooth arc in swing;
hip and knee flexion come from two-link IK in the sagittal plane, the ankle
keeps the foot's pitch. So the soles stay on z = 0 in stance without sliding
(on a circle the path is treated as locally straight: the feet slide by the
curvature only). The default walk (``gait: sine``) keeps today's sinusoidal
joint angles: its stance foot slides a few cm per step.

Step length grows with speed as in a real gait when ``step_length`` is null:
walk 0.55 m * (speed / 0.7) ** 0.42 (0.55 m at 0.7 m/s, 0.78 m at 1.6 m/s:
cadence 1.3 to 2.1 steps per second), run 1.07 m * (speed / 3) ** 0.6, both
scaled by the height / 1.68.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from .body import JOINT_NAMES, J

MOTIONS = ("walk", "kick", "turn", "run", "jump", "wave", "reach", "crouch")
BLEND_SCOPES = ("all", "arms")

DEFAULTS = {
    "blend": 0.5,
    "blend_scope": "all",
    "walk": {
        "speed": 0.7,
        "radius": 0.6,
        "step_length": 0.55,
        "arm_swing": 22.0,
        "arm_angle": None,
        "gait": "sine",
        "centered": False,
        "heading": None,
    },
    "kick": {"period": 2.2, "first": "right", "arm_angle": None},
    "turn": {"rate": 90.0, "direction": "left", "step_rate": 1.6, "arm_angle": None},
    "run": {
        "speed": 3.0,
        "step_length": None,
        "duty": 0.32,
        "lift": 0.3,
        "lean": 10.0,
        "arm_swing": 45.0,
        "elbow": 90.0,
        "arm_angle": None,
        "heading": None,
    },
    "jump": {"period": 1.4, "height": 0.25, "crouch": 0.18, "tuck": 0.1, "arm_swing": 1.0, "arm_angle": None},
    "wave": {"rate": 2.0, "arms": "both", "raise": 135.0, "amplitude": 25.0, "elbow": 50.0, "arm_angle": None},
    "reach": {"rate": 0.45, "amplitude": 1.0, "arm_angle": None},
    "crouch": {"rate": 0.6, "depth": 0.32, "hips_back": 0.14, "lean": 35.0, "arm_angle": None},
}
# arm angle from the vertical (degrees) when not given: wider in a skirt, so the hands clear it
ARM_ANGLE = {
    "walk": (12.0, 22.0),
    "kick": (30.0, 32.0),
    "turn": (20.0, 27.0),
    "run": (14.0, 24.0),
    "jump": (15.0, 25.0),
    "wave": (12.0, 22.0),
    "reach": (12.0, 22.0),
    "crouch": (15.0, 25.0),
}
ARM_JOINTS = ("l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist")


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
    inside = T * x**4 * (x * x - 3 * x + 2.5)
    return np.where(t <= T, inside, 0.5 * T + (t - T))


class _Pose:
    """Accumulates joint angles (radians) for N times, then builds rotations."""

    def __init__(self, n: int, shape):
        self.n = n
        self.shape = shape
        self.flex = {}  # about x (forward for hanging limbs)
        self.abd = {}  # about y
        self.yaw = {}  # about z
        self.roll = {}  # about the limb's own direction (unused for most)
        self.root = np.zeros((n, 3))

    def add(self, table: dict, joint: str, value):
        table[joint] = table.get(joint, 0.0) + np.broadcast_to(np.asarray(value, dtype=np.float64), (self.n,))

    def rotations(self, weight: np.ndarray, arm_weight: np.ndarray | None = None) -> np.ndarray:
        """Local rotations (N, J, 3, 3) of the angles scaled by ``weight`` (N,), those of
        the arm joints by ``arm_weight`` (default ``weight``)."""
        R = np.broadcast_to(np.eye(3), (self.n, len(JOINT_NAMES), 3, 3)).copy()
        zero = np.zeros(self.n)
        body_weight = weight
        for name in JOINT_NAMES:
            j = J[name]
            weight = arm_weight if (arm_weight is not None and name in ARM_JOINTS) else body_weight
            fl = self.flex.get(name, zero) * weight
            ab = self.abd.get(name, zero) * weight
            yw = self.yaw.get(name, zero) * weight
            if name.endswith("_elbow"):
                side = name[0]
                d = self.shape.landmarks[f"{side}_arm_dir"]
                R[:, j] = axis_angle(np.cross(d, [0.0, 1.0, 0.0]), fl)
                continue
            R[:, j] = rz(yw) @ rx(fl) @ ry(ab)
            if name in self.roll and name.endswith("_shoulder"):
                # a twist about the rest arm direction, applied first (it turns the elbow's hinge)
                d = self.shape.landmarks[f"{name[0]}_arm_dir"]
                R[:, j] = R[:, j] @ axis_angle(d, self.roll[name] * weight)
        return R


def _side_sign(side: str) -> float:
    return -1.0 if side == "l" else 1.0


def _arm_down(p: _Pose, side: str, target_deg: float, rest_deg: float) -> None:
    """Lower (or raise) an arm from its rest angle to ``target_deg`` from the vertical."""
    p.add(p.abd, f"{side}_shoulder", _side_sign(side) * np.deg2rad(rest_deg - target_deg))


# --------------------------------------------------------------------------- motions
def _walk(t: np.ndarray, prm: dict, shape, blend: float, bb: float):
    if prm["gait"] == "planted":
        return _locomotion(t, prm, shape, blend, bb, run=False)
    n = len(t)
    p = _Pose(n, shape)
    v, R, step = prm["speed"], prm["radius"], prm["step_length"]
    hip_amp = 18.0
    if step is None:  # a new setting: the hip swing grows with the step
        step = step_length(prm, shape, run=False)
        hip_amp = 18.0 * step / (0.55 * shape.height / 1.68)
    s = v * ramp_integral(t, bb)  # distance walked
    phi = 2 * np.pi * s / (2 * step)  # gait phase (left leg)
    deg = np.deg2rad
    for side, ph in (("l", phi), ("r", phi + np.pi)):
        sgn = _side_sign(side)
        p.add(p.flex, f"{side}_hip", deg(4.0) + deg(hip_amp) * np.sin(ph))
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
    w = ramp(t, bb)
    local = p.rotations(w, ramp(t, blend))
    bob = -0.022 * np.sin(phi) ** 2
    sway = 0.018 * np.cos(phi)
    return local, _path_root(s, R, heading, sway * w, bob * w)


def _path_root(s: np.ndarray, R: float, heading: np.ndarray, sway: np.ndarray, bob: np.ndarray) -> np.ndarray:
    """The pelvis (N, 3) at distance ``s`` along the path, ``sway`` to the side and ``bob`` up:
    a circle of radius R turning left, starting at the origin heading +y (R = 0: straight along +y)."""
    n = len(s)
    if R > 0:
        pos = np.stack([-R + R * np.cos(heading), R * np.sin(heading), np.zeros(n)], axis=1)
    else:
        pos = np.stack([np.zeros(n), s, np.zeros(n)], axis=1)
    lateral = np.stack([np.cos(heading), np.sin(heading), np.zeros(n)], axis=1)  # body x after the yaw
    root = pos + sway[:, None] * lateral
    root[:, 2] += bob
    return root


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
            (
                0.20,
                {
                    "root_x": 0.07 * sgn,
                    f"{leg}_hip": -28.0,
                    f"{leg}_knee": -95.0,
                    f"{o}_knee": -12.0,
                    "spine1": 6.0,
                    f"{o}_arm_abd": 35.0,
                    f"{leg}_arm_abd": 25.0,
                    f"{o}_arm_flex": 25.0,
                    f"{leg}_arm_flex": -20.0,
                    "pelvis_yaw": -10.0 * ks,
                },
            ),
            (
                0.28,
                {
                    "root_x": 0.07 * sgn,
                    "root_y": 0.03,
                    f"{leg}_hip": 52.0,
                    f"{leg}_knee": -20.0,
                    f"{o}_knee": -15.0,
                    "spine1": -8.0,
                    f"{o}_arm_abd": 40.0,
                    f"{leg}_arm_abd": 30.0,
                    f"{o}_arm_flex": -15.0,
                    f"{leg}_arm_flex": 25.0,
                    f"{leg}_ankle": -25.0,
                    "pelvis_yaw": 14.0 * ks,
                },
            ),
            (
                0.36,
                {
                    "root_x": 0.06 * sgn,
                    "root_y": 0.05,
                    f"{leg}_hip": 60.0,
                    f"{leg}_knee": -8.0,
                    f"{o}_knee": -10.0,
                    "spine1": -10.0,
                    f"{o}_arm_abd": 30.0,
                    f"{leg}_arm_abd": 25.0,
                    f"{o}_arm_flex": -20.0,
                    f"{leg}_arm_flex": 20.0,
                    f"{leg}_ankle": -20.0,
                },
            ),
            (
                0.46,
                {
                    "root_x": 0.03 * sgn,
                    "root_y": 0.05,
                    f"{leg}_hip": 22.0,
                    f"{leg}_knee": -55.0,
                    "spine1": -2.0,
                    f"{o}_arm_abd": 12.0,
                    f"{leg}_arm_abd": 10.0,
                },
            ),
        ]

    other = "l" if first == "r" else "r"
    keys = []
    for k, leg in enumerate((first, other)):
        for u, d in kick(leg):
            keys.append((0.5 * k + u, d))
    keys.append((1.0, {}))
    return keys


def _kick(t: np.ndarray, prm: dict, shape, blend: float, bb: float):
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    period = 2 * prm["period"]  # a cycle = two kicks
    first = "r" if prm["first"] == "right" else "l"
    keys = _kick_keys(first)
    names = sorted({k for _, d in keys for k in d})
    u = np.array([k for k, _ in keys])
    # the kicks start after the blend into the ready stance
    tc = np.mod(np.maximum(t - 0.6 * bb, 0.0) / period, 1.0)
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
    w = ramp(t, bb)
    local = p.rotations(w, ramp(t, blend))
    root = np.stack([g("root_x"), g("root_y"), -0.01 * np.abs(g("root_x")) / 0.07], axis=1) * w[:, None]
    return local, root


def _turn(t: np.ndarray, prm: dict, shape, blend: float, bb: float):
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    sign = 1.0 if prm["direction"] == "left" else -1.0
    yaw = sign * deg(prm["rate"]) * ramp_integral(t, bb)
    ph = 2 * np.pi * prm["step_rate"] * ramp_integral(t, bb) / 2
    for side, phase in (("l", ph), ("r", ph + np.pi)):
        lift = np.maximum(0.0, np.sin(phase)) ** 2
        p.add(p.flex, f"{side}_hip", deg(18.0) * lift)
        p.add(p.flex, f"{side}_knee", -deg(38.0) * lift - deg(4.0))
        p.add(p.flex, f"{side}_ankle", deg(8.0) * lift)
        _arm_down(p, side, prm["arm_angle"], shape.arm_angle)
        p.add(p.flex, f"{side}_elbow", deg(20.0) + 0 * t)
        p.add(p.flex, f"{side}_shoulder", deg(6.0) * np.sin(phase + np.pi))
    p.add(p.yaw, "pelvis", yaw)
    p.add(p.yaw, "neck", sign * deg(8.0) + 0 * t)  # looking into the turn
    p.add(p.yaw, "spine2", sign * deg(4.0) + 0 * t)
    w = ramp(t, bb)
    local = p.rotations(w, ramp(t, blend))
    root = np.zeros((n, 3))
    root[:, 0] = 0.012 * np.sin(ph) * w
    root[:, 2] = -0.01 * np.abs(np.sin(ph)) * w
    return local, root


# --------------------------------------------------------------------------- planted legs
def step_length(prm: dict, shape, run: bool) -> float:
    """Step length (m): ``prm["step_length"]``, or grown with speed like a real gait (module doc)."""
    if prm.get("step_length") is not None:
        return float(prm["step_length"])
    s = shape.height / 1.68
    v = max(float(prm["speed"]), 1e-3)
    return float((1.07 * (v / 3.0) ** 0.6 if run else 0.55 * (v / 0.7) ** 0.42) * s)


# sole contact points relative to the ankle joint (y, z) at 1.68 m: heel and toe
_HEEL = np.array([-0.06, -0.075])
_TOE = np.array([0.17, -0.075])


def _leg_ik(shape, side: str, target: np.ndarray):
    """Hip and knee flexion (N,) putting the ankle at ``target (N, 2)`` = (y, z) relative to the
    hip, in the pelvis frame (the leg's sagittal plane), and the ankle position reached (N, 2):
    targets beyond the rest (nearly straight) leg are reached as far as the leg goes."""
    P = shape.joints
    hip, knee, ankle = P[J[f"{side}_hip"], 1:], P[J[f"{side}_knee"], 1:], P[J[f"{side}_ankle"], 1:]
    u1, u2 = knee - hip, ankle - knee
    l1, l2 = np.linalg.norm(u1), np.linalg.norm(u2)
    a1, a2 = np.arctan2(u1[1], u1[0]), np.arctan2(u2[1], u2[0])
    d0 = np.angle(np.exp(1j * (a2 - a1)))  # rest knee angle (slightly bent back)
    d_rest = np.linalg.norm(ankle - hip)
    dist = np.linalg.norm(target, axis=1)
    d = np.clip(dist, abs(l1 - l2) + 1e-6, d_rest)
    reached = target * (d / np.maximum(dist, 1e-12))[:, None]
    gamma = np.arccos(np.clip((d * d - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0))
    knee_flex = -gamma - d0  # the shin bends backwards
    wy = l1 * np.cos(a1) + l2 * np.cos(a2 + knee_flex)
    wz = l1 * np.sin(a1) + l2 * np.sin(a2 + knee_flex)
    hip_flex = np.angle(np.exp(1j * (np.arctan2(reached[:, 1], reached[:, 0]) - np.arctan2(wz, wy))))
    return hip_flex, knee_flex, reached


def _foot_pitch(shape, ankle_z: np.ndarray, front: np.ndarray) -> np.ndarray:
    """Foot pitch (rad, toe up positive) putting the heel (``front``) or the toe on the floor
    when the ankle is ``ankle_z`` above it; 0 while the flat foot reaches the floor."""
    s = shape.height / 1.68
    rest_z = shape.joints[J["l_ankle"], 2]
    out = np.zeros_like(ankle_z)
    for pt, sel in ((_HEEL * s, front), (_TOE * s, ~front)):
        # the contact point rotated by th about x is at z = pt_y sin th + pt_z cos th = r cos(th - beta)
        r, beta = np.hypot(*pt), np.arctan2(pt[0], pt[1])
        c = np.arccos(np.clip(-ankle_z / r, -1.0, 1.0))
        cand = np.angle(np.exp(1j * np.stack([beta + c, beta - c])))
        th = cand[np.argmin(np.abs(cand), axis=0), np.arange(len(ankle_z))]
        lifted = ankle_z > rest_z + 1e-6
        out = np.where(sel & lifted, th, out)
    return out


def _locomotion(t: np.ndarray, prm: dict, shape, blend: float, bb: float, run: bool):
    """Walk (``gait: planted``) or run with the feet planted by IK (module doc)."""
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    sc = shape.height / 1.68
    v = float(prm["speed"])
    R = float(prm.get("radius", 0.0) or 0.0)
    step = step_length(prm, shape, run)
    S = 2.0 * step  # stride
    D = float(prm["duty"]) if run else 0.62  # share of the stride a foot is on the floor
    lift = float(prm["lift"]) * sc if run else 0.11 * sc
    s = v * ramp_integral(t, bb)  # distance along the path
    u = s / S  # strides
    # pelvis height: a run bounces twice per stride, lowest in mid-stance; a walk vaults over the
    # stance leg, highest in mid-stance; both a little lower than standing (bent knees)
    if run:
        bob = -0.05 * sc - 0.035 * sc * np.cos(4 * np.pi * u)
        sway_amp = 0.01 * sc
    else:
        bob = -0.02 * sc - 0.012 * sc * (1 - np.cos(4 * np.pi * u))
        sway_amp = 0.015 * sc
    sway = -sway_amp * np.sin(2 * np.pi * u)  # towards the stance leg
    P = shape.joints
    fw_of = {}
    for side, c0 in (("l", D / 2), ("r", D / 2 + 0.5)):
        ph = u + c0  # mid-stance at frac = D/2
        k = np.floor(ph)
        fr = ph - k
        stance = fr < D
        s_mid = S * (k + D / 2 - c0)  # pelvis distance at this stance's middle
        w = np.clip((fr - D) / (1 - D), 0.0, 1.0)
        q = w * w * (3 - 2 * w)
        foot_y = np.where(stance, s_mid, s_mid + S * q)  # path coordinate of the ankle
        wl = w**0.75 if run else w  # a run kicks the heel up early
        foot_z = np.where(stance, 0.0, lift * np.sin(np.pi * wl))
        hip = P[J[f"{side}_hip"]]
        ank = P[J[f"{side}_ankle"]]
        ty = foot_y - s + (ank[1] - hip[1])
        tz = (ank[2] + foot_z) - (hip[2] + bob)
        hf, kf, reached = _leg_ik(shape, side, np.stack([ty, tz], axis=1))
        az = reached[:, 1] + hip[2] + bob  # ankle height reached
        pitch = _foot_pitch(shape, az, ty > 0)
        # in swing: from the toe-off pitch to the heel-strike pitch
        if (~stance).any():
            ends = np.array([D - 1e-9, 1e-9])  # lift-off, touch-down phases
            ue = ends - c0  # pelvis strides at those phases
            bobe = (
                (-0.05 * sc - 0.035 * sc * np.cos(4 * np.pi * ue))
                if run
                else (-0.02 * sc - 0.012 * sc * (1 - np.cos(4 * np.pi * ue)))
            )
            tye = np.array([-S * D / 2, S * D / 2]) + (ank[1] - hip[1])
            tze = ank[2] - (hip[2] + bobe)
            _, _, re = _leg_ik(shape, side, np.stack([tye, tze], axis=1))
            pe = _foot_pitch(shape, re[:, 1] + hip[2] + bobe, tye > 0)
            swing_pitch = pe[0] * (1 - q) + pe[1] * q
            if run:
                swing_pitch = swing_pitch - deg(25.0) * np.sin(np.pi * w)  # toes pointed in flight
            pitch = np.where(stance, pitch, swing_pitch)
        ab = np.arcsin(np.clip(sway / (hip[2] - ank[2]), -0.5, 0.5))  # feet stay under the sway
        p.add(p.flex, f"{side}_hip", hf)
        p.add(p.flex, f"{side}_knee", kf)
        p.add(p.flex, f"{side}_ankle", pitch - hf - kf)
        p.add(p.abd, f"{side}_hip", ab)
        fw_of[side] = fr
    # arms swing against the legs: the left arm is back when the left foot strikes (fr = 0)
    amp = deg(prm["arm_swing"])
    for side in ("l", "r"):
        fr = fw_of[side]
        arm = -np.cos(2 * np.pi * fr)
        _arm_down(p, side, prm["arm_angle"], shape.arm_angle)
        if run:
            p.add(p.flex, f"{side}_shoulder", amp * arm + deg(8.0))
            p.add(p.flex, f"{side}_elbow", deg(prm["elbow"]) + deg(15.0) * arm)
        else:
            p.add(p.flex, f"{side}_shoulder", amp * arm + deg(3.0))
            p.add(p.flex, f"{side}_elbow", deg(18.0) + deg(12.0) * np.maximum(arm, 0.0))
    twist = deg(12.0 if run else 7.0) * np.sin(2 * np.pi * fw_of["l"] - np.pi / 2)
    lean = deg(prm["lean"]) if run else deg(2.0)
    p.add(p.flex, "spine1", -0.6 * lean + 0 * t)  # forward lean of the trunk (flex < 0)
    p.add(p.flex, "spine2", -0.4 * lean + 0 * t)
    p.add(p.flex, "neck", 0.7 * lean + 0 * t)  # eyes ahead
    p.add(p.yaw, "spine2", twist)
    p.add(p.yaw, "neck", -0.3 * twist)
    heading = s / R if R > 0 else np.zeros(n)
    p.add(p.yaw, "pelvis", heading)
    w = ramp(t, bb)
    local = p.rotations(w, ramp(t, blend))
    return local, _path_root(s, R, heading, sway * w, bob * w)


def _run(t, prm, shape, blend, bb):
    return _locomotion(t, prm, shape, blend, bb, run=True)


def _feet_planted(p: _Pose, shape, root: np.ndarray, lift: np.ndarray, forward: np.ndarray | None = None):
    """Legs by IK with the ankles at their rest place raised by ``lift (N,)``, the pelvis
    displaced by ``root (N, 3)`` (unrotated); the feet flat."""
    P = shape.joints
    for side in ("l", "r"):
        hip, ank = P[J[f"{side}_hip"]], P[J[f"{side}_ankle"]]
        ty = (ank[1] - hip[1]) - root[:, 1] + (0.0 if forward is None else forward)
        tz = (ank[2] + lift) - (hip[2] + root[:, 2])
        hf, kf, _ = _leg_ik(shape, side, np.stack([ty, tz], axis=1))
        p.add(p.flex, f"{side}_hip", hf)
        p.add(p.flex, f"{side}_knee", kf)
        p.add(p.flex, f"{side}_ankle", -hf - kf)


def jump_profile(t: np.ndarray, prm: dict, shape):
    """Pelvis height offset (N,) of the jump (m; 0 = standing) and the flight (N,) bool."""
    from scipy.interpolate import CubicHermiteSpline

    g = 9.81
    h = float(prm["height"])
    c = float(prm["crouch"])
    P = float(prm["period"])
    Tf = np.sqrt(8 * h / g)
    v0 = g * Tf / 2
    t_dip, t_off = 0.3, 0.5
    t_land = t_off + Tf
    t_abs = t_land + 0.15
    P = max(P, t_abs + 0.2)
    tc = np.mod(t, P)
    z = np.empty_like(tc)
    ground_a = CubicHermiteSpline([0.0, t_dip, t_off], [0.0, -c, 0.0], [0.0, 0.0, v0])
    ground_b = CubicHermiteSpline([t_land, t_abs, P], [0.0, -0.8 * c, 0.0], [-v0, 0.0, 0.0])
    fl = (tc > t_off) & (tc < t_land)
    tau = tc - t_off
    z = np.where(
        tc <= t_off,
        ground_a(np.minimum(tc, t_off)),
        np.where(fl, v0 * tau - 0.5 * g * tau * tau, ground_b(np.clip(tc, t_land, P))),
    )
    keys = {"t_dip": t_dip, "t_off": t_off, "t_land": t_land, "t_abs": t_abs, "P": P, "Tf": Tf}
    return z, fl, keys


def _jump(t, prm, shape, blend, bb):
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    tj = np.maximum(t - 0.6 * bb, 0.0)  # the first jump starts after the blend
    z, fl, k = jump_profile(tj, prm, shape)
    h = float(prm["height"])
    air = np.maximum(z, 0.0)
    lift = air + float(prm["tuck"]) * np.clip(air / h, 0.0, 1.0)  # knees tucked in flight
    root = np.zeros((n, 3))
    root[:, 2] = z
    _feet_planted(p, shape, root, lift)
    down = np.clip(-z / max(float(prm["crouch"]), 1e-6), 0.0, 1.5)
    p.add(p.flex, "spine1", -deg(30.0) * down)
    p.add(p.flex, "spine2", -deg(10.0) * down)
    p.add(p.flex, "neck", deg(25.0) * down)
    # arms: back in the crouch, forward and up at take-off, down on landing
    P = k["P"]
    u = [0.0, k["t_dip"], k["t_off"], k["t_off"] + k["Tf"] / 2, k["t_land"], k["t_abs"], P]
    arm = CubicSpline(u, [0.0, -50.0, 110.0, 150.0, 90.0, 30.0, 0.0], bc_type="periodic")(np.mod(tj, P))
    for side in ("l", "r"):
        _arm_down(p, side, prm["arm_angle"], shape.arm_angle)
        p.add(p.flex, f"{side}_shoulder", deg(arm) * float(prm["arm_swing"]))
        p.add(p.flex, f"{side}_elbow", deg(20.0) + 0 * t)
    local = p.rotations(ramp(t, bb), ramp(t, blend))
    return local, root * ramp(t, bb)[:, None]


def _wave(t, prm, shape, blend, bb):
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    ph = 2 * np.pi * float(prm["rate"]) * ramp_integral(t, bb)
    arms = {"both": ("l", "r"), "left": ("l",), "right": ("r",)}[prm["arms"]]
    for side in ("l", "r"):
        if side in arms:
            sgn = 1.0 if side == "l" else -1.0  # the two arms mirror each other
            target = prm["raise"] + prm["amplitude"] * np.sin(ph) * sgn * (1 if len(arms) == 2 else 1)
            _arm_down(p, side, target, shape.arm_angle)
            p.add(p.flex, f"{side}_shoulder", deg(15.0) + 0 * t)  # a little forward
            p.add(p.roll, f"{side}_shoulder", _side_sign(side) * deg(-80.0) + 0 * t)  # elbow bends sideways
            p.add(p.flex, f"{side}_elbow", deg(prm["elbow"]) * (0.55 + 0.45 * np.sin(ph + 1.2 * sgn)))
        else:
            _arm_down(p, side, prm["arm_angle"], shape.arm_angle)
            p.add(p.flex, f"{side}_elbow", deg(15.0) + 0 * t)
    sway = deg(3.0) * np.sin(ph)
    p.add(p.abd, "spine1", sway)
    p.add(p.abd, "neck", -sway)
    p.add(p.flex, "l_knee", -deg(4.0) + 0 * t)
    p.add(p.flex, "r_knee", -deg(4.0) + 0 * t)
    local = p.rotations(ramp(t, bb), ramp(t, blend))
    return local, np.zeros((n, 3))


_REACH_KEYS = [  # (cycle, left raise, right raise (deg from vertical), left flex, right flex, trunk bend)
    (0.00, None, None, 0.0, 0.0, 0.0),
    (0.18, 170.0, 170.0, 10.0, 10.0, 0.0),  # both overhead
    (0.36, 95.0, 95.0, 0.0, 0.0, 0.0),  # both out to the sides
    (0.54, 165.0, 80.0, 5.0, 0.0, 12.0),  # left up, right out, leaning right
    (0.72, 80.0, 165.0, 0.0, 5.0, -12.0),  # right up, left out, leaning left
    (0.86, 60.0, 60.0, 70.0, 70.0, 0.0),  # forward
]


def _reach(t, prm, shape, blend, bb):
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    a0 = prm["arm_angle"]
    u = np.array([k[0] for k in _REACH_KEYS] + [1.0])
    tc = np.mod(float(prm["rate"]) * ramp_integral(t, bb), 1.0)
    amp = float(prm["amplitude"])

    def col(i, base):
        return np.array(
            [(base if k[i] is None else k[i]) for k in _REACH_KEYS]
            + [base if _REACH_KEYS[0][i] is None else _REACH_KEYS[0][i]]
        )

    spl = {i: CubicSpline(u, col(i, a0), bc_type="periodic")(tc) for i in range(1, 6)}
    for side, ir, jf in (("l", 1, 3), ("r", 2, 4)):
        target = a0 + amp * (spl[ir] - a0)
        _arm_down(p, side, target, shape.arm_angle)
        p.add(p.flex, f"{side}_shoulder", deg(amp * spl[jf]))
        p.add(p.flex, f"{side}_elbow", deg(8.0) + deg(25.0) * np.clip(1 - (target - a0) / 90.0, 0, 1))
    bend = deg(amp * spl[5])
    p.add(p.abd, "spine1", 0.6 * bend)
    p.add(p.abd, "spine2", 0.4 * bend)
    local = p.rotations(ramp(t, bb), ramp(t, blend))
    return local, np.zeros((n, 3))


def _crouch(t, prm, shape, blend, bb):
    n = len(t)
    p = _Pose(n, shape)
    deg = np.deg2rad
    c = 0.5 - 0.5 * np.cos(2 * np.pi * float(prm["rate"]) * ramp_integral(t, bb))  # 0 up, 1 down
    root = np.zeros((n, 3))
    root[:, 1] = -float(prm["hips_back"]) * c
    root[:, 2] = -float(prm["depth"]) * c
    _feet_planted(p, shape, root, np.zeros(n))
    lean = deg(prm["lean"]) * c
    p.add(p.flex, "spine1", -0.7 * lean)
    p.add(p.flex, "spine2", -0.3 * lean)
    p.add(p.flex, "neck", 0.6 * lean)
    for side in ("l", "r"):
        _arm_down(p, side, prm["arm_angle"], shape.arm_angle)
        p.add(p.flex, f"{side}_shoulder", deg(75.0) * c)  # arms forward for balance
        p.add(p.flex, f"{side}_elbow", deg(15.0) + deg(20.0) * c)
    local = p.rotations(ramp(t, bb), ramp(t, blend))
    return local, root * ramp(t, bb)[:, None]


def motion_params(params: dict | None) -> dict:
    """The motion settings with defaults filled in (``blend``, ``blend_scope``, one section per motion)."""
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
    if prm["blend_scope"] not in BLEND_SCOPES:
        raise ValueError(f"blend_scope must be one of {BLEND_SCOPES}, got {prm['blend_scope']!r}")
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    fn = {
        "walk": _walk,
        "kick": _kick,
        "turn": _turn,
        "run": _run,
        "jump": _jump,
        "wave": _wave,
        "reach": _reach,
        "crouch": _crouch,
    }[motion]
    mp = dict(prm[motion])
    if mp.get("arm_angle") is None:
        mp["arm_angle"] = ARM_ANGLE[motion][1 if shape.clothing == "skirt" else 0]
    blend = float(prm["blend"])
    bb = blend if prm["blend_scope"] == "all" else 0.0  # the body's blend
    return fn(t, mp, shape, blend, bb)
