"""Point caches of a tracked sequence: PC2 and MDD, with the template as OBJ.

A point cache stores every vertex's position for every frame and nothing else;
an animation tool plays it on a mesh with the same vertex count and order
(Blender's Mesh Cache modifier, Houdini's and 3ds Max's point-cache readers).
:func:`write_obj` writes that mesh: one ``v`` line per vertex in the scan's
order and the triangles as given, so an importer that keeps ``v`` order (Blender
does; it only drops vertices no face uses, which :func:`loose_vertices` reports)
gives the mesh the cache belongs to.

Layouts (as the Mesh Cache modifier of Blender reads them, and as Blender's
and 3ds Max's exporters write them):

PC2, little-endian, 32-byte header then the samples::

    char[12] "POINTCACHE2\\0" | int32 version = 1 | int32 points
    float32 start frame | float32 sample rate (frames per sample) | int32 samples
    samples x points x (x, y, z) float32

MDD (LightWave Motion Designer), big-endian::

    int32 frames | int32 points | frames x float32 time (seconds)
    frames x points x (x, y, z) float32

Readers :func:`read_pc2` and :func:`read_mdd` parse these layouts with numpy
and check every count against the file size; a file that does not match
raises :class:`PointCacheError` naming it.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import atomic_path
from meshtrack.errors import MeshtrackError

PC2_MAGIC = b"POINTCACHE2\0"
PC2_HEADER = struct.Struct("<12siiffi")  # 32 bytes
MDD_HEADER = struct.Struct(">ii")  # 8 bytes


class PointCacheError(MeshtrackError):
    """A PC2/MDD/OBJ file that does not hold what its layout says (names the file)."""


def _check(path, vertices: np.ndarray, faces: np.ndarray | None = None) -> np.ndarray:
    """(F, V, 3) finite positions (and faces indexing them), else PointCacheError."""
    v = np.asarray(vertices)
    if v.ndim != 3 or v.shape[2] != 3 or v.shape[0] == 0 or v.shape[1] == 0:
        raise PointCacheError(f"{path}: vertices must be (F, V, 3) with F, V >= 1, got {v.shape}")
    if not np.isfinite(v).all():
        raise PointCacheError(f"{path}: the motion holds NaN or infinite positions")
    if faces is not None:
        f = np.asarray(faces)
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise PointCacheError(f"{path}: faces must be (T, 3), got {f.shape}")
        if f.min() < 0 or f.max() >= v.shape[1]:
            raise PointCacheError(f"{path}: faces index vertices outside 0..{v.shape[1] - 1}")
    return v


def loose_vertices(n_vertices: int, faces: np.ndarray) -> np.ndarray:
    """Indices (K,) of vertices no face uses (OBJ importers such as Blender's drop them)."""
    used = np.zeros(n_vertices, dtype=bool)
    used[np.asarray(faces).ravel()] = True
    return np.flatnonzero(~used)


def write_obj(path: str | Path, vertices: np.ndarray, faces: np.ndarray, name: str = "tracked") -> None:
    """The mesh as Wavefront OBJ, atomically: ``v`` lines in vertex order, then triangles.

    vertices (V, 3), faces (T, 3) 0-based (written 1-based). Coordinates are
    written with 9 significant digits, which gives float32 values back exactly.
    """
    v = _check(path, np.asarray(vertices)[None], faces)[0].astype(np.float32).astype(np.float64)
    f = np.asarray(faces, dtype=np.int64) + 1
    safe = "".join(c if c.isalnum() or c in "_-." else "_" for c in name) or "tracked"
    head = f"# meshtrack template: {len(v)} vertices in the scan's order, {len(f)} triangles\no {safe}\n"
    body = ("v %.9g %.9g %.9g\n" * len(v)) % tuple(v.ravel().tolist())
    tris = ("f %d %d %d\n" * len(f)) % tuple(f.ravel().tolist())
    with atomic_path(path) as tmp:
        tmp.write_text(head + body + "s 1\n" + tris, encoding="ascii")


def write_pc2(path: str | Path, vertices: np.ndarray, start_frame: float = 0.0, sample_rate: float = 1.0) -> int:
    """Write (F, V, 3) positions as a PC2 point cache, atomically; returns the byte count.

    start_frame: the header's start frame; sample_rate: frames per sample
    (1: one sample per frame).
    """
    v = _check(path, vertices)
    F, V, _ = v.shape
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(PC2_HEADER.pack(PC2_MAGIC, 1, V, float(start_frame), float(sample_rate), F))
            for frame in v:  # one frame at a time: a memory-mapped motion stays on disk
                fh.write(np.ascontiguousarray(frame, dtype="<f4").tobytes())
    return PC2_HEADER.size + F * V * 12


def read_pc2(path: str | Path) -> dict:
    """A PC2 file: {"vertices": (F, V, 3) float32, "start_frame", "sample_rate", "version"}."""
    path = Path(path)
    data = path.read_bytes()
    if len(data) < PC2_HEADER.size:
        raise PointCacheError(f"{path}: {len(data)} bytes, too short for the 32-byte PC2 header")
    magic, version, points, start, rate, samples = PC2_HEADER.unpack_from(data, 0)
    if magic != PC2_MAGIC:
        raise PointCacheError(f"{path}: not a PC2 file (starts with {magic!r}, not {PC2_MAGIC!r})")
    if points < 1 or samples < 1:
        raise PointCacheError(f"{path}: header says {points} points and {samples} samples")
    want = PC2_HEADER.size + samples * points * 12
    if len(data) != want:
        raise PointCacheError(
            f"{path}: header says {samples} samples of {points} points ({want} bytes), the file has {len(data)} bytes"
        )
    v = np.frombuffer(data, dtype="<f4", offset=PC2_HEADER.size).reshape(samples, points, 3)
    return {"vertices": v.astype(np.float32), "start_frame": start, "sample_rate": rate, "version": version}


def write_mdd(path: str | Path, vertices: np.ndarray, fps: float) -> int:
    """Write (F, V, 3) positions as an MDD point cache, atomically; returns the byte count.

    Frame f's time is f / fps seconds (as Blender's MDD exporter writes it).
    """
    v = _check(path, vertices)
    if not fps > 0:
        raise PointCacheError(f"{path}: fps must be positive, got {fps}")
    F, V, _ = v.shape
    times = (np.arange(F, dtype=np.float64) / float(fps)).astype(">f4")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(MDD_HEADER.pack(F, V))
            fh.write(times.tobytes())
            for frame in v:
                fh.write(np.ascontiguousarray(frame, dtype=">f4").tobytes())
    return MDD_HEADER.size + F * 4 + F * V * 12


def read_mdd(path: str | Path) -> dict:
    """An MDD file: {"vertices": (F, V, 3) float32, "times": (F,) float32 seconds}."""
    path = Path(path)
    data = path.read_bytes()
    if len(data) < MDD_HEADER.size:
        raise PointCacheError(f"{path}: {len(data)} bytes, too short for the 8-byte MDD header")
    frames, points = MDD_HEADER.unpack_from(data, 0)
    if frames < 1 or points < 1:
        raise PointCacheError(f"{path}: header says {frames} frames and {points} points")
    want = MDD_HEADER.size + frames * 4 + frames * points * 12
    if len(data) != want:
        raise PointCacheError(
            f"{path}: header says {frames} frames of {points} points ({want} bytes), the file has {len(data)} bytes"
        )
    times = np.frombuffer(data, dtype=">f4", count=frames, offset=MDD_HEADER.size)
    v = np.frombuffer(data, dtype=">f4", offset=MDD_HEADER.size + 4 * frames).reshape(frames, points, 3)
    return {"vertices": v.astype(np.float32), "times": times.astype(np.float32)}
