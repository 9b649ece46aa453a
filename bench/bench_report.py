"""Evaluation and report at the paper's scale: 8 cameras of 1004x1004, a 26K-triangle mesh.

    .venv/bin/python bench/bench_report.py [--frames 10] [--threads 0] [--out /tmp/bench_report]

The subject is bench_render's body-sized ellipsoid with an arm (~26K triangles),
breathing and swaying over the frames; the input frames are a noise plate with
the subject drawn in; the silhouettes are the subject's exact coverage. Prints
seconds per frame for the evaluation (ground-truth error, volume, MQLT, E_ov in
8 cameras) and for the report (a Fig.-7 panel per camera for 2 frames, 8
overlay videos with previews, the .glb, PLYs, NPZ, page) and the sizes of the
exports per frame.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_render import subject

from meshtrack.data.cameras import Camera
from meshtrack.evaluation.evaluate import Motion, evaluate_motion, write_per_frame_csv
from meshtrack.imaging.render import MeshScene
from meshtrack.report.page import build_report


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--out", default="/tmp/bench_report")
    args = ap.parse_args()
    V, F = subject()
    cams = {
        f"cam{k:02d}": Camera.look_at(
            f"cam{k:02d}", [3.5 * np.cos(a), 3.5 * np.sin(a), 0.3], [0, 0, 0], [0, 0, 1], 1004, 1004, 1450.0
        )
        for k, a in enumerate(np.linspace(0, 2 * np.pi, 9)[:-1])
    }
    T = args.frames
    s = 1 + 0.02 * np.sin(np.linspace(0, np.pi, T))
    verts = np.stack([V * [s[t], s[t], 1.0] + [0.01 * t, 0, 0] for t in range(T)]).astype(np.float32)
    rng = np.random.default_rng(0)
    plate = rng.integers(0, 255, (1004, 1004, 3), dtype=np.uint8)
    masks = {}
    t0 = time.perf_counter()
    for t in range(T):
        scene = MeshScene(verts[t], F, nthreads=args.threads)
        for c, cam in cams.items():
            masks[(c, t)] = scene.render(cam).mask
    t_prep = time.perf_counter() - t0

    def frame(c, t):
        img = plate.copy()
        img[masks[(c, t)]] = (180, 120, 90)
        return img

    gt = verts + np.float32(0.003)
    motion = Motion(vertices=verts, faces=F, overlap_error=np.zeros(T), iterations=np.ones(T))
    t0 = time.perf_counter()
    summary, cols = evaluate_motion(
        motion, list(cams.values()), lambda c, t: masks[(c, t)], gt=gt, nthreads=args.threads
    )
    t_eval = time.perf_counter() - t0
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    write_per_frame_csv(out / "per_frame.csv", cols)
    metrics = {**summary, "sequence": "bench", "method": "none", "variant": "step_b", "time": {}}
    t0 = time.perf_counter()
    build_report(
        out / "report",
        title="bench",
        vertices=verts,
        faces=F,
        cameras=cams,
        frame=frame,
        fps=25,
        metrics=metrics,
        per_frame_csv=out / "per_frame.csv",
        params={"panel_count": 2, "preview_width": 320, "glb_normals": True},
        silhouette=lambda c, t: masks[(c, t)],
        nthreads=args.threads,
    )
    t_rep = time.perf_counter() - t0
    glb = (out / "report" / "tracked.glb").stat().st_size
    vid = sum(p.stat().st_size for p in (out / "report" / "video").glob("*.mp4"))
    print(f"mesh {len(V)} vertices / {len(F)} triangles, 8 cameras 1004x1004, {T} frames")
    print(f"  (rendering the test silhouettes: {t_prep / T:.2f} s per frame)")
    print(
        f"evaluate: {t_eval / T:.2f} s per frame  (error {summary['error']['mean_mm']:.2f} mm, "
        f"E_ov {summary['eov']['mean_pct']:.3f} %)"
    )
    print(
        f"report:   {t_rep / T:.2f} s per frame  (glb {glb / T / 1e6:.2f} MB per frame, "
        f"mp4 {vid / T / 8 / 1e3:.0f} kB per frame and camera)"
    )


if __name__ == "__main__":
    main()
