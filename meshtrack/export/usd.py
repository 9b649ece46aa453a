"""The tracked sequence and its capture cameras as one USD stage (usd-core's pxr).

Layout of the stage (binary .usdc or text .usda, by the file's extension)::

    /Tracked            Xform, the default prim; its transform is the Y-up placement
                        of export.y_up_placement (meshtrack world -> Y up, subject on
                        the ground at the origin); stage upAxis "Y", metersPerUnit 1
    /Tracked/mesh       Mesh: points time-sampled at time code f = frame f (meshtrack
                        world coordinates, metres, float32), faceVertexCounts/Indices,
                        subdivisionScheme "none", extent per frame, optional per-vertex
                        normals (time-sampled)
    /Tracked/cameras/<name>   Camera per capture camera (pinhole part of its model)

Time: timeCodesPerSecond = framesPerSecond = the sequence's fps, start time
code 0, end time code F - 1.

Cameras. meshtrack cameras follow OpenCV/COLMAP: ``x_cam = R X + t``, looking
down +z with +y down in the image. A USD camera looks down its local -Z with +Y
up, so its local-to-parent transform is ``[R^T D | C]`` with D = diag(1, -1, -1)
and C = -R^T t the camera centre. Intrinsics: with s = 36 / width (a 36-unit wide
film back; only ratios matter for the projection)::

    focalLength = fx s,  horizontalAperture = width s,  verticalAperture = height s fx / fy
    horizontalApertureOffset = (width / 2 - cx) s
    verticalApertureOffset   = (cy - height / 2) s fx / fy

so that a point projects to the same pixel as meshtrack's pinhole projection
(lens distortion is not representable in UsdGeom.Camera and is left out; the
projection equals ``Camera.undistorted()``'s). Each camera prim also carries
customData meshtrack:width/height/model/fx/fy/cx/cy so a tool (or a user
setting the render resolution) knows the image it belongs to.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meshtrack.data.atomic import atomic_path
from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals
from meshtrack.errors import MeshtrackError

FILM_WIDTH = 36.0  # aperture units of the widest image side; only ratios matter


class UsdExportError(MeshtrackError):
    """usd-core is missing, or a stage could not be written (names the file)."""


def _pxr():
    try:
        from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt
    except ImportError as exc:  # pragma: no cover - usd-core is in envs/requirements.txt
        raise UsdExportError("USD export needs usd-core (pip install usd-core, see envs/requirements.txt)") from exc
    return Gf, Sdf, Tf, Usd, UsdGeom, Vt


def camera_to_parent(cam: Camera) -> np.ndarray:
    """(4, 4) column-convention transform of a USD camera with ``cam``'s pose (see the module doc)."""
    A = np.eye(4)
    A[:3, :3] = cam.R.T @ np.diag([1.0, -1.0, -1.0])
    A[:3, 3] = cam.center
    return A


def usd_intrinsics(cam: Camera) -> dict:
    """focalLength, apertures and aperture offsets of ``cam``'s pinhole part (see the module doc)."""
    fx, fy = cam.focal
    cx, cy = cam.principal_point
    s = FILM_WIDTH / cam.width
    return {
        "focalLength": fx * s,
        "horizontalAperture": cam.width * s,
        "verticalAperture": cam.height * s * fx / fy,
        "horizontalApertureOffset": (cam.width / 2.0 - cx) * s,
        "verticalApertureOffset": (cy - cam.height / 2.0) * s * fx / fy,
    }


def _matrix(Gf, A: np.ndarray):
    """Gf.Matrix4d (row-vector convention) of a column-convention (4, 4) matrix."""
    return Gf.Matrix4d(np.asarray(A, dtype=np.float64).T.tolist())


def _check_usd_input(path, vertices: np.ndarray, faces: np.ndarray, fps: float) -> None:
    """UsdExportError unless vertices is (F, V, 3) finite, faces (T, 3) indices of its vertices, fps > 0."""
    if vertices.ndim != 3 or vertices.shape[2] != 3 or len(vertices) == 0:
        raise UsdExportError(f"{path}: vertices must be (F, V, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0 or faces.min() < 0 or faces.max() >= vertices.shape[1]:
        raise UsdExportError(f"{path}: faces must be (T, 3) indices of the {vertices.shape[1]} vertices")
    if not np.isfinite(vertices).all():
        raise UsdExportError(f"{path}: the motion holds NaN or infinite positions")
    if not fps > 0:
        raise UsdExportError(f"{path}: fps must be positive, got {fps}")


def _new_stage(fps: float, n_frames: int, placement: np.ndarray | None):
    """An in-memory Y-up stage in metres, timed at ``fps``, with the root prim /Tracked holding ``placement``."""
    Gf, Sdf, Tf, Usd, UsdGeom, Vt = _pxr()
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(float(fps))
    stage.SetFramesPerSecond(float(fps))
    stage.SetStartTimeCode(0.0)
    stage.SetEndTimeCode(float(n_frames - 1))
    root = UsdGeom.Xform.Define(stage, "/Tracked")
    stage.SetDefaultPrim(root.GetPrim())
    root.AddTransformOp().Set(_matrix(Gf, np.eye(4) if placement is None else placement))
    return stage


def _define_mesh(stage, vertices: np.ndarray, faces: np.ndarray, normals: bool) -> None:
    """/Tracked/mesh: the fixed triangles and one time sample of points, extent (and normals) per frame."""
    Gf, Sdf, Tf, Usd, UsdGeom, Vt = _pxr()
    mesh = UsdGeom.Mesh.Define(stage, "/Tracked/mesh")
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateDoubleSidedAttr(True)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(faces.ravel(), dtype=np.int32)))
    points = mesh.CreatePointsAttr()
    extent = mesh.CreateExtentAttr()
    nattr = None
    if normals:
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        nattr = mesh.CreateNormalsAttr()
    for f in range(len(vertices)):  # one time sample per frame
        p = np.ascontiguousarray(vertices[f], dtype=np.float32)
        points.Set(Vt.Vec3fArray.FromNumpy(p), Usd.TimeCode(f))
        extent.Set(Vt.Vec3fArray.FromNumpy(np.stack([p.min(axis=0), p.max(axis=0)])), Usd.TimeCode(f))
        if nattr is not None:
            n = vertex_normals(p.astype(np.float64), faces).astype(np.float32)
            nattr.Set(Vt.Vec3fArray.FromNumpy(n), Usd.TimeCode(f))


