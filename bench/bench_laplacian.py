"""Speed of the Step B machinery at the paper's scale (about 13K vertices, 26K triangles,
100-300 markers): precomputations (Laplacian, segmentation, geodesics + MST, deformer
build with its factorisation and harmonic basis) and the per-iteration calls (marker
rotations, quaternion field, reconstruction). Prints the figures; not run by the tests.

    .venv/bin/python bench/bench_laplacian.py [--markers 150] [--repeat 20]

The mesh is a ridged tube (a body-sized stand-in: 1.7 m tall); the motion a rigid turn
plus a twist, so the reconstruction error against the exact pose is printed too.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from meshtrack.geometry import laplacian as lap
from meshtrack.geometry import quaternion as Q
from meshtrack.geometry.geodesic import marker_distances, minimum_spanning_tree_edges
from meshtrack.tracking.deformation import LaplacianDeformer
from meshtrack.tracking.segmentation import segment

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from geom_meshes import tube


def body_like(n_around=80):
    """A 1.7 m tube (radius 0.15 m, evenly spaced rings) with ridges: about 13K vertices."""
    V, F = tube(radius=0.15, height=1.4, n_around=n_around)
    ang = np.arctan2(V[:, 1], V[:, 0])
    V = V * (1 + 0.08 * np.sin(9 * V[:, 2:3]) * np.cos(4 * ang)[:, None])
    return V, F


def timed(fn, repeat=1):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return out, best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--markers", type=int, nargs="+", default=[150, 300])
    ap.add_argument("--repeat", type=int, default=20)
    a = ap.parse_args()
    V, F = body_like()
    print(f"mesh: {len(V)} vertices, {len(F)} triangles")
    _, t = timed(lambda: lap.normalized_laplacian(V, F), 3)
    print(f"normalised cotangent Laplacian: {t * 1e3:.1f} ms")
    _, t = timed(lambda: lap.stiffness(V, F, lap.DEFAULT_CLAMP), 3)
    print(f"clamped stiffness C: {t * 1e3:.1f} ms")
    for n in a.markers:
        print(f"--- {n} patches / markers")
        seg, t = timed(lambda: segment(V, F, n))
        print(
            f"segmentation: {t:.2f} s ({seg.iterations} Lloyd iterations, imbalance "
            f"{100 * seg.imbalance:.1f} %, sizes {seg.sizes.min()}..{seg.sizes.max()})"
        )
        m = seg.candidates
        D, t = timed(lambda: marker_distances(V, F, m))
        print(f"marker geodesics (edge Dijkstra, {n} sources): {t:.2f} s")
        _, t2 = timed(lambda: minimum_spanning_tree_edges(D), 3)
        print(f"MST: {t2 * 1e3:.1f} ms")
        dfm, t = timed(lambda: LaplacianDeformer(V, F, m, geodesics=D))
        print(f"deformer build (L, delta, LU of L^T L + A^T A, harmonic basis, neighbourhoods): {t:.2f} s")
        axis = np.array([0.2, 0.3, 1.0])
        z = (V[:, 2] - V[:, 2].min()) / np.ptp(V[:, 2])
        q = Q.multiply(
            Q.from_axis_angle(np.tile([0, 0, 1.0], (len(V), 1)), np.radians(40) * z),
            Q.from_axis_angle(axis, np.radians(30)),
        )
        target = Q.rotate(q, V) + np.array([0.1, 0.0, 0.05])
        c = target[m]
        (ql, qg), t_rot = timed(lambda: dfm.marker_rotations(c, update_state=False), a.repeat)
        (field, _), t_field = timed(lambda: dfm.rotation_field(ql, qg), a.repeat)
        p, t_rec = timed(lambda: dfm.reconstruct(c, field), a.repeat)
        r, t_all = timed(lambda: dfm.deform(c, update_state=False), a.repeat)
        err = np.linalg.norm(r.vertices - target, axis=1)
        dsp = LaplacianDeformer(V, F, m, geodesics=D, harmonic_drop_tol=0.0)
        _, t_sparse = timed(lambda: dsp.rotation_field(ql, qg), a.repeat)
        err_sp = np.linalg.norm(dsp.deform(c, update_state=False).vertices - target, axis=1)
        print(
            f"per iteration: rotations {t_rot * 1e3:.2f} ms, quaternion field {t_field * 1e3:.2f} ms, "
            f"reconstruct {t_rec * 1e3:.2f} ms, all {t_all * 1e3:.2f} ms"
        )
        print(
            f"twist+turn reconstruction error vs exact pose: mean {err.mean() * 1e3:.2f} mm, "
            f"max {err.max() * 1e3:.2f} mm (mesh 1.7 m tall)"
        )
        print(
            f"(default harmonic_drop_tol=1e-4 keeps {dfm.harmonic.phi.nnz / len(V):.0f} of {n} weights "
            f"per vertex); exact dense basis: quaternion field {t_sparse * 1e3:.2f} ms, error mean "
            f"{err_sp.mean() * 1e3:.2f} mm, max {err_sp.max() * 1e3:.2f} mm"
        )
    print("(best of repeats; the machine is shared, figures are noisy)")


if __name__ == "__main__":
    main()
