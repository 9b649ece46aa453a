"""Triangle meshes as plain arrays: I/O that keeps the vertex order, normals, edges.

A mesh is ``vertices (V, 3) float64`` and ``faces (T, 3) int32`` (counter-clockwise
seen from outside). PLY files are read and written without merging, removing or
reordering vertices: the scan's vertex order is the order of every per-vertex
array meshtrack writes.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from meshtrack.data.atomic import atomic_path
from meshtrack.errors import DatasetError


def _ply_header(path: Path) -> list[str]:
    with open(path, "rb") as f:
        head = f.read(65536)
    if not head.startswith(b"ply"):
        raise DatasetError(path, "not a PLY file (it does not start with 'ply')")
    end = head.find(b"end_header")
    if end < 0:
        raise DatasetError(path, "PLY header has no end_header")
    return head[:end].decode("ascii", errors="replace").splitlines()


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh (PLY): vertices (V, 3) float64, faces (T, 3) int32.

    Raises DatasetError naming the file when it is unreadable, has no faces,
    holds polygons other than triangles, indexes missing vertices, or holds
    NaN or infinite coordinates.
    """
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "mesh file is missing")
    n_faces_declared = None
    if path.suffix.lower() == ".ply":
        for line in _ply_header(path):
            m = re.match(r"element\s+face\s+(\d+)", line)
            if m:
                n_faces_declared = int(m.group(1))
        if not n_faces_declared:
            raise DatasetError(path, "has no faces: a triangle mesh is needed, not a point cloud")
    try:
        mesh = trimesh.load(path, process=False, maintain_order=True, force="mesh")
    except Exception as exc:
        raise DatasetError(path, f"cannot be read as a mesh ({exc})") from exc
    V = np.asarray(mesh.vertices, dtype=np.float64)
    F = np.asarray(mesh.faces)
    if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
        raise DatasetError(path, "has no triangles")
    if n_faces_declared is not None and len(F) != n_faces_declared:
        raise DatasetError(
            path,
            f"declares {n_faces_declared} faces but they make {len(F)} triangles: "
            "it holds polygons other than triangles; triangulate it first",
        )
    if not np.isfinite(V).all():
        bad = np.flatnonzero(~np.isfinite(V).all(axis=1))
        raise DatasetError(path, f"{len(bad)} vertices hold NaN or infinite coordinates (first: {bad[0]})")
    if F.min() < 0 or F.max() >= len(V):
        raise DatasetError(path, "faces index vertices that do not exist")
    return V, F.astype(np.int32)


def write_ply(path: str | Path, vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray | None = None) -> None:
    """Write a binary little-endian PLY, vertex order kept, atomically."""
    V = np.asarray(vertices, dtype=np.float32)
    F = np.asarray(faces, dtype=np.int32)
    header = [
        "ply",
        "format binary_little_endian 1.0",
        f"element vertex {len(V)}",
        "property float x",
        "property float y",
        "property float z",
    ]
    vdtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
        vdtype += [("r", "u1"), ("g", "u1"), ("b", "u1")]
    header += [f"element face {len(F)}", "property list uchar int vertex_indices", "end_header"]
    vert = np.empty(len(V), dtype=vdtype)
    vert["x"], vert["y"], vert["z"] = V[:, 0], V[:, 1], V[:, 2]
    if colors is not None:
        c = np.asarray(colors, dtype=np.uint8)
        vert["r"], vert["g"], vert["b"] = c[:, 0], c[:, 1], c[:, 2]
    face = np.empty(len(F), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"] = 3
    face["i"] = F
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(("\n".join(header) + "\n").encode("ascii"))
            f.write(vert.tobytes())
            f.write(face.tobytes())


def face_normals(vertices: np.ndarray, faces: np.ndarray, normalize: bool = True) -> np.ndarray:
    """(T, 3) face normals; unnormalised they are twice the triangle areas."""
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    n = np.cross(v1 - v0, v2 - v0)
    if normalize:
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    return n


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit vertex normals, area-weighted mean of the incident faces'."""
    fn = face_normals(vertices, faces, normalize=False)
    n = np.zeros_like(vertices, dtype=np.float64)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def edges(faces: np.ndarray) -> np.ndarray:
    """(E, 2) unique undirected edges (i < j)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def adjacency(
    faces: np.ndarray, n_vertices: int, weights: np.ndarray | None = None, vertices: np.ndarray | None = None
) -> sp.csr_matrix:
    """Symmetric (V, V) vertex adjacency; entries are edge lengths if ``vertices`` given."""
    e = edges(faces)
    if weights is None:
        weights = (
            np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1) if vertices is not None else np.ones(len(e))
        )
    A = sp.coo_matrix((weights, (e[:, 0], e[:, 1])), shape=(n_vertices, n_vertices))
    return (A + A.T).tocsr()


def bounding_box(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return vertices.min(axis=0), vertices.max(axis=0)
