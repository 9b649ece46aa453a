"""Renderer benchmark at the paper's scale: 8 cameras of 1004x1004, a 26K-triangle mesh.

    .venv/bin/python bench/bench_render.py [--repeat 5] [--threads 0]

The subject is a body-sized ellipsoid (1.7 m tall) of about 26K triangles in a
ring of 8 cameras 3.5 m away framing it like the paper's studio (~70 % of the
image height). Prints the time to build the BVH, to render all 8 cameras (triangle
ids, barycentrics, depth, silhouette) and to compute per-vertex visibility.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import trimesh

from meshtrack.data.cameras import Camera
from meshtrack.imaging.render import MeshScene


def subject():
    m = trimesh.creation.icosphere(subdivisions=4)  # 5120 faces
    m = m.subdivide()  # 20480
    V = np.asarray(m.vertices) * [0.25, 0.18, 0.85]
    F = np.asarray(m.faces)
    # top up to ~26K faces with a second, smaller body part (an "arm")
    a = trimesh.creation.icosphere(subdivisions=4)
    a = trimesh.Trimesh(a.vertices * [0.05, 0.05, 0.35] + [0.32, 0, 0.2], a.faces).subdivide_to_size(0.02)
    V = np.vstack([V, a.vertices])
    F = np.vstack([F, np.asarray(a.faces) + len(m.vertices)])
    return V, F.astype(np.int32)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=0)
    args = ap.parse_args()
    V, F = subject()
    cams = [
        Camera.look_at(f"cam{k:02d}", [3.5 * np.cos(a), 3.5 * np.sin(a), 0.3], [0, 0, 0], [0, 0, 1], 1004, 1004, 1450.0)
        for k, a in enumerate(np.linspace(0, 2 * np.pi, 9)[:-1])
    ]
    for c in cams:
        _ = c.pixel_directions  # per-camera ray table, computed once per sequence
    build, render, vis, cover = [], [], [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        scene = MeshScene(V, F, nthreads=args.threads)
        t1 = time.perf_counter()
        rs = [scene.render(c) for c in cams]
        t2 = time.perf_counter()
        scene.vertex_visibility(cams)
        t3 = time.perf_counter()
        build.append(t1 - t0)
        render.append(t2 - t1)
        vis.append(t3 - t2)
        cover.append(np.mean([r.mask.mean() for r in rs]))
    rays = sum((lambda w: (w[2] - w[0]) * (w[3] - w[1]))(scene.window(c)) for c in cams)
    print(
        f"mesh: {len(V)} vertices, {len(F)} triangles; 8 cameras 1004x1004; "
        f"subject covers {100 * np.mean(cover):.1f} % of each image; {rays / 1e6:.2f} M rays cast per state"
    )
    print("| step | median s | min s |")
    print("|---|---|---|")
    for name, ts in [("build BVH", build), ("render 8 cameras", render), ("vertex visibility, 8 cameras", vis)]:
        print(f"| {name} | {np.median(ts):.3f} | {np.min(ts):.3f} |")
    print(f"| total per mesh state | {np.median(np.add(np.add(build, render), vis)):.3f} | |")
    print(f"throughput: {rays / np.median(render) / 1e6:.1f} Mrays/s")


if __name__ == "__main__":
    main()
