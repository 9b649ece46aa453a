"""PC2 / MDD point caches and the OBJ template they play on."""

import numpy as np
import pytest
import trimesh
from helpers import ball

from meshtrack.export.pointcache import (
    PointCacheError,
    loose_vertices,
    read_mdd,
    read_pc2,
    write_mdd,
    write_obj,
    write_pc2,
)

# Two frames of two vertices whose float32 bytes are easy to state:
# frame 0: (0, 1, 2), (3, 4, 5); frame 1: (-1, 0.5, 0.25), (8, 16, 2).
TWO = np.array([[[0, 1, 2], [3, 4, 5]], [[-1, 0.5, 0.25], [8, 16, 2]]], dtype=np.float32)
# float32 little-endian: 0 = 00000000, 1 = 0000803f, 2 = 00000040, 3 = 00004040, 4 = 00008040,
# 5 = 0000a040, -1 = 000080bf, 0.5 = 0000003f, 0.25 = 0000803e, 8 = 00000041, 16 = 00008041.
PC2_BYTES = bytes.fromhex(
    "504f494e54434143484532 00"  # "POINTCACHE2\0"
    "01000000 02000000"  # version 1, 2 points
    "00000000 0000803f"  # start frame 0.0, sample rate 1.0
    "02000000"  # 2 samples
    "00000000 0000803f 00000040  00004040 00008040 0000a040"
    "000080bf 0000003f 0000803e  00000041 00008041 00000040".replace(" ", "")
)
# MDD is big-endian: 1 = 3f800000, 0.5 = 3f000000, ...; times f / fps at fps = 2: 0.0, 0.5.
MDD_BYTES = bytes.fromhex(
    "00000002 00000002"  # 2 frames, 2 points
    "00000000 3f000000"  # times 0.0 s, 0.5 s
    "00000000 3f800000 40000000  40400000 40800000 40a00000"
    "bf800000 3f000000 3e800000  41000000 41800000 40000000".replace(" ", "")
)


def test_two_frame_files_hold_exactly_the_stated_bytes(tmp_path):
    assert write_pc2(tmp_path / "a.pc2", TWO) == 80
    assert (tmp_path / "a.pc2").read_bytes() == PC2_BYTES
    assert write_mdd(tmp_path / "a.mdd", TWO, fps=2.0) == 64
    assert (tmp_path / "a.mdd").read_bytes() == MDD_BYTES
    # and the readers parse those bytes (written here by hand, not by the writers) back
    (tmp_path / "b.pc2").write_bytes(PC2_BYTES)
    (tmp_path / "b.mdd").write_bytes(MDD_BYTES)
    pc2, mdd = read_pc2(tmp_path / "b.pc2"), read_mdd(tmp_path / "b.mdd")
    np.testing.assert_array_equal(pc2["vertices"], TWO)
    assert (pc2["start_frame"], pc2["sample_rate"], pc2["version"]) == (0.0, 1.0, 1)
    np.testing.assert_array_equal(mdd["vertices"], TWO)
    np.testing.assert_array_equal(mdd["times"], [0.0, 0.5])


def test_every_vertex_of_every_frame_reads_back_exactly(tmp_path):
    V, faces = ball()
    rng = np.random.default_rng(3)
    verts = V[None] * (1 + 0.1 * rng.standard_normal((30, 1, 3))) + rng.normal(0, 0.01, (30, len(V), 3))
    verts = verts.astype(np.float32)
    write_pc2(tmp_path / "s.pc2", verts)
    write_mdd(tmp_path / "s.mdd", verts, fps=25)
    pc2, mdd = read_pc2(tmp_path / "s.pc2"), read_mdd(tmp_path / "s.mdd")
    # float32 in, float32 out: the max difference is exactly 0 for both formats
    assert np.abs(pc2["vertices"] - verts).max() == 0.0
    assert np.abs(mdd["vertices"] - verts).max() == 0.0
    np.testing.assert_allclose(mdd["times"], np.arange(30) / 25, rtol=0, atol=1e-7)
    assert (tmp_path / "s.pc2").stat().st_size == 32 + 30 * len(V) * 12


def test_obj_keeps_vertex_order_and_float32_values(tmp_path):
    V, faces = ball()
    v = (V + [0.1, -0.2, 1.3]).astype(np.float32)
    write_obj(tmp_path / "t.obj", v, faces, name="ball walk")
    text = (tmp_path / "t.obj").read_text()
    vlines = [ln for ln in text.splitlines() if ln.startswith("v ")]
    flines = [ln for ln in text.splitlines() if ln.startswith("f ")]
    # the i-th v line is vertex i, exactly (9 significant digits give float32 back)
    got = np.array([ln.split()[1:] for ln in vlines], dtype=np.float64).astype(np.float32)
    np.testing.assert_array_equal(got, v)
    np.testing.assert_array_equal(np.array([ln.split()[1:] for ln in flines], dtype=int) - 1, faces)
    assert "o ball_walk" in text
    # an independent reader (trimesh, order kept) agrees
    m = trimesh.load(tmp_path / "t.obj", process=False, maintain_order=True, force="mesh")
    np.testing.assert_array_equal(np.asarray(m.vertices, dtype=np.float32), v)
    np.testing.assert_array_equal(np.asarray(m.faces), faces)


def test_loose_vertices():
    assert loose_vertices(5, np.array([[0, 1, 3]])).tolist() == [2, 4]


def test_bad_files_and_input_name_the_file(tmp_path):
    (tmp_path / "x.pc2").write_bytes(PC2_BYTES[:-4])
    with pytest.raises(PointCacheError, match=r"x\.pc2.*2 samples of 2 points \(80 bytes\).*76 bytes"):
        read_pc2(tmp_path / "x.pc2")
    (tmp_path / "y.pc2").write_bytes(b"POINTCACHE3\0" + PC2_BYTES[12:])
    with pytest.raises(PointCacheError, match="y.pc2: not a PC2 file"):
        read_pc2(tmp_path / "y.pc2")
    (tmp_path / "z.mdd").write_bytes(MDD_BYTES + b"\0\0\0\0")
    with pytest.raises(PointCacheError, match=r"z\.mdd.*\(64 bytes\).*68 bytes"):
        read_mdd(tmp_path / "z.mdd")
    bad = TWO.copy()
    bad[1, 0, 0] = np.nan
    with pytest.raises(PointCacheError, match="n.pc2: the motion holds NaN"):
        write_pc2(tmp_path / "n.pc2", bad)
    assert not (tmp_path / "n.pc2").exists()
    with pytest.raises(PointCacheError, match="faces index vertices outside"):
        write_obj(tmp_path / "n.obj", TWO[0], np.array([[0, 1, 2]]))
    with pytest.raises(PointCacheError, match="fps must be positive"):
        write_mdd(tmp_path / "n.mdd", TWO, fps=0)
