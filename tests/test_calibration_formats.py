"""Calibration importers: each format written with its own tool's conventions, re-imported,
and projected through the imported camera and through the format's own projection.

The reference projections never go through meshtrack.data.cameras: OpenCV's cv2.projectPoints /
cv2.fisheye.projectPoints for the OpenCV-based tools (whose pixel frame puts the top-left
pixel centre at (0, 0), so meshtrack's pixel = OpenCV's + 0.5), and the camera-to-world
maths written out for ActorsHQ and nerfstudio (pixel-centre coordinates, no shift).
"""

from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshtrack.data import calibration_formats as cf
from meshtrack.data.dataset import read_calibration
from meshtrack.errors import DatasetError

TOL_PX = 0.01  # the bound on the projection difference

# Four cameras of a 3 m ring, each with its own intrinsics and OpenCV distortion
# (k1, k2, p1, p2, k3). Units: metres.
INTRINSICS = [
    # w, h, fx, fy, cx, cy (OpenCV pixel frame), dist
    (640, 480, 610.0, 605.5, 318.2, 241.7, [-0.21, 0.08, 0.0012, -0.0008, -0.015]),
    (800, 600, 700.0, 702.0, 401.3, 297.9, [0.05, -0.02, -0.0005, 0.0011, 0.004]),
    (640, 480, 590.0, 590.0, 322.0, 236.4, [-0.11, 0.03, 0.0, 0.0, 0.0]),
    (720, 540, 650.0, 648.0, 359.1, 270.6, [0.0, 0.0, 0.0, 0.0, 0.0]),
]


def rig(n=4, radius=3.0):
    """[(K, dist, rvec, tvec, (w, h))] world-to-camera, OpenCV conventions."""
    out = []
    for k in range(n):
        w, h, fx, fy, cx, cy, dist = INTRINSICS[k % len(INTRINSICS)]
        a = 2 * np.pi * k / n + 0.3
        eye = np.array([radius * np.cos(a), radius * np.sin(a), 0.4 + 0.1 * (k % 4)])
        z = -eye / np.linalg.norm(eye)
        x = np.cross(z, [0, 0, 1.0])
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z])
        R = Rotation.from_rotvec([0.02 * (k % 4), -0.01, 0.015]).as_matrix() @ R  # not exactly level
        K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        out.append((K, np.array(dist), cv2.Rodrigues(R)[0].ravel(), -R @ eye, (w, h)))
    return out


def points(n=400, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5, 0.5, (n, 3)) + [0, 0, 0.2]


def cv_project(X, K, dist, rvec, tvec, fisheye=False):
    if fisheye:
        uv, _ = cv2.fisheye.projectPoints(
            X.reshape(-1, 1, 3),
            np.asarray(rvec, float).reshape(3, 1),
            np.asarray(tvec, float).reshape(3, 1),
            K,
            np.asarray(dist, float),
        )
    else:
        uv, _ = cv2.projectPoints(X, np.asarray(rvec, float), np.asarray(tvec, float), K, np.asarray(dist, float))
    return uv.reshape(-1, 2)


def max_diff(cam, X, ref_uv):
    uv, depth = cam.project(X)
    assert np.all(depth > 0)
    inside = cam.in_image(uv)
    assert inside.mean() > 0.9  # the test points are really in view
    return float(np.abs(uv - ref_uv).max())


def check_roundtrip(cams, tmp_path, X):
    """The COLMAP model written for a dataset reads back to the same projections."""
    cf.write_calibration_folder(cams, tmp_path / "calibration")
    back = read_calibration(tmp_path / "calibration", list(cams))
    worst = max(float(np.abs(back[n].project(X)[0] - c.project(X)[0]).max()) for n, c in cams.items())
    assert worst < 1e-6  # measured 1.1e-13 px
    return back


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, (float, np.floating)) else str(int(v))


def write_toml(path, tables: dict):
    """A minimal TOML emitter (aniposelib uses toml.dump, FreeMoCap toml.dumps, Caliscope rtoml)."""
    lines = []
    for section, d in tables.items():
        lines.append(f"[{section}]")
        subs = {}
        for k, v in d.items():
            if isinstance(v, dict):
                subs[k] = v
            else:
                lines.append(f"{k} = {toml_value(v)}")
        lines.append("")
        for k, v in subs.items():
            lines.append(f"[{section}.{k}]")
            lines += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
            lines.append("")
    path.write_text("\n".join(lines))


