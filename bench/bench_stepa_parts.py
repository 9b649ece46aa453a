"""Speed (and a sanity check of accuracy) of the Step A library parts at the paper's scale.

8 cameras of 1004 x 1004 around a ~26K-triangle body made of capsules (torso,
head, arms, legs), textured with a band-limited solid texture over random
background plates. One frame pair t -> t+1 with a non-rigid motion (arms and
legs swing, the body moves); the flows are the exact (analytic) ones, so the
scene flow error printed is that of the geometry chain alone.

Times (wall clock, best of --repeat; with the process CPU time of that run: on a
busy shared machine the wall clock includes waiting for a core):
  render t            ray-cast the model at t into 8 cameras (MeshScene.render; the
                      caller has these already: the first iteration renders them)
  texture build       ProjectiveTexture from those renders (once per frame pair)
  render deformed     ray-cast the deformed model into 8 cameras (per iteration)
  texture 8 views     T_k of the deformed model given its renders (per iteration)
  scene flow          visibility + flow sampling + batched solve (per iteration);
                      "depth-aware" passes the renders of the deformed state
  silhouette test     filter step 5a (per iteration)
  gaussian            filter step 5b, normalised convolution (per iteration)
  kernel build        the mesh Gaussian (once per sequence)

    .venv/bin/python bench/bench_stepa_parts.py [--cameras 8] [--size 1004] [--sigma 0.03]

The machine is shared: treat the figures as indicative.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import trimesh

from meshtrack.data.cameras import Camera
from meshtrack.imaging.render import MeshScene
from meshtrack.tracking.projective_texture import ProjectiveTexture
from meshtrack.tracking.sceneflow import scene_flow
from meshtrack.tracking.sceneflow_filter import MeshGaussian, filter_displacements, inside_silhouettes


def capsule_mesh(r: float, length: float, h: float) -> trimesh.Trimesh:
    """A closed capsule along z (centred at 0) with edges of about ``h`` metres everywhere
    on the cylinder (a revolved profile sampled every h; the caps are UV hemispheres)."""
    n_cap = max(3, int(np.ceil(np.pi / 2 * r / h)))
    n_cyl = max(1, int(np.ceil(length / h)))
    phi = np.linspace(-np.pi / 2, 0, n_cap + 1)
    bottom = np.stack([r * np.cos(phi), r * np.sin(phi) - length / 2], 1)
    z = np.linspace(-length / 2, length / 2, n_cyl + 1)[1:-1]
    cyl = np.stack([np.full(len(z), r), z], 1)
    top = np.stack([r * np.cos(-phi[::-1]), r * np.sin(-phi[::-1]) + length / 2], 1)
    profile = np.vstack([bottom, cyl, top])
    profile[0, 0] = profile[-1, 0] = 0.0
    m = trimesh.creation.revolve(profile, sections=max(8, int(np.ceil(2 * np.pi * r / h))))
    m.merge_vertices()
    return m


def body(h: float = 0.0146) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A capsule-assembly "body" (z up, feet at z = 0, metres): vertices, faces, part id.

    Torso, head, two arms, two legs (separate closed meshes that touch or intersect
    like limbs do), edges of about ``h``: ~26K triangles for the default.
    """
    parts = []

    def capsule(r, length, centre, tilt=0.0):
        m = capsule_mesh(r, length, h)
        if tilt:
            m.apply_transform(trimesh.transformations.rotation_matrix(tilt, [1, 0, 0]))
        m.apply_translation(centre)
        parts.append(m)

    capsule(0.17, 0.45, [0, 0, 1.15])  # torso
    capsule(0.11, 0.04, [0, 0, 1.62])  # head
    for s in (-1, 1):
        capsule(0.05, 0.55, [0, s * 0.24, 1.12], tilt=s * 0.12)  # arms
        capsule(0.075, 0.75, [0, s * 0.09, 0.45])  # legs
    V = np.vstack([p.vertices for p in parts])
    F = np.vstack([p.faces + o for p, o in zip(parts, np.cumsum([0] + [len(p.vertices) for p in parts[:-1]]))])
    pid = np.concatenate([np.full(len(p.vertices), i) for i, p in enumerate(parts)])
    return V.astype(np.float64), F.astype(np.int32), pid


