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


def tube(radius: float = 0.3, height: float = 1.0, n_around: int = 24, spacing: float | None = None):
    """A closed capsule whose rings are evenly spaced along its profile (unlike
    trimesh's capsule, whose cylinder is a single band of long triangles): (V, F).

    The profile runs from the bottom pole over a quarter circle, the straight side and a
    quarter circle to the top pole; rings every ``spacing`` of arc length (default: the
    spacing of the vertices around a ring), poles closed by triangle fans.
    """
    h = 2 * np.pi * radius / n_around if spacing is None else spacing
    total = np.pi * radius + height
    n_rings = max(3, int(round(total / h)))
    s = np.linspace(0, total, n_rings + 1)[1:-1]  # without the poles
    q = np.pi * radius / 2
    r = np.where(
        s < q, radius * np.sin(s / radius), np.where(s > q + height, radius * np.sin((total - s) / radius), radius)
    )
    z = np.where(
        s < q,
        radius - radius * np.cos(s / radius),
        np.where(s > q + height, radius + height + radius * np.cos((total - s) / radius), radius + (s - q)),
    )
    a = 2 * np.pi * np.arange(n_around) / n_around
    rings = [
        np.c_[
            ri * np.cos(a + 0.5 * k * 2 * np.pi / n_around),
            ri * np.sin(a + 0.5 * k * 2 * np.pi / n_around),
            np.full(n_around, zi),
        ]
        for k, (ri, zi) in enumerate(zip(r, z))
    ]
    V = np.vstack([[0, 0, 0]] + rings + [[0, 0, height + 2 * radius]]) - [0, 0, radius + height / 2]
    n, R = n_around, len(rings)

    def idx(k, j):
        return 1 + k * n + (j % n)

    F = [[0, idx(0, j + 1), idx(0, j)] for j in range(n)]
    for k in range(R - 1):
        for j in range(n):
            a0, a1, b0, b1 = idx(k, j), idx(k, j + 1), idx(k + 1, j), idx(k + 1, j + 1)
            F += [[a0, a1, b0], [a1, b1, b0]]
    top = len(V) - 1
    F += [[top, idx(R - 1, j), idx(R - 1, j + 1)] for j in range(n)]
    return V.astype(np.float64), np.asarray(F, dtype=np.int64)
