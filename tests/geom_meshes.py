"""Small test meshes for the geometry tests (generated, no files)."""
from __future__ import annotations

import numpy as np
import trimesh


def icosphere(subdivisions: int = 3, radius: float = 1.0):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def bumpy_sphere(subdivisions: int = 3, seed: int = 0):
    """An irregular closed surface: an ellipsoid with random radial noise."""
    V, F = icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    V = V * np.array([1.0, 0.7, 1.3]) * (1.0 + 0.05 * rng.standard_normal((len(V), 1)))
    return V, F


def box(extents=(2.0, 1.0, 1.0), h: float = 0.1):
    """A closed box with a regular triangulation of edge length about h (creases at its edges)."""
    b = trimesh.creation.box(extents=extents)
    v, f = trimesh.remesh.subdivide_to_size(b.vertices, b.faces, max_edge=h)
    m = trimesh.Trimesh(v, f, process=True)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def capsule(height: float = 1.0, radius: float = 0.3, count=(24, 24)):
    m = trimesh.creation.capsule(height=height, radius=radius, count=list(count))
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)
