"""Triangulations of the synthetic subject's pieces other than the isotropic one.

Both start from a dense, closed surface (the marching-cubes mesh of a piece,
quadric-decimated) and return one closed, consistently oriented manifold with
about the requested triangle count:

- :func:`quad_split`: quad-dominant, artist-like. The dense surface is
  quadric-decimated to a sixth of the faces with a low quality threshold (long
  triangles along the limbs, more triangles where the surface curves), with the
  ``dense`` region (hands, head) kept ``density`` times finer; each triangle is
  then cut into three quads (corner, edge midpoints, centroid), and each quad
  split along one of its diagonals (chosen at random), the new vertices
  projected back onto the dense surface.
- :func:`irregular`: varied edge lengths and shapes. An isotropic mesh finer
  than the target is decimated to the target with a quality threshold falling
  with ``irregularity``, random smooth blobs kept up to ``1 + 2 irregularity``
  times denser, and the vertices jittered tangentially by up to
  ``0.3 irregularity`` of the local edge length, projected back on the surface.

Randomness comes from fixed streams (the template is deterministic for its settings).
"""

from __future__ import annotations

import numpy as np

RNG_KEY = 4711


def _pml(V, F, quality=None):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    if quality is None:
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F))
    else:
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F, f_scalar_array=np.asarray(quality, np.float64)))
    return ms


def _arrays(ms):
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int32)


def graded_decimate(
    V, F, target: int, dense_vertex: np.ndarray | None, density: float, qualitythr: float
) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to ``target`` faces, the faces touching ``dense_vertex``
    (V,) bool ending about ``density`` times finer (linear) than the rest."""
    ms = _pml(V, F)
    kw = dict(preservetopology=True, preservenormal=True, qualitythr=max(float(qualitythr), 0.01), planarquadric=True)
    if dense_vertex is None or not dense_vertex.any() or density == 1.0:
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target), **kw)
        return _arrays(ms)
    dense_face = dense_vertex[F].any(axis=1)
    a = np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    share = a[dense_face].sum() / a.sum()
    want_dense = min(target * share * density**2 / (share * density**2 + 1.0 - share), 0.7 * target)
    # first coarsen the rest (the dense part untouched), then the dense part, to the total
    ms = _pml(V, F, quality=np.where(dense_face, 1.0, 0.0))
    ms.compute_selection_by_condition_per_face(condselect="fq < 0.5")
    # (with ``selected``, targetfacenum counts the selected faces that remain)
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=max(int(round(target - want_dense)), 4), selected=True, **kw
    )
    ms.set_selection_none()
    ms.compute_selection_by_condition_per_face(condselect="fq > 0.5")
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=max(int(target - ms.current_mesh().face_number() + ms.current_mesh().selected_face_number()), 4),
        selected=True,
        **kw,
    )
    ms.set_selection_none()
    if ms.current_mesh().face_number() > 1.01 * target:  # a part could not coarsen enough: finish on the whole
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target), **kw)
    return _arrays(ms)


def project(points: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Closest points (N, 3) of the surface (V, F) to ``points``."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    out = scene.compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))
    return out["points"].numpy().astype(np.float64)


def _flipped(V0, V1, F) -> np.ndarray:
    n0 = np.cross(V0[F[:, 1]] - V0[F[:, 0]], V0[F[:, 2]] - V0[F[:, 0]])
    n1 = np.cross(V1[F[:, 1]] - V1[F[:, 0]], V1[F[:, 2]] - V1[F[:, 0]])
    return np.einsum("ij,ij->i", n0, n1) <= 0.25 * np.linalg.norm(n0, axis=1) * np.linalg.norm(n1, axis=1)


def quad_split(
    Vd,
    Fd,
    faces: int,
    dense_vertex=None,
    density: float = 2.0,
    qualitythr: float = 0.05,
    longer: float = 0.5,
    rng_key: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Quad-dominant triangulation of the dense surface (Vd, Fd), about ``faces`` triangles."""
    Vc, Fc = graded_decimate(Vd, Fd, max(int(round(faces / 6)), 4), dense_vertex, density, qualitythr)
    nv, nf = len(Vc), len(Fc)
    he = np.stack([Fc[:, [0, 1]], Fc[:, [1, 2]], Fc[:, [2, 0]]], axis=1)  # (T, 3, 2): edge k = (v_k, v_k+1)
    und = np.sort(he.reshape(-1, 2), axis=1)
    uniq, inv = np.unique(und, axis=0, return_inverse=True)
    mid = nv + inv.reshape(nf, 3)  # midpoint of edge k
    cen = nv + len(uniq) + np.arange(nf)
    P = np.vstack([Vc, Vc[uniq].mean(axis=1), Vc[Fc].mean(axis=1)])
    # quad of corner k: (v_k, m_k, c, m_{k-1}), oriented as the triangle
    q = np.stack([Fc, mid, np.repeat(cen[:, None], 3, axis=1), np.roll(mid, 1, axis=1)], axis=2).reshape(-1, 4)
    # the shorter diagonal, or (with probability ``longer``) the longer one
    d02 = np.linalg.norm(P[q[:, 0]] - P[q[:, 2]], axis=1)
    d13 = np.linalg.norm(P[q[:, 1]] - P[q[:, 3]], axis=1)
    diag = (d02 <= d13) ^ (np.random.default_rng([RNG_KEY, rng_key, 1]).random(len(q)) < longer)
    t02 = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=1)
    t13 = np.concatenate([q[:, [0, 1, 3]], q[:, [1, 2, 3]]], axis=1)
    T = np.where(diag[:, None], t02, t13).reshape(-1, 3).astype(np.int32)
    new = np.arange(nv, len(P))
    P1 = P.copy()
    P1[new] = project(P[new], Vd, Fd)
    bad = _flipped(P, P1, T)
    if bad.any():  # a projection turned a triangle over: keep those vertices on the flat subdivision
        keep = np.unique(T[bad])
        P1[keep[keep >= nv]] = P[keep[keep >= nv]]
    return P1, T


def irregular(Vd, Fd, Viso_fn, faces: int, irregularity: float, rng_key: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Irregular triangulation; ``Viso_fn(n)`` gives an isotropic mesh (V, F) of about n faces."""
    t = float(np.clip(irregularity, 0.0, 1.0))
    if t == 0.0:
        return Viso_fn(faces)
    V0, F0 = Viso_fn(int(faces * (1.0 + 3.0 * t)))
    rng = np.random.default_rng([RNG_KEY, rng_key, 2])
    # smooth random blobs: a sum of a few random plane waves of ~40 cm wavelength
    k = rng.normal(size=(6, 3))
    k *= (2 * np.pi / 0.4) / np.linalg.norm(k, axis=1, keepdims=True)
    field = np.sin(V0 @ k.T + rng.uniform(0, 2 * np.pi, 6)).sum(axis=1)
    V, F = graded_decimate(V0, F0, faces, field > 0.8, 1.0 + 2.0 * t, max(0.3 * (1.0 - t), 0.01))  # 0: pymeshlab stalls
    # tangential jitter, by a fraction of the local edge length, projected back on the surface
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    L = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    shortest = np.full(len(V), np.inf)
    np.minimum.at(shortest, e[:, 0], L)
    np.minimum.at(shortest, e[:, 1], L)
    J = V + rng.normal(size=V.shape) * (0.3 * t / np.sqrt(3)) * shortest[:, None]
    J = project(J, Vd, Fd)
    bad = _flipped(V, J, F)
    for _ in range(4):
        if not bad.any():
            break
        J[np.unique(F[bad])] = V[np.unique(F[bad])]
        bad = _flipped(V, J, F)
    return J, F
