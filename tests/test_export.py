"""Exports of a tracked sequence: animated glTF binary, per-frame PLYs, NPZ."""

import json
import struct

import numpy as np
import pytest
import trimesh
from helpers import ball

from meshtrack.data.mesh import read_mesh
from meshtrack.errors import MeshtrackError
from meshtrack.export.formats import (
    GlbError,
    accessor_array,
    check_glb,
    glb_chunks,
    read_glb_json,
    up_to_y_transform,
    write_exports,
    write_glb,
    write_meshes,
    write_sequence_npz,
)


def moving_ball(frames=5):
    """A ball that moves along x and swells along z: (F, V, 3) float32, faces."""
    V, F = ball()
    out = []
    for t in range(frames):
        x = V * [1.0, 1.0, 1.0 + 0.05 * t] + [0.04 * t, 0.0, 0.01 * t]
        out.append(x)
    return np.asarray(out, dtype=np.float32), F


def quat_rotate(q, v):
    x, y, z, w = q
    u = np.array([x, y, z])
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def test_glb_round_trip_frames_and_layout(tmp_path):
    verts, faces = moving_ball(5)
    path = tmp_path / "seq.glb"
    info = write_glb(path, verts, faces, fps=25, up=[0.0, 0.0, 1.0])
    assert info == {
        "vertices": 642,
        "faces": 1280,
        "targets": 4,
        "keyframes": 5,
        "duration": pytest.approx(4 / 25),
        "animations": 1,
    }
    # trimesh (as three.js / Blender would) reads the base mesh: frame 0, connectivity intact
    scene = trimesh.load(path)
    (mesh,) = scene.geometry.values()
    assert len(mesh.vertices) == 642 and len(mesh.faces) == 1280
    np.testing.assert_allclose(np.asarray(mesh.vertices), verts[0], atol=1e-6)
    np.testing.assert_array_equal(np.asarray(mesh.faces), faces)
    # the JSON chunk: one morph target per later frame, one keyframe per frame
    gltf, binary = read_glb_json(path)
    prim = gltf["meshes"][0]["primitives"][0]
    assert len(prim["targets"]) == 4 and len(gltf["meshes"][0]["weights"]) == 4
    assert gltf["meshes"][0]["extras"]["targetNames"] == [f"frame_{f:06d}" for f in range(1, 5)]
    sampler = gltf["animations"][0]["samplers"][0]
    times = accessor_array(gltf, binary, sampler["input"]).ravel()
    np.testing.assert_allclose(times, np.arange(5) / 25, atol=1e-7)
    weights = accessor_array(gltf, binary, sampler["output"]).reshape(5, 4)
    np.testing.assert_array_equal(weights, np.vstack([np.zeros(4), np.eye(4)]))
    # base + target f reproduces frame f exactly (morph targets are displacements)
    base = accessor_array(gltf, binary, prim["attributes"]["POSITION"])
    for f in range(1, 5):
        d = accessor_array(gltf, binary, prim["targets"][f - 1]["POSITION"])
        np.testing.assert_allclose(base + d, verts[f], atol=1e-6)
    # every bufferView 4-byte aligned, chunks padded
    assert all(v["byteOffset"] % 4 == 0 for v in gltf["bufferViews"])
    raw = path.read_bytes()
    jlen = struct.unpack_from("<I", raw, 12)[0]
    assert jlen % 4 == 0 and len(raw) % 4 == 0
    # the node puts world up (z) along glTF's +Y and the subject on the ground at the origin
    node = gltf["nodes"][0]
    np.testing.assert_allclose(quat_rotate(np.array(node["rotation"]), np.array([0.0, 0, 1])), [0, 1, 0], atol=1e-12)
    placed = np.array([quat_rotate(np.array(node["rotation"]), p) for p in verts[0].astype(float)])
    placed += node["translation"]
    assert placed[:, 1].min() == pytest.approx(0.0, abs=1e-6)
    assert (placed[:, 0].min() + placed[:, 0].max()) / 2 == pytest.approx(0.0, abs=1e-6)


