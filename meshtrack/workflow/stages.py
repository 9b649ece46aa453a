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

from meshtrack.data.dataset import Dataset, read_mask, silhouette_reader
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
        own_unmeasured=bool(params["own_unmeasured"]),
        own_markers=bool(params["own_unmeasured_markers"]),
        local_rotations=int(params["local_rotations"]),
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
        log.info("step_b: %d markers, own_unmeasured %s", len(markers), bool(step_b["own_unmeasured"]))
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


def run_check(dataset_dir, params: dict, log=log) -> dict:
    """The check stage: a dataset's summary (cameras, frames, scan, calibration sanity), or a clear error."""
    from meshtrack.data.dataset_check import summarize

    ds = Dataset(dataset_dir)
    summary = summarize(ds, decode_all=params["decode_all"], min_cameras=params["min_cameras"])
    log.info(
        "%d cameras (%s), %d frames, scan %d vertices / %d faces",
        len(summary["cameras"]),
        ", ".join(summary["image_sizes"]),
        summary["frames"],
        summary["scan"]["vertices"],
        summary["scan"]["faces"],
    )
    return summary


def run_hull(dataset_dir, camera_names, mask_paths, params: dict, log=log) -> dict:
    """The hull stage: the visual hull of frame 0 and how well it covers each camera's silhouette.

    Returns the hull's vertices and faces and its JSON-ready stats (with per_camera coverage).
    """
    from meshtrack.alignment.hull import silhouette_consistency, visual_hull

    ds = Dataset(dataset_dir, check_frames=False)
    names = list(camera_names)
    cameras = [ds.cameras[n] for n in names]
    masks = [read_mask(p) for p in mask_paths]
    hull = visual_hull(cameras, masks, params, log)
    consistency = silhouette_consistency(hull, cameras, masks)
    for n in names:
        c = consistency[n]
        log.info("camera %s: the hull covers %.1f%% of its silhouette (IoU %.3f)", n, 100 * c["coverage"], c["iou"])
        if c["coverage"] < 0.9:
            log.warning(
                "camera %s: the hull covers only %.0f%% of its silhouette: the other cameras carve "
                "away what it sees, so its calibration or its mask is likely wrong (hull.tolerance "
                "lets the hull ignore it; see align/overlay/%s.png)",
                n,
                100 * c["coverage"],
                n,
            )
    stats = dict(hull.stats, cameras=names, per_camera=consistency)
    log.info(
        "hull: volume %.4f m^3, extent %s m, %d vertices, %d faces",
        stats["volume_m3"],
        [round(x, 3) for x in stats["extent_m"]],
        stats["vertices"],
        stats["faces"],
    )
    return {"vertices": hull.vertices, "faces": hull.faces, "stats": stats}


