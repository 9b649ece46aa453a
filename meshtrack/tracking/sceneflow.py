"""3D scene flow of the mesh vertices from K 2D optical flows (Vedula et al.; docs/METHOD.md 2).

Step A 4 of the paper: for every vertex visible in at least two cameras, the
displacement f that best explains the 2D flows o_k sampled at its projections
u_k = pi_k(x) in the renderings T_k (T_k shows the current model, so the vertex
projects exactly there) through the 2x3 projection Jacobians J_k = d pi_k / dX
(Camera.jacobian, lens distortion included):

    f = argmin_f  sum_k w_k |J_k f - o_k|^2      (a weighted linear least squares)

solved for all vertices at once as stacked 3x3 normal equations
``(sum_k w_k J_k^T J_k) f = sum_k w_k J_k^T o_k``. A vertex is invalid when fewer
than ``min_views`` cameras contribute or the system is ill-conditioned:
sigma_min / sigma_max of the weighted stacked matrix W^(1/2) B below
``min_condition`` (two nearly parallel cameras leave the depth direction
unconstrained). Flows are finite displacements, so optional Gauss-Newton steps
re-linearise at the moved point X = x + f with the residual
``r_k = (u_k + o_k) - pi_k(X)`` (this converges to the triangulation of the
displaced 2D points). Cameras where the flow is NaN at the vertex's projection
(undefined flow, outside the image) are dropped for that vertex.

Flows are (H, W, 2) float32 in the DATASET.md convention: the value at row j,
column i carries the pixel centre (i + 0.5, j + 0.5) of T_k to
(i + 0.5 + u, j + 0.5 + v) in I_{t+1}^k. With flows in pixels per frame the
displacement is in metres per frame.

    sf = scene_flow(vertices, faces, cameras, flows, weights=tex.weights)
    sf.displacement (V, 3), sf.valid (V,)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals
from meshtrack.imaging.render import MeshScene, Render
from meshtrack.imaging.sampling import sample_bilinear


@dataclass
class SceneFlow:
    """Per-vertex scene flow.

    displacement (V, 3) float64: metres to add to each vertex (0 where invalid)
    valid (V,) bool: enough cameras and a well-conditioned system
    n_views (V,) int: cameras that contributed (visible, finite flow, weight > 0)
    condition (V,) float64: sigma_min / sigma_max of W^(1/2) B (0 with < 2 views)
    residual (V,) float64: weighted rms of the 2D residuals at the solution, pixels
             (NaN where invalid): |pi_k(x + f) - (u_k + o_k)| after Gauss-Newton
             steps, |J_k f - o_k| for the linear solve
    """

    displacement: np.ndarray
    valid: np.ndarray
    n_views: np.ndarray
    condition: np.ndarray
    residual: np.ndarray


def project_all(cameras: Sequence[Camera], points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (K, N, 2) and depths (K, N) of ``points`` (N, 3) in every camera."""
    res = [cam.project(points) for cam in cameras]
    return np.stack([r[0] for r in res]), np.stack([r[1] for r in res])