# ------------------------------------------------------------------ TOML family
def test_anipose_toml(tmp_path):
    # Layout of aniposelib CameraGroup.dump (lambdaloop/aniposelib, aniposelib/cameras.py):
    # [cam_<i>] sections with name, size, matrix, distortions, rotation, translation; [metadata].
    # Eleven cameras so that natural order (cam_2 before cam_10) differs from string order.
    cams_cv = rig(11)
    tables = {
        f"cam_{i}": {
            "name": f"view{i}",
            "size": list(s),
            "matrix": K.tolist(),
            "distortions": d.tolist(),
            "rotation": r.tolist(),
            "translation": (t * 1000).tolist(),
        }  # anipose: board units, here mm
        for i, (K, d, r, t, s) in enumerate(cams_cv)
    }
    tables["metadata"] = {"adjusted": False, "error": 0.31}
    write_toml(tmp_path / "calibration.toml", tables)
    cams = cf.import_calibration(tmp_path / "calibration.toml", units="mm")
    assert list(cams) == [f"view{i}" for i in range(11)]  # natural order of the sections
    assert cams["view0"].model == "FULL_OPENCV" and cams["view2"].model == "OPENCV"
    assert cams["view3"].model == "PINHOLE"
    X = points()
    worst = 0.0
    for i, (K, d, r, t, _s) in enumerate(cams_cv):
        ref = cv_project(X * 1000, K, d, r, t * 1000) + 0.5  # OpenCV pixel frame -> COLMAP's
        worst = max(worst, max_diff(cams[f"view{i}"], X, ref))
    assert worst <= TOL_PX  # measured 1.1e-13 px
    check_roundtrip(cams, tmp_path, X)


def test_pose2sim_toml(tmp_path):
    # Pose2Sim/calibration.py toml_write (perfanalytics/pose2sim): f-strings, section = name,
    # size as floats, 4 distortion coefficients, fisheye = false, [metadata], metres.
    text = ""
    cams_cv = rig(4)
    for i, (K, d, r, t, s) in enumerate(cams_cv):
        c = f"cam_{i + 1:02d}"
        text += (
            f'[{c}]\nname = "{c}"\nsize = [ {float(s[0])}, {float(s[1])}]\n'
            f"matrix = [ [ {K[0, 0]}, 0.0, {K[0, 2]}], [ 0.0, {K[1, 1]}, {K[1, 2]}], [ 0.0, 0.0, 1.0]]\n"
            f"distortions = [ {d[0]}, {d[1]}, {d[2]}, {d[3]}]\n"
            f"rotation = [ {r[0]}, {r[1]}, {r[2]}]\ntranslation = [ {t[0]}, {t[1]}, {t[2]}]\n"
            f"fisheye = false\n\n"
        )
    text += "[metadata]\nadjusted = false\nerror = 0.0\n"
    (tmp_path / "Calib.toml").write_text(text)
    cams = cf.import_calibration(tmp_path / "Calib.toml", units="m")
    assert list(cams) == ["cam_01", "cam_02", "cam_03", "cam_04"]
    # Pose2Sim's conversions without an image size write 2 x the principal point as size
    # (Pose2Sim/calibration.py read_intrinsic_yml): not whole pixels, so the frames' size is asked for
    (tmp_path / "Calib2.toml").write_text(text.replace("size = [ 640.0, 480.0]", "size = [ 636.4, 483.4]"))
    with pytest.raises(
        DatasetError,
        match=r"Calib2\.toml: \[cam_01\]: size \[636.4, 483.4\] is not whole "
        r"pixels .*--image-size WxH",
    ):
        cf.import_calibration(tmp_path / "Calib2.toml", units="m")
    sizes = {f"cam_{i + 1:02d}": s for i, (_, _, _, _, s) in enumerate(cams_cv)}
    fixed = cf.import_calibration(tmp_path / "Calib2.toml", units="m", image_size=sizes)
    assert (fixed["cam_01"].width, fixed["cam_01"].height) == (640, 480)
    with pytest.raises(
        DatasetError,
        match=r"Calib\.toml: \[cam_01\]: size \[640, 480\] disagrees with the "
        r"image size given, 640x488",
    ):
        cf.import_calibration(tmp_path / "Calib.toml", units="m", image_size=(640, 488))
    assert all(c.model in ("OPENCV", "PINHOLE") for c in cams.values())  # 4 coefficients: no k3
    X = points()
    worst = max(
        max_diff(cams[f"cam_{i + 1:02d}"], X, cv_project(X, K, d[:4], r, t) + 0.5)
        for i, (K, d, r, t, s) in enumerate(cams_cv)
    )
    assert worst <= TOL_PX  # measured 1.1e-13 px


