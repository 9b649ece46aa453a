"""Evaluating a tracked motion: per-frame and overall metrics, as the paper's Table 1.

For a motion (``vertices (n_frames, V, 3)`` world positions in metres, fixed
``faces (T, 3)``) this computes, per frame t:

- vertex position error against ground truth (when the dataset has it): mean
  and max over vertices of |x_i(t) - x_i^GT(t)|, in millimetres, and the mean of its
  parts along the true surface's normal and along the surface (metrics.error_split: the
  silhouettes can see the first, only the texture the second);
- volume (litres, boundary loops capped) and its change against frame 0 (%);
- MQLT: mean over triangles of the Frobenius aspect ratio minus 1 (docs/METHOD.md 7);
- the silhouette overlap error E_ov: the mesh rendered into every camera
  (meshtrack.imaging.render.MeshScene) against that camera's silhouette of frame t,
  sum_k |S_mesh xor S_video| / sum_k |S_video|, in %, overall and per camera.
  It needs no ground truth: on real captures it is the quality signal. With ground truth,
  the true mesh's own E_ov against the same silhouettes too: the part of E_ov the
  silhouettes themselves account for (their errors, the rendering's pixel grid), which no
  tracker can go below;
- the tracker's own iterations and overlap error, and its seconds per frame
  when motion.npz carries them (``seconds``).

The formulas are meshtrack.evaluation.metrics' (one implementation for the whole project).
Overall figures follow Table 1: means over all frames (frame 0 included), the
run time per frame pair from the Snakemake benchmark files of the tracking and
flow stages (:func:`timing`).

    motion = read_motion("results/walk/brox/step_b/motion.npz")  # meshtrack.data.motion
    summary, per_frame = evaluate_motion(motion, cameras, silhouette, gt=gt)
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import atomic_path
from meshtrack.data.motion import Motion
from meshtrack.errors import DatasetError, MeshtrackError
from meshtrack.imaging.render import MeshScene


# ------------------------------------------------------------------ benchmarks
def read_benchmark_seconds(path: str | Path) -> tuple[float, float]:
    """(seconds, max_rss MB) of a Snakemake benchmark TSV; NaN for what is missing.

    With ``repeat`` (several lines) the mean is taken.
    """
    path = Path(path)
    if not path.is_file():
        return math.nan, math.nan
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f, delimiter="\t"))
    except OSError:
        return math.nan, math.nan

    def mean(key):
        vals = []
        for r in rows:
            try:
                vals.append(float(r.get(key, "nan")))
            except (TypeError, ValueError):
                pass
        vals = [v for v in vals if math.isfinite(v)]
        return float(np.mean(vals)) if vals else math.nan

    return mean("s"), mean("max_rss")


def timing(
    n_frames: int,
    track_benchmark: str | Path | None,
    flow_benchmarks: list[str | Path],
    motion_seconds: np.ndarray | None = None,
) -> dict:
    """TIME per frame pair = (tracking seconds + the method's flow seconds over all
    cameras) / (n_frames - 1), with both parts.

    Tracking seconds come from the track rule's benchmark, else from the sum of
    motion.npz's ``seconds``; flow seconds are the sum over the flow stage's
    benchmark files (one per camera or chunk). Missing parts are NaN (null in
    JSON), and so is the total then: flow seconds need every camera's file
    (``flow_benchmarks_found`` of ``flow_benchmarks_expected``), as a partial
    sum would understate the time.
    """
    pairs = max(n_frames - 1, 0)
    track_s, rss = read_benchmark_seconds(track_benchmark) if track_benchmark else (math.nan, math.nan)
    source = "benchmark" if math.isfinite(track_s) else None
    if not math.isfinite(track_s) and motion_seconds is not None and np.isfinite(motion_seconds).any():
        track_s, source = float(np.nansum(motion_seconds)), "motion.npz seconds"
    flow = [read_benchmark_seconds(p)[0] for p in flow_benchmarks]
    flow_found = [s for s in flow if math.isfinite(s)]
    flow_s = float(sum(flow_found)) if flow_found and len(flow_found) == len(flow) else math.nan

    def per_pair(x):
        return x / pairs if pairs and math.isfinite(x) else math.nan

    return {
        "track_seconds": track_s,
        "track_source": source,
        "track_max_rss_mb": rss,
        "flow_seconds": flow_s,
        "flow_benchmarks_found": len(flow_found),
        "flow_benchmarks_expected": len(flow),
        "frame_pairs": pairs,
        "track_seconds_per_frame_pair": per_pair(track_s),
        "flow_seconds_per_frame_pair": per_pair(flow_s),
        "seconds_per_frame_pair": per_pair(track_s + flow_s),
    }


# ------------------------------------------------------------------ evaluation
def silhouette_overlap(
    vertices: np.ndarray, faces: np.ndarray, cameras: list, masks: list[np.ndarray], nthreads: int = 0
) -> tuple[float, np.ndarray]:
    """E_ov of one mesh state: the mesh rendered into every camera against ``masks``.

    cameras: K Camera; masks: K (H, W) bool video silhouettes. Returns the
    relative error over all cameras (metrics.overlap_error) and per camera (K,)
    (metrics.overlap_counts; NaN for a camera whose silhouette is empty).
    """
    from meshtrack.evaluation import metrics as M

    scene = MeshScene(vertices, faces, nthreads=nthreads)
    rendered = [r.mask for r in scene.render_all(cameras)]
    for cam, m in zip(cameras, masks):
        if m.shape != (cam.height, cam.width):
            raise MeshtrackError(
                f"camera {cam.name}: silhouette is {m.shape[1]}x{m.shape[0]}, the camera is {cam.width}x{cam.height}"
            )
    total = M.overlap_error(rendered, masks)
    counts = [M.overlap_counts([r], [m]) for r, m in zip(rendered, masks)]
    each = np.array([x / ref if ref else np.nan for x, ref in counts])  # NaN: subject not in view
    return float(total), each


def evaluate_motion(
    motion: Motion, cameras: list, silhouette, gt: np.ndarray | None = None, nthreads: int = 0, progress=None
) -> tuple[dict, dict[str, np.ndarray]]:
    """Per-frame and overall metrics of a motion (see the module docstring).

    cameras: list of Camera; silhouette(camera_name, t) -> (H, W) bool video
    silhouette of frame t; gt: (n_frames, V, 3) ground-truth positions or None;
    progress: a meshtrack.workflow.runtime.Progress over the frames, or None.

    Returns (summary, columns): the JSON-ready overall figures and the
    per-frame columns (name -> (n_frames,) float64) of per_frame.csv.
    """
    from meshtrack.evaluation import metrics as M

    V, faces = motion.vertices, motion.faces
    n_frames = motion.n_frames
    if gt is not None and (gt.shape != V.shape):
        raise MeshtrackError(f"ground truth is {tuple(gt.shape)} but the motion is {tuple(V.shape)}")
    cols: dict[str, np.ndarray] = {"frame": np.arange(n_frames, dtype=np.float64)}
    nan = np.full(n_frames, np.nan)
    err_mean, err_max, err_normal, err_tangential = nan.copy(), nan.copy(), nan.copy(), nan.copy()
    eov, eov_truth = nan.copy(), nan.copy()
    eov_cam = np.full((n_frames, len(cameras)), np.nan)
    for t in range(n_frames):
        x = np.asarray(V[t], dtype=np.float64)
        masks = [silhouette(cam.name, t) for cam in cameras]
        eov[t], eov_cam[t] = silhouette_overlap(x, faces, cameras, masks, nthreads)
        if gt is not None:
            x_gt = np.asarray(gt[t], dtype=np.float64)
            e = M.vertex_errors(x, x_gt)
            err_mean[t], err_max[t] = float(e.mean()), float(e.max())
            normal, tangential = M.error_split(x, x_gt, faces)
            err_normal[t], err_tangential[t] = float(normal.mean()), float(tangential.mean())
            eov_truth[t], _ = silhouette_overlap(x_gt, faces, cameras, masks, nthreads)
        if progress is not None:
            progress.step(
                f"E_ov {100 * eov[t]:.2f} %" + (f", error {1000 * err_mean[t]:.1f} mm" if gt is not None else "")
            )
    vc = M.volume_change(V, faces)  # holes capped, frame by frame
    mq = M.mesh_quality(V, faces)
    volume, mqlt = vc["volume"], mq["mqlt"]
    change = vc["change_pct"] / 100.0
    cols["error_mean_mm"] = err_mean * 1000.0
    cols["error_max_mm"] = err_max * 1000.0
    cols["error_normal_mm"] = err_normal * 1000.0
    cols["error_tangential_mm"] = err_tangential * 1000.0
    cols["volume_l"] = volume * 1000.0
    cols["volume_change_pct"] = change * 100.0
    cols["mqlt"] = mqlt
    cols["eov_pct"] = eov * 100.0
    cols["truth_eov_pct"] = eov_truth * 100.0
    for k, cam in enumerate(cameras):
        cols[f"eov_{cam.name}_pct"] = eov_cam[:, k] * 100.0
    cols["iterations"] = np.asarray(motion.iterations, dtype=np.float64)
    cols["tracker_overlap_error"] = np.asarray(motion.overlap_error, dtype=np.float64)
    cols["seconds_track"] = np.asarray(motion.seconds, dtype=np.float64) if motion.seconds is not None else nan.copy()

    has_gt = gt is not None
    later = slice(1, None) if n_frames > 1 else slice(0, None)
    summary = {
        "frames": n_frames,
        "vertices": int(V.shape[1]),
        "faces": int(len(faces)),
        "cameras": [c.name for c in cameras],
        "units": {
            "error": "mm",
            "volume": "litres",
            "volume_change": "% of the frame-0 volume",
            "mqlt": "Frobenius aspect ratio - 1 (0 = equilateral)",
            "eov": "% of the video silhouettes' area, all cameras",
            "time": "seconds",
        },
        "has_ground_truth": has_gt,
        "error": {
            "mean_mm": _opt(np.mean(cols["error_mean_mm"])) if has_gt else None,
            "max_mm": _opt(np.max(cols["error_max_mm"])) if has_gt else None,
            "peak_mean_mm": _opt(np.max(cols["error_mean_mm"])) if has_gt else None,
            "peak_frame": int(np.argmax(cols["error_mean_mm"])) if has_gt else None,
            "frame0_mean_mm": _opt(cols["error_mean_mm"][0]) if has_gt else None,
            "last_frame_mean_mm": _opt(cols["error_mean_mm"][-1]) if has_gt else None,
            "normal_mean_mm": _opt(np.mean(cols["error_normal_mm"])) if has_gt else None,
            "tangential_mean_mm": _opt(np.mean(cols["error_tangential_mm"])) if has_gt else None,
        },
        "volume": {
            "frame0_l": _opt(cols["volume_l"][0]),
            "volchg_pct": _opt(np.mean(cols["volume_change_pct"])),
            "max_change_pct": _opt(np.max(cols["volume_change_pct"])),
            "capped_holes": int(vc["holes"]),
            "orientation_flipped": bool(vc["flipped"]),
        },
        "mqlt": {
            "mean": _opt(mq["mean"]),
            "frame0": _opt(mq["baseline"]),
            "delta": _opt(mq["delta"]),
            "max_frame": _opt(np.max(mqlt)),
            "median_mean": _opt(np.mean(mq["median"])),
        },
        "eov": {
            "mean_pct": _opt(np.mean(cols["eov_pct"])),
            "max_pct": _opt(np.max(cols["eov_pct"])),
            "max_frame": int(np.argmax(eov)),
            "truth_mean_pct": _opt(np.mean(cols["truth_eov_pct"])) if has_gt else None,
            "truth_max_pct": _opt(np.max(cols["truth_eov_pct"])) if has_gt else None,
            "per_camera_mean_pct": {
                c.name: _opt(np.nanmean(eov_cam[:, k]) * 100.0) if np.isfinite(eov_cam[:, k]).any() else None
                for k, c in enumerate(cameras)
            },
        },
        "iterations": {
            "mean": _opt(
                np.nanmean(cols["iterations"][later]) if np.isfinite(cols["iterations"][later]).any() else math.nan
            ),
            "total": _opt(np.nansum(cols["iterations"])) if np.isfinite(cols["iterations"]).any() else None,
        },
        "tracker": {
            "overlap_error_mean": _opt(np.nanmean(cols["tracker_overlap_error"]))
            if np.isfinite(cols["tracker_overlap_error"]).any()
            else None
        },
    }
    return summary, cols


def _opt(x) -> float | None:
    """A float for JSON, None (null) when it is NaN or infinite."""
    x = float(x)
    return x if math.isfinite(x) else None


def write_per_frame_csv(path: str | Path, columns: dict[str, np.ndarray]) -> None:
    """Columns (name -> (n_frames,) array) as CSV, one line per frame; NaN as an empty cell."""
    names = list(columns)
    n_frames = len(columns[names[0]])
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(names)
            for t in range(n_frames):
                row = []
                for n in names:
                    v = float(columns[n][t])
                    if not math.isfinite(v):
                        row.append("")
                    elif n in ("frame", "iterations") and v == int(v):
                        row.append(str(int(v)))
                    else:
                        row.append(f"{v:.6g}")
                w.writerow(row)


def read_per_frame_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A per_frame.csv as columns: name -> (n_frames,) float64 (empty cells are NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise DatasetError(path, "per-frame table is empty")
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}


def json_clean(obj):
    """``obj`` with NaN and infinite floats replaced by None (strict JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_metrics_json(path: str | Path, summary: dict) -> None:
    """metrics.json, strict JSON (missing values are null), atomically."""
    from meshtrack.data.atomic import write_json

    write_json(path, json_clean(summary))
