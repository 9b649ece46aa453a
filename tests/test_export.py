"""Exports of a tracked sequence: animated glTF binary, per-frame PLYs, NPZ."""
import json
import struct

import numpy as np
import pytest
import trimesh

from helpers import ball
from meshtrack.export import (GlbError, accessor_array, check_glb, read_glb_json, up_to_y_transform,
                              write_glb, write_meshes, write_sequence_npz)
from meshtrack.mesh import read_mesh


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
    assert info == {"vertices": 642, "faces": 1280, "targets": 4, "keyframes": 5,
                    "duration": pytest.approx(4 / 25), "animations": 1}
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
    np.testing.assert_allclose(quat_rotate(np.array(node["rotation"]), np.array([0.0, 0, 1])), [0, 1, 0],
                               atol=1e-12)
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
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(js), 0x4E4F534A) + js
                     + struct.pack("<II", len(binary), 0x004E4942) + binary)


@pytest.mark.parametrize("edit, message", [
    (lambda g: g["accessors"][1].pop("min"), "only one of min/max"),
    (lambda g: g["accessors"][1].update(min=[-9, -9, -9]), "min/max do not match"),
    (lambda g: [g["accessors"][i].pop(k) for i in (1,) for k in ("min", "max")], "lacks min/max"),
    (lambda g: g["meshes"][0].update(weights=[0.0]), "weights has 1 entries"),
    (lambda g: g["bufferViews"][2].update(byteOffset=g["bufferViews"][2]["byteOffset"] + 2), "aligned"),
    (lambda g: g["accessors"][-1].update(count=5), "5 weights for 3 keyframes"),
])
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