def test_glb_with_normals_off_and_a_single_frame(tmp_path):
    verts, faces = moving_ball(1)
    info = write_glb(tmp_path / "one.glb", verts, faces, fps=30, normals=False)
    assert info["targets"] == 0 and info["animations"] == 0 and info["keyframes"] == 0
    gltf, _ = read_glb_json(tmp_path / "one.glb")
    assert set(gltf["meshes"][0]["primitives"][0]["attributes"]) == {"POSITION"}
    assert "animations" not in gltf and "rotation" not in gltf["nodes"][0]


def test_glb_large_mesh_uses_32_bit_indices(tmp_path):
    n = 300  # a 300 x 300 grid: 90000 vertices > 65535
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    V = np.stack([i.ravel() * 0.01, j.ravel() * 0.01, np.zeros(n * n)], axis=1)
    a = (i[:-1, :-1] * n + j[:-1, :-1]).ravel()
    faces = np.concatenate([np.stack([a, a + n, a + 1], 1), np.stack([a + 1, a + n, a + n + 1], 1)])
    verts = np.stack([V, V + [0, 0, 0.1]]).astype(np.float32)
    info = write_glb(tmp_path / "grid.glb", verts, faces, fps=25, normals=False)
    gltf, binary = read_glb_json(tmp_path / "grid.glb")
    acc = gltf["accessors"][gltf["meshes"][0]["primitives"][0]["indices"]]
    assert acc["componentType"] == 5125 and info["vertices"] == n * n
    np.testing.assert_array_equal(accessor_array(gltf, binary, 0).reshape(-1, 3), faces)


def _rewrite_json(path, edit):
    gltf, binary = read_glb_json(path)
    edit(gltf)
    js = json.dumps(gltf).encode()
    js += b" " * ((4 - len(js) % 4) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    path.write_bytes(
        struct.pack("<III", 0x46546C67, 2, total)
        + struct.pack("<II", len(js), 0x4E4F534A)
        + js
        + struct.pack("<II", len(binary), 0x004E4942)
        + binary
    )


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda g: g["accessors"][1].pop("min"), "only one of min/max"),
        (lambda g: g["accessors"][1].update(min=[-9, -9, -9]), "min/max do not match"),
        (lambda g: [g["accessors"][i].pop(k) for i in (1,) for k in ("min", "max")], "lacks min/max"),
        (lambda g: g["meshes"][0].update(weights=[0.0]), "weights has 1 entries"),
        (lambda g: g["bufferViews"][2].update(byteOffset=g["bufferViews"][2]["byteOffset"] + 2), "aligned"),
        (lambda g: g["accessors"][-1].update(count=5), "5 weights for 3 keyframes"),
    ],
)
def test_check_glb_catches_layout_errors(tmp_path, edit, message):
    verts, faces = moving_ball(3)
    path = tmp_path / "bad.glb"
    write_glb(path, verts, faces, fps=25, normals=False)
    check_glb(path)
    _rewrite_json(path, edit)
    with pytest.raises(GlbError, match=message):
        check_glb(path)


def test_check_glb_rejects_truncated_files(tmp_path):
    verts, faces = moving_ball(2)
    path = tmp_path / "t.glb"
    write_glb(path, verts, faces, fps=25)
    path.write_bytes(path.read_bytes()[:-8])
    with pytest.raises(GlbError, match="header says"):
        check_glb(path)


def test_up_to_y_handles_antiparallel_up():
    q, t = up_to_y_transform([0.0, -1.0, 0.0], np.array([[0.0, 0.0, 0.0], [0.0, -2.0, 0.0]]))
    np.testing.assert_allclose(quat_rotate(np.array(q), np.array([0.0, -1.0, 0.0])), [0, 1, 0], atol=1e-12)
    assert t[1] == pytest.approx(0.0)


