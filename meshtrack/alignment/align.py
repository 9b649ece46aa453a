"""Initial alignment of the scan to the subject in frame 0 (paper Section 3.1).

The scan comes in its own frame (any rotation, any translation, a scale near
the subject's). We find the similarity ``world = s R scan + t`` in three steps:

1. Coarse start. Both the scan and the visual hull are sampled uniformly over
   their surfaces. Their sizes (RMS distance from the centroid) give the
   initial scale, and a ratio beyond ``max_scale_ratio`` (3) stops with an
   error (a scan in millimetres, say). Their principal axes give candidate
   rotations: all 24 proper rotations that map the scan's axes onto the
   hull's (6 axis orders x 4 sign patterns), since the axes of a person's
   width and depth can swap between a scan and a hull and every axis has a
   sign ambiguity. Each candidate gets a short similarity ICP and is scored
   by its silhouette overlap error at a coarse resolution.
2. ICP with scale: open3d's point-to-point ``registration_icp`` with
   ``TransformationEstimationPointToPoint(with_scaling=True)``, scan samples
   against hull samples, with shrinking correspondence distances, from each
   of the ``finalists`` (3) best candidates. ICP fits the hull, not the
   silhouettes, and the hull is biased wherever one camera's silhouettes are
   (JPEG chroma blur grows them): two orientations a half turn apart can end
   ICP with nearly the same overlap error, the wrong one ahead. So each
   finalist gets the first level of step 3, and the best refined fit wins.
3. Silhouette refinement. The visual hull is fatter than the subject (it fills
   concavities), so ICP leaves a bias. We minimise the silhouette overlap
   error of the scan rendered into every camera against the frame-0
   silhouettes, over the 7 similarity parameters (log-scale, a rotation
   vector about the scan's centroid, a translation; each scaled so that one
   unit moves the surface by about ``refine_step`` metres) with Nelder-Mead,
   coarse to fine over ``refine_levels`` (image sizes in cells along the
   longer side: the image is downsampled by an integer factor to about that).
   Rendering is by ray casting into a BVH of the scan built once: the rays of
   each camera are moved into the scan's frame by the inverse similarity. The
   objective is a soft XOR: per low-resolution cell, ``|model - coverage|``,
   where coverage is the fraction of the cell's full-resolution pixels inside
   the video silhouette, summed over cameras and divided by the silhouettes'
   area (the relative E_ov of docs/METHOD.md 1b).

The paper then corrects subtle pose differences with its flow-driven Laplacian
scheme; that refinement lives with step B, not here.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meshtrack.data.cameras import Camera
from meshtrack.defaults import with_defaults
from meshtrack.errors import MeshtrackError

DEFAULTS = {
    "samples": 4000,
    "max_scale_ratio": 3.0,
    "icp_distances": [0.3, 0.12, 0.05],
    "icp_iterations": 40,
    "coarse_size": 128,
    "refine": True,
    "refine_levels": [128, 256],
    "refine_step": 0.01,
    "refine_max_evaluations": 400,
    "finalists": 3,
    "max_overlap_error": 0.15,
    "poor_fit": "warn",
    "seed": 0,
}


# ------------------------------------------------------------------ geometry helpers
def surface_samples(vertices: np.ndarray, faces: np.ndarray, n: int, rng) -> np.ndarray:
    """(n, 3) points drawn uniformly (by area) over a triangle mesh's surface."""
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1)
    if area.sum() <= 0:
        raise MeshtrackError("the mesh has zero surface area")
    tri = rng.choice(len(faces), size=n, p=area / area.sum())
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    return v0[tri] + a[:, None] * (v1[tri] - v0[tri]) + b[:, None] * (v2[tri] - v0[tri])


