"""Silhouette rim constraints for the scene flow (an addition to the paper).

The paper uses the silhouettes only to validate displacements and to stop the
iterations. Its tracker therefore has no force that pulls a model that has
drifted off the silhouettes back onto them: fast limbs (a foot in its swing
phase moves 15 cm per frame), whose flow is missed once, stay lost. Later
work of the same group (de Aguiar et al., SIGGRAPH 2008) fits the model's
silhouette rim to the video silhouettes; this module supplies that as extra
rows of the per-vertex scene-flow least squares (meshtrack.tracking.sceneflow):

For camera k, a *rim vertex* is a vertex that projects into the band of width
``band_px`` inside the outer boundary of the model's rendered silhouette and is
seen nearly edge-on (|cos| of its normal to the viewing direction below
``max_cos``). Its normal, carried into the image by the projection Jacobian,
gives the outward direction n (unit, pixels). The difference s between the
signed distances (pixels, positive outside) of the video silhouette and of
the model's rendered silhouette at its projection u says how far the video
contour lies beyond the model's own, along n; the constraint is that the
vertex moves along n by that much:

    n . (pi_k(x + f) - u) = -s          (one scalar equation per rim vertex and camera)

only where |s| <= ``max_px`` (farther contours belong to something else).
Taking the difference (not the video distance alone) matters: a rim vertex
lies a fraction of a pixel inside its own contour (it is seldom exactly on
the contour generator), and the video distance alone would push every rim
outward by that much, iteration after iteration.
With ``weight`` w the row enters the normal equations as w (J^T n)(n^T J).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from meshtrack.data.cameras import Camera
from meshtrack.imaging.render import Render
from meshtrack.imaging.sampling import sample_bilinear, signed_distance


@dataclass
class LineConstraints:
    """Per camera and vertex: weight (K, V) (0 = no constraint), unit image
    direction normal (K, V, 2) and the target point (K, V, 2) that the vertex's
    projection should reach along that direction (pixels, DATASET.md convention)."""

    weight: np.ndarray
    normal: np.ndarray
    target: np.ndarray

    @property
    def count(self) -> np.ndarray:
        """(V,) number of cameras constraining each vertex."""
        return (self.weight > 0).sum(axis=0)


def carried(uv: np.ndarray, flows: np.ndarray | None) -> np.ndarray:
    """Where a camera's own flow carries the projections ``uv`` (n, 2): uv + flow where the
    flow (n, 2) is finite, uv where it is NaN (the camera has no flow there) or None.

    The silhouette rows are measured there, not at uv: the video silhouette is that of t+1,
    and a limb that moves by more than the rows' reach between the frames would otherwise be
    pulled to whatever contour of t+1 lies nearest to where it was at t (often the body's),
    against its flow. Measured where the flow takes it, a row asks only for what the flow
    leaves between the vertex and the silhouette, and agrees with an exact flow."""
    if flows is None:
        return uv
    f = np.asarray(flows, dtype=np.float64)
    return np.where(np.isfinite(f).all(axis=1, keepdims=True), uv + f, uv)


def rim_vertices(
    vertices: np.ndarray, normals: np.ndarray, cam: Camera, render: Render, band_px: float, max_cos: float
) -> tuple[np.ndarray, np.ndarray]:
    """The model's rim in camera ``cam``: (indices (n,) of the vertices that project into the band
    of width ``band_px`` inside the outer boundary of ``render``'s silhouette, are seen nearly
    edge-on (|cos| of normal and viewing direction below ``max_cos``) and are the rendered
    surface there (not occluded), the projections uv (V, 2) of every vertex)."""
    X = vertices
    mask = render.mask
    r = int(np.ceil(band_px))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    band = mask & ~cv2.erode(mask.astype(np.uint8), kernel, borderValue=0).astype(bool)
    uv, z = cam.project(X)
    view = cam.center - X
    cos = np.einsum("ij,ij->i", normals, view) / np.maximum(np.linalg.norm(view, axis=1), 1e-30)
    idx = np.flatnonzero((z > 0) & cam.in_image(uv, margin=1.0) & (np.abs(cos) < max_cos))
    px = np.floor(uv[idx]).astype(np.int64)
    idx = idx[band[px[:, 1], px[:, 0]]]
    # depth check: the rendered surface at the pixel is this vertex's (not an occluder)
    px = np.floor(uv[idx]).astype(np.int64)
    idx = idx[np.abs(render.depth[px[:, 1], px[:, 0]] - z[idx]) < 0.02 + 0.01 * z[idx]]
    return idx, uv


def rim_constraints(
    vertices: np.ndarray,
    normals: np.ndarray,
    cameras: Sequence[Camera],
    renders: Sequence[Render],
    video_sdf: Sequence[np.ndarray],
    weight: float = 0.5,
    band_px: float = 1.5,
    max_px: float = 8.0,
    max_cos: float = 0.5,
    flows2d: np.ndarray | None = None,
) -> LineConstraints:
    """Rim constraints of the mesh state ``vertices`` (V, 3) with unit ``normals`` (V, 3).

    renders: K Render of this state (the rendered silhouettes); video_sdf: K (H, W)
    signed distances of the video silhouettes at t+1 (meshtrack.imaging.sampling.signed_distance,
    ``precise=False``); flows2d (K, V, 2): each camera's 2D flow at the vertices (NaN where it
    has none), see :func:`carried`.
    See the module docstring for the construction.
    """
    X = np.asarray(vertices, dtype=np.float64)
    K, V = len(cameras), len(X)
    w = np.zeros((K, V))
    nrm = np.zeros((K, V, 2))
    tgt = np.zeros((K, V, 2))
    for k, cam in enumerate(cameras):
        mask = renders[k].mask
        idx, uv = rim_vertices(X, normals, cam, renders[k], band_px, max_cos)
        if not len(idx):
            continue
        J = cam.jacobian(X[idx])  # (n, 2, 3)
        n2 = np.einsum("nij,nj->ni", J, normals[idx])
        length = np.linalg.norm(n2, axis=1)
        good = length > 1e-9
        idx, n2 = idx[good], n2[good] / length[good, None]
        p = carried(uv[idx], None if flows2d is None else flows2d[k, idx])
        s = sample_bilinear(video_sdf[k], p).reshape(-1) - sample_bilinear(
            signed_distance(mask, precise=False), uv[idx]
        ).reshape(-1)
        good = np.isfinite(s) & (np.abs(s) <= max_px)
        idx, n2, s, p = idx[good], n2[good], s[good], p[good]
        w[k, idx] = weight
        nrm[k, idx] = n2
        tgt[k, idx] = p - s[:, None] * n2
    return LineConstraints(weight=w, normal=nrm, target=tgt)


def outside_constraints(
    vertices: np.ndarray,
    cameras: Sequence[Camera],
    video_sdf: Sequence[np.ndarray],
    weight: float = 0.5,
    min_px: float = 1.0,
    camera_tolerance: int = 1,
    flows2d: np.ndarray | None = None,
) -> LineConstraints:
    """Pull rows for the vertices of ``vertices`` (V, 3) that project outside the video silhouettes.

    The rim rows above only act within ``max_px`` of the model's own contour, so a
    limb the flow has lost by more than that keeps no force towards the subject. A
    point of the surface can never project outside the subject's silhouette,
    visible or not, so wherever a vertex does by more than ``min_px`` in more than
    ``camera_tolerance`` cameras (one camera's silhouette may miss a thin limb),
    each such camera k gets the row n . (pi_k(x + f) - u) = -s: the vertex moves
    along the video signed distance's gradient n (unit, outward) by the distance
    s it lies outside. Together these rows pull it towards the visual hull of
    t+1; once inside, a vertex has none. ``video_sdf``: K (H, W) signed distances
    (meshtrack.imaging.sampling.signed_distance, ``precise=False``); ``flows2d`` (K, V, 2):
    each camera's 2D flow at the vertices (NaN where it has none): the distance is then
    measured where camera k's flow carries the vertex (:func:`carried`).
    """
    X = np.asarray(vertices, dtype=np.float64)
    K, V = len(cameras), len(X)
    s_all = np.full((K, V), np.nan)
    n_all = np.zeros((K, V, 2))
    uv_all = np.zeros((K, V, 2))
    for k, cam in enumerate(cameras):
        uv, z = cam.project(X)
        ok = (z > 0) & cam.in_image(uv, margin=1.0)
        idx = np.flatnonzero(ok)
        sdf = np.asarray(video_sdf[k], dtype=np.float32)
        p = carried(uv[idx], None if flows2d is None else flows2d[k, idx])
        s = sample_bilinear(sdf, p).reshape(-1)
        out = np.isfinite(s) & (s > min_px)
        idx, s, p = idx[out], s[out], p[out]
        if not len(idx):
            continue
        gy, gx = np.gradient(sdf)
        g = np.stack([sample_bilinear(gx, p).reshape(-1), sample_bilinear(gy, p).reshape(-1)], axis=1)
        length = np.linalg.norm(g, axis=1)
        good = np.isfinite(length) & (length > 1e-6)
        idx, s, g, p = idx[good], s[good], g[good] / length[good, None], p[good]
        s_all[k, idx] = s
        n_all[k, idx] = g
        uv_all[k, idx] = p
    outside = np.isfinite(s_all)
    pulled = outside & (outside.sum(axis=0) > camera_tolerance)[None, :]
    w = np.where(pulled, float(weight), 0.0)
    s_all = np.where(pulled, s_all, 0.0)
    return LineConstraints(
        weight=w,
        normal=np.where(pulled[..., None], n_all, 0.0),
        target=np.where(pulled[..., None], uv_all - s_all[..., None] * n_all, 0.0),
    )


def coverage_constraints(
    vertices: np.ndarray,
    normals: np.ndarray,
    cameras: Sequence[Camera],
    renders: Sequence[Render],
    video_sdf: Sequence[np.ndarray],
    weight: float = 0.5,
    min_px: float = 8.0,
    band_px: float = 1.5,
    max_cos: float = 0.5,
) -> LineConstraints:
    """Coverage rows: the video contour the model does not reach pulls the model's nearest rim.

    Rim and pull rows go from the model to the video silhouette; a limb the flow has lost
    by more than the rim rows' reach leaves part of the silhouette uncovered, and nothing
    moves the model there. For camera k, every pixel of the video silhouette's contour that
    lies more than ``min_px`` outside the model's rendered silhouette is a data point; each
    goes to its nearest rim vertex (:func:`rim_vertices`), and a rim vertex with data points gets
    the row n . (pi_k(x + f) - u) = |c - u| towards their mean c (n = (c - u) / |c - u|).
    """
    from scipy.spatial import cKDTree

    X = np.asarray(vertices, dtype=np.float64)
    K, V = len(cameras), len(X)
    w = np.zeros((K, V))
    nrm = np.zeros((K, V, 2))
    tgt = np.zeros((K, V, 2))
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    for k, cam in enumerate(cameras):
        sil = (np.asarray(video_sdf[k]) <= 0).astype(np.uint8)
        contour = (sil > 0) & ~cv2.erode(sil, cross, borderValue=0).astype(bool)
        ys, xs = np.nonzero(contour & (signed_distance(renders[k].mask, precise=False) > min_px))
        if len(ys) < 3:
            continue
        data = np.stack([xs + 0.5, ys + 0.5], axis=1)
        idx, uv = rim_vertices(X, normals, cam, renders[k], band_px, max_cos)
        if not len(idx):
            continue
        _, nearest = cKDTree(uv[idx]).query(data)
        count = np.bincount(nearest, minlength=len(idx))
        sx = np.bincount(nearest, weights=data[:, 0], minlength=len(idx))
        sy = np.bincount(nearest, weights=data[:, 1], minlength=len(idx))
        has = count > 0
        c = np.stack([sx[has], sy[has]], axis=1) / count[has, None]
        sel = idx[has]
        d = c - uv[sel]
        length = np.linalg.norm(d, axis=1)
        good = length > 1e-6
        sel, d, c = sel[good], d[good] / length[good, None], c[good]
        w[k, sel] = weight
        nrm[k, sel] = d
        tgt[k, sel] = c
    return LineConstraints(weight=w, normal=nrm, target=tgt)


def merge_constraints(first: LineConstraints, second: LineConstraints) -> LineConstraints:
    """One row per camera and vertex: ``second``'s where it has one, else ``first``'s."""
    use = second.weight > 0
    return LineConstraints(
        weight=np.where(use, second.weight, first.weight),
        normal=np.where(use[..., None], second.normal, first.normal),
        target=np.where(use[..., None], second.target, first.target),
    )


def rigid_step(
    vertices: np.ndarray, cameras: Sequence[Camera], rows: LineConstraints, damping: float = 1e-6, min_px: float = 0.0
) -> np.ndarray:
    """The rigid motion that best satisfies the silhouette rows ``rows`` (rim and pull rows of
    the mesh state ``vertices`` (V, 3)) in least squares; returns the moved vertices.

    Each row n . J_k (w x (x - c) + tau) = n . (target - u) is linear in the small rotation w
    and translation tau about the centroid c (a . (w x y) = w . (y x a) with a = J^T n), so
    all rows of all cameras stack into one 6 x 6 system. The rotation is applied exactly
    (Rodrigues), so the result is a rigid copy of ``vertices``. Rows that ask for less than
    ``min_px`` pixels are left out: within the silhouettes' quantisation they carry no
    information about the pose, and a model that fits has no row left and does not move.
    """
    from meshtrack.alignment.align import rotation_from_vector

    X = np.asarray(vertices, dtype=np.float64)
    c = X.mean(axis=0)
    A = np.zeros((6, 6))
    b = np.zeros(6)
    for k, cam in enumerate(cameras):
        idx = np.flatnonzero(rows.weight[k] > 0)
        if not len(idx):
            continue
        uv, _ = cam.project(X[idx])
        J = cam.jacobian(X[idx])  # (n, 2, 3)
        a = np.einsum("ni,nij->nj", rows.normal[k, idx], J)  # (n, 3)
        y = X[idx] - c
        M = np.concatenate([np.cross(y, a), a], axis=1)  # (n, 6)
        r = np.einsum("ni,ni->n", rows.normal[k, idx], rows.target[k, idx] - uv)
        ok = np.isfinite(M).all(axis=1) & np.isfinite(r) & (np.abs(r) > min_px)
        w = rows.weight[k, idx][ok]
        A += (M[ok] * w[:, None]).T @ M[ok]
        b += (M[ok] * w[:, None]).T @ r[ok]
    if not np.any(A):
        return X.copy()
    scale = np.trace(A) / 6.0
    x = np.linalg.solve(A + damping * scale * np.eye(6), b)
    R = rotation_from_vector(x[:3])
    return (X - c) @ R.T + c + x[3:]


def part_rigid_displacements(
    vertices: np.ndarray,
    cameras: Sequence[Camera],
    rows: LineConstraints,
    labels: np.ndarray,
    min_rows: int = 30,
    damping: float = 1e-6,
    min_px: float = 0.0,
) -> np.ndarray:
    """(V, 3) displacements of the mesh state ``vertices`` (V, 3) that move every part of
    ``labels`` (V,) int (0..L-1) by its own :func:`rigid_step` on the rows ``rows`` of its
    vertices only. A part with fewer than ``min_rows`` rows asking for more than ``min_px``
    (over all its vertices and cameras) keeps still (0): a few rows do not determine 6
    degrees of freedom, and a part that fits has none."""
    X = np.asarray(vertices, dtype=np.float64)
    lab = np.asarray(labels)
    out = np.zeros_like(X)
    # rows asking for more than min_px, per vertex (over cameras)
    ask = np.zeros(rows.weight.shape, dtype=bool)
    for k, cam in enumerate(cameras):
        idx = np.flatnonzero(rows.weight[k] > 0)
        if len(idx):
            uv, _ = cam.project(X[idx])
            r = np.einsum("ni,ni->n", rows.normal[k, idx], rows.target[k, idx] - uv)
            ask[k, idx] = np.abs(r) > min_px
    per_part = np.bincount(lab, weights=ask.sum(axis=0), minlength=int(lab.max()) + 1)
    for part in np.flatnonzero(per_part >= min_rows):
        idx = np.flatnonzero(lab == part)
        sub = LineConstraints(weight=rows.weight[:, idx], normal=rows.normal[:, idx], target=rows.target[:, idx])
        out[idx] = rigid_step(X[idx], cameras, sub, damping=damping, min_px=min_px) - X[idx]
    return out