def _define_cameras(stage, path, cameras: dict[str, Camera], clipping) -> dict[str, str]:
    """/Tracked/cameras/<name>: each capture camera with its pose, intrinsics and meshtrack custom data.

    Returns camera name -> prim name (UsdExportError when two names map to one prim name).
    """
    Gf, Sdf, Tf, Usd, UsdGeom, Vt = _pxr()
    if cameras:
        UsdGeom.Scope.Define(stage, "/Tracked/cameras")
    names = {}
    for name, cam in cameras.items():
        prim_name = Tf.MakeValidIdentifier(name)
        if prim_name in names.values():
            raise UsdExportError(f"{path}: cameras {name!r} and another share the prim name {prim_name!r}")
        names[name] = prim_name
        ucam = UsdGeom.Camera.Define(stage, f"/Tracked/cameras/{prim_name}")
        ucam.AddTransformOp().Set(_matrix(Gf, camera_to_parent(cam)))
        ucam.CreateProjectionAttr(UsdGeom.Tokens.perspective)
        for key, value in usd_intrinsics(cam).items():
            ucam.GetPrim().GetAttribute(key).Set(float(value))
        ucam.CreateClippingRangeAttr(Gf.Vec2f(*map(float, clipping)))
        fx, fy = cam.focal
        cx, cy = cam.principal_point
        for key, value in {
            "name": name,
            "width": cam.width,
            "height": cam.height,
            "model": cam.model,
            "fx": fx,
            "fy": fy,
            "cx": cx,
            "cy": cy,
        }.items():
            ucam.GetPrim().SetCustomDataByKey(f"meshtrack:{key}", value)
    return names


def _export_stage(path, stage, n_frames: int, n_vertices: int) -> int:
    """Write the stage atomically after reading it back (every frame, every point); its size in bytes."""
    Gf, Sdf, Tf, Usd, UsdGeom, Vt = _pxr()
    F, V = n_frames, n_vertices
    with atomic_path(path) as tmp:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise UsdExportError(f"{path}: pxr could not write the stage")
        check = Usd.Stage.Open(str(tmp))
        got = UsdGeom.Mesh(check.GetPrimAtPath("/Tracked/mesh")).GetPointsAttr()
        if got.GetNumTimeSamples() != F or len(got.Get(Usd.TimeCode(F - 1))) != V:
            raise UsdExportError(f"{path}: the written stage does not read back with {F} frames of {V} points")
        return tmp.stat().st_size


def write_usd(
    path: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    fps: float,
    cameras: dict[str, Camera] | None = None,
    placement: np.ndarray | None = None,
    normals: bool = True,
    clipping=(0.01, 1000.0),
) -> dict:
    """Write the sequence (and cameras) as a USD stage, atomically; returns a summary.

    vertices (F, V, 3) world positions (metres); faces (T, 3); fps > 0;
    cameras: name -> Camera (None: none); placement (4, 4): the root prim's
    transform (e.g. export.y_up_placement; None: identity); normals: also
    store time-sampled per-vertex normals; clipping: camera near/far (metres).

    Returns {"frames", "vertices", "faces", "cameras", "fps", "normals", "bytes"}.
    """
    _pxr()
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    _check_usd_input(path, vertices, faces, fps)
    F, V, _ = vertices.shape
    stage = _new_stage(fps, F, placement)
    _define_mesh(stage, vertices, faces, normals)
    names = _define_cameras(stage, path, cameras or {}, clipping)
    nbytes = _export_stage(path, stage, F, V)
    return {
        "frames": F,
        "vertices": V,
        "faces": int(len(faces)),
        "cameras": names,
        "fps": float(fps),
        "normals": bool(normals),
        "bytes": nbytes,
    }