def principal_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centroid (3,), principal axes (3, 3) (columns, largest variance first), RMS radius."""
    c = points.mean(axis=0)
    d = points - c
    cov = d.T @ d / len(d)
    w, E = np.linalg.eigh(cov)
    order = np.argsort(w)[::-1]
    return c, E[:, order], float(np.sqrt(w.sum()))


def candidate_rotations(E_scan: np.ndarray, E_hull: np.ndarray) -> list[np.ndarray]:
    """The 24 proper rotations taking the scan's principal axes onto the hull's (any order, sign)."""
    out = []
    for perm in itertools.permutations(range(3)):
        P = np.eye(3)[:, list(perm)]
        for signs in itertools.product((1.0, -1.0), repeat=3):
            R = E_hull @ P @ np.diag(signs) @ E_scan.T
            if np.linalg.det(R) > 0:
                out.append(R)
    return out


def rotation_from_vector(w: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation (3, 3) by |w| radians about w."""
    w = np.asarray(w, dtype=np.float64)
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.eye(3)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def rotation_angle(A: np.ndarray, B: np.ndarray) -> float:
    """Degrees of the rotation taking B to A."""
    return float(np.degrees(np.arccos(np.clip((np.trace(A @ B.T) - 1) / 2, -1.0, 1.0))))


def similarity_matrix(s: float, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = s * R
    T[:3, 3] = t
    return T


def split_similarity(T: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, R, t) of a 4x4 similarity; R re-orthonormalised."""
    M = T[:3, :3]
    s = float(np.cbrt(np.linalg.det(M)))
    U, _, Vt = np.linalg.svd(M / s)
    R = U @ Vt
    return s, R, T[:3, 3].copy()


def apply(s: float, R: np.ndarray, t: np.ndarray, X: np.ndarray) -> np.ndarray:
    return s * X @ R.T + t


# ------------------------------------------------------------------ ICP
def icp_similarity(
    source: np.ndarray, target: np.ndarray, init: np.ndarray, distances: list[float], iterations: int
) -> tuple[np.ndarray, float]:
    """Similarity ICP (open3d point-to-point with scaling): (4x4 transform, final inlier RMSE)."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(source, dtype=np.float64)))
    dst = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(target, dtype=np.float64)))
    T = np.asarray(init, dtype=np.float64)
    rmse = float("nan")
    for d in distances:
        res = reg.registration_icp(
            src,
            dst,
            float(d),
            T,
            reg.TransformationEstimationPointToPoint(with_scaling=True),
            reg.ICPConvergenceCriteria(relative_fitness=1e-7, relative_rmse=1e-7, max_iteration=int(iterations)),
        )
        if res.fitness > 0:
            T = np.asarray(res.transformation)
            rmse = float(res.inlier_rmse)
    return T, rmse


# ------------------------------------------------------------------ silhouette objective
@dataclass
class _View:
    camera: Camera
    d: int  # downsampling factor
    dirs: np.ndarray  # (h, w, 3) float32 world ray directions of the cell centres
    target: np.ndarray  # (h, w) float32 silhouette coverage of each cell
    box: tuple  # (x0, y0, x1, y1) cells around the video silhouette


def _cells(camera: Camera, mask: np.ndarray, d: int) -> _View:
    h, w = camera.height // d, camera.width // d
    i, j = np.meshgrid((np.arange(w) + 0.5) * d, (np.arange(h) + 0.5) * d)
    _, dirs = camera.rays(np.column_stack([i.ravel(), j.ravel()]))
    cov = mask[: h * d, : w * d].reshape(h, d, w, d).mean(axis=(1, 3)).astype(np.float32)
    ys, xs = np.nonzero(cov > 0)
    return _View(
        camera,
        d,
        dirs.reshape(h, w, 3).astype(np.float32),
        cov,
        (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1),
    )


