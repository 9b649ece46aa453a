"""Synthesize a complete dataset (DATASET.md) with exact ground truth.

    from meshtrack.synthetic import synthesize
    synthesize("datasets/walk", {"motion": "walk", "frames": 24})

``params`` is the ``synthetic`` section of the config (config/schema.yaml
documents every key; :data:`DEFAULTS` holds the same defaults, and a test keeps
the two equal). The dataset holds:

- ``scan.ply``: the rest-pose template in its own scanner frame (a seeded
  random rotation and offset, times ``scan.scale``), vertex order = everything's;
- ``calibration/``: the ring of cameras in the world frame (the studio moved by
  a seeded random rigid transform, so no axis is up by accident);
- ``background/<cam>.png``: the empty studio, with its own sensor noise;
- ``frames/<cam>/<t>.png``: the subject shaded, with its soft shadow, noisy;
- ``ground_truth/vertices.npy`` (F, V, 3) float32: world positions; frame 0 is
  the rest pose placed in the world (exactly the scan, moved);
- ``ground_truth/silhouettes/<cam>/<t>.png``: the subject's coverage (no shadow);
- ``ground_truth/flow/<cam>/<t>.exr``: forward flow t -> t+1, NaN off the subject;
- ``ground_truth/synthetic.json``: the parameters, the world and scan
  transforms (``world_from_scan`` is what alignment should find), the light;
- ``ground_truth/parts.npy`` (V,) int8: each scan vertex's garment
  (texture.REGION_NAMES), e.g. to report errors on the skirt separately.
"""

from __future__ import annotations

import copy
import functools
import logging
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import write_json
from meshtrack.data.dataset import DatasetWriter
from meshtrack.errors import MeshtrackError
from meshtrack.imaging.render import MeshScene
from meshtrack.workflow.runtime import Progress

from . import cloth as cloth_mod
from . import motion as motion_mod
from .animation import animate
from .body import MESH_KINDS, PIECES, build_template
from .solid_texture import REGION_NAMES, BodyTexture
from .studio import Studio, forward_flow, random_rotation

log = logging.getLogger("meshtrack.synthetic")

DEFAULTS: dict = {
    "seed": 0,
    "motion": "walk",
    "clothing": "none",
    "frames": 24,
    "fps": 25.0,
    "subject": None,
    "template": {
        "faces": 8000,
        "height": 1.68,
        "arm_angle": 38.0,
        "weight_blend": 0.03,
        "build": 1.0,
        "limbs": 1.0,
        "head": 1.0,
        "mesh": "isotropic",
        "irregularity": 0.5,
        "pieces": [],
    },
    "skirt": {"hem_height": 0.58, "hem_radius": 0.30, "folds": 9, "fold_amplitude": 0.04},
    "blend": motion_mod.DEFAULTS["blend"],
    "walk": dict(motion_mod.DEFAULTS["walk"]),
    "kick": dict(motion_mod.DEFAULTS["kick"]),
    "turn": dict(motion_mod.DEFAULTS["turn"]),
    "blend_scope": motion_mod.DEFAULTS["blend_scope"],
    "run": dict(motion_mod.DEFAULTS["run"]),
    "jump": dict(motion_mod.DEFAULTS["jump"]),
    "wave": dict(motion_mod.DEFAULTS["wave"]),
    "reach": dict(motion_mod.DEFAULTS["reach"]),
    "crouch": dict(motion_mod.DEFAULTS["crouch"]),
    "cloth": dict(cloth_mod.DEFAULTS),
    "cameras": {
        "count": 8,
        "resolution": [320, 320],
        "focal": None,
        "frame_extent": 1.3,
        "distance": 4.0,
        "height": 1.6,
        "target_height": 0.9,
        "jitter": 0.03,
        "distortion": "none",
        "opencv_coeffs": [-0.06, 0.015, 0.0004, -0.0003],
        "heights": None,
        "spacing": 0.0,
        "distance_spread": 0.0,
        "cutoff": None,
    },
    "texture": {"richness": 0.75, "detail": None},
    "lighting": {
        "ambient": 0.4,
        "elevation": 55.0,
        "azimuth": None,
        "exposure": 0.95,
        "shadow_strength": 0.35,
        "shadow_softness": 6.0,
        "shadow_samples": 8,
        "shadow_cell": 0.01,
        "change": {"exposure": 0.0, "azimuth": 0.0},
    },
    "background": {"wall_radius": 6.5, "wall_height": 3.2},
    "noise": {"sigma": 2.0},
    "world": {"random_transform": True, "offset": 2.0},
    "scan": {"random_transform": True, "offset": 1.0, "scale": 1.0, "pose_jitter_deg": 0.0},
}