def test_plys_keep_vertex_order_and_npz_shapes(tmp_path):
    verts, faces = moving_ball(3)
    paths = write_meshes(tmp_path / "meshes", verts, faces)
    assert [p.name for p in paths] == ["000000.ply", "000001.ply", "000002.ply"]
    for f, p in enumerate(paths):
        V, Fc = read_mesh(p)
        np.testing.assert_array_equal(V.astype(np.float32), verts[f])
        np.testing.assert_array_equal(Fc, faces)
    write_sequence_npz(tmp_path / "s.npz", verts, faces, fps=25)
    z = np.load(tmp_path / "s.npz")
    assert z["vertices"].shape == (3, 642, 3) and z["vertices"].dtype == np.float32
    assert z["faces"].dtype == np.int32 and float(z["fps"]) == 25 and list(z["frames"]) == [0, 1, 2]


def test_write_glb_rejects_bad_input(tmp_path):
    verts, faces = moving_ball(2)
    bad = verts.copy()
    bad[1, 5, 0] = np.nan
    with pytest.raises(Exception, match="NaN"):
        write_glb(tmp_path / "x.glb", bad, faces, fps=25)
    with pytest.raises(Exception, match="outside"):
        write_glb(tmp_path / "x.glb", verts, faces + 1000, fps=25)
    assert not (tmp_path / "x.glb").exists()


def test_glb_chunks_ranges():
    assert glb_chunks(5, 100) == [(0, 4)]
    assert glb_chunks(7, 3) == [(0, 2), (3, 5), (6, 6)]
    assert glb_chunks(6, 3) == [(0, 2), (3, 5)]
    with pytest.raises(MeshtrackError, match="glb_max_frames must be >= 1"):
        glb_chunks(5, 0)


def test_write_exports_every_format_reads_back(tmp_path):
    """Every format of one sequence, read back with its own reader; a long glb comes in chunks."""
    pytest.importorskip("pxr")
    from helpers import ring_cameras
    from pxr import Usd, UsdGeom

    from meshtrack.export.pointcache import read_mdd, read_pc2

    verts, faces = moving_ball(7)
    cams = ring_cameras(3)  # z up
    s = write_exports(tmp_path, verts, faces, fps=25, cameras=cams, params={"glb_max_frames": 3}, name="ball")
    listed = {f["path"] for f in s["files"]}
    assert listed == {
        "glb/tracked_000000-000002.glb",
        "glb/tracked_000003-000005.glb",
        "glb/tracked_000006-000006.glb",
        "tracked.npz",
        "meshes",
        "tracked.obj",
        "tracked.pc2",
        "tracked.mdd",
        "tracked.usdc",
    }
    assert all((tmp_path / p).exists() for p in listed)
    # glb: three standalone chunks, placed alike (the ground of frame 0), base + target = the frame
    g = s["glb"]
    assert g["mode"] == "chunks" and "3 files of at most 3 frames" in g["choice"]
    assert [(c["first"], c["last"], c["targets"]) for c in g["chunks"]] == [(0, 2, 2), (3, 5, 2), (6, 6, 0)]
    nodes = []
    for c in g["chunks"]:
        check_glb(tmp_path / c["path"])
        gltf, binary = read_glb_json(tmp_path / c["path"])
        nodes.append(gltf["nodes"][0])
        prim = gltf["meshes"][0]["primitives"][0]
        base = accessor_array(gltf, binary, prim["attributes"]["POSITION"])
        np.testing.assert_array_equal(base, verts[c["first"]])
        for k, t in enumerate(prim.get("targets", []), start=1):
            d = accessor_array(gltf, binary, t["POSITION"])
            assert np.abs(base + d - verts[c["first"] + k]).max() < 1e-6  # float32 sum (measured 7.5e-9 m)
    assert all(n["translation"] == nodes[0]["translation"] and n["rotation"] == nodes[0]["rotation"] for n in nodes)
    # the placement: z (the cameras' up) goes to +Y, the subject stands on y = 0 at the origin
    M = np.array(s["placement"])
    np.testing.assert_allclose(M[:3, :3] @ [0, 0, 1.0], [0, 1, 0], atol=1e-12)
    placed = verts.astype(np.float32) @ M[:3, :3].T.astype(np.float32) + M[:3, 3].astype(np.float32)
    assert placed[0][:, 1].min() == pytest.approx(0.0, abs=1e-6)
    # point caches: exactly the placed float32 positions; back in world coordinates within float32 rounding
    pc2, mdd = read_pc2(tmp_path / "tracked.pc2")["vertices"], read_mdd(tmp_path / "tracked.mdd")["vertices"]
    assert np.abs(pc2 - placed).max() == 0.0 and np.abs(mdd - placed).max() == 0.0
    back = (pc2.astype(np.float64) - M[:3, 3]) @ M[:3, :3]
    assert np.abs(back - verts).max() < 1e-6  # measured 6.0e-8 m
    obj = trimesh.load(tmp_path / "tracked.obj", process=False, maintain_order=True, force="mesh")
    np.testing.assert_array_equal(np.asarray(obj.vertices, dtype=np.float32), placed[0])
    np.testing.assert_array_equal(np.asarray(obj.faces), faces)
    # USD: world coordinates, exact
    stage = Usd.Stage.Open(str(tmp_path / "tracked.usdc"))
    pts = UsdGeom.Mesh(stage.GetPrimAtPath("/Tracked/mesh")).GetPointsAttr()
    got = np.stack([np.array(pts.Get(Usd.TimeCode(f))) for f in range(7)])
    assert np.abs(got - verts).max() == 0.0
    assert sorted(c.GetName() for c in stage.GetPrimAtPath("/Tracked/cameras").GetChildren()) == list(cams)
    # a short sequence stays one tracked.glb; formats choose the files
    s2 = write_exports(tmp_path / "short", verts[:3], faces, fps=25, cameras=cams, params={"formats": ["glb", "pc2"]})
    assert {f["path"] for f in s2["files"]} == {"tracked.glb", "tracked.obj", "tracked.pc2"}
    assert s2["glb"]["mode"] == "single" and "one file" in s2["glb"]["choice"]
    with pytest.raises(MeshtrackError, match=r"unknown format\(s\) \['fbx'\]"):
        write_exports(tmp_path / "bad", verts, faces, fps=25, params={"formats": ["fbx"]})