def vertex_flows(
    flows: Sequence[np.ndarray],
    uv: np.ndarray,
    min_support: float | None = 0.25,
    depths: np.ndarray | None = None,
    renders: Sequence[Render] | None = None,
    depth_tol: float = 0.02,
    cosines: np.ndarray | None = None,
    focals: Sequence[float] | None = None,
    slope_px: float = 1.5,
) -> np.ndarray:
    """2D flows (K, N, 2) sampled bilinearly at pixel positions ``uv`` (K, N, 2).

    ``flows``: K arrays (H, W, 2). NaN outside the image. NaN flow pixels are left
    out of the bilinear interpolation (the others renormalised) as long as the
    remaining neighbours carry ``min_support`` of the weight, else NaN; None makes
    any NaN neighbour give NaN (see meshtrack.imaging.sampling.sample_bilinear). A vertex on the rim
    of the model projects within a pixel of the silhouette, where a ground-truth
    flow is NaN on the background side: the support rule keeps its camera.

    With ``renders`` (K Render of the current mesh state, the renderings T_k was
    drawn from) and the points' camera depths ``depths`` (K, N), neighbour pixels
    that show another surface (rendered depth more than the tolerance from the
    point's, or the background) are left out, too: at an occlusion edge (an arm
    in front of the body) they carry the other surface's motion. The tolerance is
    ``depth_tol`` metres plus, with the viewing-angle ``cosines`` (K, N) and the
    cameras' ``focals`` (pixels), the depth change of the surface over
    ``slope_px`` pixels at that angle (z / f * tan(theta), theta clamped at 84 deg).
    """
    out = []
    for k, f in enumerate(flows):
        accept = None
        if renders is not None and min_support is not None:
            dmap, zk = renders[k].depth, depths[k]
            tol = np.full(len(zk), float(depth_tol))
            if cosines is not None and focals is not None:
                c = np.clip(cosines[k], 0.1, 1.0)
                tol = tol + slope_px * np.abs(zk) / float(focals[k]) * np.sqrt(1.0 - c * c) / c

            def accept(rows, cols, idx, dmap=dmap, zk=zk, tol=tol):
                return np.abs(dmap[rows, cols] - zk[idx]) <= tol[idx]

        out.append(sample_bilinear(np.asarray(f), uv[k], min_support=min_support, accept=accept))
    return np.stack(out)


def viewing_cosines(vertices: np.ndarray, normals: np.ndarray, cameras: Sequence[Camera]) -> np.ndarray:
    """(K, V) cosine of the angle between each normal and the direction to each camera."""
    out = np.empty((len(cameras), len(vertices)))
    for k, cam in enumerate(cameras):
        d = cam.center - vertices
        out[k] = np.einsum("ij,ij->i", normals, d) / np.maximum(np.linalg.norm(d, axis=1), 1e-30)
    return out