_CHOICES = {
    ("motion",): motion_mod.MOTIONS,
    ("blend_scope",): motion_mod.BLEND_SCOPES,
    ("walk", "gait"): ("sine", "planted"),
    ("wave", "arms"): ("both", "left", "right"),
    ("clothing",): ("none", "skirt"),
    ("template", "mesh"): MESH_KINDS,
    ("cameras", "distortion"): ("none", "opencv"),
}


def _merge(base: dict, over: dict, path: str = "synthetic") -> dict:
    out = copy.deepcopy(base)
    for k, v in (over or {}).items():
        if k not in base:
            raise MeshtrackError(f"config: {path}.{k} is not a setting (known: {', '.join(sorted(base))})")
        if isinstance(base[k], dict):
            if not isinstance(v, dict):
                raise MeshtrackError(f"config: {path}.{k} must be a mapping")
            out[k] = _merge(base[k], v, f"{path}.{k}")
        else:
            out[k] = copy.deepcopy(v)
    return out


def resolve(params: dict | None) -> dict:
    """``params`` merged over :data:`DEFAULTS`, checked; MeshtrackError names a bad key."""
    p = _merge(DEFAULTS, params or {})
    for keys, allowed in _CHOICES.items():
        v = p
        for k in keys:
            v = v[k]
        if v not in allowed:
            raise MeshtrackError(f"config: synthetic.{'.'.join(keys)} must be one of {allowed}, got {v!r}")
    bad = [x for x in (p["template"]["pieces"] or []) if x not in PIECES]
    if bad:
        raise MeshtrackError(f"config: synthetic.template.pieces must be a list of {PIECES}, got {bad!r}")
    if int(p["frames"]) < 2:
        raise MeshtrackError("config: synthetic.frames must be at least 2 (flow needs a next frame)")
    if int(p["cameras"]["count"]) < 2:
        raise MeshtrackError("config: synthetic.cameras.count must be at least 2")
    return p


def _rigid(R: np.ndarray, t: np.ndarray, s: float = 1.0) -> dict:
    return {"scale": float(s), "R": np.asarray(R).tolist(), "t": np.asarray(t).tolist()}


@functools.lru_cache(maxsize=4)
def _template(
    faces: int,
    height: float,
    clothing: str,
    arm_angle: float,
    skirt: tuple,
    blend: float,
    build: float = 1.0,
    limbs: float = 1.0,
    head: float = 1.0,
    mesh: str = "isotropic",
    irregularity: float = 0.5,
    pieces: tuple = (),
):
    # building takes seconds; a process making several sequences of one subject builds it once
    return build_template(
        faces=faces,
        height=height,
        clothing=clothing,
        arm_angle=arm_angle,
        skirt=dict(skirt),
        blend=blend,
        build=build,
        limbs=limbs,
        head=head,
        mesh=mesh,
        irregularity=irregularity,
        pieces=pieces,
    )


