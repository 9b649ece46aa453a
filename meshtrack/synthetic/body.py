"""The synthetic subject: a skeleton, an implicit body blended from primitives along
it, meshed by marching cubes and isotropically remeshed to a target face count,
with smooth skinning weights.

Body frame (metres): x to the subject's right, y forward (the way the subject
faces), z up, the soles on z = 0. The rest pose is the "scan pose": standing,
legs slightly apart, arms lowered to ``arm_angle`` degrees from the vertical
(an A-pose), every joint's rest rotation the identity.

    tpl = build_template(faces=8000, clothing="skirt")
    tpl.vertices  (V, 3) float64   rest positions, body frame
    tpl.faces     (T, 3) int32     one closed, connected, oriented 2-manifold
    tpl.weights   (V, J) float64   skinning weights (rows sum to 1, at most 4 non-zero)
    tpl.skirt     (V,)   float64   membership of the skirt (0 on the body), drives cloth.py

The implicit surface is the union of blended groups: a torso (hips, waist,
chest, breasts, shoulders, neck), a head, two arms (upper arm, forearm, a
mitten hand with a thumb), two legs (thigh, calf, shin, ankle, foot) and
optionally a skirt (an elliptic bell with folds). Each limb is smoothly blended
with the torso only (never with the other limbs), so arms do not web to the
torso and legs not to each other. Each primitive belongs to one joint; a
vertex's weights are the one-hot labels of its nearest primitive, diffused
over the mesh (an implicit heat step, so weights never bleed across a gap
between limbs) and pruned to four influences.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from meshtrack.evaluation.metrics import signed_volume

from . import sdf

log = logging.getLogger("meshtrack.synthetic")

REFERENCE_HEIGHT = 1.68  # the proportions below are for this height; build_template scales them

JOINTS: list[tuple[str, int]] = [
    ("pelvis", -1),
    ("spine1", 0),
    ("spine2", 1),
    ("neck", 2),
    ("head", 3),
    ("l_shoulder", 2),
    ("l_elbow", 5),
    ("l_wrist", 6),
    ("r_shoulder", 2),
    ("r_elbow", 8),
    ("r_wrist", 9),
    ("l_hip", 0),
    ("l_knee", 11),
    ("l_ankle", 12),
    ("r_hip", 0),
    ("r_knee", 14),
    ("r_ankle", 15),
]
JOINT_NAMES = [n for n, _ in JOINTS]
J = {n: i for i, n in enumerate(JOINT_NAMES)}
SKIRT_LABEL = len(JOINTS)  # the skirt's label: skinned to the pelvis, moved by cloth.py


@dataclass
class Skeleton:
    """Joint tree: ``parents (J,)`` (-1 for the root) and rest positions ``rest (J, 3)``.

    Rest rotations are the identity, so a pose is a local rotation per joint
    (in the parent's frame, which at rest is the body frame) and a root
    translation.
    """

    names: list[str]
    parents: np.ndarray
    rest: np.ndarray

    def forward(self, local: np.ndarray, root_offset: np.ndarray) -> np.ndarray:
        """Global joint transforms (n_frames, J, 4, 4) of poses ``local (n_frames, J, 3, 3)``, with the
        root displaced from its rest position by ``root_offset (n_frames, 3)``."""
        local = np.asarray(local, dtype=np.float64)
        n, nj = local.shape[:2]
        G = np.zeros((n, nj, 4, 4))
        G[..., 3, 3] = 1.0
        for j in range(nj):
            p = self.parents[j]
            if p < 0:
                G[:, j, :3, :3] = local[:, j]
                G[:, j, :3, 3] = self.rest[j] + root_offset
            else:
                off = self.rest[j] - self.rest[p]
                G[:, j, :3, :3] = G[:, p, :3, :3] @ local[:, j]
                G[:, j, :3, 3] = G[:, p, :3, :3] @ off + G[:, p, :3, 3]
        return G

    def skinning_matrices(self, G: np.ndarray) -> np.ndarray:
        """(n_frames, J, 3, 4) matrices taking rest positions to posed positions per joint."""
        M = G[..., :3, :].copy()
        # G_rest = translation by rest[j], identity rotation: M = G @ inv(G_rest)
        M[..., 3] -= np.einsum("fjab,jb->fja", G[..., :3, :3], self.rest)
        return M


def linear_blend(vertices: np.ndarray, weights: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Linear blend skinning: rest ``vertices (V, 3)``, ``weights (V, J)``,
    ``M (n_frames, J, 3, 4)`` -> posed vertices (n_frames, V, 3)."""
    A = np.einsum("vj,fjab->fvab", weights, M)  # (n_frames, V, 3, 4)
    return np.einsum("fvab,vb->fva", A[..., :3], vertices) + A[..., 3]


@dataclass
class Primitive:
    kind: str  # "cone" (round cone) or "ellipsoid"
    args: tuple
    label: int  # joint index, or SKIRT_LABEL
    group: str  # blend group
    detail: float = 0.0  # smallest radius: dropped when the mesh is too coarse to hold it

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box (lo, hi) holding the primitive."""
        if self.kind == "cone":
            a, b, r1, r2 = self.args
            return np.minimum(a - r1, b - r2), np.maximum(a + r1, b + r2)
        if self.kind == "ellipsoid":
            c, r, _ = self.args
            return c - max(r), c + max(r)
        g = self.args[0]
        r = max(g["bottom_radii"] + g["top_radii"]) * (1 + g["fold_amplitude"])
        c = np.asarray(g["center_top"])
        return np.array([c[0] - r, c[1] - r, g["z_bottom"]]), np.array([c[0] + r, c[1] + r, g["z_top"]])

    def __call__(self, p: np.ndarray) -> np.ndarray:
        if self.kind == "cone":
            return sdf.round_cone(p, *self.args)
        if self.kind == "ellipsoid":
            return sdf.ellipsoid(p, *self.args)
        if self.kind == "frustum":
            return sdf.elliptic_frustum(p, **self.args[0])
        raise ValueError(self.kind)


@dataclass
class BodyShape:
    """Dimensions of the subject (metres, at ``height``) and its primitives."""

    height: float
    arm_angle: float
    clothing: str
    skirt_params: dict
    build: float = 1.0  # girth: horizontal radii of the torso and limb primitives (joints kept)
    limbs: float = 1.0  # length of the upper arm, forearm, thigh and shin (the height kept)
    head: float = 1.0  # size of the head (the height kept)
    scale: float = field(init=False)  # metres per reference metre
    joints: np.ndarray = field(init=False)
    primitives: list[Primitive] = field(init=False)
    landmarks: dict = field(init=False)
    skirt_geometry: dict | None = field(init=False)

    def __post_init__(self):
        # proportions: the legs (hip to ankle) and arms (shoulder to wrist) are ``limbs`` times
        # as long, lifting everything above the hips by dz; the head grows by ``head`` about
        # its base; then the whole body is scaled uniformly to ``height``
        k, hf, b = float(self.limbs), float(self.head), float(self.build)
        dz = LEG_REST_LENGTH * (k - 1.0)
        s = self.height / (REFERENCE_HEIGHT + dz + (HEAD_TOP_Z - HEAD_PIVOT[2]) * (hf - 1.0))
        self.scale = s
        up = np.array([0.0, 0.0, dz])
        pivot = np.asarray(HEAD_PIVOT) + up

        def headed(q):  # a reference point of the head, moved with the body and scaled with the head
            return pivot + (np.asarray(q, dtype=np.float64) + up - pivot) * hf

        a = np.deg2rad(self.arm_angle)
        P = {}
        P["pelvis"] = (0.0, 0.0, 0.95 + dz)
        P["spine1"] = (0.0, -0.005, 1.06 + dz)
        P["spine2"] = (0.0, -0.01, 1.22 + dz)
        P["neck"] = (0.0, -0.02, 1.43 + dz)
        P["head"] = (0.0, -0.01, 1.52 + dz)
        arm_len = (0.275 * k, 0.245 * k, 0.17)  # upper arm, forearm, hand
        land = {}
        for side, sx in (("l", -1.0), ("r", 1.0)):
            d = np.array([sx * np.sin(a), 0.0, -np.cos(a)])
            sh = np.array([sx * 0.175, -0.02, 1.395 + dz])
            el = sh + arm_len[0] * d
            wr = el + arm_len[1] * d
            P[f"{side}_shoulder"], P[f"{side}_elbow"], P[f"{side}_wrist"] = sh, el, wr
            land[f"{side}_arm_dir"] = d
            land[f"{side}_hand_tip"] = wr + arm_len[2] * d
            P[f"{side}_hip"] = (sx * 0.095, 0.0, 0.075 + (0.90 - 0.075) * k)
            P[f"{side}_knee"] = (sx * 0.11, 0.01, 0.075 + (0.49 - 0.075) * k)
            P[f"{side}_ankle"] = (sx * 0.125, -0.015, 0.075)
            land[f"{side}_heel"] = np.array([sx * 0.125, -0.075, 0.04])
            land[f"{side}_toe"] = np.array([sx * 0.135, 0.155, 0.03])
        joints = np.array([P[n] for n in JOINT_NAMES], dtype=np.float64)
        land["head_center"] = headed(HEAD_CENTER)
        land["eyes"] = np.array([headed((sx * 0.032, 0.086, 1.58)) for sx in (-1.0, 1.0)])
        land["mouth"] = headed((0.0, 0.09, 1.51))
        land["bun"] = headed(BUN)
        land["head_scale"] = hf
        land["waist_z"] = 1.02 + dz
        land["neck_base_z"] = 1.44 + dz
        land["sleeve"] = 0.13  # short sleeves: length along the upper arm
        land["shoe_z"] = 0.10
        prims = self._primitives(joints, land)
        prims = [_proportioned(p, dz, pivot, hf, b) for p in prims]
        geom = None
        if self.clothing == "skirt":
            sk = self.skirt_params
            hem_z = float(sk.get("hem_height", 0.58))
            hem_r = float(sk.get("hem_radius", 0.30))
            geom = {
                "z_top": 1.08 + dz,
                "z_bottom": hem_z,
                "top_radii": (0.13 * b, 0.095 * b),
                "bottom_radii": (hem_r, hem_r * 0.92),
                "rounding": 0.02,
                "folds": int(sk.get("folds", 9)),
                "fold_amplitude": float(sk.get("fold_amplitude", 0.04)),
                "center_top": (0.0, -0.01, 0.0),
            }
            prims.append(Primitive("frustum", (geom,), SKIRT_LABEL, "skirt"))
        # scale everything to the requested height
        self.joints = joints * s
        self.primitives = [_scaled(p, s) for p in prims]
        self.landmarks = {
            key: (np.asarray(v) * s if not isinstance(v, float) else v * s)
            for key, v in land.items()
            if key != "head_scale"
        }
        if geom is not None:
            geom = _scale_frustum(geom, s)
        self.skirt_geometry = geom

    @staticmethod
    def _primitives(P: np.ndarray, land: dict) -> list[Primitive]:
        pr: list[Primitive] = []

        def cone(a, b, r1, r2, joint, group, detail=0.0):
            pr.append(Primitive("cone", (np.asarray(a, float), np.asarray(b, float), r1, r2), J[joint], group, detail))

        def ell(c, r, joint, group, axes=None, detail=0.0):
            pr.append(
                Primitive("ellipsoid", (np.asarray(c, float), np.asarray(r, float), axes), J[joint], group, detail)
            )

        # torso
        ell((0.0, -0.01, 0.945), (0.165, 0.115, 0.12), "pelvis", "torso")
        for sx in (-1.0, 1.0):
            ell((sx * 0.07, -0.05, 0.90), (0.085, 0.07, 0.09), "pelvis", "torso")
        ell((0.0, 0.0, 1.09), (0.125, 0.09, 0.125), "spine1", "torso")
        ell((0.0, -0.005, 1.30), (0.15, 0.10, 0.16), "spine2", "torso")
        for sx in (-1.0, 1.0):
            ell((sx * 0.068, 0.06, 1.28), (0.06, 0.055, 0.058), "spine2", "torso")
            cone((sx * 0.05, -0.02, 1.40), (sx * 0.175, -0.02, 1.385), 0.055, 0.05, "spine2", "torso")
        cone((0.0, -0.02, 1.38), (0.0, -0.01, 1.50), 0.05, 0.046, "neck", "torso")
        # head
        ell(HEAD_CENTER, (0.075, 0.095, 0.10), "head", "head")
        ell((0.0, 0.035, 1.53), (0.06, 0.07, 0.07), "head", "head")
        ell((0.0, 0.096, 1.55), (0.012, 0.02, 0.024), "head", "head", detail=0.012)
        ell(BUN, (0.045, 0.045, 0.045), "head", "head")
        # arms
        for side in ("l", "r"):
            sh, el, wr = P[J[f"{side}_shoulder"]], P[J[f"{side}_elbow"]], P[J[f"{side}_wrist"]]
            d = land[f"{side}_arm_dir"]
            g = f"arm_{side}"
            cone(sh, el, 0.05, 0.039, f"{side}_shoulder", g)
            cone(el, wr, 0.038, 0.028, f"{side}_elbow", g)
            fwd = np.array([0.0, 1.0, 0.0])
            n = np.cross(d, fwd)
            n /= np.linalg.norm(n)
            axes = np.stack([d, fwd, n], axis=1)
            ell(wr + 0.08 * d, (0.09, 0.047, 0.021), f"{side}_wrist", g, axes=axes, detail=0.021)
            cone(
                wr + 0.025 * d + 0.03 * fwd - 0.005 * n,
                wr + 0.075 * d + 0.06 * fwd - 0.01 * n,
                0.014,
                0.012,
                f"{side}_wrist",
                g,
                detail=0.012,
            )
        # legs
        for side in ("l", "r"):
            hip, knee, ank = P[J[f"{side}_hip"]], P[J[f"{side}_knee"]], P[J[f"{side}_ankle"]]
            g = f"leg_{side}"
            cone(hip + np.array([0.0, 0.0, 0.03]), knee, 0.078, 0.052, f"{side}_hip", g)
            ell(knee + 0.33 * (ank - knee) + np.array([0.0, -0.018, 0.0]), (0.046, 0.048, 0.12), f"{side}_knee", g)
            cone(knee, ank, 0.05, 0.033, f"{side}_knee", g)
            heel, toe = land[f"{side}_heel"], land[f"{side}_toe"]
            ax = toe - heel
            L = np.linalg.norm(ax)
            ax /= L
            up = np.array([0.0, 0.0, 1.0])
            side_ax = np.cross(ax, up)
            side_ax /= np.linalg.norm(side_ax)
            up2 = np.cross(side_ax, ax)
            ell(
                (heel + toe) / 2 + np.array([0.0, 0.0, 0.0]),
                (L / 2 + 0.02, 0.045, 0.036),
                f"{side}_ankle",
                g,
                axes=np.stack([ax, side_ax, up2], axis=1),
            )
            cone(ank, ank + np.array([0.0, 0.02, -0.03]), 0.036, 0.036, f"{side}_ankle", g)
        return pr


# reference geometry (metres at REFERENCE_HEIGHT, limbs = head = 1)
LEG_REST_LENGTH = 0.90 - 0.075  # hip to ankle height: what ``limbs`` stretches
HEAD_CENTER = (0.0, 0.005, 1.575)
HEAD_PIVOT = (0.0, -0.01, 1.47)  # the head's base (chin level on the neck): ``head`` scales about it
HEAD_TOP_Z = 1.675  # the crown
BUN = (0.0, -0.095, 1.615)


def _proportioned(p: Primitive, dz: float, pivot: np.ndarray, hf: float, b: float) -> Primitive:
    """A reference primitive with the proportions applied: torso and head lifted by ``dz``
    (arms and legs are built on the final joints already), the head scaled by ``hf`` about
    ``pivot`` and the girth (horizontal radii) of torso and limbs by ``b``; hands, feet and
    details keep their size."""
    if dz == 0.0 and hf == 1.0 and b == 1.0:
        return p
    args, detail = p.args, p.detail
    up = np.array([0.0, 0.0, dz])
    if p.group in ("torso", "head"):
        if p.kind == "cone":
            a, bb, r1, r2 = args
            args = (a + up, bb + up, r1, r2)
        else:
            c, r, axes = args
            args = (c + up, r, axes)
    if p.group == "head":
        c, r, axes = args
        args = (pivot + (c - pivot) * hf, np.asarray(r) * hf, axes)
        detail = detail * hf
    elif not p.detail and p.label not in (J["l_wrist"], J["r_wrist"], J["l_ankle"], J["r_ankle"]):
        if p.kind == "cone":
            a, bb, r1, r2 = args
            args = (a, bb, r1 * b, r2 * b)
        else:
            c, r, axes = args
            if p.group == "torso":  # spread the buttocks, breasts about the spine too
                c = c * np.array([b, 1.0, 1.0]) + np.array([0.0, c[1] * (b - 1.0), 0.0])
            if axes is None:
                r = np.asarray(r) * np.array([b, b, 1.0])
            else:  # girth: across the primitive's first (long) axis
                r = np.asarray(r) * np.array([1.0, b, b])
            args = (c, r, axes)
    return Primitive(p.kind, args, p.label, p.group, detail)


def _scaled(p: Primitive, s: float) -> Primitive:
    if p.kind == "cone":
        a, b, r1, r2 = p.args
        args = (a * s, b * s, r1 * s, r2 * s)
    elif p.kind == "ellipsoid":
        c, r, axes = p.args
        args = (c * s, r * s, axes)
    else:
        args = (_scale_frustum(p.args[0], s),)
    return Primitive(p.kind, args, p.label, p.group, p.detail * s)


def _scale_frustum(g: dict, s: float) -> dict:
    out = dict(g)
    for k in ("z_top", "z_bottom", "rounding"):
        out[k] = out[k] * s
    for k in ("top_radii", "bottom_radii", "center_top"):
        out[k] = tuple(float(x) * s for x in out[k])
    return out


# blend radii (metres at the reference height): within a group, and of a group onto the torso
GROUP_BLEND = {"torso": 0.05, "head": 0.03, "arm_l": 0.02, "arm_r": 0.02, "leg_l": 0.03, "leg_r": 0.03, "skirt": 0.0}
ATTACH_BLEND = {"head": 0.03, "arm_l": 0.025, "arm_r": 0.025, "leg_l": 0.05, "leg_r": 0.05, "skirt": 0.03}


def body_sdf(shape: BodyShape, p: np.ndarray, min_detail: float = 0.0) -> np.ndarray:
    """Signed distance (N,) of the blended body at points ``p (N, 3)``."""
    s = shape.scale
    groups: dict[str, np.ndarray] = {}
    for prim in shape.primitives:
        if prim.detail and prim.detail < min_detail:
            continue
        d = prim(p)
        g = prim.group
        groups[g] = d if g not in groups else sdf.smooth_min(groups[g], d, GROUP_BLEND[g] * s)
    torso = groups.pop("torso")
    out = torso
    for g, d in groups.items():
        out = np.minimum(out, sdf.smooth_min(torso, d, ATTACH_BLEND[g] * s))
    return out


def primitive_distances(shape: BodyShape, p: np.ndarray) -> np.ndarray:
    """(N, P) signed distance of every primitive."""
    return np.stack([prim(p) for prim in shape.primitives], axis=1)


# --------------------------------------------------------------------------- meshing
def _grid_sdf(shape: BodyShape, lo: np.ndarray, hi: np.ndarray, h: float, min_detail: float) -> np.ndarray:
    """The body's signed distance on the grid ``lo + h * (i, j, k)`` (float32).

    Each primitive is evaluated only in its bounding box grown by the largest
    blend radius; outside it cannot change the blended surface, and the field
    there is only an upper bound of the distance (its sign is still right).
    """
    n = np.ceil((hi - lo) / h).astype(int) + 1
    axes = [lo[k] + h * np.arange(n[k]) for k in range(3)]
    s = shape.scale
    grow = max(max(GROUP_BLEND.values()), max(ATTACH_BLEND.values())) * s + 2 * h
    big = np.float32(10.0)
    groups: dict[str, np.ndarray] = {}
    for prim in shape.primitives:
        if prim.detail and prim.detail < min_detail:
            continue
        plo, phi = prim.bounds()
        i0 = np.clip(np.floor((plo - grow - lo) / h).astype(int), 0, n)
        i1 = np.clip(np.ceil((phi + grow - lo) / h).astype(int) + 1, 0, n)
        if np.any(i1 <= i0):
            continue
        sub = np.meshgrid(*(axes[k][i0[k] : i1[k]] for k in range(3)), indexing="ij")
        pts = np.stack([g.ravel() for g in sub], axis=1)
        d = prim(pts).astype(np.float32).reshape(sub[0].shape)
        g = groups.setdefault(prim.group, np.full(tuple(n), big, dtype=np.float32))
        sl = tuple(slice(i0[k], i1[k]) for k in range(3))
        g[sl] = sdf.smooth_min(g[sl], d, GROUP_BLEND[prim.group] * s)
    torso = groups.pop("torso")
    out = torso.copy()
    for g, d in groups.items():
        np.minimum(out, sdf.smooth_min(torso, d, ATTACH_BLEND[g] * s), out=out)
    return out


def _bounds(shape: BodyShape, margin: float) -> tuple[np.ndarray, np.ndarray]:
    pts = [shape.joints]
    for k, v in shape.landmarks.items():
        # the bun lies within the head's margin; leaving it out keeps the reference body's grid
        if isinstance(v, np.ndarray) and v.shape[-1] == 3 and "dir" not in k and k != "bun":
            pts.append(v.reshape(-1, 3))
    if shape.skirt_geometry is not None:
        r = max(shape.skirt_geometry["bottom_radii"])
        pts.append(np.array([[-r, -r, shape.skirt_geometry["z_bottom"]], [r, r, shape.skirt_geometry["z_top"]]]))
    allp = np.vstack(pts)
    s = shape.scale
    lo = allp.min(axis=0) - margin - 0.12 * s
    hi = allp.max(axis=0) + margin + 0.12 * s
    lo[2] = -margin
    hi[2] = shape.height + margin + 0.03 * s
    return lo, hi


def _decimate(V: np.ndarray, F: np.ndarray, faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to about ``faces`` triangles (topology kept): a fast first
    step from the dense marching-cubes mesh, so remeshing has less to do."""
    import pymeshlab

    if len(F) <= faces:
        return V, F
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F))
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(faces), preservetopology=True, preservenormal=True, qualitythr=0.5
    )
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int32)