def _normal_equations(J: np.ndarray, r: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A (V, 3, 3) = sum_k w J^T J and b (V, 3) = sum_k w J^T r for J (K, V, 2, 3), r (K, V, 2)."""
    A = np.einsum("kv,kvij,kvil->vjl", w, J, J, optimize=True)
    b = np.einsum("kv,kvij,kvi->vj", w, J, r, optimize=True)
    return A, b


def _condition(A: np.ndarray) -> np.ndarray:
    """sigma_min / sigma_max of B from A = B^T B (V, 3, 3); 0 for a zero matrix."""
    eig = np.linalg.eigvalsh(A)  # ascending
    top = eig[:, 2]
    ratio = np.divide(np.maximum(eig[:, 0], 0.0), top, out=np.zeros(len(A)), where=top > 0)
    return np.sqrt(ratio)


def _line_equations(
    J: np.ndarray, normal: np.ndarray, target: np.ndarray, u: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Normal equations of the scalar rows n^T J f = n^T (target - u): A (V, 3, 3), b (V, 3)."""
    row = np.einsum("kvi,kvij->kvj", normal, J)  # (K, V, 3)
    r = np.einsum("kvi,kvi->kv", normal, target - u)
    A = np.einsum("kv,kvj,kvl->vjl", w, row, row, optimize=True)
    b = np.einsum("kv,kvj,kv->vj", w, row, r, optimize=True)
    return A, b


def solve_scene_flow(
    vertices: np.ndarray,
    cameras: Sequence[Camera],
    flows2d: np.ndarray,
    weights: np.ndarray,
    min_views: int = 2,
    min_condition: float = 1e-2,
    gauss_newton: int = 0,
    lines=None,
) -> SceneFlow:
    """Weighted least-squares scene flow from per-vertex 2D flows.

    vertices (V, 3) float64: current positions (where the 2D flows start);
    flows2d (K, V, 2): the flow of camera k at vertex v's projection (NaN: no flow);
    weights (K, V) >= 0: per camera and vertex (0 drops the camera, e.g. where the
    vertex is not visible). See the module docstring for the method.
    lines: optional meshtrack.tracking.rim_constraints.LineConstraints, scalar rows
    n . (pi_k(x + f) - target) = 0 added to the least squares (silhouette rims);
    a constrained camera counts as a view for ``min_views``.
    """
    X0 = np.asarray(vertices, dtype=np.float64)
    K, V = len(cameras), len(X0)
    o = np.asarray(flows2d, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if o.shape != (K, V, 2) or w.shape != (K, V):
        raise ValueError(
            f"flows2d {o.shape} and weights {w.shape} do not match {K} cameras "
            f"and {V} vertices: expected ({K}, {V}, 2) and ({K}, {V})"
        )
    u0, z0 = project_all(cameras, X0)
    use = (w > 0) & np.isfinite(w) & np.isfinite(o).all(axis=2) & np.isfinite(u0).all(axis=2) & (z0 > 0)
    w = np.where(use, w, 0.0)
    o = np.where(use[..., None], o, 0.0)
    n_views = use.sum(axis=0)

    with np.errstate(divide="ignore", invalid="ignore"):  # points behind a camera: dropped below
        J = np.stack([cam.jacobian(X0) for cam in cameras])  # (K, V, 2, 3)
    if lines is not None:
        lw = np.where(np.isfinite(u0).all(axis=2) & (z0 > 0), np.asarray(lines.weight, dtype=np.float64), 0.0)
        Jl = np.where(np.isfinite(J), J, 0.0)
        n_lines = (lw > 0).sum(axis=0)
    J[~use] = 0.0
    A, b = _normal_equations(J, o, w)
    if lines is not None:
        Al, bl = _line_equations(Jl, lines.normal, lines.target, np.where(np.isfinite(u0), u0, 0.0), lw)
        A, b = A + Al, b + bl
        n_views = n_views + n_lines
    cond = _condition(A)
    valid = (n_views >= min_views) & (cond >= min_condition)
    f = np.zeros((V, 3))
    idx = np.flatnonzero(valid)
    if len(idx):
        f[idx] = np.linalg.solve(A[idx], b[idx][..., None])[..., 0]
    r = np.einsum("kvij,vj->kvi", J, f) - o

    target = u0 + o  # where the 2D flows carry the projections
    for _ in range(int(gauss_newton)):
        if not len(idx):
            break
        X = X0[idx] + f[idx]
        u, z = project_all(cameras, X)
        with np.errstate(divide="ignore", invalid="ignore"):
            Jn = np.stack([cam.jacobian(X) for cam in cameras])
        ok = use[:, idx] & np.isfinite(u).all(axis=2) & (z > 0)
        wn = np.where(ok, w[:, idx], 0.0)
        rn = np.where(ok[..., None], target[:, idx] - u, 0.0)
        Jln = np.where(np.isfinite(Jn), Jn, 0.0) if lines is not None else None
        Jn[~ok] = 0.0
        An, bn = _normal_equations(Jn, rn, wn)
        n_ok = ok.sum(axis=0)
        if lines is not None:
            okl = (lw[:, idx] > 0) & np.isfinite(u).all(axis=2) & (z > 0)
            Al, bl = _line_equations(
                Jln,
                lines.normal[:, idx],
                lines.target[:, idx],
                np.where(okl[..., None], u, 0.0),
                np.where(okl, lw[:, idx], 0.0),
            )
            An, bn = An + Al, bn + bl
            n_ok = n_ok + okl.sum(axis=0)
        good = (n_ok >= min_views) & (_condition(An) >= min_condition)
        step = np.zeros((len(idx), 3))
        if good.any():
            step[good] = np.linalg.solve(An[good], bn[good][..., None])[..., 0]
        f[idx] += step
        valid[idx[~good]] = False
        f[idx[~good]] = 0.0
        idx = idx[good]
    if gauss_newton and len(idx):
        # Reprojection residual at the final point.
        u, z = project_all(cameras, X0[idx] + f[idx])
        ok = use[:, idx] & np.isfinite(u).all(axis=2) & (z > 0)
        r = np.zeros_like(o)
        r[:, idx] = np.where(ok[..., None], u - target[:, idx], 0.0)
    wsum = w.sum(axis=0)
    res = np.sqrt(np.divide(np.einsum("kv,kvi,kvi->v", w, r, r), wsum, out=np.zeros(V), where=wsum > 0))
    res[~valid] = np.nan
    f[~valid] = 0.0
    return SceneFlow(displacement=f, valid=valid, n_views=n_views, condition=cond, residual=res)


def scene_flow(
    vertices: np.ndarray,
    faces: np.ndarray,
    cameras: Sequence[Camera],
    flows: Sequence[np.ndarray],
    visible: np.ndarray | None = None,
    weights: np.ndarray | str | None = "cosine",
    min_views: int = 2,
    min_condition: float = 1e-2,
    gauss_newton: int = 0,
    vis_tol: float = 1e-3,
    flow_support: float | None = 0.25,
    renders: Sequence[Render] | None = None,
    depth_tol: float = 0.02,
    nthreads: int = 0,
    lines=None,
) -> SceneFlow:
    """Scene flow of the mesh state ``vertices`` (V, 3) from flow images ``flows`` (K of (H, W, 2)).

    visible (K, V) bool: cameras that see each vertex; None computes it on the
    current geometry (MeshScene.visible: front-facing and not occluded, ``vis_tol``
    metres). weights: (K, V) array (e.g. the ProjectiveTexture blending weights),
    "cosine" (the cosine of the viewing angle, clipped at 0), or None (uniform).
    The flow of camera k is sampled bilinearly at the vertex's projection
    (``flow_support``, ``renders``, ``depth_tol``: see :func:`vertex_flows`; pass
    the renderings of the current state that T_k was drawn from, so flow from an
    occluding or occluded surface next to the vertex is not used); NaN drops the
    camera. ``lines``: LineConstraints (see :func:`solve_scene_flow`), or a function of
    the sampled 2D flows (K, V, 2; NaN where a camera has none) that returns them (the
    silhouette rows measured where each camera's flow carries the vertex).
    """
    X = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    K = len(cameras)
    if len(flows) != K:
        raise ValueError(f"{K} cameras but {len(flows)} flows")
    for cam, fl in zip(cameras, flows):
        if np.shape(fl) != (cam.height, cam.width, 2):
            raise ValueError(
                f"camera {cam.name}: flow of shape {np.shape(fl)}, expected ({cam.height}, {cam.width}, 2)"
            )
    normals = vertex_normals(X, faces) if renders is not None else None
    if visible is None:
        normals = vertex_normals(X, faces) if normals is None else normals
        scene = MeshScene(X, faces, nthreads)
        visible = scene.visible_all(cameras, X, normals, vis_tol)
    visible = np.asarray(visible, dtype=bool)
    if isinstance(weights, str):
        if weights != "cosine":
            raise ValueError(f"weights must be an array, 'cosine' or None, not {weights!r}")
        normals = vertex_normals(X, faces) if normals is None else normals
        w = np.clip(viewing_cosines(X, normals, cameras), 0.0, None)
    elif weights is None:
        w = np.ones((K, len(X)))
    else:
        w = np.asarray(weights, dtype=np.float64)
    w = np.where(visible, w, 0.0)
    uv, z = project_all(cameras, X)
    if renders is not None and len(renders) != K:
        raise ValueError(f"{K} cameras but {len(renders)} renders")
    cosines = viewing_cosines(X, normals, cameras) if renders is not None else None
    o = vertex_flows(
        flows,
        uv,
        flow_support,
        depths=z,
        renders=renders,
        depth_tol=depth_tol,
        cosines=cosines,
        focals=[np.mean(c.focal) for c in cameras],
    )
    if callable(lines):
        lines = lines(o)
    return solve_scene_flow(
        X, cameras, o, w, min_views=min_views, min_condition=min_condition, gauss_newton=gauss_newton, lines=lines
    )