def run_align(
    dataset_dir, camera_names, mask_paths, hull_ply, hull_stats_json, params: dict, hull_params: dict, log=log
) -> dict:
    """The align stage: the similarity taking the scan onto the subject of frame 0, and its verdict.

    A poor fit (align.max_overlap_error) or cameras that disagree run the leave-one-out hulls,
    which name the camera that drags the fit. Returns the aligned vertices, the faces and the
    JSON-ready transform.json.
    """
    from meshtrack.alignment.align import align_scan, fit_verdict, needs_consistency_check, overlap_errors
    from meshtrack.alignment.hull import camera_outliers
    from meshtrack.evaluation.metrics import signed_volume

    ds = Dataset(dataset_dir, check_frames=False)
    names = list(camera_names)
    cameras = [ds.cameras[n] for n in names]
    masks = [read_mask(p) for p in mask_paths]
    V, F = ds.scan
    HV, HF = read_mesh(hull_ply)
    hull_stats = json.loads(Path(hull_stats_json).read_text())
    log.info(
        "scan %d vertices, %d faces; hull %d faces, volume %.4f m^3", len(V), len(F), len(HF), hull_stats["volume_m3"]
    )
    a = align_scan(V, F, HV, HF, cameras, masks, params, log, scan_path=ds.root / "scan.ply")
    errors, _ = overlap_errors(a.vertices, F, cameras, masks)
    log.info("aligned: scale %.5f, overlap error (XOR / silhouette area, all cameras) %.4f", a.scale, errors["total"])
    for n in names:
        log.info("camera %s: overlap error %.4f, IoU %.4f", n, errors[n]["relative"], errors[n]["iou"])
    # a poor fit stops before the overlays exist: point at the silhouette the stage read
    see = str(Path(mask_paths[0]).parent.parent / "{camera}" / "000000.png")
    outliers = None
    if needs_consistency_check(errors, names, params):
        # the joint fit is dragged by a bad camera: the leave-one-out hulls say which one it is
        outliers = camera_outliers(cameras, masks, hull_params)
        log.info("silhouette consistency: %s", outliers["line"])
    verdict = fit_verdict(errors, names, params, see, log, outliers)
    out = a.to_dict()
    out.update(
        {
            "overlap_error": errors["total"],
            "per_camera": {n: errors[n] for n in names},
            "poor_fit": verdict["poor_fit"],
            "disagreeing_cameras": verdict["disagreeing_cameras"],
            "silhouette_consistency": outliers,
            "hull": {k: hull_stats[k] for k in ("volume_m3", "extent_m", "resolution", "faces")},
            # enclosed volume of the aligned scan (meaningful when the scan is closed)
            "scan_volume_m3": abs(signed_volume(a.vertices, F)),
        }
    )
    return {"vertices": a.vertices, "faces": F, "json": out}


def run_flow_epe(dataset_dir, flow_paths, method: str, log=log) -> dict:
    """The flow_epe stage: end-point error of a method's flows (``<camera>/<frame>.exr``) against
    the dataset's ground truth, inside the ground-truth silhouettes. Returns epe.json's dict."""
    from meshtrack.imaging.flow import OUTLIER_PX, epe_report, flow_error_stats

    ds = Dataset(dataset_dir)
    if not (ds.root / "ground_truth" / "flow").is_dir():
        raise DatasetError(
            ds.root / "ground_truth" / "flow", "ground-truth flow is missing: the flow of this dataset cannot be scored"
        )

    def scored():
        for path in map(Path, flow_paths):
            cam, t = path.parent.name, int(path.stem)
            est = read_flow(path)
            gt = ds.gt_flow(cam, t)
            if gt.shape != est.shape:
                raise DatasetError(
                    ds.root / "ground_truth" / "flow" / cam / f"{t:06d}.exr",
                    f"ground-truth flow is {gt.shape[1]}x{gt.shape[0]}, the frames are {est.shape[1]}x{est.shape[0]}",
                )
            yield cam, t, flow_error_stats(est, gt, ds.gt_silhouette(cam, t))

    report = epe_report(scored())
    overall = report["overall"]
    for cam, s in report["per_camera"].items():
        log.info(
            "%s: EPE %.3f px, %.2f%% > %g px over %d pixels",
            cam,
            s["epe"],
            100 * s["outliers"],
            OUTLIER_PX,
            s["pixels"],
        )
    log.info("%s overall: EPE %.3f px, %.2f%% > %g px", method, overall["epe"], 100 * overall["outliers"], OUTLIER_PX)
    return {
        "method": method,
        "dataset": str(ds.root),
        "outlier_px": OUTLIER_PX,
        "region": "ground-truth silhouette of the source frame, where the ground-truth flow is finite",
        "overall": overall,
        "per_camera": report["per_camera"],
        "per_frame_epe": report["per_frame_epe"],
    }