def test_freemocap_toml(tmp_path):
    # freemocap CalibrationResult.dump_anipose_toml (freemocap/freemocap,
    # freemocap/core/tasks/calibration/shared/calibration_result.py): section = camera id,
    # extra keys id/index/world_orientation/world_position, metadata with a nested board; mm.
    cams_cv = rig(3)
    tables = {}
    for i, (K, d, r, t, s) in enumerate(cams_cv):
        R = cv2.Rodrigues(r)[0]
        tables[str(i)] = {
            "name": str(i),
            "id": str(i),
            "index": i,
            "size": list(s),
            "matrix": K.tolist(),
            "distortions": d.tolist(),
            "rotation": r.tolist(),
            "translation": (t * 1000).tolist(),
            "world_orientation": R.T.tolist(),
            "world_position": (-R.T @ t * 1000).tolist(),
        }
    tables["metadata"] = {"reprojection_error_px": 0.4, "board": {"squares_x": 5, "square_length_mm": 54.0}}
    write_toml(tmp_path / "camera_calibration.toml", tables)
    cams = cf.import_calibration(tmp_path / "camera_calibration.toml", units="mm")
    assert list(cams) == ["0", "1", "2"]  # names stay strings
    X = points()
    worst = max(
        max_diff(cams[str(i)], X, cv_project(X * 1000, K, d, r, t * 1000) + 0.5)
        for i, (K, d, r, t, s) in enumerate(cams_cv)
    )
    assert worst <= TOL_PX  # measured 1.1e-13 px


def test_caliscope_camera_array_toml(tmp_path):
    # caliscope CameraArray.to_toml (mprib/caliscope, src/caliscope/cameras/camera_array.py):
    # [cameras.<cam_id>], Rodrigues rotation, metres; an ignored camera without pose is skipped.
    cams_cv = rig(3)
    text = "[cameras.0]\ncam_id = 0\nignore = true\nsize = [1280, 720]\n\n"
    for i, (K, d, r, t, s) in enumerate(cams_cv, start=1):
        text += (
            f"[cameras.{i}]\ncam_id = {i}\nrotation_count = 0\nerror = 0.37\nignore = false\n"
            f"size = {toml_value(list(s))}\nmatrix = {toml_value(K.tolist())}\n"
            f"distortions = {toml_value(d.tolist())}\ntranslation = {toml_value(t.tolist())}\n"
            f"rotation = {toml_value(r.tolist())}\nverified_resolutions = [[640, 480]]\n\n"
        )
    (tmp_path / "camera_array.toml").write_text(text)
    cams = cf.import_calibration(tmp_path / "camera_array.toml")  # Caliscope is metric: m by default
    assert list(cams) == ["cam_1", "cam_2", "cam_3"]
    X = points()
    worst = max(
        max_diff(cams[f"cam_{i}"], X, cv_project(X, K, d, r, t) + 0.5)
        for i, (K, d, r, t, s) in enumerate(cams_cv, start=1)
    )
    assert worst <= TOL_PX  # measured 1.1e-13 px


