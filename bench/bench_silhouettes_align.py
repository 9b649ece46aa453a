"""Silhouettes, visual hull and alignment: speed at the paper's scale, accuracy against ground truth.

    .venv/bin/python bench/bench_silhouettes_align.py                     # generated paper-scale scene
    .venv/bin/python bench/bench_silhouettes_align.py --dataset datasets/walk [--dataset datasets/skirt]

Without ``--dataset`` it generates a scene like the paper's studio: 8 cameras of
1004x1004 in a ring 3.2 m away, an asymmetric 1.7 m subject of about 26K
triangles in an arbitrary world frame, a textured plate, a soft shadow and
Gaussian noise (sigma 2.5 of 255), and a scan in its own frame. With
``--dataset`` it reads a dataset folder (DATASET.md) and uses its ground truth
when it has any. Prints:

- silhouettes: threshold estimation per camera, time per frame (all cameras),
  and the IoU against the ground-truth silhouettes per camera;
- hull: time at the configured resolution, volume, extent, voxels, whether it
  holds the ground-truth frame-0 mesh (largest distance outside);
- align: time, scale, final overlap error, mean / max vertex error against the
  ground-truth frame 0 (ICP alone and after the silhouette refinement).

Timings on a shared machine are noisy; accuracy figures are deterministic.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def paper_scene(root: Path) -> Path:
    """Write the generated paper-scale dataset into ``root`` and return it."""
    sys.path.insert(0, str(REPO / "tests"))
    import helpers

    orig = helpers.asymmetric_subject

    def dense_subject(sections: int = 57):
        return orig(sections)  # about 26K triangles

    helpers.asymmetric_subject = dense_subject
    try:
        helpers.make_subject_dataset(
            root, n_cams=8, frames=3, width=1004, height=1004, focal=1000.0, noise=2.5, shadow=0.35, seed=0
        )
    finally:
        helpers.asymmetric_subject = orig
    return root


def bench_dataset(path: Path, sil_params: dict, hull_params: dict, align_params: dict) -> dict:
    import open3d as o3d

    from meshtrack.alignment.align import align_scan, overlap_errors
    from meshtrack.alignment.hull import silhouette_consistency, visual_hull
    from meshtrack.data.dataset import Dataset
    from meshtrack.imaging.silhouettes import CameraSilhouettes, check_mask, iou, silhouette

    ds = Dataset(path)
    names = ds.camera_names
    cams = [ds.cameras[n] for n in names]
    out = {
        "dataset": str(path),
        "cameras": len(names),
        "frames": ds.num_frames,
        "image": f"{cams[0].width}x{cams[0].height}",
        "scan_faces": len(ds.scan[1]),
    }
    print(
        f"\n== {path}: {len(names)} cameras {out['image']}, {ds.num_frames} frames, scan "
        f"{len(ds.scan[0])} vertices / {len(ds.scan[1])} faces"
    )

    # ---------------------------------------------------------------- silhouettes
    t0 = time.perf_counter()
    sils = {n: CameraSilhouettes(ds, n, sil_params) for n in names}
    t_est = (time.perf_counter() - t0) / len(names)
    frames = list(range(ds.num_frames))
    t_frames, ious = [], {n: [] for n in names}
    masks0 = {}
    for t in frames:
        imgs = {n: ds.frame(n, t) for n in names}  # decoding is not timed
        t1 = time.perf_counter()
        ms = {}
        for n in names:
            s = sils[n]
            ms[n] = s(t) if s.from_dataset else silhouette(imgs[n], s.plate, s.thresholds, s.params)
            check_mask(ms[n], n, t, s.params)
        t_frames.append(time.perf_counter() - t1)
        if t == 0:
            masks0 = ms
        if ds.has_ground_truth and (ds.root / "ground_truth/silhouettes").is_dir():
            for n in names:
                ious[n].append(iou(ms[n], ds.gt_silhouette(n, t)))
    per_frame = float(np.median(t_frames))
    out["silhouettes"] = {
        "threshold_estimation_s_per_camera": t_est,
        "s_per_frame_all_cameras": per_frame,
        "ms_per_image": 1000 * per_frame / len(names),
    }
    print(
        f"silhouettes: thresholds {t_est:.2f} s per camera; {per_frame:.3f} s per frame of "
        f"{len(names)} cameras ({1000 * per_frame / len(names):.0f} ms per image)"
    )
    if any(ious.values()):
        per_cam = {n: float(np.mean(v)) for n, v in ious.items()}
        out["silhouettes"]["iou_per_camera"] = per_cam
        out["silhouettes"]["iou_mean"] = float(np.mean(list(per_cam.values())))
        out["silhouettes"]["iou_min_frame"] = float(min(min(v) for v in ious.values()))
        print("  IoU vs ground truth per camera: " + ", ".join(f"{n} {v:.4f}" for n, v in per_cam.items()))
        print(
            f"  IoU mean {out['silhouettes']['iou_mean']:.4f}, worst single frame "
            f"{out['silhouettes']['iou_min_frame']:.4f}"
        )
        for n in names:
            thr = sils[n].thresholds
            if thr is not None:
                print(
                    f"  {n}: chroma {thr.chroma:.1f} (noise spread {thr.chroma_spread:.2f}), brightness "
                    f"{thr.brightness:.1f} (spread {thr.brightness_spread:.2f})"
                )

    # ---------------------------------------------------------------- hull
    masks = [masks0[n] for n in names]
    t1 = time.perf_counter()
    hull = visual_hull(cams, masks, hull_params)
    t_hull = time.perf_counter() - t1
    st = hull.stats
    out["hull"] = {
        "seconds": t_hull,
        **{
            k: st[k]
            for k in ("resolution", "volume_m3", "extent_m", "grid_shape", "voxels_inside", "faces", "components")
        },
    }
    cons = silhouette_consistency(hull, cams, masks)
    out["hull"]["silhouette_coverage_min"] = min(c["coverage"] for c in cons.values())
    out["hull"]["reprojection_iou_mean"] = float(np.mean([c["iou"] for c in cons.values()]))
    print(
        f"hull: {t_hull:.2f} s at {st['resolution']} m, grid {st['grid_shape']}, volume {st['volume_m3']:.4f} "
        f"m^3, extent {np.round(st['extent_m'], 3).tolist()} m, {st['faces']} faces; reprojection IoU "
        f"{out['hull']['reprojection_iou_mean']:.3f}"
    )
    V, F = ds.scan
    gt0 = np.asarray(ds.gt_vertices[0], dtype=np.float64) if ds.has_ground_truth else None
    if gt0 is not None:
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(
            o3d.core.Tensor(hull.vertices.astype(np.float32)), o3d.core.Tensor(hull.faces.astype(np.uint32))
        )
        from meshtrack.alignment.align import surface_samples

        pts = surface_samples(gt0, F, 50000, np.random.default_rng(0))
        sd = scene.compute_signed_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy()
        gt_vol = abs(float(np.einsum("ij,ij->i", gt0[F[:, 0]], np.cross(gt0[F[:, 1]], gt0[F[:, 2]])).sum() / 6))
        out["hull"].update(
            {
                "gt_points_outside_fraction": float((sd > 1e-3).mean()),
                "gt_max_outside_m": float(max(sd.max(), 0.0)),
                "gt_volume_m3": gt_vol,
                "volume_ratio_to_gt": st["volume_m3"] / gt_vol,
            }
        )
        print(
            f"  holds the GT frame-0 mesh: {100 * (1 - out['hull']['gt_points_outside_fraction']):.2f} % of "
            f"its surface inside (largest distance outside {1000 * out['hull']['gt_max_outside_m']:.1f} mm); "
            f"hull / GT volume {out['hull']['volume_ratio_to_gt']:.3f}"
        )

    # ---------------------------------------------------------------- align
    t1 = time.perf_counter()
    a = align_scan(V, F, hull.vertices, hull.faces, cams, masks, align_params, scan_path=ds.root / "scan.ply")
    t_align = time.perf_counter() - t1
    errs, _ = overlap_errors(a.vertices, F, cams, masks)
    out["align"] = {
        "seconds": t_align,
        "scale": a.scale,
        "overlap_error": errs["total"],
        "refinement": a.stats.get("refinement"),
    }
    print(f"align: {t_align:.2f} s, scale {a.scale:.5f}, overlap error {errs['total']:.4f}")
    if gt0 is not None:
        e = np.linalg.norm(a.vertices - gt0, axis=1)
        icp = align_scan(V, F, hull.vertices, hull.faces, cams, masks, dict(align_params, refine=False))
        e_icp = np.linalg.norm(icp.vertices - gt0, axis=1)
        gt_err, _ = overlap_errors(gt0, F, cams, masks)
        out["align"].update(
            {
                "vertex_error_mean_m": float(e.mean()),
                "vertex_error_max_m": float(e.max()),
                "icp_only_vertex_error_mean_m": float(e_icp.mean()),
                "gt_overlap_error": gt_err["total"],
            }
        )
        print(
            f"  vertex error vs GT frame 0: mean {1000 * e.mean():.2f} mm, max {1000 * e.max():.2f} mm "
            f"(ICP alone: mean {1000 * e_icp.mean():.2f} mm); overlap error of the GT pose "
            f"{gt_err['total']:.4f}"
        )
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", action="append", type=Path, help="dataset folder(s); default: generate one")
    ap.add_argument("--resolution", type=float, default=None, help="hull voxel size (m)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()
    hull_params = {} if args.resolution is None else {"resolution": args.resolution}
    results = []
    if args.dataset:
        for d in args.dataset:
            results.append(bench_dataset(d, {}, hull_params, {}))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            root = paper_scene(Path(tmp) / "paper")
            print(f"generated the paper-scale scene in {time.perf_counter() - t0:.1f} s")
            results.append(bench_dataset(root, {}, hull_params, {}))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