def run_flow(
    dataset_dir,
    camera: str,
    method: str,
    params: dict,
    out_paths,
    threads: int = 1,
    log=log,
    silhouettes_dir=None,
    roi_dilation_px: int = 0,
) -> None:
    """The flow stage: forward flow t -> t+1 of one camera with one method, one ``<frame>.exr``
    per path of ``out_paths`` (named by the frame t the flow starts from).

    With ``silhouettes_dir`` and ``roi_dilation_px`` > 0 (config flow.roi_dilation_px), each
    pair's flow is computed where the subject is (a meshtrack addition): inside the union of the
    silhouettes of t and t+1 grown by ``roi_dilation_px``, on its bounding box plus the flow's
    context margin (meshtrack.imaging.flow.compute_flow with that mask); the EXR is full size,
    NaN outside the grown union."""
    import cv2

    from meshtrack.data.flow_exr import write_flow
    from meshtrack.imaging.flow import METHODS, compute_flow

    cv2.setNumThreads(int(threads))
    out_paths = list(out_paths)
    ds = Dataset(dataset_dir)
    if camera not in ds.cameras:
        raise MeshtrackError(f"{ds.root}: camera {camera!r} is not in the dataset (cameras: {ds.camera_names})")
    d = int(roi_dilation_px) if silhouettes_dir is not None else 0
    silhouette = silhouette_reader(silhouettes_dir, ds.cameras) if d > 0 else None
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * d + 1, 2 * d + 1)) if d > 0 else None
    log.info(
        "%s, camera %s: %d frame pairs, method %s (%s input, %d OpenCV threads), params %s, %s",
        ds.root,
        camera,
        len(out_paths),
        method,
        "colour" if METHODS[method].colour else "grey",
        cv2.getNumThreads(),
        params,
        f"inside the silhouettes of t and t+1 grown by {d} px" if d > 0 else "whole images",
    )
    progress = Progress(log, len(out_paths), "frame pair")
    loaded = (None, None, None)  # (frame index, image, silhouette): frame t+1 of one pair is frame t of the next
    for out in out_paths:
        t = int(Path(out).stem)
        img0 = loaded[1] if loaded[0] == t else ds.frame(camera, t)
        img1 = ds.frame(camera, t + 1)
        mask = None
        if silhouette is not None:
            s0 = loaded[2] if loaded[0] == t else silhouette(camera, t)
            s1 = silhouette(camera, t + 1)
            loaded = (t + 1, img1, s1)
            mask = cv2.dilate((s0 | s1).astype(np.uint8), kernel) > 0
        else:
            loaded = (t + 1, img1, None)
        flow = compute_flow(method, img0, img1, params, mask=mask)
        write_flow(out, flow)
        mag = np.linalg.norm(flow, axis=2)
        ok = np.isfinite(mag)
        progress.step(
            f"{camera} {t:06d} -> {t + 1:06d}: median |flow| "
            f"{np.median(mag[ok]) if ok.any() else float('nan'):.2f} px, max "
            f"{mag[ok].max() if ok.any() else float('nan'):.1f} px, {1 - ok.mean():.1%} NaN"
        )


def run_silhouettes(dataset_dir, camera: str, params: dict, mask_paths, log=log) -> dict:
    """The silhouettes stage: every frame's silhouette of one camera, written to ``mask_paths``
    (``<frame>.png``, one per frame of the dataset). Returns the JSON-ready stats (source,
    thresholds, the area the silhouette covers frame by frame)."""
    from meshtrack.data.atomic import write_mask
    from meshtrack.imaging.silhouettes import CameraSilhouettes

    ds = Dataset(dataset_dir)
    if camera not in ds.cameras:
        raise MeshtrackError(f"camera {camera!r} is not in {ds.root / 'sequence.yaml'} (cameras: {ds.camera_names})")
    outputs = {int(Path(p).stem): p for p in mask_paths}
    if sorted(outputs) != list(range(ds.num_frames)):
        raise MeshtrackError(
            f"{ds.root / 'sequence.yaml'} says {ds.num_frames} frames but the workflow "
            f"expected {len(outputs)}: the dataset changed since the run was planned; "
            "run again"
        )
    sil = CameraSilhouettes(ds, camera, params)
    if sil.from_dataset:
        log.info("camera %s: using the dataset's own silhouettes", camera)
    else:
        t = sil.thresholds
        log.info(
            "camera %s: thresholds chroma %.2f, brightness %.2f (%s; noise: chroma mode %.2f, "
            "spread %.2f; brightness spread %.2f)",
            camera,
            t.chroma,
            t.brightness,
            "estimated" if t.estimated else "from config",
            t.chroma_mode,
            t.chroma_spread,
            t.brightness_spread,
        )
    progress = Progress(log, ds.num_frames)
    areas = []
    for frame in range(ds.num_frames):
        mask = sil(frame)
        write_mask(outputs[frame], mask)
        areas.append(float(mask.mean()))
        if frame % 25 == 24 or frame == ds.num_frames - 1:
            progress.step(f"silhouette covers {areas[-1]:.1%}", n=frame + 1 - progress.done)
    return {
        "camera": camera,
        "source": "dataset" if sil.from_dataset else "background subtraction",
        "thresholds": None if sil.thresholds is None else sil.thresholds.to_dict(),
        "area_fraction": {"min": min(areas), "mean": float(np.mean(areas)), "max": max(areas), "per_frame": areas},
    }