def _remesh(V: np.ndarray, F: np.ndarray, target_len: float, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F))
    ms.meshing_isotropic_explicit_remeshing(
        iterations=iterations,
        targetlen=pymeshlab.PureValue(target_len),
        featuredeg=180.0,
        maxsurfdist=pymeshlab.PureValue(target_len * 0.25),
    )
    # keep the largest connected piece (marching cubes may leave crumbs at thin details)
    ms.meshing_remove_connected_component_by_face_number(mincomponentsize=max(50, len(F) // 100))
    ms.meshing_remove_unreferenced_vertices()
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int32)


def mesh_topology(faces: np.ndarray, n_vertices: int) -> dict:
    """Boundary and non-manifold edge counts, orientation consistency, components, Euler characteristic."""
    F = np.asarray(faces)
    he = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    und = np.sort(he, axis=1)
    key = und[:, 0].astype(np.int64) * n_vertices + und[:, 1]
    uniq, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    directed = he[:, 0].astype(np.int64) * n_vertices + he[:, 1]
    dup_directed = len(directed) - len(np.unique(directed))
    A = sp.coo_matrix((np.ones(len(und)), (und[:, 0], und[:, 1])), shape=(n_vertices, n_vertices))
    ncomp, _ = sp.csgraph.connected_components(A, directed=False)
    used = len(np.unique(F))
    return {
        "boundary_edges": int((counts == 1).sum()),
        "nonmanifold_edges": int((counts > 2).sum()),
        "misoriented_edges": int(dup_directed),
        "components": int(ncomp - (n_vertices - used)),
        "euler": int(used - len(uniq) + len(F)),
    }


def mesh_body(
    shape: BodyShape, faces: int, passes: int = 3, tolerance: float = 0.04, iterations: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """Marching cubes of the implicit body, remeshed isotropically to about ``faces`` triangles.

    Returns vertices (V, 3) float64 and faces (T, 3) int32: one closed,
    connected, outward-oriented manifold surface.
    """
    Vmc, Fmc = _marching_body(shape, faces)
    V, F = _isotropic(Vmc, Fmc, faces, passes, tolerance, iterations)
    _check_closed(V, F, "synthetic body mesh")
    return V, F


def _voxel(shape: BodyShape, faces: int) -> tuple[float, float]:
    """(marching-cubes voxel, expected isotropic edge length) for ``faces`` triangles over the body."""
    s = shape.scale
    # expected edge length of an isotropic mesh with `faces` triangles over the body's area (~1.75 m^2)
    area_guess = 1.75 * s * s * (1.25 if shape.clothing == "skirt" else 1.0) * shape.build
    edge = np.sqrt(4.0 * area_guess / (np.sqrt(3.0) * faces))
    return float(np.clip(edge * 0.45, 0.004 * s, 0.009 * s)), float(edge)


def _marching(vol: np.ndarray, lo: np.ndarray, h: float, what: str) -> tuple[np.ndarray, np.ndarray]:
    from skimage.measure import marching_cubes

    faces_of_box = [vol[0], vol[-1], vol[:, 0], vol[:, -1], vol[:, :, 0], vol[:, :, -1]]
    if min(float(f.min()) for f in faces_of_box) <= 0:
        raise RuntimeError(f"synthetic {what}: the implicit surface leaves its meshing box")
    Vmc, Fmc, _, _ = marching_cubes(vol, level=0.0, spacing=(h, h, h), allow_degenerate=False)
    Vmc = Vmc.astype(np.float64) + lo
    Fmc = Fmc.astype(np.int32)
    if signed_volume(Vmc, Fmc) < 0:
        Fmc = Fmc[:, ::-1].copy()
    return Vmc, Fmc


def _marching_body(shape: BodyShape, faces: int) -> tuple[np.ndarray, np.ndarray]:
    """The body's marching-cubes surface, quadric-decimated to 4 ``faces``."""
    h, edge = _voxel(shape, faces)
    min_detail = 0.45 * edge  # primitives thinner than this would only make crumbs
    lo, hi = _bounds(shape, 2 * h)
    vol = _grid_sdf(shape, lo, hi, h, min_detail)
    Vmc, Fmc = _marching(vol, lo, h, "body")
    return _decimate(Vmc, Fmc, 4 * faces)


def surface_area(V: np.ndarray, F: np.ndarray) -> float:
    return float(np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum() / 2)


def _check_closed(V: np.ndarray, F: np.ndarray, what: str) -> None:
    topo = mesh_topology(F, len(V))
    if topo["boundary_edges"] or topo["nonmanifold_edges"] or topo["misoriented_edges"] or topo["components"] != 1:
        raise RuntimeError(f"{what} is not one closed oriented manifold: {topo}")


def _isotropic(
    Vmc: np.ndarray, Fmc: np.ndarray, faces: int, passes: int = 3, tolerance: float = 0.04, iterations: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """Isotropic remesh of a dense closed surface to about ``faces`` triangles, outward oriented."""
    area = surface_area(Vmc, Fmc)
    target = np.sqrt(4.0 * area / (np.sqrt(3.0) * faces))
    best = None
    for _ in range(passes):
        V, F = _remesh(Vmc, Fmc, target, iterations)
        err = len(F) / faces - 1.0
        if best is None or abs(err) < abs(best[2]):
            best = (V, F, err)
        log.info("remesh: target edge %.4f m -> %d faces (%+.1f %% of %d)", target, len(F), 100 * err, faces)
        if abs(err) <= tolerance:
            break
        target *= np.sqrt(len(F) / faces)
    V, F, _ = best
    if signed_volume(V, F) < 0:
        F = F[:, ::-1].copy()
    return V, np.ascontiguousarray(F, dtype=np.int32)


MESH_KINDS = ("isotropic", "quad", "irregular")
PIECES = ("hair",)
HAIR_NORMAL = np.array([0.0, -0.62, 0.78]) / np.linalg.norm([0.0, -0.62, 0.78])  # texture.py's hair boundary


def hair_sdf(shape: BodyShape, p: np.ndarray) -> np.ndarray:
    """The hair cap: the head's skull grown by 1.3 cm, cut by texture.py's hair boundary
    plane (back and top of the head), with the bun; mostly inside the head, as artist
    hair shells are."""
    s, L = shape.scale, shape.landmarks
    hf = float(np.linalg.norm(L["bun"] - L["head_center"]) / (np.linalg.norm(np.subtract(BUN, HEAD_CENTER)) * s))
    hc = L["head_center"]
    skull = sdf.ellipsoid(p, hc, np.array([0.075, 0.095, 0.10]) * hf * s + 0.013 * s, None)
    bun = sdf.ellipsoid(p, L["bun"], np.full(3, 0.045 * hf * s + 0.012 * s), None)
    shell = sdf.smooth_min(skull, bun, 0.02 * s)
    cut = -((p - hc) @ HAIR_NORMAL + 0.01 * hf * s)
    k = 0.015 * s
    return -sdf.smooth_min(-shell, -cut, k)  # smooth intersection


def _marching_hair(shape: BodyShape, faces: int) -> tuple[np.ndarray, np.ndarray]:
    h, _ = _voxel(shape, faces)
    h = min(h, 0.005 * shape.scale)
    s, hc = shape.scale, shape.landmarks["head_center"]
    r = 0.2 * s * max(1.0, float(np.linalg.norm(shape.landmarks["bun"] - hc)) / (0.1 * s))
    lo, hi = hc - r, hc + r
    n = np.ceil((hi - lo) / h).astype(int) + 1
    g = np.meshgrid(*(lo[k] + h * np.arange(n[k]) for k in range(3)), indexing="ij")
    vol = hair_sdf(shape, np.stack([a.ravel() for a in g], axis=1)).reshape(g[0].shape).astype(np.float32)
    Vmc, Fmc = _marching(vol, lo, h, "hair")
    return _decimate(Vmc, Fmc, 4 * faces)


def mesh_template(
    shape: BodyShape, faces: int, kind: str = "isotropic", irregularity: float = 0.5, pieces: tuple = ()
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body and its ``pieces`` (each one closed oriented manifold), triangulated as ``kind``,
    about ``faces`` triangles in all shared by area. Returns vertices (V, 3), faces (T, 3)
    and the piece of each vertex (V,) int8 (0 the body, then ``pieces`` in order)."""
    if kind not in MESH_KINDS:
        raise ValueError(f"mesh must be one of {MESH_KINDS}, got {kind!r}")
    for pc in pieces:
        if pc not in PIECES:
            raise ValueError(f"pieces must be among {PIECES}, got {pc!r}")
    if not pieces and kind == "isotropic":
        V, F = mesh_body(shape, faces)
        return V, F, np.zeros(len(V), dtype=np.int8)
    dense = [_marching_body(shape, faces)] + [_marching_hair(shape, faces) for pc in pieces if pc == "hair"]
    areas = np.array([surface_area(*d) for d in dense])
    share = np.maximum(np.round(faces * areas / areas.sum()).astype(int), 300)  # a piece needs a few rings
    share[0] = faces - share[1:].sum()
    Vs, Fs, piece, off = [], [], [], 0
    for i, ((Vd, Fd), n) in enumerate(zip(dense, share)):
        if kind == "isotropic":
            V, F = _isotropic(Vd, Fd, int(n))
        elif kind == "quad":
            dv = None
            if i == 0:  # hands and head meshed finer, as artists do
                lab = np.array([p.label for p in shape.primitives])[np.argmin(primitive_distances(shape, Vd), 1)]
                dv = np.isin(lab, [J["head"], J["l_wrist"], J["r_wrist"]])
            from .meshing import quad_split

            V, F = quad_split(
                Vd,
                Fd,
                int(n),
                dense_vertex=dv,
                density=2.0,
                qualitythr=0.3,
                longer=0.5 * float(irregularity),
                rng_key=i,
            )
        else:
            from .meshing import irregular

            V, F = irregular(Vd, Fd, lambda m, Vd=Vd, Fd=Fd: _isotropic(Vd, Fd, m), int(n), irregularity, rng_key=i)
        if signed_volume(V, F) < 0:
            F = F[:, ::-1].copy()
        _check_closed(V, F, f"synthetic {(['body'] + list(pieces))[i]} mesh ({kind})")
        Vs.append(V)
        Fs.append(F + off)
        piece.append(np.full(len(V), i, dtype=np.int8))
        off += len(V)
    return np.vstack(Vs), np.ascontiguousarray(np.vstack(Fs), dtype=np.int32), np.concatenate(piece)


# --------------------------------------------------------------------------- skinning
def _graph_laplacian(V: np.ndarray, F: np.ndarray) -> tuple[sp.csr_matrix, float]:
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    n = len(V)
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    A = (A + A.T).tocsr()
    D = sp.diags(np.asarray(A.sum(axis=1)).ravel())
    h = float(np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1).mean())
    return (D - A).tocsr(), D, h


# leg capsules: (upper joint, lower joint, upper radius, lower radius) at the reference height
LEG_SEGMENTS = [("hip", "knee", 0.078, 0.052), ("knee", "ankle", 0.05, 0.033)]


def smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Distance of points ``p (..., V, 3)`` to segments a-b (..., 1, 3): (distance, parameter u, foot)."""
    ab = b - a
    u = np.clip(np.einsum("...k,...k->...", p - a, ab) / np.einsum("...k,...k->...", ab, ab), 0.0, 1.0)
    foot = a + u[..., None] * ab
    return np.linalg.norm(p - foot, axis=-1), u, foot


def leg_clearance(shape: BodyShape, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rest distance (V,) of points to the nearest leg capsule's surface, and that leg (0 left, 1 right)."""
    s = shape.scale * shape.build
    best = np.full(len(V), np.inf)
    side = np.zeros(len(V), dtype=np.int8)
    for k, sd in enumerate(("l", "r")):
        for up, lo, r1, r2 in LEG_SEGMENTS:
            a, b = shape.joints[J[f"{sd}_{up}"]], shape.joints[J[f"{sd}_{lo}"]]
            d, u, _ = segment_distance(V, a[None], b[None])
            c = d - (r1 + u * (r2 - r1)) * s
            side = np.where(c < best, k, side)
            best = np.minimum(best, c)
    return best, side


def skinning_weights(
    shape: BodyShape, V: np.ndarray, F: np.ndarray, blend: float = 0.03, max_influences: int = 4
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth weights from nearest-primitive labels diffused over the mesh.

    Returns ``weights (V, J)`` (LBS, the skirt folded into the pelvis),
    ``skirt (V,)`` (the diffused skirt label) and ``labels (V,)`` (nearest
    primitive's label).
    """
    nl = SKIRT_LABEL + 1
    d = primitive_distances(shape, V)
    labels = np.array([p.label for p in shape.primitives])[np.argmin(d, axis=1)]
    W0 = np.zeros((len(V), nl))
    W0[np.arange(len(V)), labels] = 1.0
    L, D, h = _graph_laplacian(V, F)
    width = max(blend * shape.scale, 1.5 * h)  # at least a couple of rings on coarse meshes
    t = (width / h) ** 2
    solve = spla.factorized((D + t * L).tocsc())
    DW = D @ W0
    W = np.stack([solve(DW[:, k]) for k in range(nl)], axis=1)
    W = np.clip(W, 0.0, None)
    W /= W.sum(axis=1, keepdims=True)
    if shape.skirt_geometry is not None:
        # the skirt's underside joins the legs: hand it over to the thigh smoothly across the
        # annulus between leg and rim, so hip flexion stretches it instead of folding it
        clear, side = leg_clearance(shape, V)
        fade = smoothstep(clear / (0.08 * shape.scale))
        moved = W[:, SKIRT_LABEL] * (1.0 - fade)
        W[:, SKIRT_LABEL] -= moved
        hips = np.where(side == 0, J["l_hip"], J["r_hip"])
        np.add.at(W, (np.arange(len(V)), hips), moved)
    skirt = W[:, SKIRT_LABEL].copy()
    skirt[skirt < 0.01] = 0.0  # the diffusion's faint tail: the body itself is no cloth
    Wl = W[:, :SKIRT_LABEL].copy()
    Wl[:, J["pelvis"]] += W[:, SKIRT_LABEL]
    if max_influences < Wl.shape[1]:
        drop = np.argsort(Wl, axis=1)[:, :-max_influences]
        np.put_along_axis(Wl, drop, 0.0, axis=1)
    Wl /= Wl.sum(axis=1, keepdims=True)
    return Wl, skirt, labels


@dataclass
class Template:
    """The rest-pose subject: mesh, skeleton, skinning (see module docstring)."""

    vertices: np.ndarray
    faces: np.ndarray
    skeleton: Skeleton
    weights: np.ndarray
    skirt: np.ndarray
    labels: np.ndarray
    shape: BodyShape
    piece: np.ndarray | None = None  # (V,) int8: 0 the body, i the i-th of ``pieces``
    pieces: tuple = ()

    @property
    def has_skirt(self) -> bool:
        return self.shape.skirt_geometry is not None


def build_template(
    faces: int = 8000,
    height: float = 1.68,
    clothing: str = "none",
    arm_angle: float = 38.0,
    skirt: dict | None = None,
    blend: float = 0.03,
    build: float = 1.0,
    limbs: float = 1.0,
    head: float = 1.0,
    mesh: str = "isotropic",
    irregularity: float = 0.5,
    pieces: tuple | list = (),
) -> Template:
    """The subject at rest (see module docstring); deterministic for given arguments.

    ``build`` (girth), ``limbs`` (arm and leg length) and ``head`` (head size) are factors
    of the reference body, the height kept; ``mesh`` is the triangulation (isotropic, quad,
    irregular, see meshing.py), ``pieces`` extra closed pieces (``hair``: a hair cap
    over the head) meshed apart from the body and skinned by nearest-body-vertex transfer.
    """
    if clothing not in ("none", "skirt"):
        raise ValueError(f"clothing must be 'none' or 'skirt', got {clothing!r}")
    pieces = tuple(pieces)
    shape = BodyShape(
        height=height,
        arm_angle=arm_angle,
        clothing=clothing,
        skirt_params=dict(skirt or {}),
        build=build,
        limbs=limbs,
        head=head,
    )
    Vall, Fall, piece = mesh_template(shape, faces, kind=mesh, irregularity=irregularity, pieces=pieces)
    nb = int((piece == 0).sum())  # the body comes first
    V, F = Vall[:nb], Fall[np.all(Fall < nb, axis=1)]
    W, sk, labels = skinning_weights(shape, V, F, blend=blend)
    if nb < len(Vall):
        from scipy.spatial import cKDTree

        near = cKDTree(V).query(Vall[nb:])[1]
        W = np.vstack([W, W[near]])
        sk = np.concatenate([sk, sk[near]])
        labels = np.concatenate([labels, labels[near]])
        V, F = Vall, Fall
    skel = Skeleton(names=list(JOINT_NAMES), parents=np.array([p for _, p in JOINTS]), rest=shape.joints.copy())
    return Template(
        vertices=V, faces=F, skeleton=skel, weights=W, skirt=sk, labels=labels, shape=shape, piece=piece, pieces=pieces
    )