class Sequence:
    """Everything of a synthetic sequence but the images: template, motion, placement, studio."""

    def __init__(self, params: dict | None):
        p = resolve(params)
        self.p = p
        seed = int(p["seed"])
        tp = p["template"]
        self.template = _template(
            int(tp["faces"]),
            float(tp["height"]),
            p["clothing"],
            float(tp["arm_angle"]),
            tuple(sorted(p["skirt"].items())),
            float(tp["weight_blend"]),
            float(tp["build"]),
            float(tp["limbs"]),
            float(tp["head"]),
            str(tp["mesh"]),
            float(tp["irregularity"]),
            tuple(tp["pieces"] or ()),
        )
        mparams = {k: p[k] for k in ("blend", "blend_scope") + motion_mod.MOTIONS}
        self.animation = animate(self.template, p["motion"], int(p["frames"]), float(p["fps"]), mparams, p["cloth"])
        rng = np.random.default_rng([seed, 23])
        # body frame -> studio: a seeded heading; the walk's circle is centred on the capture area
        yaw = rng.uniform(0, 2 * np.pi)
        c, s = np.cos(yaw), np.sin(yaw)
        self.place_R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.place_t = np.zeros(3)
        mo = p["motion"]
        if mo in ("walk", "run") and p[mo]["heading"] is not None:
            # a configured heading (degrees from the studio x axis) replaces the seeded one (still drawn)
            h = np.deg2rad(float(p[mo]["heading"])) - np.pi / 2
            c, s = np.cos(h), np.sin(h)
            self.place_R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        if mo == "walk" and p["walk"]["radius"] > 0:
            self.place_t = -self.place_R @ np.array([-float(p["walk"]["radius"]), 0.0, 0.0])
        elif mo == "run" or (mo == "walk" and p["walk"]["centered"]):
            # a straight path across the capture area: the pelvis passes its centre at mid-sequence
            t_mid = 0.5 * (int(p["frames"]) - 1) / float(p["fps"])
            _, root = motion_mod.pose(mo, np.array([t_mid]), self.template.shape, mparams)
            self.place_t = -self.place_R @ np.array([0.0, root[0, 1], 0.0])
        self.studio = Studio(p, seed)
        V_studio = self.animation.vertices @ self.place_R.T + self.place_t
        self.vertices_studio = V_studio
        self.gt = self.studio.to_world(V_studio).astype(np.float32)  # (F, V, 3)
        # the scanner frame: a similarity away from the world rest pose
        sc = p["scan"]
        if sc["random_transform"]:
            Rs = random_rotation(rng)
            ts = rng.uniform(-1, 1, 3) * float(sc["offset"])
        else:
            Rs, ts = np.eye(3), np.zeros(3)
        scale = float(sc["scale"])
        self.scan_from_world = (scale, Rs, ts)
        scan_world = self.gt[0].astype(np.float64)
        if float(sc["pose_jitter_deg"]) > 0:
            scan_world = self.studio.to_world(
                self._jittered_rest(float(sc["pose_jitter_deg"]), rng) @ self.place_R.T + self.place_t
            )
        self.scan_vertices = scale * (scan_world @ Rs.T) + ts
        self.texture = BodyTexture(
            self.template.shape, seed, richness=float(p["texture"]["richness"]), detail=self.texture_detail()
        )

    def _jittered_rest(self, degrees: float, rng: np.random.Generator) -> np.ndarray:
        """The template skinned with every joint turned by a random small rotation of
        about ``degrees`` (body frame): the pose the subject held in the scanner is
        only roughly the pose of frame 0 (paper 3.1, "subtle pose differences")."""
        from .body import linear_blend

        tpl = self.template
        nj = len(tpl.skeleton.parents)
        axis = rng.normal(size=(nj, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        ang = np.radians(degrees) * rng.uniform(0.5, 1.0, nj)
        K = np.zeros((nj, 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
        K = K - K.transpose(0, 2, 1)
        local = np.eye(3) + np.sin(ang)[:, None, None] * K + (1 - np.cos(ang))[:, None, None] * (K @ K)  # Rodrigues
        local[0] = np.eye(3)  # the root stays: pose, not placement
        G = tpl.skeleton.forward(local[None], np.zeros((1, 3)))
        return linear_blend(tpl.vertices, tpl.weights, tpl.skeleton.skinning_matrices(G))[0]

    def texture_detail(self) -> float:
        """The finest texture wavelength (m): ``texture.detail``, or 2.5 pixel footprints at the
        capture centre (at least 6 mm), so no camera aliases the texture."""
        d = self.p["texture"]["detail"]
        if d is not None:
            return float(d)
        cams = list(self.studio.cameras_studio.values())
        footprint = max(
            np.linalg.norm(c.center - [0.0, 0.0, self.p["cameras"]["target_height"]]) / min(c.focal) for c in cams
        )
        return float(max(2.5 * footprint, 0.006))

    @property
    def faces(self) -> np.ndarray:
        return self.template.faces

    def subject(self) -> str:
        if self.p["subject"]:
            return str(self.p["subject"])
        dress = ", skirt" if self.p["clothing"] == "skirt" else ""
        return f"synthetic mannequin{dress}, {self.p['motion']}, {len(self.faces)} triangles, seed {self.p['seed']}"

    def metadata(self) -> dict:
        scale, Rs, ts = self.scan_from_world
        inv_R = Rs.T
        return {
            "params": self.p,
            "world_from_studio": _rigid(self.studio.R, self.studio.t),
            "scan_from_world": _rigid(Rs, ts, scale),
            "world_from_scan": _rigid(inv_R, -inv_R @ ts / scale, 1.0 / scale),
            "up_world": (self.studio.R @ np.array([0.0, 0.0, 1.0])).tolist(),
            "floor_point_world": self.studio.t.tolist(),
            "light_world": self.studio.light_world.tolist(),
            "template": {"vertices": int(len(self.template.vertices)), "faces": int(len(self.faces))},
            "parts": dict(enumerate(REGION_NAMES)),
        }


def _prepare_root(root: Path) -> None:
    """Remove a previous synthetic dataset at ``root`` (ours: it has ground_truth/synthetic.json);
    refuse to touch anything else."""
    if not root.exists():
        return
    if root.is_dir() and not any(root.iterdir()):
        return
    if (root / "ground_truth" / "synthetic.json").is_file():
        shutil.rmtree(root)
        return
    raise MeshtrackError(
        f"{root}: exists and is not a synthetic dataset written by meshtrack; "
        "not overwriting it (move it away or choose another sequence name)"
    )


def synthesize(root: str | Path, params: dict | None = None, threads: int = 1, report: bool = True) -> Sequence:
    """Write the dataset of ``params`` to ``root`` atomically (module docstring); returns the Sequence.

    ``threads`` encode and write images in parallel with the rendering;
    ``report`` logs progress per frame (logger ``meshtrack.synthetic``).
    """
    root = Path(root)
    t_setup = time.perf_counter()
    resolve(params)
    _prepare_root(root)
    seq = Sequence(params)
    p = seq.p
    F = int(p["frames"])
    log.info(
        "template: %d vertices, %d faces; motion %s, %d frames at %g fps (%.1f s)",
        len(seq.template.vertices),
        len(seq.faces),
        p["motion"],
        F,
        p["fps"],
        time.perf_counter() - t_setup,
    )
    cams = seq.studio.cameras
    rest = seq.template.vertices
    faces = seq.faces
    gt64 = seq.gt.astype(np.float64)
    pool = ThreadPoolExecutor(max_workers=max(1, int(threads)))
    progress = Progress(log, F, "frame") if report else None
    try:
        with DatasetWriter(root, cams, fps=float(p["fps"]), frames=F, subject=seq.subject()) as w:
            w.write_scan(seq.scan_vertices, faces)
            w.write_gt_vertices(seq.gt)
            np.save(w.tmp / "ground_truth" / "parts.npy", seq.texture.regions(rest).astype(np.int8))
            for name in cams:
                w.write_background(name, seq.studio.background(name))
            pending = []
            for t in range(F):
                scene = MeshScene(gt64[t], faces)
                frame = seq.studio.render(t, gt64[t], faces, rest, seq.texture, seq.vertices_studio[t], scene)
                for name, (img, r) in frame.items():
                    pending.append(pool.submit(w.write_frame, name, t, img))
                    pending.append(pool.submit(w.write_gt_silhouette, name, t, r.mask))
                    if t + 1 < F:
                        flow = forward_flow(r, cams[name], faces, gt64[t + 1])
                        pending.append(pool.submit(w.write_gt_flow, name, t, flow))
                if len(pending) > 6 * len(cams):
                    for f in pending:
                        f.result()
                    pending = []
                if progress is not None:
                    progress.step()
            for f in pending:
                f.result()
            write_json(w.tmp / "ground_truth" / "synthetic.json", seq.metadata())
    finally:
        pool.shutdown(wait=True)
    return seq