def run_evaluate(
    dataset_dir,
    motion_path,
    silhouette_dir,
    name: tuple[str, str, str],
    params: dict,
    track_benchmark=None,
    flow_benchmarks=(),
    threads: int = 1,
    log=log,
) -> tuple[dict, dict]:
    """The evaluate stage: the metrics of one motion (``name``: sequence, method, variant) against
    the silhouettes of ``silhouette_dir`` and, if the dataset has it, the ground truth.

    Returns metrics.json's dict and per_frame.csv's columns.
    """
    from meshtrack.data.motion import read_motion
    from meshtrack.evaluation.evaluate import evaluate_motion, timing

    seq, method, variant = name
    ds = Dataset(dataset_dir, check_frames=False)
    motion = read_motion(motion_path, n_vertices=len(ds.scan[0]))
    n_frames = motion.n_frames
    if n_frames > ds.num_frames:
        raise MeshtrackError(f"{motion_path}: {n_frames} frames but the dataset has {ds.num_frames}")
    cams = [ds.cameras[c] for c in ds.camera_names]
    gt = ds.gt_frames[:n_frames] if ds.has_ground_truth else None  # read frame by frame
    log.info(
        "%s/%s/%s: %d frames, %d vertices, %d cameras, ground truth: %s, silhouettes: %s",
        seq,
        method,
        variant,
        n_frames,
        motion.vertices.shape[1],
        len(cams),
        "yes" if gt is not None else "no",
        params["silhouettes"],
    )
    summary, columns = evaluate_motion(
        motion,
        cams,
        silhouette_reader(silhouette_dir, ds.cameras),
        gt=gt,
        nthreads=threads,
        progress=Progress(log, n_frames, "frame"),
    )
    summary = {
        "sequence": seq,
        "method": method,
        "variant": variant,
        "motion": str(motion_path),
        "silhouettes": params["silhouettes"],
        **summary,
        "time": timing(n_frames, track_benchmark, list(flow_benchmarks), motion.seconds),
    }
    e, t = summary["error"], summary["time"]

    def num(x):  # a figure of the summary, which may be missing (None)
        return "n/a" if x is None else f"{x:.2f}"

    log.info(
        "error %s mm (peak %s), VOLCHG %.2f %%, MQLT %.4f (frame 0: %.4f), E_ov %.2f %%, "
        "%s s per frame pair (track %s + flow %s; %d flow benchmark files)",
        num(e["mean_mm"]),
        num(e["peak_mean_mm"]),
        summary["volume"]["volchg_pct"],
        summary["mqlt"]["mean"],
        summary["mqlt"]["frame0"],
        summary["eov"]["mean_pct"],
        num(t["seconds_per_frame_pair"]),
        num(t["track_seconds_per_frame_pair"]),
        num(t["flow_seconds_per_frame_pair"]),
        t["flow_benchmarks_found"],
    )
    return summary, columns