def test_fisheye_toml(tmp_path):
    # aniposelib FisheyeCamera.get_dict adds fisheye = true; 4 coefficients of cv2.fisheye.
    cams_cv = rig(2)
    dists = [np.array([0.03, -0.01, 0.002, -0.0005]), np.array([-0.02, 0.004, 0.0, 0.0])]
    tables = {
        f"cam_{i}": {
            "name": f"fe{i}",
            "size": list(s),
            "matrix": K.tolist(),
            "distortions": dk.tolist(),
            "rotation": r.tolist(),
            "translation": t.tolist(),
            "fisheye": True,
        }
        for i, ((K, _, r, t, s), dk) in enumerate(zip(cams_cv, dists))
    }
    write_toml(tmp_path / "calibration.toml", tables)
    cams = cf.import_calibration(tmp_path / "calibration.toml", units="m")
    assert {c.model for c in cams.values()} == {"OPENCV_FISHEYE"}
    X = points()
    worst = max(
        max_diff(cams[f"fe{i}"], X, cv_project(X, K, dk, r, t, fisheye=True) + 0.5)
        for i, ((K, _, r, t, s), dk) in enumerate(zip(cams_cv, dists))
    )
    assert worst <= TOL_PX  # measured 1.1e-13 px


# ------------------------------------------------------------------ EasyMocap
def easymocap_write(path, entries):
    """EasyMocap's own FileStorage.write (zju3dv/EasyMocap, easymocap/mytools/camera_utils.py):
    '%YAML:1.0', '---', CRLF line ends, names as quoted strings, matrices with 6 decimals."""
    out = ["%YAML:1.0", "---"]
    for key, (dt, value) in entries.items():
        if dt == "list":
            out.append(f"{key}:")
            out += [f'  - "{v}"' for v in value]
        elif dt == "int":
            out.append(f"{key}: {value}")
        else:
            value = np.atleast_2d(value)
            out += [
                f"{key}: !!opencv-matrix",
                f"  rows: {value.shape[0]}",
                f"  cols: {value.shape[1]}",
                "  dt: d",
                "  data: [{}]".format(", ".join(f"{v:.6f}" for v in value.reshape(-1))),
            ]
    path.write_text("\r\n".join(out) + "\r\n")


def r6(a):
    return np.round(np.asarray(a, float), 6)


def test_easymocap_yml(tmp_path):
    cams_cv = rig(3)
    names = ["01", "2", "10"]  # look like numbers; "01" must not become "1"
    intri = {"names": ("list", names)}
    extri = {"names": ("list", names)}
    for n, (K, d, r, t, s) in zip(names, cams_cv):
        intri[f"K_{n}"] = ("mat", K)
        intri[f"dist_{n}"] = ("mat", d[None])
        intri[f"H_{n}"] = ("int", s[1])
        intri[f"W_{n}"] = ("int", s[0])
        extri[f"R_{n}"] = ("mat", r[:, None])
        extri[f"Rot_{n}"] = ("mat", cv2.Rodrigues(r)[0])
        extri[f"T_{n}"] = ("mat", t[:, None])
    easymocap_write(tmp_path / "intri.yml", intri)
    easymocap_write(tmp_path / "extri.yml", extri)
    cams = cf.import_calibration(tmp_path)  # a folder with intri.yml: detected; EasyMocap is metric
    assert list(cams) == names
    with pytest.raises(DatasetError, match=r"intri\.yml: W_01/H_01 say 640x480, the image size given is 640x488"):
        cf.import_calibration(tmp_path, image_size=(640, 488))
    X = points()
    # the reference uses the values as the file holds them (6 decimals)
    worst = max(
        max_diff(cams[n], X, cv_project(X, r6(K), r6(d), r6(r), r6(t)) + 0.5)
        for n, (K, d, r, t, s) in zip(names, cams_cv)
    )
    assert worst <= TOL_PX  # measured 1.1e-13 px