class SilhouetteObjective:
    """Soft silhouette overlap error of the scan under a similarity, over all cameras.

    ``vertices (V, 3)``, ``faces (T, 3)``: the scan in its own frame;
    ``masks``: the frame-0 silhouettes (H, W) bool, one per camera.
    """

    def __init__(
        self, vertices: np.ndarray, faces: np.ndarray, cameras: list[Camera], masks: list[np.ndarray], nthreads: int = 0
    ):
        from scipy.spatial import ConvexHull

        from meshtrack.imaging.render import MeshScene

        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int32)
        self.cameras, self.masks = cameras, masks
        self.scene = MeshScene(self.vertices, self.faces, nthreads)
        try:
            self.outline = self.vertices[ConvexHull(self.vertices).vertices]
        except Exception:
            self.outline = self.vertices
        self._views: dict[int, list[_View]] = {}
        self.evaluations = 0

    def views(self, d: int) -> list[_View]:
        if d not in self._views:
            self._views[d] = [_cells(c, m, d) for c, m in zip(self.cameras, self.masks)]
        return self._views[d]

    def model_masks(self, s, R, t, d: int) -> list[np.ndarray]:
        """Low-resolution (cells) silhouettes of the scan under (s, R, t), one per camera."""
        out = []
        Rinv = R.T / s
        world_outline = apply(s, R, t, self.outline)
        for v in self.views(d):
            h, w = v.target.shape
            m = np.zeros((h, w), np.float32)
            uv, depth = v.camera.project(world_outline)
            x0, y0, x1, y1 = v.box
            if (depth > 0).all() and np.isfinite(uv).all():
                x0 = min(x0, int(np.floor(uv[:, 0].min() / d)) - 1)
                y0 = min(y0, int(np.floor(uv[:, 1].min() / d)) - 1)
                x1 = max(x1, int(np.ceil(uv[:, 0].max() / d)) + 1)
                y1 = max(y1, int(np.ceil(uv[:, 1].max() / d)) + 1)
            else:
                x0, y0, x1, y1 = 0, 0, w, h
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
            if x1 > x0 and y1 > y0:
                dirs = v.dirs[y0:y1, x0:x1].reshape(-1, 3) @ Rinv.T.astype(np.float32)
                origin = (Rinv @ (v.camera.center - t)).astype(np.float32)
                _, tri, _ = self.scene.cast(origin, dirs.astype(np.float32))
                m[y0:y1, x0:x1] = (tri >= 0).reshape(y1 - y0, x1 - x0)
            out.append(m)
        return out

    def __call__(self, s, R, t, d: int) -> float:
        self.evaluations += 1
        views = self.views(d)
        err = 0.0
        area = 0.0
        for v, m in zip(views, self.model_masks(s, R, t, d)):
            err += float(np.abs(m - v.target).sum())
            area += float(v.target.sum())
        return err / max(area, 1e-9)


def overlap_errors(
    vertices: np.ndarray, faces: np.ndarray, cameras: list[Camera], masks: list[np.ndarray]
) -> tuple[dict, list[np.ndarray]]:
    """Full-resolution XOR error per camera of a mesh state against silhouettes.

    Returns ({camera: {xor_pixels, silhouette_pixels, relative, iou}, "total": relative E_ov},
    rendered masks).
    """
    from meshtrack.evaluation.metrics import overlap_by_camera
    from meshtrack.imaging.render import MeshScene

    scene = MeshScene(vertices, faces)
    rendered = [scene.render(cam).mask for cam in cameras]
    return overlap_by_camera(rendered, masks, [c.name for c in cameras]), rendered


def disagreeing_cameras(relative: dict[str, float], floor: float = 0.1, factor: float = 3.0) -> list[str]:
    """Cameras whose relative overlap error stands out, worst first: above ``floor`` and
    ``factor`` times the median of the cameras."""
    med = float(np.median(list(relative.values())))
    return sorted((c for c, e in relative.items() if e > max(floor, factor * med)), key=lambda c: -relative[c])


def needs_consistency_check(errors: dict, names: list[str], params: dict | None = None) -> bool:
    """Whether an alignment's overlap errors (:func:`overlap_errors`) call for the leave-one-out
    hulls (meshtrack.alignment.hull.camera_outliers), which name a camera that drags the joint fit:
    the error over all cameras above align.max_overlap_error, or some cameras disagreeing with the
    rest (:func:`disagreeing_cameras`)."""
    if errors["total"] > with_defaults(DEFAULTS, params)["max_overlap_error"]:
        return True
    return bool(disagreeing_cameras({n: errors[n]["relative"] for n in names}))