def table1_metrics(rows: list[dict]) -> dict:
    """(method, variant) -> metrics.json of every row whose evaluation exists; a row without one
    is left out (Table 1 shows it as failed)."""
    return {
        (r["method"], r["variant"]): json.loads(Path(r["metrics"]).read_text())
        for r in rows
        if Path(r["metrics"]).is_file()
    }


def table1_markdown(seq: str, rows: list[dict], dataset_dir, metrics: dict | None = None) -> str:
    """Table 1 of a sequence as Markdown from the evaluations the rows name (table1_metrics unless
    ``metrics`` is given); a row whose evaluation is missing is a failed row."""
    from meshtrack.evaluation.paper_table import render_markdown

    metrics = table1_metrics(rows) if metrics is None else metrics
    ds = Dataset(dataset_dir, check_frames=False)
    first = next(iter(metrics.values()), None)
    if first is None:  # every row failed: the scan's own sizes
        V, F = ds.scan
        first = {"vertices": len(V), "faces": len(F), "has_ground_truth": ds.has_ground_truth}
    info = {
        "frames": ds.num_frames,
        "cameras": len(ds.camera_names),
        "image_size": ", ".join(sorted({f"{c.width}x{c.height}" for c in ds.cameras.values()})),
        "vertices": first["vertices"],
        "faces": first["faces"],
        "has_ground_truth": first["has_ground_truth"],
    }
    return render_markdown(seq, rows, metrics, info)


def run_table1(seq: str, rows: list[dict], dataset_dir, reference: str, out: dict, log=log) -> None:
    """The table1 stage: Table 1 (Markdown and CSV) and Figs. 5 and 6 of a sequence from the
    evaluations the rows name (their metrics.json and per_frame.csv), written to the paths
    ``out`` gives for table, csv, fig5 and fig6. Each row states the frames it covers (a method
    flow.max_frames limits covers fewer; its curves end there)."""
    from meshtrack.data.atomic import atomic_path
    from meshtrack.evaluation.evaluate import read_per_frame_csv
    from meshtrack.evaluation.paper_table import plot_fig5, plot_fig6, table_csv

    metrics = table1_metrics(rows)
    md = table1_markdown(seq, rows, dataset_dir, metrics)
    with atomic_path(out["table"]) as tmp:
        tmp.write_text(md)
    with atomic_path(out["csv"]) as tmp:
        tmp.write_text(table_csv(rows, metrics))
    done = [r for r in rows if (r["method"], r["variant"]) in metrics and Path(r["per_frame"]).is_file()]
    fig5 = {r["method"]: read_per_frame_csv(r["per_frame"]) for r in done if r["variant"] == "step_b"}
    fig6 = {r["variant"]: read_per_frame_csv(r["per_frame"]) for r in done if r["method"] == reference}
    plot_fig5(fig5, out["fig5"], seq, reference)
    plot_fig6(fig6, out["fig6"], seq, reference)
    log.info("Table 1 of %s (%d rows):\n%s", seq, len(rows), md)


def write_track(result: TrackResult, aligned_ply, motion_path, meshes_dir=None) -> None:
    """The track stage's outputs: motion.npz (meshtrack.data.motion) and, for Step B, one PLY per
    frame in ``meshes_dir`` (written as a whole: a killed job leaves no folder that looks complete)."""
    from meshtrack.data.atomic import atomic_dir
    from meshtrack.data.mesh import write_ply
    from meshtrack.data.motion import write_motion

    faces = read_mesh(aligned_ply)[1]
    if meshes_dir is not None:
        with atomic_dir(meshes_dir) as tmp:
            for t, X in enumerate(result.vertices):
                write_ply(Path(tmp) / f"{t:06d}.ply", X, faces)
    write_motion(motion_path, result.motion(faces))


