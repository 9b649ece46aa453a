"""Visual hull of one frame by voxel carving (shape from silhouette).

1. Bounding volume. Each camera's silhouette lies in the convex hull of its
   outline; in undistorted normalised coordinates (x/z, y/z) that hull's edges
   are half-planes ``a . (x, y) <= b z``: linear in the world point. The
   intersection of all cameras' cones (and z > 0) is a convex polyhedron that
   holds the visual hull; its axis-aligned bounding box comes from six linear
   programs (scipy HiGHS). No up axis or floor is assumed. With a tolerance of
   ``m`` cameras the box is the union of the boxes of every subset without
   ``m`` of them. An empty polyhedron means the silhouettes do not intersect
   in 3D (calibration wrong); the cameras whose cones miss the others are named.
2. Carving. Every voxel centre of a grid of ``resolution`` metres over the box
   is projected into every camera at once (vectorised, lens distortion
   honoured). Each camera contributes the signed distance of the projection
   to its silhouette's boundary (pixels, from distance transforms, sampled
   bilinearly; positive inside), converted to metres at the voxel's depth. The
   hull's field is the minimum over cameras, or with a tolerance of m cameras
   the (m+1)-th smallest value: a voxel is kept when it is inside all but m
   silhouettes (default m = 1: one camera's mask missing a limb does not cut
   it off). Silhouettes are grown by ``margin_px`` (half a pixel) so the hull
   holds the subject although masks only sample pixel centres. Where a
   silhouette touches the image border its camera does not carve beyond it.
   The field is sampled coarse to fine (``coarse_factor``).
3. Meshing. Components of kept voxels smaller than ``keep_component_fraction``
   of the largest are dropped, and the zero level set of the field is meshed
   with scikit-image's marching cubes: the surface falls between voxel centres
   where the silhouette boundary is, not on the voxel grid.

    hull = visual_hull(cameras, masks, resolution=0.01)
    hull.vertices, hull.faces, hull.stats
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import cv2
import numpy as np

from meshtrack.data.cameras import Camera
from meshtrack.defaults import with_defaults
from meshtrack.errors import MeshtrackError
from meshtrack.evaluation.metrics import signed_volume
from meshtrack.imaging.sampling import sample_image, signed_distance

DEFAULTS = {
    "resolution": 0.01,
    "tolerance": 1,
    "max_voxels": 40_000_000,
    "keep_component_fraction": 0.05,
    "padding": 2,
    "margin_px": 0.5,
    "coarse_factor": 4,
}

_OUTSIDE = -1.0e3  # field value (metres) of points behind a camera
_FAR = 50.0  # normalised-coordinate offset opening a viewing cone where a silhouette leaves the image


@dataclass
class Hull:
    """A visual hull: the mesh ``vertices (V, 3) float64``, ``faces (T, 3) int32`` and its figures."""

    vertices: np.ndarray
    faces: np.ndarray
    stats: dict = field(default_factory=dict)


# ------------------------------------------------------------------ viewing cones
def cone_halfspaces(
    camera: Camera, mask: np.ndarray, margin_px: float = 1.5, near: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """Half-spaces ``A X <= b`` (world points X) holding camera's silhouette cone.

    The cone is bounded by the convex hull of the silhouette's outline (pixel
    corners, undistorted to normalised coordinates) grown by ``margin_px``
    pixels, and by the plane ``near`` metres in front of the camera.
    Returns A (n, 3), b (n,).
    """
    from scipy.spatial import ConvexHull

    m = np.ascontiguousarray(mask, dtype=np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        raise MeshtrackError(f"camera {camera.name}: the silhouette is empty")
    pix = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(np.float64)
    corners = (pix[:, None, :] + np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)[None]).reshape(-1, 2)
    corners = np.unique(corners, axis=0)
    xn = camera.normalized_from_pixels(corners)
    # where the silhouette touches the image border the subject goes on beyond the view: open the cone
    # there (points far out in normalised coordinates), so this camera does not bound it on that side
    far = []
    for _side, (axis, value, direction) in enumerate(
        ((0, 0.0, (-1, 0)), (0, camera.width, (1, 0)), (1, 0.0, (0, -1)), (1, camera.height, (0, 1)))
    ):
        on = corners[:, axis] == value
        if on.any():
            far.append(xn[on] + _FAR * np.asarray(direction, float))
    if far:
        xn = np.vstack([xn, *far])
    try:
        ch = ConvexHull(xn)
        eq = ch.equations  # a . x + c <= 0 inside, |a| = 1
    except Exception:  # degenerate (a line of pixels): fall back to the box of the points
        lo, hi = xn.min(axis=0), xn.max(axis=0)
        eq = np.array([[1, 0, -hi[0]], [-1, 0, lo[0]], [0, 1, -hi[1]], [0, -1, lo[1]]], float)
    a, c = eq[:, :2], eq[:, 2]
    c = c - margin_px / max(camera.focal)  # grow outwards
    # a . (x/z, y/z) + c <= 0  with z > 0  <=>  a1 x + a2 y + c z <= 0, x_cam = R X + t
    coeff = np.column_stack([a, c])  # rows act on (x, y, z)_cam
    A = coeff @ camera.R
    b = -coeff @ camera.t
    A = np.vstack([A, -camera.R[2]])  # z_cam >= near
    b = np.append(b, camera.t[2] - near)
    return A, b


def _lp_box(A: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray | None]:
    """Axis-aligned box of {X : A X <= b}: (status, (2, 3) lo/hi); status 0 ok, 2 empty, 3 unbounded."""
    from scipy.optimize import linprog

    box = np.empty((2, 3))
    for axis in range(3):
        for side, sign in ((0, 1.0), (1, -1.0)):
            c = np.zeros(3)
            c[axis] = sign
            res = linprog(c, A_ub=A, b_ub=b, bounds=[(None, None)] * 3, method="highs")
            if res.status != 0:
                return (2 if res.status == 2 else 3), None
            box[side, axis] = res.x[axis]
    return 0, box


def _feasible(A: np.ndarray, b: np.ndarray) -> bool:
    from scipy.optimize import linprog

    res = linprog(np.zeros(3), A_ub=A, b_ub=b, bounds=[(None, None)] * 3, method="highs")
    return res.status == 0


def _no_intersection_error(cameras, cones, context: str) -> MeshtrackError:
    names = [c.name for c in cameras]
    misses = {n: [] for n in names}
    for i, j in itertools.combinations(range(len(cameras)), 2):
        if not _feasible(np.vstack([cones[i][0], cones[j][0]]), np.concatenate([cones[i][1], cones[j][1]])):
            misses[names[i]].append(names[j])
            misses[names[j]].append(names[i])
    worst = sorted((n for n in names if misses[n]), key=lambda n: -len(misses[n]))
    if worst:
        detail = "; ".join(f"{n} misses {', '.join(misses[n])}" for n in worst[:4])
        hint = (
            f"camera {worst[0]}'s viewing cone meets none or few of the others ({detail})"
            if len(misses[worst[0]]) > 1
            else f"pairs of cones do not meet ({detail})"
        )
    else:
        hint = "every pair of cones meets, but not all of them together"
    return MeshtrackError(
        f"the silhouettes of frame 0 do not intersect in 3D{context}: {hint}. The calibration is "
        "likely wrong (a pose inverted or from another capture, wrong units, cameras swapped with "
        "each other's frames), or a silhouette is wrong (hull.tolerance lets one or two cameras disagree)"
    )


def bounding_box(
    cameras: list[Camera], masks: list[np.ndarray], tolerance: int = 0, margin_px: float = 1.5
) -> np.ndarray:
    """(2, 3) lo/hi world box holding the visual hull (module docstring, step 1)."""
    cones = [cone_halfspaces(c, m, margin_px) for c, m in zip(cameras, masks)]
    K = len(cameras)
    if K - tolerance < 2:
        raise MeshtrackError(f"hull.tolerance {tolerance} leaves fewer than 2 of {K} cameras to carve with")
    box = None
    for subset in itertools.combinations(range(K), K - tolerance):
        A = np.vstack([cones[i][0] for i in subset])
        b = np.concatenate([cones[i][1] for i in subset])
        status, bb = _lp_box(A, b)
        if status == 3:
            raise MeshtrackError(
                "the cameras' viewing cones do not close around a finite volume (cameras "
                f"{', '.join(cameras[i].name for i in subset)}): they are nearly parallel; the "
                "calibration is likely wrong or the cameras do not surround the subject"
            )
        if status == 2:
            if tolerance == 0:
                raise _no_intersection_error(cameras, cones, "")
            continue
        box = bb if box is None else np.stack([np.minimum(box[0], bb[0]), np.maximum(box[1], bb[1])])
    if box is None:
        raise _no_intersection_error(cameras, cones, f" (even leaving out {tolerance} camera(s))")
    return box


# ------------------------------------------------------------------ carving
def camera_field(camera: Camera, sdf: np.ndarray, points: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
    """(N,) float32 signed distance in metres of ``points`` (N, 3) to camera's silhouette cone.

    ``sdf`` (H, W) float32: the silhouette's signed distance in pixels, positive inside
    (meshtrack.imaging.sampling.signed_distance negated), sampled bilinearly.

    ``margin_px`` grows the silhouette: 0.5 px makes the hull hold the true
    subject although the mask only samples pixel centres. Beyond the image
    border the border's verdict continues: where the silhouette touches the
    border, the camera cannot see the rest and does not carve it. Points
    behind the camera are outside.
    """
    uv, depth = camera.project(points)
    ok = (depth > 0) & np.isfinite(uv).all(axis=1)
    out = np.full(len(points), _OUTSIDE, np.float32)
    if ok.any():
        px = sample_image(sdf, uv[ok], clip=True) + np.float32(margin_px)
        out[ok] = px * (depth[ok] / float(np.mean(camera.focal))).astype(np.float32)
    return out


def _field_at(
    points: np.ndarray, cameras, sdfs, tolerance: int, margin_px: float, chunk: int = 1_000_000
) -> np.ndarray:
    """(N,) float32 hull field (metres, positive inside) at world ``points`` (N, 3)."""
    out = np.empty(len(points), np.float32)
    for a in range(0, len(points), chunk):
        pts = points[a : a + chunk]
        vals = np.stack([camera_field(c, s, pts, margin_px) for c, s in zip(cameras, sdfs)])  # (K, n)
        out[a : a + chunk] = np.partition(vals, tolerance, axis=0)[tolerance] if tolerance > 0 else vals.min(axis=0)
    return out


def _open_cones(cameras: list[Camera], masks: list[np.ndarray]) -> str:
    """Why viewing cones are wide, for an error: the silhouettes touching the image border
    (cone_halfspaces opens a cone there) or in several pieces (the cone holds all of them)."""
    said = []
    for cam, m in zip(cameras, masks):
        m = np.asarray(m, bool)
        sides = [s for s, e in (("top", m[0]), ("bottom", m[-1]), ("left", m[:, 0]), ("right", m[:, -1])) if e.any()]
        pieces = cv2.connectedComponents(m.astype(np.uint8), connectivity=8)[0] - 1
        if sides or pieces > 1:
            said.append(
                f"{cam.name}"
                + (f" touches the {'/'.join(sides)} border" if sides else "")
                + (" and" if sides and pieces > 1 else "")
                + (f" is in {pieces} pieces" if pieces > 1 else "")
            )
    if not said:
        return "the calibration is likely wrong (cameras that do not surround the subject) or hull.resolution too fine"
    return (
        "the silhouettes of frame 0 are at fault: " + ", ".join(said) + " (speckle from a lossy video, "
        "plates that do not match the frames, or the subject cut off by the view; look at "
        "results/<seq>/silhouettes/)"
    )


def carve(
    cameras: list[Camera],
    masks: list[np.ndarray],
    box: np.ndarray,
    resolution: float,
    tolerance: int = 0,
    max_voxels: int = DEFAULTS["max_voxels"],
    margin_px: float = 0.0,
    coarse_factor: int = 4,
    log=None,
):
    """The hull's field on a voxel grid over ``box``: (field (nx, ny, nz) float32, origin (3,)).

    Voxel (i, j, k) has its centre at ``origin + resolution * (i, j, k)``. With
    ``coarse_factor`` c > 1 the field is first sampled every c voxels; fine
    voxels are evaluated only near coarse samples whose value is within twice
    a coarse cell's diagonal of zero (the field is a distance, so farther
    voxels cannot change sign); the others take their nearest coarse value.
    """
    from scipy import ndimage

    r = float(resolution)
    origin = box[0]
    shape = tuple(int(np.ceil((box[1, a] - box[0, a]) / r)) + 1 for a in range(3))
    n = int(np.prod(shape, dtype=np.int64))
    if n > max_voxels:
        ext = np.round(box[1] - box[0], 2).tolist()
        raise MeshtrackError(
            f"the hull's bounding volume {ext} m needs {n:,} voxels at hull.resolution = {r} m, over "
            f"hull.max_voxels = {max_voxels:,}: the silhouettes' cones barely constrain it; "
            f"{_open_cones(cameras, masks)}"
        )
    sdfs = [-signed_distance(m) for m in masks]  # positive inside

    def grid_points(idx: np.ndarray) -> np.ndarray:
        return origin + r * idx.astype(np.float64)

    c = max(1, int(coarse_factor))
    if c == 1:
        idx = np.indices(shape).reshape(3, -1).T
        field_ = _field_at(grid_points(idx), cameras, sdfs, tolerance, margin_px).reshape(shape)
        evaluated = n
    else:
        cs = tuple((m - 1) // c + 1 for m in shape)
        cidx = np.indices(cs).reshape(3, -1).T
        Fc = _field_at(grid_points(cidx * c), cameras, sdfs, tolerance, margin_px).reshape(cs)
        near = np.abs(Fc) < 2.0 * c * r * np.sqrt(3.0)
        near = ndimage.binary_dilation(near, iterations=1)
        nearest = [np.minimum(np.round(np.arange(m) / c).astype(np.int64), k - 1) for m, k in zip(shape, cs)]
        ix = np.ix_(*nearest)
        field_ = Fc[ix]
        need = near[ix]
        fidx = np.argwhere(need)
        field_[need] = _field_at(grid_points(fidx), cameras, sdfs, tolerance, margin_px)
        evaluated = len(cidx) + len(fidx)
    if log is not None:
        log.info(
            "carved %d x %d x %d voxels (%.3f m) with %d cameras: %d evaluated (%.0f%%)",
            *shape,
            r,
            len(cameras),
            evaluated,
            100.0 * evaluated / n,
        )
    return field_, origin


def _keep_components(field_: np.ndarray, fraction: float) -> tuple[np.ndarray, int, int]:
    """Set the field of small components of kept voxels to the outside value."""
    from scipy import ndimage

    occ = field_ > 0
    labels, n = ndimage.label(occ)
    if n <= 1:
        return field_, n, n
    sizes = np.bincount(labels.ravel())[1:]
    small = np.flatnonzero(sizes < fraction * sizes.max()) + 1
    if len(small):
        drop = np.isin(labels, small)
        field_ = field_.copy()
        field_[drop] = np.minimum(field_[drop], -1e-6)
    return field_, n, n - len(small)


def visual_hull(cameras: list[Camera], masks: list[np.ndarray], params: dict | None = None, log=None) -> Hull:
    """Carve and mesh the visual hull of ``masks`` ((H, W) bool, one per camera)."""
    from skimage.measure import marching_cubes

    p = with_defaults(DEFAULTS, params)
    r = float(p["resolution"])
    tol = int(p["tolerance"])
    for cam, m in zip(cameras, masks):
        if m.shape != (cam.height, cam.width):
            raise MeshtrackError(
                f"camera {cam.name}: silhouette is {m.shape[1]}x{m.shape[0]}, camera is {cam.width}x{cam.height}"
            )
        if not m.any():
            raise MeshtrackError(
                f"camera {cam.name}: the silhouette of frame 0 is empty: the hull needs the subject in every view"
            )
    margin = float(p["margin_px"])
    box = bounding_box(cameras, masks, tol, margin_px=1.0 + margin)
    pad = int(p["padding"])
    box = np.stack([box[0] - pad * r, box[1] + pad * r])
    field_, origin = carve(cameras, masks, box, r, tol, int(p["max_voxels"]), margin, int(p["coarse_factor"]), log)
    if not (field_ > 0).any():
        raise MeshtrackError(
            "the silhouettes of frame 0 do not intersect in 3D: no voxel is inside all of them "
            f"(resolution {r} m, tolerance {tol}): the calibration is likely wrong, or the resolution "
            "is too coarse for the subject"
        )
    field_, n_comp, n_kept = _keep_components(field_, float(p["keep_component_fraction"]))
    # close the surface at the grid's border
    F = np.pad(field_, 1, constant_values=-r)
    # values at (or within round-off of) zero at voxel centres are common (pixel distances are
    # integers); marching cubes then emits coincident vertices and degenerate triangles, and dropping
    # those opens the surface. Moving them a hair off the level keeps the mesh watertight.
    tiny = np.float32(1e-4 * r)
    F[np.abs(F) < tiny] = -tiny
    verts, faces, _, _ = marching_cubes(F, level=0.0, spacing=(r, r, r), allow_degenerate=False)
    verts = verts.astype(np.float64) + (origin - r)
    faces = faces.astype(np.int32)
    vol = signed_volume(verts, faces)
    if vol < 0:
        faces = faces[:, ::-1].copy()
        vol = -vol
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    stats = {
        "resolution": r,
        "tolerance": tol,
        "margin_px": margin,
        "grid_shape": list(field_.shape),
        "bounding_box": [box[0].tolist(), box[1].tolist()],
        "voxels_inside": int((field_ > 0).sum()),
        "voxel_volume_m3": float((field_ > 0).sum() * r**3),
        "volume_m3": vol,
        "extent_m": (hi - lo).tolist(),
        "center": ((hi + lo) / 2).tolist(),
        "components": int(n_comp),
        "components_kept": int(n_kept),
        "vertices": int(len(verts)),
        "faces": int(len(faces)),
    }
    return Hull(verts, faces, stats)


def silhouette_consistency(hull: Hull, cameras: list[Camera], masks: list[np.ndarray]) -> dict:
    """Per camera, the fraction of its silhouette the hull's projection covers, and the IoU.

    A camera whose silhouette the others carve away (coverage well below 1)
    has a wrong pose or a wrong mask.
    """
    from meshtrack.imaging.render import MeshScene

    scene = MeshScene(hull.vertices, hull.faces)
    out = {}
    for cam, m in zip(cameras, masks):
        r = scene.render(cam).mask
        inter = np.count_nonzero(r & m)
        out[cam.name] = {
            "coverage": inter / max(np.count_nonzero(m), 1),
            "iou": inter / max(np.count_nonzero(r | m), 1),
        }
    return out


CONSISTENT_UNCOVERED = 0.05  # silhouettes agree when at most this fraction of their area lies outside their hull


def _uncovered(cameras: list[Camera], masks: list[np.ndarray], params: dict) -> tuple[dict, float]:
    """Per camera the fraction of its silhouette outside the projection of the strict hull
    (tolerance 0) of ``cameras``, and that fraction over all their silhouettes' area. 1 where
    the silhouettes do not intersect at all."""
    area = {c.name: int(np.count_nonzero(m)) for c, m in zip(cameras, masks)}
    try:
        cons = silhouette_consistency(visual_hull(cameras, masks, {**params, "tolerance": 0}), cameras, masks)
        out = {n: 1.0 - float(cons[n]["coverage"]) for n in area}
    except MeshtrackError:  # no voxel inside every silhouette (or a degenerate bounding volume)
        out = dict.fromkeys(area, 1.0)
    total = sum(out[n] * area[n] for n in area) / max(sum(area.values()), 1)
    return out, float(total)


def camera_outliers(cameras: list[Camera], masks: list[np.ndarray], params: dict | None = None) -> dict:
    """Which camera's silhouette disagrees with the others' (leave-one-out silhouette consistency).

    The strict hull of silhouettes that agree projects back onto each of them (little of any
    silhouette lies outside it); a camera with a wrong pose, or silhouettes grown or cut, makes
    the others' silhouettes stick out of the hull and its own. For every camera the hull of the
    others is carved: the camera whose removal leaves silhouettes that agree (at most
    CONSISTENT_UNCOVERED outside, or half the all-camera figure) is the outlier; when several
    removals do, the one with most of its own silhouette outside the all-camera hull. A joint
    model fit cannot tell this apart: it is dragged by the bad camera, and a good camera opposite
    can end worst (tests/test_plausibility.py). Costs one hull per camera: call it when a fit is
    already poor.

    Returns {"uncovered": {camera: fraction outside the hull of all}, "without": {camera:
    fraction of the others' silhouettes outside their hull}, "total": that fraction for all,
    "outliers": [the camera] or [], "line": one line saying so}.
    """
    p = with_defaults(DEFAULTS, params)
    names = [c.name for c in cameras]
    unc, total = _uncovered(cameras, masks, p)
    without = {}
    if len(cameras) >= 3 and total > CONSISTENT_UNCOVERED:
        for j, n in enumerate(names):
            keep = [k for k in range(len(cameras)) if k != j]
            without[n] = _uncovered([cameras[k] for k in keep], [masks[k] for k in keep], p)[1]
    bound = max(CONSISTENT_UNCOVERED, 0.5 * total)
    explaining = [n for n in names if without.get(n, 1.0) <= bound]
    outliers = [max(explaining, key=lambda n: unc[n])] if explaining else []
    pct = lambda x: f"{100 * x:.0f}%"  # noqa: E731
    if total <= CONSISTENT_UNCOVERED:
        line = f"the cameras' silhouettes agree ({pct(total)} of their area outside their common hull)"
    elif outliers:
        o = outliers[0]
        others = [unc[n] for n in names if n != o]
        line = (
            f"camera {o} disagrees with the others: {pct(unc[o])} of its silhouette lies outside the hull "
            f"of all cameras (the others {pct(min(others))}..{pct(max(others))}), and without it the others' "
            f"silhouettes agree ({pct(without[o])} outside their hull, against {pct(total)} with it): its "
            f"pose (calibration) or its silhouettes are wrong"
        )
    else:
        line = (
            f"no single camera explains the disagreement: {pct(total)} of the silhouettes lie outside "
            f"their common hull, and leaving out any one camera leaves at least "
            f"{pct(min(without.values())) if without else pct(total)}: several poses (swapped cameras?), "
            "the calibration's units, or every camera's silhouettes are wrong"
        )
    return {"uncovered": unc, "without": without, "total": total, "outliers": outliers, "line": line}