def fit_verdict(
    errors: dict,
    names: list[str],
    params: dict | None = None,
    see: str = "align/overlay/{camera}.png",
    log=None,
    outliers: dict | None = None,
) -> dict:
    """What an alignment's overlap errors (:func:`overlap_errors`) say about its inputs.

    Returns {"disagreeing_cameras": the cameras that stand out, worst first, "warnings": one
    line each, "poor_fit": the poor-fit line or None}. The fit is poor when the overall E_ov
    exceeds ``max_overlap_error``; the line names the cameras that disagree most (or says
    that all disagree alike) and a file to look at, ``see`` with the camera's name. With ``poor_fit: error`` a poor fit raises
    MeshtrackError with that line; with ``warn`` it is logged.

    ``outliers``: meshtrack.alignment.hull.camera_outliers of the same silhouettes. The joint fit is
    dragged by a bad camera (a good camera can end worst), so when it names a camera that one
    is the cause, ahead of the cameras the fit's errors single out.
    """
    p = with_defaults(DEFAULTS, params)
    rel = {n: float(errors[n]["relative"]) for n in names}
    med = float(np.median(list(rel.values())))
    odd = disagreeing_cameras(rel)
    warnings = [
        f"camera {n}: the aligned scan disagrees with its silhouette (overlap error {rel[n]:.3f}, the "
        f"cameras' median {med:.3f}): its calibration or its silhouettes are likely wrong; see "
        f"{see.format(camera=n)}"
        for n in odd
    ]
    if log is not None:
        for w in warnings:
            log.warning("%s", w)
    named = list(outliers["outliers"]) if outliers else []
    out = {"disagreeing_cameras": named + [c for c in odd if c not in named], "warnings": warnings, "poor_fit": None}
    total, bound = float(errors["total"]), float(p["max_overlap_error"])
    if total <= bound:
        return out
    ranked = sorted(rel, key=lambda c: -rel[c])
    per_camera = ", ".join(f"{c} {rel[c]:.3f}" for c in names)
    if named:
        cause = (
            f"{outliers['line']} (the fit's overlap error per camera: {per_camera}); see {see.format(camera=named[0])}"
        )
    elif odd:
        others = [rel[c] for c in names if c not in odd]
        cause = (
            f"camera(s) {', '.join(f'{c} ({rel[c]:.3f})' for c in odd)} disagree most (the others' "
            f"median {float(np.median(others)) if others else med:.3f}): their silhouettes (frames stored "
            f"lossily, in greyscale, or a wrong plate?) or their calibration are likely wrong; see "
            f"{see.format(camera=odd[0])}"
        )
    else:
        cause = (
            f"every camera disagrees alike ({rel[ranked[-1]]:.3f} {ranked[-1]} .. {rel[ranked[0]]:.3f} "
            f"{ranked[0]}): the scan is likely not the subject of frame 0, or the silhouettes fail in "
            f"every camera (plates, thresholds); see {see.format(camera=ranked[0])}"
        )
    if outliers and not named:
        cause += f"; {outliers['line']}"
    out["poor_fit"] = (
        f"the best fit of the scan leaves an overlap error of {total:.3f} over all cameras "
        f"(align.max_overlap_error {bound:g}): {cause}. Fix them, or set align.poor_fit: warn "
        f"to go on with this fit"
    )
    if p["poor_fit"] == "error":
        raise MeshtrackError(f"align: {out['poor_fit']}")
    if log is not None:
        log.warning("align: %s", out["poor_fit"])
    return out


# ------------------------------------------------------------------ the alignment
@dataclass
class Alignment:
    """world = scale * rotation @ scan + translation, and the figures of how it was found."""

    scale: float
    rotation: np.ndarray
    translation: np.ndarray
    vertices: np.ndarray  # (V, 3) aligned scan, scan vertex order
    stats: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "scale": self.scale,
            "rotation": self.rotation.tolist(),
            "translation": self.translation.tolist(),
            "matrix": similarity_matrix(self.scale, self.rotation, self.translation).tolist(),
            **self.stats,
        }


