"""File sizes and read-back accuracy of every export format (meshtrack.export.formats.write_exports).

    .venv/bin/python bench/bench_exports.py [--frames 24,100,500] [--triangles 8000] [--out DIR]

A synthetic UV sphere of about --triangles triangles whose vertices move with
smooth sine waves (numpy, no tracking), 25 fps, 4 ring cameras, written with
the default export section (glb chunks above export.glb_max_frames = 100).
Each format is read back with its own reader: the glb's base + morph target
(meshtrack.export.formats.accessor_array), PC2 / MDD with meshtrack.export.pointcache's
readers (compared with the placed float32 positions they store, and back in
world coordinates), USD with pxr, the OBJ with trimesh. Prints a markdown
table: frames, format, bytes (MB), the max vertex difference over every
vertex of every frame. Files go to a temporary folder unless --out is given.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from meshtrack.data.cameras import Camera
from meshtrack.export.formats import accessor_array, read_glb_json, write_exports
from meshtrack.export.pointcache import read_mdd, read_pc2


def sequence(frames: int, triangles: int, fps: float = 25.0):
    n = int(round(np.sqrt(triangles / 4)))  # uv_sphere(count=[n, n]) has about 4 n^2 triangles
    m = trimesh.creation.uv_sphere(radius=0.3, count=[n, n])
    V, F = np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int32)
    t = (np.arange(frames) / fps)[:, None, None]
    wave = 0.03 * np.sin(6.0 * V[None, :, 2:3] + 2 * np.pi * 0.7 * t) * np.array([1.0, 1.0, 0.0])
    walk = np.concatenate([0.4 * t, 0.0 * t, 0.02 * np.sin(2 * np.pi * 2 * t)], axis=2)
    return (V[None] + wave + walk + [0.0, 0.0, 0.9]).astype(np.float32), F


def ring(n=4):
    """n cameras around the subject, their up tilted off the z axis (as a calibrated rig's world is)."""
    up = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    cams = {}
    for k in range(n):
        a = 2 * np.pi * k / n
        eye = np.array([3 * np.cos(a), 3 * np.sin(a), 0.0]) + 1.2 * up
        cams[f"cam{k:02d}"] = Camera.look_at(f"cam{k:02d}", eye, 0.9 * up, up, 1004, 1004, 1100.0)
    return cams


def glb_error(out: Path, summary: dict, verts: np.ndarray) -> float:
    worst = 0.0
    for c in summary["glb"]["chunks"]:
        gltf, binary = read_glb_json(out / c["path"])
        prim = gltf["meshes"][0]["primitives"][0]
        base = accessor_array(gltf, binary, prim["attributes"]["POSITION"])
        worst = max(worst, float(np.abs(base - verts[c["first"]]).max()))
        for k, t in enumerate(prim.get("targets", []), start=1):
            d = accessor_array(gltf, binary, t["POSITION"])
            worst = max(worst, float(np.abs(base + d - verts[c["first"] + k]).max()))
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", default="24,100,500")
    ap.add_argument("--triangles", type=int, default=8000)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    from pxr import Usd, UsdGeom

    cams = ring()
    print("| frames | format | files | MB | max vertex difference on read-back | write s |")
    print("|---:|---|---:|---:|---|---:|")
    for frames in (int(x) for x in a.frames.split(",")):
        verts, faces = sequence(frames, a.triangles)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(a.out) / f"f{frames}" if a.out else Path(tmp)
            t0 = time.perf_counter()
            s = write_exports(out, verts, faces, 25.0, cameras=cams, name="bench")
            dt = time.perf_counter() - t0
            M = np.array(s["placement"])
            placed = verts @ M[:3, :3].T.astype(np.float32) + M[:3, 3].astype(np.float32)

            def size(paths):
                return sum(p.stat().st_size for q in paths for p in ([q] if q.is_file() else q.rglob("*")))

            rows = []
            g = s["glb"]
            rows.append(
                (
                    f"glb ({g['mode']})",
                    len(g["chunks"]),
                    size([out / c["path"] for c in g["chunks"]]),
                    f"{glb_error(out, s, verts):.2g} m",
                )
            )
            for fmt, reader in (("pc2", read_pc2), ("mdd", read_mdd)):
                got = reader(out / f"tracked.{fmt}")["vertices"]
                world = (got.astype(np.float64) - M[:3, 3]) @ M[:3, :3]
                rows.append(
                    (
                        fmt,
                        1,
                        size([out / f"tracked.{fmt}"]),
                        f"{np.abs(got - placed).max():.2g} (stored), {np.abs(world - verts).max():.2g} m (world)",
                    )
                )
            obj = trimesh.load(out / "tracked.obj", process=False, maintain_order=True, force="mesh")
            rows.append(
                (
                    "obj (template)",
                    1,
                    size([out / "tracked.obj"]),
                    f"{np.abs(np.asarray(obj.vertices, dtype=np.float32) - placed[0]).max():.2g} (frame 0, as float32)",
                )
            )
            stage = Usd.Stage.Open(str(out / "tracked.usdc"))
            pts = UsdGeom.Mesh(stage.GetPrimAtPath("/Tracked/mesh")).GetPointsAttr()
            got = np.stack([np.array(pts.Get(Usd.TimeCode(f))) for f in range(frames)])
            rows.append(("usd (usdc, normals)", 1, size([out / "tracked.usdc"]), f"{np.abs(got - verts).max():.2g} m"))
            rows.append(
                (
                    "npz",
                    1,
                    size([out / "tracked.npz"]),
                    f"{np.abs(np.load(out / 'tracked.npz')['vertices'] - verts).max():.2g} m",
                )
            )
            rows.append(("ply", frames, size([out / "meshes"]), "-"))
            for i, (fmt, n, nbytes, err) in enumerate(rows):
                print(
                    f"| {frames} | {fmt} | {n} | {nbytes / 1e6:.2f} | {err} | {dt:.1f} |"
                    if i == 0
                    else f"| {frames} | {fmt} | {n} | {nbytes / 1e6:.2f} | {err} | |"
                )
    print(f"\n{len(verts[0])} vertices, {len(faces)} triangles, 25 fps, 4 cameras; write s: all formats together.")


if __name__ == "__main__":
    main()