def run_align_overlay(dataset_dir, camera: str, scan_ply, mask_path, log=log) -> np.ndarray:
    """The align_overlay stage: frame 0 of ``camera`` with the aligned scan's contour (green) and
    the video silhouette's (magenta), labelled with the camera's overlap error."""
    from meshtrack.evaluation.metrics import overlap_by_camera
    from meshtrack.imaging.overlay import contour_overlay
    from meshtrack.imaging.render import MeshScene

    ds = Dataset(dataset_dir, check_frames=False)
    cam = ds.cameras[camera]
    V, F = read_mesh(scan_ply)
    video = read_mask(mask_path)
    model = MeshScene(V, F).render(cam).mask
    row = overlap_by_camera([model], [video], [camera])[camera]
    x, rel = row["xor_pixels"], row["relative"]
    log.info("camera %s: overlap error %.4f (%d pixels disagree)", camera, rel, x)
    label = f"{camera}  overlap error {rel:.3f}  (green: aligned scan, magenta: silhouette)"
    return contour_overlay(ds.frame(camera, 0), model, video, label)


def run_export(
    dataset_dir, motion_path, out_dir, name: tuple[str, str, str], params: dict, glb_normals, log=log
) -> dict:
    """The export stage: the motion ``name`` (sequence, method, variant) as glTF, PLYs, NPZ, USD and
    point caches in ``out_dir`` (meshtrack.export.formats), with a manifest.json; the folder
    appears only when complete. Returns the exports' summary."""
    from meshtrack.data.atomic import atomic_dir, write_json
    from meshtrack.export.formats import write_exports

    seq, method, variant = name
    ds = Dataset(dataset_dir, check_frames=False)
    motion = read_motion(motion_path, n_vertices=len(ds.scan[0]))
    with atomic_dir(out_dir) as tmp:
        summary = write_exports(
            tmp,
            motion.vertices,
            motion.faces,
            ds.info.fps,
            cameras=ds.cameras,
            params=params,
            glb_normals=glb_normals,
            name=f"{seq}_{method}_{variant}",
            log=log,
        )
        write_json(
            tmp / "manifest.json",
            {"sequence": seq, "method": method, "variant": variant, "fps": ds.info.fps, **summary},
        )
    log.info("export: %d files in %s (%s)", len(summary["files"]), out_dir, ", ".join(summary["formats"]))
    return summary


def run_report(
    dataset_dir,
    motion_path,
    metrics_json,
    per_frame_csv,
    silhouette_dir,
    out_dir,
    name: tuple[str, str, str],
    params: dict,
    export_params: dict,
    threads: int = 1,
    log=log,
) -> dict:
    """The report stage: the report of the motion ``name`` (sequence, method, variant) in
    ``out_dir`` (meshtrack.report.page), the ground truth beside it where the dataset has one for
    every frame; the folder appears only when complete. Returns the report's manifest."""
    from meshtrack.data.atomic import atomic_dir
    from meshtrack.report.page import build_report

    seq, method, variant = name
    ds = Dataset(dataset_dir, check_frames=False)
    motion = read_motion(motion_path, n_vertices=len(ds.scan[0]))
    metrics = json.loads(Path(metrics_json).read_text())
    sil = silhouette_reader(silhouette_dir, ds.cameras) if params["silhouettes"] else None
    gt = ds.gt_vertices if ds.has_ground_truth and len(ds.gt_vertices) == len(motion.vertices) else None
    with atomic_dir(out_dir) as tmp:
        manifest = build_report(
            tmp,
            title=f"{seq}: {method} / {variant}",
            vertices=motion.vertices,
            faces=motion.faces,
            cameras=ds.cameras,
            frame=ds.frame,
            fps=ds.info.fps,
            metrics=metrics,
            per_frame_csv=per_frame_csv,
            params=params,
            silhouette=sil,
            log=log,
            progress_cls=lambda total, what: Progress(log, total, what),
            nthreads=threads,
            export_params=export_params,
            gt_vertices=gt,
        )
    log.info("report: %d files in %s; open %s/index.html", len(manifest["files"]), out_dir, out_dir)
    return manifest