def check_scale(scan_size: float, hull_size: float, max_ratio: float, scan_path=None) -> float:
    """Ratio hull / scan size; MeshtrackError when beyond ``max_ratio`` either way."""
    ratio = hull_size / scan_size
    if ratio > max_ratio or ratio < 1.0 / max_ratio:
        name = str(scan_path) if scan_path else "the scan"
        if ratio < 1:
            guess = " (a scan in millimetres against a calibration in metres?)" if ratio < 0.01 else ""
            what = f"{1 / ratio:.3g} times larger than"
        else:
            guess = " (a scan in metres against a calibration in millimetres, or in km?)" if ratio > 100 else ""
            what = f"{ratio:.3g} times smaller than"
        raise MeshtrackError(
            f"{name}: its size ({scan_size:.4g} RMS radius, scan units) is {what} the visual hull of frame "
            f"0 ({hull_size:.4g} m){guess}; the scan and the calibration must both be in metres "
            f"(align.max_scale_ratio = {max_ratio}). Convert the scan, or check the calibration's units"
        )
    return ratio


def align_scan(
    scan_vertices: np.ndarray,
    scan_faces: np.ndarray,
    hull_vertices: np.ndarray,
    hull_faces: np.ndarray,
    cameras: list[Camera],
    masks: list[np.ndarray],
    params: dict | None = None,
    log=None,
    scan_path: str | Path | None = None,
) -> Alignment:
    """Register the scan to the subject of frame 0 (module docstring)."""
    p = with_defaults(DEFAULTS, params)
    rng = np.random.default_rng(int(p["seed"]))
    Vs = np.asarray(scan_vertices, dtype=np.float64)
    Fs = np.asarray(scan_faces, dtype=np.int32)
    n = int(p["samples"])
    P_scan = surface_samples(Vs, Fs, n, rng)
    P_hull = surface_samples(np.asarray(hull_vertices, float), np.asarray(hull_faces), n, rng)
    c_s, E_s, rho_s = principal_frame(P_scan)
    c_h, E_h, rho_h = principal_frame(P_hull)
    ratio = check_scale(rho_s, rho_h, float(p["max_scale_ratio"]), scan_path)
    s0 = ratio
    obj = SilhouetteObjective(Vs, Fs, cameras, masks)
    dists = [float(f) * rho_h for f in p["icp_distances"]]
    iters = int(p["icp_iterations"])
    d_coarse = downsample_factor(cameras, int(p["coarse_size"]))

    # 1. coarse start: every principal-axis correspondence, a short ICP each, best silhouette overlap
    cands = []
    for R in candidate_rotations(E_s, E_h):
        T0 = similarity_matrix(s0, R, c_h - s0 * R @ c_s)
        T, _ = icp_similarity(P_scan, P_hull, T0, dists[:1], max(5, iters // 4))
        s, Rr, t = split_similarity(T)
        cands.append((obj(s, Rr, t, d_coarse), T))
    cands.sort(key=lambda c: c[0])
    if log is not None:
        log.info(
            "coarse start: 24 orientations, overlap errors %.3f (best) .. %.3f (worst) at 1/%d resolution",
            cands[0][0],
            cands[-1][0],
            d_coarse,
        )

    # 2. full ICP with scale from the best few candidates
    finalists = []
    for _e0, T in cands[: int(p["finalists"])]:
        T, rmse = icp_similarity(P_scan, P_hull, T, dists, iters)
        s, R, t = split_similarity(T)
        finalists.append({"icp_error": obj(s, R, t, d_coarse), "icp_scale": s, "s": s, "R": R, "t": t, "rmse": rmse})
    # ICP fits the hull, which is fatter than the subject wherever a camera's silhouettes are (a
    # JPEG-blurred camera's grow by 60 %): two orientations a half turn apart can end ICP within
    # a percent of each other with the wrong one ahead. So every finalist is refined against the
    # silhouettes at the first level and the best refined fit wins (``finalists: 1``: ICP decides).
    if p["refine"] and len(finalists) > 1:
        first = {**p, "refine_levels": list(p["refine_levels"])[:1]}
        for c in finalists:
            c["s"], c["R"], c["t"], c["info"] = refine_silhouette(obj, c["s"], c["R"], c["t"], Vs, first)
            c["refined_error"] = c["info"][-1]["error_after"]
        finalists.sort(key=lambda c: c["refined_error"])
    else:
        finalists.sort(key=lambda c: c["icp_error"])
    best = finalists[0]
    e_icp, s, R, t, rmse = best["icp_error"], best["s"], best["R"], best["t"], best["rmse"]
    if log is not None:
        log.info("ICP with scale: scale %.4f, inlier RMSE %.4f m, overlap error %.4f", best["icp_scale"], rmse, e_icp)
        for k, c in enumerate(finalists):
            log.info(
                "orientation %d: %.1f degrees from the chosen one, overlap error %.4f after ICP%s",
                k,
                rotation_angle(c["R"], R),
                c["icp_error"],
                f", {c['refined_error']:.4f} refined" if "refined_error" in c else "",
            )
    stats = {
        "scan_rms_radius": rho_s,
        "hull_rms_radius_m": rho_h,
        "initial_scale": s0,
        "coarse_overlap_error": cands[0][0],
        "icp_scale": best["icp_scale"],
        "icp_rmse_m": rmse,
        "icp_overlap_error": e_icp,
        "finalists": [
            {
                "degrees_from_chosen": rotation_angle(c["R"], R),
                "icp_overlap_error": c["icp_error"],
                **({"refined_overlap_error": c["refined_error"]} if "refined_error" in c else {}),
            }
            for c in finalists
        ],
    }

    # 3. silhouette refinement over the 7 similarity parameters
    if p["refine"]:
        done = best.get("info", [])
        rest = {**p, "refine_levels": list(p["refine_levels"])[len(done) :]}
        s, R, t, info = refine_silhouette(obj, s, R, t, Vs, rest, log)
        stats["refinement"] = done + info
    V_world = apply(s, R, t, Vs)
    return Alignment(scale=s, rotation=R, translation=t, vertices=V_world, stats=stats)


def downsample_factor(cameras: list[Camera], size: int) -> int:
    """The integer factor taking the largest image's longer side to about ``size`` cells."""
    longest = max(max(c.width, c.height) for c in cameras)
    return max(1, int(round(longest / max(int(size), 1))))


def refine_silhouette(
    obj: SilhouetteObjective, s: float, R: np.ndarray, t: np.ndarray, scan_vertices: np.ndarray, params: dict, log=None
):
    """Nelder-Mead over (log-scale, rotation vector, translation), coarse to fine."""
    from scipy.optimize import minimize

    p = with_defaults(DEFAULTS, params)
    c = scan_vertices.mean(axis=0)
    step = float(p["refine_step"])
    info = []
    for size in p["refine_levels"]:
        d = downsample_factor(obj.cameras, int(size))
        rho = float(np.sqrt(((s * (scan_vertices - c)) ** 2).sum(axis=1).mean()))
        unit = np.array([step / rho] * 4 + [step] * 3)  # parameter units: ~``step`` metres of motion
        cw = apply(s, R, t, c[None])[0]  # the centroid in the world

        def unpack(x, s=s, R=R, cw=cw, unit=unit):
            x = x * unit
            s1 = s * np.exp(x[0])
            R1 = rotation_from_vector(x[1:4]) @ R
            t1 = cw + x[4:7] - s1 * R1 @ c  # rotate and scale about the centroid, then translate
            return s1, R1, t1

        def f(x, d=d):
            return obj(*unpack(x), d)

        e0 = f(np.zeros(7))
        scale = float(d)  # initial simplex: about d * refine_step (d cells of 1/d resolution)
        simplex = np.vstack([np.zeros(7), np.eye(7) * scale])
        n_eval0 = obj.evaluations
        res = minimize(
            f,
            np.zeros(7),
            method="Nelder-Mead",
            options={
                "initial_simplex": simplex,
                "xatol": 0.05,
                "fatol": 1e-6,
                "maxfev": int(p["refine_max_evaluations"]),
            },
        )
        if res.fun < e0:
            s, R, t = unpack(res.x)
        info.append(
            {
                "downsample": d,
                "error_before": e0,
                "error_after": float(min(res.fun, e0)),
                "evaluations": obj.evaluations - n_eval0,
            }
        )
        if log is not None:
            log.info(
                "silhouette refinement at 1/%d: overlap error %.4f -> %.4f (%d evaluations)",
                d,
                e0,
                min(res.fun, e0),
                obj.evaluations - n_eval0,
            )
    return s, R, t, info