def motion(V: np.ndarray, pid: np.ndarray) -> np.ndarray:
    """t+1 positions: arms and legs swing about their top, everything moves 2 cm."""
    out = V.copy()
    for p, pivot_z, deg in ((2, 1.40, 8.0), (4, 1.40, -8.0), (3, 0.85, -5.0), (5, 0.85, 5.0)):
        m = pid == p
        R = trimesh.transformations.rotation_matrix(np.deg2rad(deg), [0, 1, 0])[:3, :3]
        pivot = np.array([0.0, V[m, 1].mean(), pivot_z])
        out[m] = (V[m] - pivot) @ R.T + pivot
    return out + [0.02, 0.005, 0.0]


def texture(p: np.ndarray) -> np.ndarray:
    r = 128 + 60 * np.sin(p[..., 0] * 40 + 1) * np.cos(p[..., 1] * 33) + 40 * np.sin(p[..., 2] * 51)
    g = 128 + 80 * np.sin(p[..., 1] * 39 + p[..., 2] * 27)
    b = 128 + 80 * np.cos(p[..., 0] * 30 - p[..., 2] * 45)
    return np.stack([r, g, b], -1)


def shoot(rest, V, F, cam, bg):
    r = MeshScene(V, F).render(cam)
    img = bg.astype(np.float32).copy()
    img[r.mask] = texture(r.interpolate(F, rest)[r.mask])
    return img, r.mask


CPU = {}


