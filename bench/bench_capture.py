"""The three ways in on one sequence: a dataset folder, a capture with plates, a capture without.

    PYTHONPATH=. .venv/bin/python bench/bench_capture.py [--frames 6] [--take 24] [--codec mp4v|FFV1] [--work DIR] [--no-hull]

Synthesizes config/tiny.yaml's walk (4 cameras of 160x160, ``--take`` frames at 10 fps) and
writes it out as a capture (tests/capture_utils.py), of which the first ``--frames`` are
tracked (the plates are estimated from the whole take): one mp4 per camera (mp4v, lossy), the
calibration as an Anipose TOML in mm (EasyMocap's intri/extri.yml for the hull case), the
clean plates and the scan. Then one snakemake run tracks (dis, step_b) these sequences:

- ``dataset``: the synthesized dataset's first ``--frames`` frames (lossless PNG, true plates);
- ``capture_plates``: the capture, its plates given;
- ``capture``: the capture without plates (estimated from the frames, method mode);
- ``capture_hull``: without plates and without a scan (template: the visual hull of frame 0).

Prints, per sequence: the silhouette IoU against the ground truth (mean and worst camera,
over every frame), the mean vertex error of the aligned frame 0 and of the tracked motion
(mean and last frame; for the hull template, whose vertices are not the scan's, the mean
distance of its vertices to the true surface and of the true surface to it), and the
snakemake wall time. Deterministic apart from the times.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO))


def iou(a: np.ndarray, b: np.ndarray) -> float:
    u = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / u) if u else 1.0


def main(argv=None) -> int:
    from capture_utils import first_frames, surface_distances_mm, write_capture
    from workflow_utils import run_snakemake, write_config

    from meshtrack.data.dataset import Dataset, read_mask
    from meshtrack.data.mesh import read_mesh
    from meshtrack.synthetic import synthesize
    from meshtrack.workflow.config import deep_merge

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=6, help="frames tracked")
    ap.add_argument("--take", type=int, default=24, help="frames of the capture (the plates' source)")
    ap.add_argument("--work", type=Path, default=None, help="working folder (default: a temporary one)")
    ap.add_argument("--codec", default="mp4v", choices=("mp4v", "FFV1"), help="FFV1: lossless .mkv")
    ap.add_argument("--no-hull", action="store_true", help="leave out the capture without a scan")
    a = ap.parse_args(argv)
    work = a.work or Path(tempfile.mkdtemp(prefix="bench_capture_"))
    work.mkdir(parents=True, exist_ok=True)

    tiny = yaml.safe_load((REPO / "config" / "tiny.yaml").read_text())
    take_root, truth_root = work / "take", work / "truth"
    if not (take_root / "sequence.yaml").is_file():
        synthesize(
            take_root,
            deep_merge(deep_merge(tiny["synthetic"], tiny["sequences"]["tiny"]["synthetic"]), {"frames": a.take}),
            report=False,
        )
    take = Dataset(take_root)
    cap = work / "capture"
    if not cap.exists():
        write_capture(take, cap, a.codec)
    if not (truth_root / "sequence.yaml").is_file():
        first_frames(take, truth_root, a.frames)
    truth = Dataset(truth_root)
    toml = {"file": str(cap / "calibration.toml"), "units": "mm"}
    part = {"stop": a.frames}
    seqs = {
        "dataset": {"path": str(truth_root)},
        "capture_plates": {
            "capture": {
                "videos": str(cap / "videos"),
                "calibration": toml,
                "frames": part,
                "plates": str(cap / "plates"),
                "scan": str(cap / "scan.ply"),
            }
        },
        "capture": {
            "capture": {
                "videos": str(cap / "videos"),
                "calibration": toml,
                "frames": part,
                "scan": str(cap / "scan.ply"),
            }
        },
    }
    if not a.no_hull:
        seqs["capture_hull"] = {
            "capture": {
                "videos": str(cap / "videos"),
                "calibration": {"file": str(cap / "easymocap")},
                "frames": part,
                "template": {"faces": 3000},
            }
        }
    cfg = write_config(work / "bench.yaml", {"sequences": seqs, "check": {"decode_all": True}})
    targets = [f"results/{s}/dis/step_b/motion.npz" for s in seqs]
    t0 = time.perf_counter()
    run_snakemake(work, cfg, *targets)
    wall = time.perf_counter() - t0

    gt = np.asarray(truth.gt_vertices, float)
    _, gt_faces = truth.scan
    print(
        f"tiny walk: {len(truth.camera_names)} cameras, {truth.num_frames} of {take.num_frames} frames, "
        f"{truth.cameras[truth.camera_names[0]].width}x{truth.cameras[truth.camera_names[0]].height}; "
        f"snakemake {wall:.0f} s for {len(seqs)} sequences"
    )
    print(
        "| way in | silhouette IoU mean (worst camera) | aligned frame 0 (mm) | tracked mean (mm) | "
        "tracked last frame (mm) |"
    )
    print("|---|---|---|---|---|")
    for s in seqs:
        res = work / "results" / s
        ious = {
            c: np.mean(
                [
                    iou(read_mask(res / "silhouettes" / c / f"{t:06d}.png"), truth.gt_silhouette(c, t))
                    for t in range(truth.num_frames)
                ]
            )
            for c in truth.camera_names
        }
        worst = min(ious, key=ious.get)
        with np.load(res / "dis/step_b/motion.npz") as z:
            motion, faces = np.asarray(z["vertices"], float), z["faces"]
        V0, _ = read_mesh(res / "align/scan_aligned.ply")
        if s == "capture_hull":
            acc, comp = surface_distances_mm(motion, faces, gt, gt_faces)
            a0, c0 = surface_distances_mm(V0[None], faces, gt[:1], gt_faces)
            row = (
                f"{a0[0]:.1f} / {c0[0]:.1f} (surface)",
                f"{acc.mean():.1f} / {comp.mean():.1f} (surface)",
                f"{acc[-1]:.1f} / {comp[-1]:.1f} (surface)",
            )
        else:
            err = np.linalg.norm(motion - gt, axis=2).mean(axis=1) * 1000
            row = (f"{np.linalg.norm(V0 - gt[0], axis=1).mean() * 1000:.1f}", f"{err.mean():.1f}", f"{err[-1]:.1f}")
        print(f"| {s} | {np.mean(list(ious.values())):.3f} ({worst} {ious[worst]:.3f}) | " + " | ".join(row) + " |")
    print(f"(work folder: {work})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