@pytest.mark.slow
def test_export_stage_alone_in_the_workflow(ball_dataset, tmp_path):
    """results/<seq>/<method>/export: the export files of a motion without evaluation or report."""
    pytest.importorskip("pxr")
    from workflow_utils import run_snakemake, write_config

    from meshtrack.export.pointcache import read_pc2

    gt = np.load(ball_dataset / "ground_truth" / "vertices.npy")
    _, faces = read_mesh(ball_dataset / "scan.ply")
    np.savez(tmp_path / "gt.npz", vertices=gt, faces=faces)
    cfg = write_config(
        tmp_path / "cfg.yaml",
        {
            "sequences": {"ball": {"path": str(ball_dataset), "evaluate": {"motions": {"brox/step_b": "gt.npz"}}}},
            "export": {"formats": ["glb", "pc2", "usd"], "glb_max_frames": 2},
        },
    )
    run_snakemake(tmp_path, cfg, "results/ball/brox/export")
    out = tmp_path / "results/ball/brox/export"
    man = json.loads((out / "manifest.json").read_text())
    assert man["sequence"] == "ball" and man["formats"] == ["glb", "pc2", "usd"]
    assert sorted(f["path"] for f in man["files"]) == [
        "glb/tracked_000000-000001.glb",
        "glb/tracked_000002-000002.glb",
        "tracked.obj",
        "tracked.pc2",
        "tracked.usdc",
    ]
    M = np.array(man["placement"])
    back = (read_pc2(out / "tracked.pc2")["vertices"].astype(np.float64) - M[:3, 3]) @ M[:3, :3]
    assert np.abs(back - gt).max() < 1e-5  # float32 of world-scale coordinates (measured 3.0e-8 m)
    assert "export: glb as 2 files of at most 2 frames" in (tmp_path / "logs/ball/brox/export.log").read_text()
