"""Stage-level glue: what the track and markers rules run, free of Snakemake.

The workflow scripts call these with paths and the config sections; the
functions read the inputs, run the library and return arrays to write.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from meshtrack.data.dataset import Dataset, silhouette_reader
from meshtrack.data.flow_exr import read_flow
from meshtrack.data.mesh import read_mesh
from meshtrack.data.motion import read_motion
from meshtrack.errors import DatasetError, MeshtrackError
from meshtrack.tracking.loop import (
    DatasetFrames,
    FlowProvider,
    OracleFlow,
    RawFlow,
    StepA,
    StepB,
    Tracker,
    TrackParams,
    TrackResult,
)
from meshtrack.workflow.runtime import Progress

log = logging.getLogger("meshtrack.workflow.stages")


def flow_reader(folder: str | Path) -> Callable[[str, int], np.ndarray]:
    """(camera, t) -> (H, W, 2) cached flow t -> t+1 from ``folder/<camera>/<frame>.exr``."""
    folder = Path(folder)
    return lambda cam, t: read_flow(folder / cam / f"{t:06d}.exr")


def load_aligned(path: str | Path, n_vertices: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    V, F = read_mesh(path)
    if n_vertices is not None and len(V) != n_vertices:
        raise DatasetError(
            path,
            f"has {len(V)} vertices but the scan has {n_vertices}: the aligned "
            "scan must keep the scan's vertices and their order",
        )
    return V, F


def silhouette_inside(ds: Dataset, silhouette: Callable[[str, int], np.ndarray]):
    """``inside(k, t, points) -> bool`` for the marker selection (meshtrack.tracking.markers)."""
    names = ds.camera_names
    cams = [ds.cameras[c] for c in names]
    cache: dict = {}

    def inside(k, t, points):
        key = (k, t)
        if key not in cache:
            cache.clear()  # called frame-major, camera-minor: one mask at a time suffices
            cache[key] = silhouette(names[k], t)
        mask = cache[key]
        uv, z = cams[k].project(points)
        ok = (z > 0) & cams[k].in_image(uv)
        out = np.zeros(len(points), dtype=bool)
        ij = np.floor(uv[ok]).astype(np.int64)
        ij[:, 0] = np.clip(ij[:, 0], 0, mask.shape[1] - 1)
        ij[:, 1] = np.clip(ij[:, 1], 0, mask.shape[0] - 1)
        out[ok] = mask[ij[:, 1], ij[:, 0]]
        return out

    return inside


def run_markers(dataset_dir, aligned_ply, step_a_motion, silhouettes_dir, params: dict) -> dict:
    """Segmentation of the aligned scan, candidates, eqs. 1 and 2, verdicts (paper 3.3).

    Returns a JSON-ready dict (markers.json) and the (V,) int segmentation labels.
    """
    from meshtrack.geometry.laplacian import connected_components
    from meshtrack.tracking.markers import select_markers
    from meshtrack.tracking.segmentation import segment

    ds = Dataset(dataset_dir, check_frames=False)
    V, F = load_aligned(aligned_ply)
    step_a = read_motion(step_a_motion)
    motion = step_a.vertices
    eov = step_a.overlap_error if np.isfinite(step_a.overlap_error).any() else None
    if motion.shape[1] != len(V):
        raise DatasetError(step_a_motion, f"has {motion.shape[1]} vertices, the aligned scan {len(V)}")
    frames_used = judged_frames(eov, params.get("max_step_a_overlap"), len(motion))
    if frames_used < len(motion):
        log.info(
            "markers: Step A's E_ov exceeds %.2f from frame %d on (it has lost the subject there): "
            "tsc and mov judged on frames 0..%d of %d",
            float(params["max_step_a_overlap"]),
            frames_used,
            frames_used - 1,
            len(motion),
        )
    motion = motion[:frames_used]
    seg = segment(
        V,
        F,
        n_patches=int(params["candidates"]),
        lam=float(params["lam"]),
        iterations=int(params["iterations"]),
        balance_tol=float(params["balance_tol"]),
        seed=int(params["seed"]),
    )
    log.info(
        "segmentation: %d patches, sizes %d..%d (imbalance %.1f %%), %d Lloyd iterations",
        len(seg.candidates),
        seg.sizes.min(),
        seg.sizes.max(),
        100 * seg.imbalance,
        seg.iterations,
    )
    silhouette = silhouette_reader(silhouettes_dir, ds.cameras)
    inside = silhouette_inside(ds, silhouette)
    # topped up whatever too_few says: a shortfall is explained (cameras first) before it stops the stage
    sel = select_markers(
        motion,
        seg.candidates,
        inside,
        len(ds.camera_names),
        tr_tsc=float(params["tr_tsc"]),
        tr_mov=float(params["tr_mov"]),
        min_markers=int(params["min_markers"]),
        components=connected_components(F, len(V))[1],
        too_few="best",
    )
    early = eov[: min(3, len(eov))] if eov is not None else None
    bound = params.get("early_overlap_error")
    high_early = early is not None and bound is not None and len(early) and float(early.min()) > float(bound)
    cameras = None
    if sel.shortfall or high_early:
        cameras = camera_report(ds, motion, F, silhouette, sel.outside_by_camera)
        why = (
            f"the selection falls short of markers.min_markers {int(params['min_markers'])}"
            if sel.shortfall
            else f"Step A's E_ov is above markers.early_overlap_error {float(bound):g} from frame 0 on "
            f"({', '.join(f'{e:.3f}' for e in early)})"
        )
        cameras["line"] = f"markers: {why}; {cameras['line']}"
        log.warning("%s", cameras["line"])
    if sel.shortfall:
        if params.get("too_few", "best") == "error":
            raise MeshtrackError(f"{cameras['line']}. Then: {sel.shortfall}")
        log.warning(
            "markers: %s Kept the best-scoring rejected candidates instead (markers.too_few: best; "
            "markers.json lists them as 'marker: best of the rest').",
            sel.shortfall,
        )
    log.info(
        "markers: %d of %d candidates (tsc median %.3f, mov median %.3f m)",
        len(sel.markers),
        len(sel.candidates),
        float(np.median(sel.tsc)),
        float(np.median(sel.mov)),
    )
    doc = {
        "markers": sel.markers.tolist(),
        "n_markers": int(len(sel.markers)),
        "n_candidates": int(len(sel.candidates)),
        "thresholds": sel.thresholds,
        "frames_judged": int(frames_used),
        "rejected": {
            "tsc": int(np.sum([v == "rejected: tsc" for v in sel.verdict])),
            "mov": int(np.sum([v == "rejected: mov" for v in sel.verdict])),
            "both": int(np.sum([v == "rejected: tsc+mov" for v in sel.verdict])),
        },
        "kept_for_component": int(np.sum([v == "marker: best of its component" for v in sel.verdict])),
        "kept_best_of_rest": int(np.sum([v == "marker: best of the rest" for v in sel.verdict])),
        "shortfall": sel.shortfall,
        "cameras": cameras,
        "segmentation": {
            "patches": int(len(seg.candidates)),
            "imbalance": float(seg.imbalance),
            "sizes_min": int(seg.sizes.min()),
            "sizes_max": int(seg.sizes.max()),
            "iterations": int(seg.iterations),
        },
        "candidates": sel.as_records(),
    }
    return {"json": doc, "labels": seg.labels.astype(np.int32)}


def camera_report(
    ds: Dataset,
    motion: np.ndarray,
    faces: np.ndarray,
    silhouette: Callable[[str, int], np.ndarray],
    outside_by_camera: np.ndarray | None = None,
    hull_params: dict | None = None,
) -> dict:
    """Which cameras disagree with a tracked model, for a failure message: the model's overlap
    error camera by camera over the first (up to 3) frames (meshtrack.evaluation.metrics.overlap_by_camera),
    the share of the marker candidates' projections outside each camera's silhouette, and the
    leave-one-out hulls of frame 0 (meshtrack.alignment.hull.camera_outliers), which name the culprit
    where a joint fit is dragged by it. Returns a JSON-ready dict with ``named`` (the cameras
    that disagree, the hulls' first) and ``line`` (one line, cameras before thresholds)."""
    from meshtrack.alignment.align import disagreeing_cameras
    from meshtrack.alignment.hull import camera_outliers
    from meshtrack.evaluation.metrics import overlap_by_camera
    from meshtrack.imaging.render import MeshScene

    names = ds.camera_names
    cams = [ds.cameras[n] for n in names]
    frames = range(min(3, len(motion)))
    video = {t: [silhouette(n, t) for n in names] for t in frames}
    rel = np.zeros(len(names))
    for t in frames:
        scene = MeshScene(np.asarray(motion[t], dtype=np.float64), faces)
        rows = overlap_by_camera([scene.render(c).mask for c in cams], video[t], names)
        rel += [rows[n]["relative"] / len(frames) for n in names]
    e_ov = {n: float(e) for n, e in zip(names, rel)}
    outliers = camera_outliers(cams, video[0], hull_params)
    named = list(outliers["outliers"])
    named += [n for n in disagreeing_cameras(e_ov) if n not in named]
    outside = {n: float(x) for n, x in zip(names, outside_by_camera)} if outside_by_camera is not None else None
    per_cam = ", ".join(f"{n} {e_ov[n]:.3f}" for n in names)
    text = (
        f"{outliers['line']}"
        if outliers["outliers"]
        else f"camera(s) {', '.join(named)} disagree most"
        if named
        else outliers["line"]
    )
    text += f" (the model's overlap error per camera, frames 0..{len(frames) - 1}: {per_cam}"
    if outside is not None:
        text += "; candidates' projections outside each camera's silhouette: " + ", ".join(
            f"{n} {100 * outside[n]:.0f}%" for n in names
        )
    text += ")"
    if named:
        text += f". Fix camera {named[0]}'s calibration or silhouettes before changing thresholds"
    return {"overlap_error": e_ov, "outside_silhouette": outside, "hull": outliers, "named": named, "line": text}


def judged_frames(overlap_error, max_overlap, n_frames: int) -> int:
    """How many leading frames of Step A the marker selection judges: all of them, or
    (with ``max_overlap``) those before Step A's E_ov first exceeds it, at least 2. Past
    that frame Step A has lost the subject and every candidate looks bad."""
    if max_overlap is None or overlap_error is None:
        return n_frames
    bad = np.flatnonzero(np.asarray(overlap_error)[:n_frames] > float(max_overlap))
    return n_frames if len(bad) == 0 else max(int(bad[0]), min(2, n_frames))


def read_markers(path: str | Path) -> np.ndarray:
    try:
        doc = json.loads(Path(path).read_text())
        return np.asarray(doc["markers"], dtype=np.int64)
    except (OSError, KeyError, ValueError) as exc:
        raise DatasetError(path, f"not a markers.json of the markers stage ({exc})") from exc


def build_deformer(V, F, markers, params: dict):
    from meshtrack.tracking.deformation import LaplacianDeformer

    return LaplacianDeformer(
        V,
        F,
        markers,
        weights=float(params["marker_weight"]),
        laplacian=params["laplacian"],
        min_neighbours=int(params["min_neighbours"]),
        remove_global_rotation=bool(params["remove_global_rotation"]),
        harmonic_drop_tol=float(params["harmonic_drop_tol"]),
        dense_weight=float(params["dense_weight"]),
    )


def run_track(
    dataset_dir,
    aligned_ply,
    silhouettes_dir,
    method: str,
    flow_params: dict | None,
    variant: str,
    track: dict,
    flows_dir=None,
    markers_json=None,
    step_b: dict | None = None,
    oracle: bool = False,
    frames: int | None = None,
) -> TrackResult:
    """Track a sequence with one flow method and one deformation variant."""
    ds = Dataset(dataset_dir, check_frames=False)
    Vs, _ = ds.scan
    V, F = load_aligned(aligned_ply, len(Vs))
    cams = [ds.cameras[c] for c in ds.camera_names]
    p = TrackParams.from_config(track)
    if flows_dir is None:
        p.cached_flow_first_iteration = False
    source = DatasetFrames(
        ds, silhouette_reader(silhouettes_dir, ds.cameras), flow_reader(flows_dir) if flows_dir else None
    )
    if oracle:
        if not ds.has_ground_truth:
            raise MeshtrackError("the oracle flow needs ground truth (synthetic data)")
        flow = OracleFlow(ds.gt_frames, F, cams)  # reads frame t + 1 when it needs it
        p.cached_flow_first_iteration = False
    else:
        flow = FlowProvider(method, flow_params)
    if variant == "rawfl":
        deformation = RawFlow()
    elif variant == "step_a":
        deformation = StepA()
    elif variant == "step_b":
        if markers_json is None or step_b is None:
            raise MeshtrackError("step_b needs the markers and the step_b parameters")
        markers = read_markers(markers_json)
        deformation = StepB(build_deformer(V, F, markers, step_b))
        log.info("step_b: %d markers, Laplacian system factorised once", len(markers))
    else:
        raise MeshtrackError(f"unknown tracking variant {variant!r}")
    n = ds.num_frames if frames is None else min(int(frames), ds.num_frames)
    tracker = Tracker(cams, F, source, flow, p, rest_vertices=V)
    prog = Progress(log, n - 1, "frame pair")

    def report(t, res):
        prog.step(
            f"frame {t}: {res.iterations} iterations, E_ov {res.overlap_start:.4f} -> "
            f"{res.overlap_error:.4f}, {res.seconds:.1f} s"
        )

    result = tracker.run(V, deformation, n, progress=report)
    log.info("time per part (s): %s", ", ".join(f"{k} {v:.1f}" for k, v in result.timing.items()))
    return result


def run_refine(dataset_dir, aligned_ply, silhouettes_dir, params: dict, flow_params: dict | None = None) -> dict:
    """The refine stage: the flow-driven Laplacian correction of the aligned scan at frame 0.

    Returns the refined vertices (V, 3), the faces and a JSON-ready report (E_ov
    before and after, iterations, and with ground truth the frame-0 vertex error
    before and after, mm).
    """
    from meshtrack.alignment.refine import refine_alignment
    from meshtrack.imaging.flow import compute_flow
    from meshtrack.tracking.segmentation import segment

    ds = Dataset(dataset_dir, check_frames=False)
    V, F = load_aligned(aligned_ply, len(ds.scan[0]))
    cams = [ds.cameras[c] for c in ds.camera_names]
    sil = silhouette_reader(silhouettes_dir, ds.cameras)
    images = [ds.frame(c, 0) for c in ds.camera_names]
    sils = [sil(c, 0) for c in ds.camera_names]
    plates = [p if p is not None else (0.0, 0.0, 0.0) for p in (ds.background(c) for c in ds.camera_names)]
    seg = segment(V, F, n_patches=int(params["candidates"]), seed=int(params.get("seed", 0)))
    method = params["method"]
    res = refine_alignment(
        V,
        F,
        cams,
        images,
        sils,
        plates,
        lambda a, b, mask: compute_flow(method, a, b, flow_params, mask=mask),
        seg.candidates,
        params,
    )
    report = {
        "overlap_error_before": res.overlap_before,
        "overlap_error_after": res.overlap_after,
        "iterations": res.iterations,
        "history": res.history,
        "markers": int(len(seg.candidates)),
        "method": method,
    }
    if ds.has_ground_truth:
        gt = np.asarray(ds.gt_vertices[0], dtype=np.float64)
        for key, X in (("before", V), ("after", res.vertices)):
            e = np.linalg.norm(X - gt, axis=1) * 1000
            report[f"error_{key}_mean_mm"] = float(e.mean())
            report[f"error_{key}_max_mm"] = float(e.max())
    log.info(
        "refine: E_ov %.4f -> %.4f in %d iterations%s",
        res.overlap_before,
        res.overlap_after,
        res.iterations,
        (
            f"; frame-0 error {report['error_before_mean_mm']:.1f} -> {report['error_after_mean_mm']:.1f} mm"
            if ds.has_ground_truth
            else ""
        ),
    )
    return {"vertices": res.vertices, "faces": F, "report": report}