def test_easymocap_rot_only_no_size_opencv_filestorage(tmp_path):
    # Written by cv2.FileStorage itself (EasyMocap reads through it); only Rot_ matrices
    # (rounded to 6 decimals, so orthonormal to ~1e-6 only) and no H_/W_: size given.
    cams_cv = rig(2)
    names = ["cam_a", "cam_b"]
    fi = cv2.FileStorage(str(tmp_path / "intri.yml"), cv2.FILE_STORAGE_WRITE)
    fe = cv2.FileStorage(str(tmp_path / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    for fs in (fi, fe):
        fs.startWriteStruct("names", cv2.FileNode_SEQ)
        for n in names:
            fs.write("", n)
        fs.endWriteStruct()
    rots = []
    for n, (K, d, r, t, _s) in zip(names, cams_cv):
        fi.write(f"K_{n}", K)
        fi.write(f"dist_{n}", d[None])
        rots.append(r6(cv2.Rodrigues(r)[0]))
        fe.write(f"Rot_{n}", rots[-1])
        fe.write(f"T_{n}", t[:, None])
    fi.release()
    fe.release()
    with pytest.raises(DatasetError, match=r"intri\.yml: has no H_cam_a/W_cam_a: give the image size"):
        cf.import_calibration(tmp_path / "intri.yml", "easymocap")
    cams = cf.import_calibration(tmp_path / "intri.yml", "easymocap", image_size=(640, 480))
    X = points()
    worst = 0.0
    for n, (K, d, _r, t, _s), Rm in zip(names, cams_cv, rots):
        rvec = cv2.Rodrigues(Rm)[0]  # OpenCV's own reading of the file's matrix
        worst = max(worst, max_diff(cams[n], X, cv_project(X, K, d, rvec, t) + 0.5))
        assert (cams[n].width, cams[n].height) == (640, 480)
    # measured 1.4e-13 px: OpenCV's Rodrigues and meshtrack both take the rotation nearest the
    # rounded matrix (6 decimals, orthonormal to ~1e-6 only)
    assert worst <= TOL_PX


# ------------------------------------------------------------------ CMU Panoptic
def test_panoptic_json(tmp_path):
    # calibration_<seq>.json of the Panoptic Studio (CMU-Perceptual-Computing-Lab/panoptic-toolbox,
    # python/demo_3Dkeypoints_reprojection_hd.ipynb reads K, distCoef, R, t; panutils.projectPoints
    # is "cv2.projectPoints" with Kd = [k1, k2, p1, p2, k3]); t and the world in centimetres.
    cams_cv = rig(4)
    entries = [
        {
            "name": f"00_{i:02d}",
            "type": "hd",
            "resolution": list(s),
            "panel": 0,
            "node": i,
            "K": K.tolist(),
            "distCoef": d.tolist(),
            "R": cv2.Rodrigues(r)[0].tolist(),
            "t": (t * 100)[:, None].tolist(),
        }
        for i, (K, d, r, t, s) in enumerate(cams_cv)
    ]
    entries.append(
        {
            "name": "50_01",
            "type": "kinect-color",
            "resolution": [1920, 1080],
            "K": np.eye(3).tolist(),
            "distCoef": [0, 0, 0, 0, 0],
            "R": np.eye(3).tolist(),
            "t": [[0], [0], [0]],
        }
    )
    (tmp_path / "calibration_seq.json").write_text(json.dumps({"calibDataSource": "x", "cameras": entries}))
    cams = cf.read_panoptic(tmp_path / "calibration_seq.json", types=("hd",))
    assert list(cams) == [f"00_{i:02d}" for i in range(4)]
    X = points()  # metres
    worst = max(
        max_diff(cams[f"00_{i:02d}"], X, cv_project(X * 100, K, d, r, t * 100) + 0.5)
        for i, (K, d, r, t, s) in enumerate(cams_cv)
    )
    assert worst <= TOL_PX  # measured 1.1e-13 px
    # all types, auto-detected, default unit cm
    assert "50_01" in cf.import_calibration(tmp_path / "calibration_seq.json", check_units=False)


# ------------------------------------------------------------------ ActorsHQ
def actorshq_reference(X, row):
    """ActorsHQ CameraData.projection_matrix_world2pixel (synthesiaresearch/humanrf,
    actorshq/dataset/camera_data.py): K @ inverse(cam-to-world)[:3], fx*w, fy*h, px*w, py*h."""
    w, h = row["w"], row["h"]
    c2w = np.eye(4)
    c2w[:3, :3] = Rotation.from_rotvec([row["rx"], row["ry"], row["rz"]]).as_matrix()
    c2w[:3, 3] = [row["tx"], row["ty"], row["tz"]]
    K = np.array([[row["fx"] * w, 0, row["px"] * w], [0, row["fy"] * h, row["py"] * h], [0, 0, 1]])
    P = K @ np.linalg.inv(c2w)[:3]
    x = np.hstack([X, np.ones((len(X), 1))]) @ P.T
    return x[:, :2] / x[:, 2:]


def test_actorshq_csv(tmp_path):
    rows = []
    for i, (K, _d, r, t, s) in enumerate(rig(4)):
        R = cv2.Rodrigues(r)[0]
        c2w_rot = Rotation.from_matrix(R.T).as_rotvec()
        C = -R.T @ t
        w, h = s
        rows.append(
            {
                "name": f"Cam{i + 1:03d}",
                "w": w,
                "h": h,
                "rx": c2w_rot[0],
                "ry": c2w_rot[1],
                "rz": c2w_rot[2],
                "tx": C[0],
                "ty": C[1],
                "tz": C[2],
                "fx": K[0, 0] / w,
                "fy": K[1, 1] / h,
                "px": K[0, 2] / w,
                "py": K[1, 2] / h,
            }
        )
    # csv.DictWriter with the header of actorshq write_calibration_csv
    with open(tmp_path / "calibration.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=cf.ACTORSHQ_COLUMNS)
        wr.writeheader()
        wr.writerows(rows)
    cams = cf.import_calibration(tmp_path / "calibration.csv")
    assert list(cams) == [r["name"] for r in rows]
    X = points()
    worst = max(max_diff(cams[r["name"]], X, actorshq_reference(X, r)) for r in rows)
    assert worst <= TOL_PX  # measured 2.3e-13 px
    # the README's sample line (spaces after the commas) reads too
    (tmp_path / "b.csv").write_text(
        "name, w, h, rx, ry, rz, tx, ty, tz, fx, fy, px, py\n"
        "Cam001, 4112, 3008, 3.14159265359, 0.0, 0.0, 1.0, 0.0, 2.30, "
        "1.773863, 1.773863, 0.5, 0.5\n"
    )
    c = cf.read_actorshq(tmp_path / "b.csv")["Cam001"]
    assert c.focal == pytest.approx((1.773863 * 4112, 1.773863 * 3008))
    assert c.center == pytest.approx([1.0, 0.0, 2.3])


# ------------------------------------------------------------------ nerfstudio
def nerfstudio_reference(X, c2w, fx, fy, cx, cy, k1=0, k2=0, k3=0, p1=0, p2=0):
    """nerfstudio's conventions written out (docs.nerf.studio "Data conventions";
    nerfstudio/cameras/cameras.py: coord = ((x - cx)/fx, (y - cy)/fy) is distorted with
    camera_utils' radial-tangential model, direction = (coord_x, -coord_y, -1) in OpenGL
    camera axes, pixel coordinates at pixel centres)."""
    Xg = (X - c2w[:3, 3]) @ c2w[:3, :3]  # camera-from-world in OpenGL axes
    x, y = Xg[:, 0] / -Xg[:, 2], -Xg[:, 1] / -Xg[:, 2]
    r = x * x + y * y
    d = 1 + k1 * r + k2 * r**2 + k3 * r**3
    xd = d * x + 2 * p1 * x * y + p2 * (r + 2 * x * x)
    yd = d * y + 2 * p2 * x * y + p1 * (r + 2 * y * y)
    return np.stack([fx * xd + cx, fy * yd + cy], axis=1)


def test_nerfstudio_transforms(tmp_path):
    cams_cv = rig(4)
    frames, refs = [], {}
    X = points()
    for i, (K, d, r, t, s) in enumerate(cams_cv):
        R = cv2.Rodrigues(r)[0]
        c2w = np.eye(4)
        c2w[:3, :3] = R.T @ np.diag([1.0, -1.0, -1.0])  # OpenCV camera axes -> OpenGL
        c2w[:3, 3] = -R.T @ t
        fr = {"file_path": f"images/cam{i}.png", "transform_matrix": c2w.tolist()}
        k = dict(k1=d[0], k2=d[1], p1=d[2], p2=d[3], k3=d[4])
        if i % 2:  # odd frames: their own intrinsics and distortion per frame
            fr.update(fl_x=K[0, 0], fl_y=K[1, 1], cx=K[0, 2], cy=K[1, 2], w=s[0], h=s[1], **k)
            refs[f"cam{i}"] = nerfstudio_reference(X, c2w, K[0, 0], K[1, 1], K[0, 2], K[1, 2], **k)
        frames.append(fr)
    K, d, _, _, s = cams_cv[0]
    top = dict(
        camera_model="OPENCV",
        fl_x=K[0, 0],
        fl_y=K[1, 1],
        cx=K[0, 2],
        cy=K[1, 2],
        w=s[0],
        h=s[1],
        k1=d[0],
        k2=d[1],
        p1=d[2],
        p2=d[3],
    )  # shared by the even frames (no k3)
    for i in (0, 2):
        c2w = np.array(frames[i]["transform_matrix"])
        refs[f"cam{i}"] = nerfstudio_reference(
            X, c2w, K[0, 0], K[1, 1], K[0, 2], K[1, 2], k1=d[0], k2=d[1], p1=d[2], p2=d[3]
        )
    (tmp_path / "transforms.json").write_text(json.dumps({**top, "frames": frames}))
    cams = cf.import_calibration(tmp_path / "transforms.json")
    assert list(cams) == ["cam0", "cam1", "cam2", "cam3"]
    assert cams["cam0"].model == "OPENCV" and cams["cam1"].model == "FULL_OPENCV"
    worst = max(max_diff(cams[n], X, refs[n]) for n in cams)
    assert worst <= TOL_PX  # measured 2.3e-13 px


# ------------------------------------------------------------------ errors
def test_missing_key_names_file_and_key(tmp_path):
    K, d, r, t, s = rig(1)[0]
    write_toml(
        tmp_path / "calibration.toml",
        {
            "cam_0": {
                "name": "A",
                "size": list(s),
                "matrix": K.tolist(),
                "distortions": d.tolist(),
                "rotation": r.tolist(),
            }
        },
    )
    with pytest.raises(DatasetError, match=r"calibration\.toml: \[cam_0\] lacks the required key 'translation'"):
        cf.import_calibration(tmp_path / "calibration.toml", units="m")
    # Caliscope: a camera that is not ignored but has no extrinsics yet
    (tmp_path / "camera_array.toml").write_text(
        f"[cameras.0]\ncam_id = 0\nsize = {toml_value(list(s))}\nmatrix = {toml_value(K.tolist())}\n"
        f"distortions = {toml_value(d.tolist())}\n"
    )
    with pytest.raises(
        DatasetError,
        match=r"camera_array\.toml: \[cameras\.0\] lacks the required key "
        r"'rotation'; is the camera posed",
    ):
        cf.import_calibration(tmp_path / "camera_array.toml")
    (tmp_path / "calibration.csv").write_text("name,w,h,rx,ry,rz,tx,ty,tz,fx,fy,px\nC,1,1,0,0,0,0,0,0,1,1,0.5\n")
    with pytest.raises(DatasetError, match=r"calibration\.csv: lacks the column\(s\) py"):
        cf.import_calibration(tmp_path / "calibration.csv")
    (tmp_path / "transforms.json").write_text(
        json.dumps({"frames": [{"file_path": "a.png", "transform_matrix": np.eye(4).tolist()}]})
    )
    with pytest.raises(DatasetError, match=r"transforms\.json: frames\[0\] \(camera 'a'\) lacks 'fl_x'"):
        cf.import_calibration(tmp_path / "transforms.json")


def test_wrong_units_gives_a_hint(tmp_path):
    cams_cv = rig(4)
    entries = [
        {
            "name": f"00_{i:02d}",
            "resolution": list(s),
            "K": K.tolist(),
            "distCoef": d.tolist(),
            "R": cv2.Rodrigues(r)[0].tolist(),
            "t": (t * 100)[:, None].tolist(),
        }
        for i, (K, d, r, t, s) in enumerate(cams_cv)
    ]
    (tmp_path / "calibration_seq.json").write_text(json.dumps({"cameras": entries}))
    # a 6 m rig in centimetres read as metres: 600 m apart
    with pytest.raises(
        DatasetError,
        match=r"calibration_seq\.json: the cameras are 6.+ m apart with units: m.+"
        r"did you mean units: cm\?",
    ):
        cf.import_calibration(tmp_path / "calibration_seq.json", units="m")
    # and the Anipose-style TOML has no unit of its own: it must be stated
    K, d, r, t, s = cams_cv[0]
    write_toml(
        tmp_path / "c.toml",
        {
            "cam_0": {
                "name": "A",
                "size": list(s),
                "matrix": K.tolist(),
                "distortions": d.tolist(),
                "rotation": r.tolist(),
                "translation": t.tolist(),
            }
        },
    )
    with pytest.raises(DatasetError, match=r"c\.toml: .*carry no unit: say units: m, cm or mm"):
        cf.import_calibration(tmp_path / "c.toml")
    with pytest.raises(DatasetError, match=r"c\.toml: units must be one of m, cm, mm, got 'inch'"):
        cf.import_calibration(tmp_path / "c.toml", units="inch")


def test_name_clash(tmp_path):
    K, d, r, t, s = rig(1)[0]
    cam = {
        "size": list(s),
        "matrix": K.tolist(),
        "distortions": d.tolist(),
        "rotation": r.tolist(),
        "translation": t.tolist(),
    }
    write_toml(tmp_path / "calibration.toml", {"cam_0": {"name": "A", **cam}, "cam_1": {"name": "A", **cam}})
    with pytest.raises(DatasetError, match=r"calibration\.toml: two cameras are named 'A'"):
        cf.import_calibration(tmp_path / "calibration.toml", units="m")
    easymocap_write(tmp_path / "intri.yml", {"names": ("list", ["1", "1"])})
    easymocap_write(tmp_path / "extri.yml", {"names": ("list", ["1", "1"])})
    with pytest.raises(DatasetError, match=r"intri\.yml: two cameras are named '1'"):
        cf.import_calibration(tmp_path / "intri.yml")


def test_unrepresentable_cameras_are_refused(tmp_path):
    K, d, r, t, s = rig(1)[0]
    Ks = K.copy()
    Ks[0, 1] = 2.0  # skew
    write_toml(
        tmp_path / "a.toml",
        {
            "cam_0": {
                "name": "A",
                "size": list(s),
                "matrix": Ks.tolist(),
                "distortions": d.tolist(),
                "rotation": r.tolist(),
                "translation": t.tolist(),
            }
        },
    )
    with pytest.raises(DatasetError, match=r"a\.toml: camera 'A': the camera matrix .* has skew"):
        cf.import_calibration(tmp_path / "a.toml", units="m")
    frame = {
        "file_path": "x.png",
        "transform_matrix": np.eye(4).tolist(),
        "fl_x": 500,
        "fl_y": 500,
        "cx": 320,
        "cy": 240,
        "w": 640,
        "h": 480,
        "k4": 0.01,
    }
    (tmp_path / "transforms.json").write_text(json.dumps({"frames": [frame]}))
    with pytest.raises(DatasetError, match=r"transforms\.json: camera 'x': nerfstudio's k4"):
        cf.import_calibration(tmp_path / "transforms.json")


def test_command_line_writes_a_calibration_folder(tmp_path, capsys):
    rows = []
    for i, (K, _d, r, t, s) in enumerate(rig(3)):
        R = cv2.Rodrigues(r)[0]
        rv, C = Rotation.from_matrix(R.T).as_rotvec(), -R.T @ t
        rows.append(
            f"C{i},{s[0]},{s[1]},{rv[0]},{rv[1]},{rv[2]},{C[0]},{C[1]},{C[2]},"
            f"{K[0, 0] / s[0]},{K[1, 1] / s[1]},{K[0, 2] / s[0]},{K[1, 2] / s[1]}"
        )
    (tmp_path / "calibration.csv").write_text(",".join(cf.ACTORSHQ_COLUMNS) + "\n" + "\n".join(rows) + "\n")
    out = tmp_path / "ds" / "calibration"
    assert cf.main(["auto", str(tmp_path / "calibration.csv"), str(out)]) == 0
    assert "3 camera(s)" in capsys.readouterr().out
    assert list(read_calibration(out)) == ["C0", "C1", "C2"]
    # a second run refuses to overwrite, and a failing import leaves nothing behind
    assert cf.main(["auto", str(tmp_path / "calibration.csv"), str(out)]) == 1
    bad = tmp_path / "bad"
    assert cf.main(["actorshq", str(tmp_path / "calibration.csv"), str(bad), "--units", "mm"]) == 1
    assert "did you mean units: m?" in capsys.readouterr().err
    assert not bad.exists() and not any(p.name.startswith(".bad") for p in tmp_path.iterdir())
