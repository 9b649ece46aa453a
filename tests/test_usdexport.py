"""USD export: the stage read back with pxr, vertices and camera projections compared."""

import numpy as np
import pytest

pxr = pytest.importorskip("pxr", reason="usd-core is not installed (envs/requirements.txt pins it)")
from helpers import ball, ring_cameras
from pxr import Usd, UsdGeom

from meshtrack.data.cameras import Camera, mean_up
from meshtrack.export.formats import y_up_placement
from meshtrack.export.usd import UsdExportError, write_usd


def sequence(frames=6):
    V, faces = ball()
    t = np.arange(frames)[:, None, None]
    verts = V[None] * [1.0, 1.0, 1.0] + t * [0.03, 0.0, 0.01] + 0.02 * np.sin(V[None] * 5 + t)
    return verts.astype(np.float32), faces


def cameras():
    cams = ring_cameras(3, width=160, height=120)
    c = cams["cam01"]
    # non-square pixels and an off-centre principal point, at a pose of the ring
    cams["odd cam"] = Camera("odd cam", "PINHOLE", 200, 150, [210.0, 190.0, 93.0, 81.0], c.R, c.t)
    # a distorted model: USD gets its pinhole part
    cams["radial"] = Camera(
        "radial", "OPENCV", 160, 120, [170.0, 175.0, 84.0, 57.0, -0.1, 0.02, 0.0, 0.0], cams["cam02"].R, cams["cam02"].t
    )
    return cams


def usd_project(stage, cam_path, Xw_usd, width, height, time=0):
    """Pixels (N, 2) of world points through the read-back USD camera (Gf.Camera's frustum)."""
    gc = UsdGeom.Camera(stage.GetPrimAtPath(cam_path)).GetCamera(Usd.TimeCode(time))
    fr = gc.frustum
    M = np.array(fr.ComputeViewMatrix()) @ np.array(fr.ComputeProjectionMatrix())  # row-vector convention
    clip = np.hstack([Xw_usd, np.ones((len(Xw_usd), 1))]) @ M
    ndc = clip[:, :3] / clip[:, 3:4]
    return np.stack([(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height], axis=1)


@pytest.mark.parametrize("ext", ["usdc", "usda"])
def test_usd_points_time_samples_and_stage_metadata(tmp_path, ext):
    verts, faces = sequence()
    cams = cameras()
    M = y_up_placement(mean_up(list(cams.values())), verts[0])
    info = write_usd(tmp_path / f"t.{ext}", verts, faces, fps=24, cameras=cams, placement=M)
    assert info["frames"] == 6 and info["vertices"] == len(verts[0])
    assert info["cameras"] == {
        "cam00": "cam00",
        "cam01": "cam01",
        "cam02": "cam02",
        "odd cam": "odd_cam",
        "radial": "radial",
    }
    stage = Usd.Stage.Open(str(tmp_path / f"t.{ext}"))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert (stage.GetTimeCodesPerSecond(), stage.GetFramesPerSecond()) == (24.0, 24.0)
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 5.0)
    assert stage.GetDefaultPrim().GetPath() == "/Tracked"
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Tracked/mesh"))
    assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
    np.testing.assert_array_equal(np.array(mesh.GetFaceVertexCountsAttr().Get()), 3)
    np.testing.assert_array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3), faces)
    pts = mesh.GetPointsAttr()
    assert pts.GetTimeSamples() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    got = np.stack([np.array(pts.Get(Usd.TimeCode(f))) for f in range(6)])
    assert np.abs(got - verts).max() == 0.0  # float32 stored as float32: exact (measured 0)
    # normals, per vertex, time-sampled and unit length
    assert mesh.GetNormalsInterpolation() == UsdGeom.Tokens.vertex
    n = np.array(mesh.GetNormalsAttr().Get(Usd.TimeCode(3)))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    # the root's transform is the Y-up placement: world up goes to +Y, the subject stands on y = 0
    L = np.array(mesh.ComputeLocalToWorldTransform(Usd.TimeCode(0)))  # row-vector convention
    np.testing.assert_allclose(L.T, M, atol=1e-12)
    placed = np.hstack([verts[0], np.ones((len(verts[0]), 1))]) @ L
    assert placed[:, 1].min() == pytest.approx(0.0, abs=1e-6)


def test_usd_cameras_project_like_meshtrack_cameras(tmp_path):
    verts, faces = sequence()
    cams = cameras()
    M = y_up_placement(mean_up(list(cams.values())), verts[0])
    write_usd(tmp_path / "t.usdc", verts, faces, fps=25, cameras=cams, placement=M, normals=False)
    stage = Usd.Stage.Open(str(tmp_path / "t.usdc"))
    L = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/Tracked/mesh")).ComputeLocalToWorldTransform(0))
    X = verts[4].astype(np.float64)
    Xw = (np.hstack([X, np.ones((len(X), 1))]) @ L)[:, :3]  # the mesh's points in USD world space
    worst = {}
    for name, cam in cams.items():
        prim = stage.GetPrimAtPath(f"/Tracked/cameras/{name.replace(' ', '_')}")
        assert prim.GetCustomDataByKey("meshtrack:width") == cam.width
        assert prim.GetCustomDataByKey("meshtrack:model") == cam.model
        uv_usd = usd_project(stage, prim.GetPath(), Xw, cam.width, cam.height)
        uv, depth = cam.undistorted().project(X)
        assert (depth > 0).all()
        worst[name] = np.abs(uv_usd - uv).max()
    # measured: 7e-14 px for the ring cameras, 1.3e-6 px for the non-square / off-centre one and 6e-7 px
    # for the distorted one's pinhole part (USD stores apertures as float32)
    assert max(worst.values()) < 1e-4, worst
    # the USD camera looks down its -Z: the camera centre is the prim's world position
    gc = UsdGeom.Camera(stage.GetPrimAtPath("/Tracked/cameras/cam00")).GetCamera(Usd.TimeCode(0))
    C = np.array(gc.transform)[3, :3]
    np.testing.assert_allclose(C, (np.append(cams["cam00"].center, 1) @ L)[:3], atol=1e-9)


def test_usd_rejects_bad_input_and_leaves_nothing(tmp_path):
    verts, faces = sequence(2)
    bad = verts.copy()
    bad[1, 3, 0] = np.inf
    with pytest.raises(UsdExportError, match="b.usdc: the motion holds NaN or infinite"):
        write_usd(tmp_path / "b.usdc", bad, faces, fps=25)
    with pytest.raises(UsdExportError, match="fps must be positive"):
        write_usd(tmp_path / "b.usdc", verts, faces, fps=0)
    with pytest.raises(UsdExportError, match="faces must be"):
        write_usd(tmp_path / "b.usdc", verts, faces + len(verts[0]), fps=25)
    assert list(tmp_path.iterdir()) == []