def best_of(fn, repeat):
    """Best wall-clock time of ``repeat`` runs (and its process CPU time, in CPU[wall])."""
    best, out = np.inf, None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if wall < best:
            best = wall
            CPU[best] = cpu
    return best, out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cameras", type=int, default=8)
    ap.add_argument("--size", type=int, default=1004)
    ap.add_argument("--focal", type=float, default=1500.0)
    ap.add_argument("--sigma", type=float, default=0.03, help="mesh Gaussian sigma, metres")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    V, F, pid = body()
    V1 = motion(V, pid)
    K, S = args.cameras, args.size
    cams = []
    for k in range(K):
        a = 2 * np.pi * k / K
        eye = [4.0 * np.cos(a), 4.0 * np.sin(a), 1.0 + (0.8 if k % 2 else 0.2)]
        cams.append(Camera.look_at(f"cam{k:02d}", eye, [0, 0, 0.9], [0, 0, 1], S, S, args.focal))
    rng = np.random.default_rng(0)
    import cv2

    bgs = [cv2.resize(rng.uniform(0, 255, (S // 16, S // 16, 3)).astype(np.float32), (S, S)) for _ in cams]
    print(f"mesh: {len(V)} vertices, {len(F)} triangles; {K} cameras {S}x{S}; threads: {os.cpu_count()} cores visible")
    shots0 = [shoot(V, V, F, c, b) for c, b in zip(cams, bgs)]
    shots1 = [shoot(V, V1, F, c, b) for c, b in zip(cams, bgs)]
    imgs0 = [s[0] for s in shots0]
    sil1 = [s[1] for s in shots1]
    print(f"model covers {np.mean([s[1].sum() for s in shots0]) / S**2 * 100:.1f} % of each image")

    # Deformed state of an iteration: half-way to t+1 (what the 2D flows then start from).
    Vd = V + 0.5 * (V1 - V)
    rows = []

    t, renders0 = best_of(lambda: [MeshScene(V, F).render(c) for c in cams], args.repeat)
    rows.append(("render t (8 ray casts)", t, "per frame pair"))
    t, tex = best_of(lambda: ProjectiveTexture(V, F, cams, imgs0, renders=renders0), args.repeat)
    rows.append(("texture build", t, "per frame pair"))
    t, rend_d = best_of(lambda: [MeshScene(Vd, F).render(c) for c in cams], args.repeat)
    rows.append(("render deformed (8 ray casts)", t, "per iteration"))
    t, outs = best_of(lambda: [tex.render(k, rend_d[k], background=bgs[k]) for k in range(K)], args.repeat)
    rows.append(("texture 8 views", t, "per iteration"))

    # Exact flows of the deformed state to t+1 (points keep their identity along the path).
    flows = []
    for cam, r in zip(cams, rend_d):
        fl = np.full((S, S, 2), np.nan, np.float32)
        j, i = np.nonzero(r.mask)
        uv1, _ = cam.project(r.interpolate(F, V1)[r.mask])
        fl[j, i] = uv1 - np.stack([i + 0.5, j + 0.5], 1)
        flows.append(fl)
    for gn, rr in ((0, None), (2, None), (2, rend_d)):
        t, sf = best_of(lambda: scene_flow(Vd, F, cams, flows, gauss_newton=gn, renders=rr), args.repeat)
        err = np.linalg.norm(sf.displacement - (V1 - Vd), axis=1)[sf.valid]
        rows.append(
            (
                f"scene flow (Gauss-Newton {gn}{', depth-aware' if rr else ''})",
                t,
                f"valid {sf.valid.mean() * 100:.0f} %, error median {np.median(err) * 1e3:.3f} mm, "
                f"p99 {np.percentile(err, 99) * 1e3:.2f} mm, max {err.max() * 1e3:.1f} mm",
            )
        )
    t, inside = best_of(lambda: inside_silhouettes(Vd + sf.displacement, cams, sil1, 1.0), args.repeat)
    rows.append(("silhouette test", t, f"inside {inside[sf.valid].mean() * 100:.1f} % of valid"))
    for method in ("dijkstra", "diffusion"):
        t, g = best_of(lambda: MeshGaussian(V, F, args.sigma, method=method), 1)
        info = f"{g.matrix.nnz / len(V):.0f} nonzeros per row" if method == "dijkstra" else f"{g.iterations} steps"
        rows.append((f"kernel build {method} (sigma {args.sigma * 100:.0f} cm)", t, f"once per sequence; {info}"))
        ok = sf.valid & inside
        t, sm = best_of(lambda: g.smooth(sf.displacement, ok), args.repeat)
        rows.append((f"gaussian {method}", t, "per iteration"))
    t, filt = best_of(lambda: filter_displacements(Vd, sf.displacement, sf.valid, cams, sil1, g, 1.0), args.repeat)
    rows.append(("filter_displacements (diffusion)", t, f"valid {filt.valid.mean() * 100:.0f} %"))

    err_t = []
    for k in range(K):
        m = outs[k].textured
        err_t.append(np.abs(outs[k].image - shoot(V, Vd, F, cams[k], bgs[k])[0]).max(axis=2)[m].mean())
    print(
        f"texture check: mean |T_k - true image of the deformed model| on textured pixels "
        f"{np.mean(err_t):.2f} grey levels; untextured "
        f"{np.mean([(o.mask & ~o.textured).sum() / o.mask.sum() for o in outs]) * 100:.2f} % of the mask"
    )

    width = max(len(r[0]) for r in rows)
    print(f"\n{'part':<{width}}  wall s   cpu s  note")
    for name, t, note in rows:
        print(f"{name:<{width}}  {t:6.3f}  {CPU.get(t, np.nan):6.3f}  {note}")
    per_it = {n: t for n, t, _ in rows}
    it = (
        per_it["texture 8 views"]
        + per_it["scene flow (Gauss-Newton 2, depth-aware)"]
        + per_it["silhouette test"]
        + per_it["gaussian dijkstra"]
    )
    print(
        f"\nper iteration without ray casting (texture + depth-aware scene flow GN2 + silhouette + gaussian): "
        f"{it:.3f} s"
    )
    print(f"per iteration with ray casting of the deformed model: {it + per_it['render deformed (8 ray casts)']:.3f} s")


if __name__ == "__main__":
    main()
