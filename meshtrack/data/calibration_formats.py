"""Other tools' camera calibrations, imported into meshtrack's camera model.

Each reader turns one tool's calibration file into ``{name: Camera}`` (see
meshtrack/data/cameras.py: COLMAP conventions, world-to-camera ``x_cam = R X + t``,
metres, the centre of the top-left pixel at (0.5, 0.5)); :func:`write_calibration_folder`
then writes it as the COLMAP model a dataset's ``calibration/`` holds (DATASET.md),
through meshtrack.data.dataset.write_calibration.

Formats (``FORMATS``; docs/CAPTURE.md lists their conventions):

- ``colmap``: a COLMAP model folder (what a dataset already holds).
- ``toml``: the TOML written by Anipose/aniposelib (``CameraGroup.dump``), Pose2Sim
  (``calibration.toml_write``), FreeMoCap (``CalibrationResult.dump_anipose_toml``) and
  Caliscope (``CameraArray.to_aniposelib_toml``, and its own ``camera_array.toml``
  with ``[cameras.<id>]`` tables): one table per camera with ``size = [w, h]``,
  ``matrix`` (3x3), ``distortions`` (4 or 5 OpenCV coefficients, or 4 fisheye ones
  when ``fisheye = true``), ``rotation`` (Rodrigues, world to camera; a 3x3 matrix is
  accepted too), ``translation`` (world to camera). The camera's name is its ``name``
  key, else its table's name; cameras come in the natural order of the table names.
- ``easymocap``: EasyMocap's ``intri.yml`` + ``extri.yml`` (OpenCV FileStorage YAML:
  ``names``, ``K_<n>``, ``dist_<n>`` (or ``D_<n>``), ``H_<n>``/``W_<n>`` when written,
  ``R_<n>`` Rodrigues or ``Rot_<n>`` matrix, ``T_<n>``). Names stay strings exactly
  as written (``"01"`` stays ``01``).
- ``panoptic``: CMU Panoptic's ``calibration_<seq>.json`` (``cameras``: ``name``,
  ``resolution`` [w, h], ``K``, ``distCoef`` [k1, k2, p1, p2, k3], ``R``, ``t``),
  centimetres.
- ``actorshq``: ActorsHQ's ``calibration.csv`` (``name, w, h, rx, ry, rz, tx, ty, tz,
  fx, fy, px, py``): camera-to-world axis-angle rotation and camera centre,
  ``fx, px`` relative to the width and ``fy, py`` to the height.
- ``nerfstudio``: nerfstudio's ``transforms.json``: ``transform_matrix`` camera-to-world
  in OpenGL camera axes (x right, y up, z back), ``fl_x, fl_y, cx, cy, w, h`` and
  ``k1..k4, p1, p2`` (or ``distortion_params``) at the top level or per frame,
  ``camera_model`` OPENCV / OPENCV_FISHEYE / PINHOLE / SIMPLE_PINHOLE. One frame per
  camera; a frame's camera name is ``camera_name`` if given, else its file's stem.

Pixel origin: OpenCV puts the centre of the top-left pixel at (0, 0), COLMAP at
(0.5, 0.5). The OpenCV-based tools (the TOML family, EasyMocap, Panoptic) therefore
get ``cx + 0.5, cy + 0.5``; nerfstudio documents pixel-centre coordinates
(docs.nerf.studio "Data conventions") and ActorsHQ's own COLMAP exporter
(actorshq/toolbox/export_colmap.py) copies ``px * w`` unchanged, so those two keep
their principal point.

Distortion: 4 OpenCV coefficients -> COLMAP ``OPENCV``; 5 (k3) or 8 (rational) ->
``FULL_OPENCV`` (``OPENCV`` has no k3; a zero k3 stays ``OPENCV``); all zero ->
``PINHOLE``; fisheye -> ``OPENCV_FISHEYE``.

Units: ``units`` is the unit of the file's translations (``m``, ``cm`` or ``mm``,
converted to metres). Formats that fix a unit default to it (Panoptic cm; EasyMocap,
ActorsHQ, Caliscope's camera_array.toml, COLMAP and nerfstudio m); the Anipose-style
TOML needs it stated (Anipose and FreeMoCap calibrate in the board's unit, usually
mm; Pose2Sim in m). The imported rig is then checked against the size of a capture
space (:func:`check_rig_size`): cameras 400 m apart fail with "did you mean cm?".

    cams = import_calibration("calibration.toml", units="mm")
    write_calibration_folder(cams, "datasets/mine/calibration")

Command line: ``python -m meshtrack.data.calibration_formats FORMAT FILE OUT_DIR [--units U]
[--image-size WxH]`` writes the COLMAP model folder and prints a summary.
"""

from __future__ import annotations

import csv
import json
import logging
import re
from pathlib import Path

import numpy as np

from meshtrack.data.cameras import Camera
from meshtrack.errors import DatasetError

log = logging.getLogger(__name__)

FORMATS = ("colmap", "toml", "easymocap", "panoptic", "actorshq", "nerfstudio")
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
# Largest distance between two camera centres, in metres, that a capture rig for a
# person plausibly spans: a webcam pair is ~0.2 m apart, a large stage ~60 m.
RIG_SPAN_M = (0.2, 60.0)
# Rotation matrices written with few decimals (EasyMocap writes 6) are orthonormal
# only to ~1e-6; anything further off than this is not a rotation.
ROTATION_TOL = 1e-4
# Skew (K[0, 1]) below this many pixels per unit focal length is taken as zero.
SKEW_TOL = 1e-6

TOML_SKIP = {"metadata", "capture_volume", "charuco", "checkerboard", "board"}


# ------------------------------------------------------------------ helpers
def natural_key(text: str):
    """Sort key putting ``cam2`` before ``cam10``."""
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", str(text))]


def _array(value, shape, path, what) -> np.ndarray:
    """``value`` as a float64 array reshaped to ``shape`` (a tuple, or a set of sizes)."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DatasetError(path, f"{what} is not numeric ({value!r})") from exc
    if isinstance(shape, tuple):
        if a.size != int(np.prod(shape)):
            raise DatasetError(path, f"{what} must have {int(np.prod(shape))} numbers (shape {shape}), got {a.size}")
        a = a.reshape(shape)
    if not np.all(np.isfinite(a)):
        raise DatasetError(path, f"{what} holds a non-finite number ({a.ravel().tolist()})")
    return a


def _need(mapping: dict, key: str, path, where: str, hint: str = ""):
    if not isinstance(mapping, dict) or key not in mapping:
        raise DatasetError(path, f"{where} lacks the required key {key!r}{hint}")
    return mapping[key]


def _size(value, path, where) -> tuple[int, int]:
    a = _array(value, (2,), path, f"{where}: image size")
    if np.any(a != np.round(a)) or np.any(a < 1):
        raise DatasetError(
            path, f"{where}: image size must be two positive whole numbers [w, h], got {np.asarray(value).tolist()}"
        )
    return int(a[0]), int(a[1])


def rotation_from(value, path, where) -> np.ndarray:
    """A 3x3 rotation from a Rodrigues vector (3 numbers) or a 3x3 matrix (9)."""
    import cv2

    a = _array(value, None, path, f"{where}: rotation")
    if a.size == 3:
        return cv2.Rodrigues(a.reshape(3, 1))[0]
    if a.size == 9:
        return nearest_rotation(a.reshape(3, 3), path, where)
    raise DatasetError(
        path, f"{where}: rotation must be a Rodrigues vector (3 numbers) or a 3x3 matrix, got {a.size} numbers"
    )


def nearest_rotation(M: np.ndarray, path, where) -> np.ndarray:
    """The rotation nearest to ``M``, which must be one up to rounding (ROTATION_TOL)."""
    err = np.abs(M @ M.T - np.eye(3)).max()
    if err > ROTATION_TOL or np.linalg.det(M) <= 0:
        raise DatasetError(
            path,
            f"{where}: the rotation matrix is not a rotation (|R R^T - I| = {err:.2g}, det = {np.linalg.det(M):.3g})",
        )
    U, _, Vt = np.linalg.svd(M)
    return U @ Vt


def camera_from_opencv(
    name: str, K, dist, R, t, size, *, path, fisheye: bool = False, opencv_pixels: bool = True, scale: float = 1.0
) -> Camera:
    """A meshtrack Camera from OpenCV-style parameters.

    ``K`` 3x3, ``dist`` OpenCV's (k1, k2, p1, p2[, k3[, k4, k5, k6]]) or, with
    ``fisheye``, cv2.fisheye's (k1, k2, k3, k4); ``R`` (3x3) and ``t`` world to camera,
    ``t`` in the file's unit (times ``scale`` gives metres); ``size`` (w, h).
    ``opencv_pixels``: the principal point is in OpenCV's pixel frame (top-left pixel
    centre at 0, 0) and is moved to COLMAP's (0.5, 0.5).
    """
    where = f"camera {name!r}"
    K = _array(K, (3, 3), path, f"{where}: camera matrix")
    dist = _array(dist, None, path, f"{where}: distortion").ravel()
    t = _array(t, (3,), path, f"{where}: translation") * scale
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if not (fx > 0 and fy > 0):
        raise DatasetError(path, f"{where}: focal lengths must be positive, got fx={fx}, fy={fy}")
    if abs(K[0, 1]) > SKEW_TOL * fx or K[1, 0] != 0 or not np.allclose(K[2], [0, 0, 1]):
        raise DatasetError(
            path,
            f"{where}: the camera matrix {K.tolist()} has skew or is not of the "
            "form [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; COLMAP cannot represent it",
        )
    if opencv_pixels:
        cx, cy = cx + 0.5, cy + 0.5
    if fisheye:
        if dist.size != 4:
            raise DatasetError(
                path,
                f"{where}: a fisheye camera takes 4 distortion coefficients (k1..k4 of cv2.fisheye), got {dist.size}",
            )
        model, params = "OPENCV_FISHEYE", [fx, fy, cx, cy, *dist]
    else:
        if dist.size in (12, 14) and not np.any(dist[8:]):
            dist = dist[:8]  # thin-prism / tilt terms present but zero
        if dist.size not in (0, 4, 5, 8):
            raise DatasetError(
                path,
                f"{where}: {dist.size} distortion coefficients; meshtrack reads "
                "OpenCV's 4 (k1 k2 p1 p2), 5 (+ k3) or 8 (+ k4 k5 k6, rational)",
            )
        full = np.zeros(8)
        full[: dist.size] = dist
        if not np.any(full):
            model, params = "PINHOLE", [fx, fy, cx, cy]
        elif not np.any(full[4:]):
            model, params = "OPENCV", [fx, fy, cx, cy, *full[:4]]
        else:  # k3 (or the rational k4..k6): OPENCV has no k3
            model, params = "FULL_OPENCV", [fx, fy, cx, cy, *full]
    w, h = size
    return Camera(name=name, model=model, width=w, height=h, params=params, R=R, t=t)


def _check_name(name, path, seen: set) -> str:
    name = str(name)
    if not name or re.search(r"[\s/\\]", name):
        raise DatasetError(
            path,
            f"camera name {name!r} is empty or holds a space or slash; a camera name must be usable as a folder name",
        )
    if name in seen:
        raise DatasetError(path, f"two cameras are named {name!r}; camera names must be unique")
    seen.add(name)
    return name


def _scale(units, default, path, fmt) -> float:
    if units is None:
        if default is None:
            raise DatasetError(
                path,
                f"{fmt} calibrations carry no unit: say units: m, cm or mm "
                "(Anipose and FreeMoCap use the calibration board's unit, usually mm; "
                "Pose2Sim and Caliscope use m)",
            )
        units = default
    if units not in UNITS:
        raise DatasetError(path, f"units must be one of {', '.join(UNITS)}, got {units!r}")
    return UNITS[units]


def check_rig_size(cameras: dict[str, Camera], path, units: str) -> None:
    """Fail with a hint when the rig's span (metres) is implausible for ``units``.

    The span is the largest distance between two camera centres; RIG_SPAN_M bounds it.
    The hint names the unit that would bring the span nearest a 4 m studio.
    """
    if len(cameras) < 2:
        return
    C = np.array([c.center for c in cameras.values()])
    span = float(np.max(np.linalg.norm(C[:, None] - C[None], axis=-1)))
    lo, hi = RIG_SPAN_M
    if lo <= span <= hi:
        return
    raw = span / UNITS[units]  # the span in the file's own numbers
    best = min(UNITS, key=lambda u: abs(np.log(max(raw * UNITS[u], 1e-12) / 4.0)))
    hint = (
        f"; did you mean units: {best}? (then they are {raw * UNITS[best]:.3g} m apart)"
        if best != units and lo <= raw * UNITS[best] <= hi
        else ""
    )
    raise DatasetError(
        path,
        f"the cameras are {span:.3g} m apart with units: {units}, outside the "
        f"{lo:g}-{hi:g} m a capture rig spans{hint}. If the rig really is that "
        "size, pass check_units=False (--no-unit-check)",
    )


# ------------------------------------------------------------------ TOML family
def _whole_size(raw, path, where) -> tuple[int, int]:
    """A TOML ``size``; Pose2Sim writes 2 x the principal point (not whole) when it converts a
    calibration that has no image size, which only the frames can then tell."""
    a = _array(raw, (2,), path, f"{where}: image size")
    if np.any(a != np.round(a)):
        raise DatasetError(
            path,
            f"{where}: size {a.tolist()} is not whole pixels (Pose2Sim writes twice "
            "the principal point when it does not know the image size); give the "
            "image size of the frames (image_size=(w, h), --image-size WxH)",
        )
    return _size(a, path, where)


def read_toml(path, units=None, image_size=None) -> dict[str, Camera]:
    """Anipose / aniposelib, Pose2Sim, FreeMoCap and Caliscope TOML (module docstring).

    ``image_size`` (w, h) or ``{name: (w, h)}`` stands in for a ``size`` that is missing
    or not whole pixels; a whole ``size`` must equal it.
    """
    import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(path, f"is not valid TOML ({exc})") from exc
    caliscope = (
        isinstance(data.get("cameras"), dict)
        and "matrix" not in data["cameras"]
        and all(isinstance(v, dict) for v in data["cameras"].values())
    )
    if caliscope:  # Caliscope's own camera_array.toml: [cameras.<cam_id>], metres
        scale = _scale(units, "m", path, "Caliscope")
        tables = {
            f"cam_{k}": v for k, v in data["cameras"].items() if not (isinstance(v, dict) and v.get("ignore", False))
        }
        where_of = {f"cam_{k}": f"[cameras.{k}]" for k in data["cameras"]}
    else:
        scale = _scale(units, None, path, "Anipose-style TOML")
        tables = {k: v for k, v in data.items() if isinstance(v, dict) and k not in TOML_SKIP}
        where_of = {k: f"[{k}]" for k in tables}
    if not tables:
        raise DatasetError(
            path,
            "holds no camera table (expected [cam_0], [cam_1], ... with matrix, "
            "distortions, rotation, translation, size)",
        )
    cams, seen = {}, set()
    for key in sorted(tables, key=natural_key):
        d, where = tables[key], where_of[key]
        name = key if caliscope else d.get("name", key)
        name = _check_name(name, path, seen)
        given = image_size.get(name) if isinstance(image_size, dict) else image_size
        raw = d.get("size", d.get("image_size"))  # FreeMoCap's loader accepts either key
        if given is not None:
            size = _size(given, path, f"camera {name!r}: the image size given")
            file_size = None if raw is None else _array(raw, (2,), path, f"{where}: image size")
            if (
                file_size is not None
                and np.all(file_size == np.round(file_size))
                and tuple(file_size.astype(int)) != size
            ):
                raise DatasetError(
                    path,
                    f"{where}: size {file_size.astype(int).tolist()} disagrees with the "
                    f"image size given, {size[0]}x{size[1]}",
                )
        elif raw is None:
            _need(d, "size", path, where)
        else:
            size = _whole_size(raw, path, where)
        for k in ("matrix", "distortions", "rotation", "translation"):
            _need(
                d,
                k,
                path,
                where,
                "; is the camera posed (extrinsics calibrated)? Set ignore = true to leave it out"
                if caliscope and k in ("rotation", "translation")
                else "",
            )
        R = rotation_from(d["rotation"], path, where)
        cams[name] = camera_from_opencv(
            name,
            d["matrix"],
            d["distortions"],
            R,
            d["translation"],
            size,
            path=path,
            fisheye=bool(d.get("fisheye", False)),
            scale=scale,
        )
    return cams


# ------------------------------------------------------------------ EasyMocap
def _read_opencv_yaml(path: Path) -> dict:
    """An OpenCV FileStorage YAML file as a dict of strings (PyYAML's BaseLoader).

    BaseLoader keeps every scalar a string, so camera names stay as written; the
    ``%YAML:1.0`` header OpenCV writes is not YAML 1.1 and is dropped.
    """
    import yaml

    if not path.is_file():
        raise DatasetError(path, "does not exist")
    text = path.read_text(errors="replace")
    text = re.sub(r"^%YAML[: ]1\.0[^\n]*\n", "", text.lstrip("\ufeff"))
    try:
        data = yaml.load(text, Loader=yaml.BaseLoader)
    except yaml.YAMLError as exc:
        raise DatasetError(path, f"is not a readable OpenCV YAML file ({exc})") from exc
    if not isinstance(data, dict):
        raise DatasetError(path, "is not an OpenCV FileStorage mapping")
    return data


def _opencv_matrix(data: dict, key: str, path) -> np.ndarray | None:
    node = data.get(key)
    if node is None:
        return None
    if not isinstance(node, dict) or not {"rows", "cols", "data"} <= set(node):
        raise DatasetError(path, f"{key} is not an !!opencv-matrix (rows, cols, dt, data)")
    rows, cols = int(node["rows"]), int(node["cols"])
    values = node["data"] if isinstance(node["data"], list) else [node["data"]]
    return _array([float(v) for v in values], (rows, cols), path, key)


def read_easymocap(path, units=None, image_size=None, extri=None) -> dict[str, Camera]:
    """EasyMocap intri.yml + extri.yml; ``path`` is either file or their folder.

    ``image_size`` (w, h), or ``{name: (w, h)}``, gives the size of cameras whose
    intri.yml has no ``H_``/``W_`` (take it from the frames).
    """
    path = Path(path)
    intri = path / "intri.yml" if path.is_dir() else path
    extri = Path(extri) if extri else intri.with_name("extri.yml")
    if path.is_file() and path.name == "extri.yml":
        intri = path.with_name("intri.yml")
    scale = _scale(units, "m", intri, "EasyMocap")
    di, de = _read_opencv_yaml(intri), _read_opencv_yaml(extri)
    names = _need(di, "names", intri, "intri.yml")
    if not isinstance(names, list) or not names:
        raise DatasetError(intri, "names must be a list of camera names")
    names = [n for n in names if n != "none"]  # EasyMocap's own reader drops these too
    ext_names = de.get("names")
    if isinstance(ext_names, list) and set(ext_names) - {"none"} != set(names):
        raise DatasetError(extri, f"names {ext_names} differ from intri.yml's {names}")
    seen: set = set()
    names = [_check_name(n, intri, seen) for n in names]
    cams = {}
    for name in names:
        K = _opencv_matrix(di, f"K_{name}", intri)
        if K is None:
            raise DatasetError(intri, f"lacks K_{name} (camera {name!r} is in names)")
        dist = _opencv_matrix(di, f"dist_{name}", intri)
        if dist is None:
            dist = _opencv_matrix(di, f"D_{name}", intri)
        if dist is None:
            raise DatasetError(intri, f"lacks dist_{name} (or D_{name}) for camera {name!r}")
        given = image_size.get(name) if isinstance(image_size, dict) else image_size
        if f"W_{name}" in di and f"H_{name}" in di:
            size = _size([float(di[f"W_{name}"]), float(di[f"H_{name}"])], intri, f"camera {name!r}")
            if given is not None and _size(given, intri, f"camera {name!r}") != size:
                raise DatasetError(
                    intri, f"W_{name}/H_{name} say {size[0]}x{size[1]}, the image size given is {given[0]}x{given[1]}"
                )
        elif given is not None:
            size = _size(given, intri, f"camera {name!r}")
        else:
            raise DatasetError(
                intri, f"has no H_{name}/W_{name}: give the image size (w, h) from the frames for camera {name!r}"
            )
        rvec, Rm = _opencv_matrix(de, f"R_{name}", extri), _opencv_matrix(de, f"Rot_{name}", extri)
        if rvec is None and Rm is None:
            raise DatasetError(extri, f"lacks R_{name} (Rodrigues) or Rot_{name} (matrix) for camera {name!r}")
        R = rotation_from(rvec if rvec is not None else Rm, extri, f"camera {name!r}")
        if rvec is not None and Rm is not None and np.abs(R - Rm).max() > ROTATION_TOL:
            raise DatasetError(extri, f"R_{name} and Rot_{name} disagree by {np.abs(R - Rm).max():.2g}")
        T = _opencv_matrix(de, f"T_{name}", extri)
        if T is None:
            raise DatasetError(extri, f"lacks T_{name} for camera {name!r}")
        cams[name] = camera_from_opencv(name, K, dist, R, T, size, path=intri, scale=scale)
    return cams


# ------------------------------------------------------------------ CMU Panoptic
def _read_json(path: Path):
    if not path.is_file():
        raise DatasetError(path, "does not exist")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(path, f"is not valid JSON ({exc})") from exc


def read_panoptic(path, units=None, types=None) -> dict[str, Camera]:
    """CMU Panoptic calibration JSON (centimetres); ``types`` keeps e.g. ("hd",) only."""
    path = Path(path)
    scale = _scale(units, "cm", path, "Panoptic")
    data = _read_json(path)
    entries = _need(data, "cameras", path, "the file")
    if not isinstance(entries, list):
        raise DatasetError(path, "cameras must be a list")
    cams, seen = {}, set()
    for i, c in enumerate(entries):
        where = f"cameras[{i}]"
        if types is not None and c.get("type") not in types:
            continue
        name = _check_name(_need(c, "name", path, where), path, seen)
        where = f"camera {name!r}"
        for k in ("K", "distCoef", "R", "t", "resolution"):
            _need(c, k, path, where)
        R = nearest_rotation(_array(c["R"], (3, 3), path, f"{where}: R"), path, where)
        cams[name] = camera_from_opencv(
            name, c["K"], c["distCoef"], R, c["t"], _size(c["resolution"], path, where), path=path, scale=scale
        )
    if not cams:
        raise DatasetError(path, "holds no camera" + (f" of type {list(types)}" if types else ""))
    return dict(sorted(cams.items(), key=lambda kv: natural_key(kv[0])))


# ------------------------------------------------------------------ ActorsHQ
ACTORSHQ_COLUMNS = ["name", "w", "h", "rx", "ry", "rz", "tx", "ty", "tz", "fx", "fy", "px", "py"]


def read_actorshq(path, units=None) -> dict[str, Camera]:
    """ActorsHQ calibration.csv (actorshq/dataset/camera_data.py): camera to world."""
    import cv2

    path = Path(path)
    if path.is_dir():
        path = path / "calibration.csv"
    scale = _scale(units, "m", path, "ActorsHQ")
    if not path.is_file():
        raise DatasetError(path, "does not exist")
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f, skipinitialspace=True))
    if not rows:
        raise DatasetError(path, "holds no camera row")
    missing = [k for k in ACTORSHQ_COLUMNS if k not in rows[0]]
    if missing:
        raise DatasetError(
            path, f"lacks the column(s) {', '.join(missing)} (header must be {', '.join(ACTORSHQ_COLUMNS)})"
        )
    cams, seen = {}, set()
    for i, row in enumerate(rows, start=2):
        where = f"line {i}"
        try:
            v = {k: float(row[k]) for k in ACTORSHQ_COLUMNS[1:]}
        except (TypeError, ValueError) as exc:
            raise DatasetError(path, f"{where}: a value is not a number ({exc})") from exc
        name = _check_name(row["name"].strip(), path, seen)
        w, h = _size([v["w"], v["h"]], path, f"camera {name!r}")
        R_c2w = cv2.Rodrigues(np.array([v["rx"], v["ry"], v["rz"]]).reshape(3, 1))[0]
        C = np.array([v["tx"], v["ty"], v["tz"]])
        R = R_c2w.T
        K = [[v["fx"] * w, 0, v["px"] * w], [0, v["fy"] * h, v["py"] * h], [0, 0, 1]]
        cams[name] = camera_from_opencv(name, K, [], R, -R @ C, (w, h), path=path, scale=scale, opencv_pixels=False)
    return cams


# ------------------------------------------------------------------ nerfstudio
NERFSTUDIO_MODELS = {"OPENCV", "OPENCV_FISHEYE", "PINHOLE", "SIMPLE_PINHOLE"}
# OpenGL camera axes (x right, y up, z back) to COLMAP's (x right, y down, z forward)
GL_TO_CV = np.diag([1.0, -1.0, -1.0])


def read_nerfstudio(path, units=None) -> dict[str, Camera]:
    """nerfstudio transforms.json (docs.nerf.studio, "Data conventions"), one frame per camera."""
    path = Path(path)
    if path.is_dir():
        path = path / "transforms.json"
    scale = _scale(units, "m", path, "nerfstudio")
    meta = _read_json(path)
    frames = _need(meta, "frames", path, "the file")
    if not isinstance(frames, list) or not frames:
        raise DatasetError(path, "frames must be a non-empty list")
    cams, seen = {}, set()
    for i, fr in enumerate(frames):
        where = f"frames[{i}]"
        if "camera_name" in fr:
            raw_name = fr["camera_name"]
        else:
            raw_name = Path(str(_need(fr, "file_path", path, where))).stem
        if str(raw_name) in seen:
            raise DatasetError(
                path,
                f"{where}: two frames give camera {raw_name!r}; meshtrack takes one "
                "frame per camera (a transforms.json of a video holds several)",
            )
        name = _check_name(raw_name, path, seen)

        def get(key, default=None, required=True, fr=fr, where=where, name=name):
            if key in fr:
                return fr[key]
            if key in meta:
                return meta[key]
            if required:
                raise DatasetError(
                    path, f"{where} (camera {name!r}) lacks {key!r}, neither per frame nor at the top level"
                )
            return default

        model = get("camera_model", "OPENCV", required=False)
        if model not in NERFSTUDIO_MODELS:
            raise DatasetError(
                path,
                f"camera {name!r}: camera_model {model!r} is not supported "
                f"(meshtrack reads {', '.join(sorted(NERFSTUDIO_MODELS))})",
            )
        fx, fy, cx, cy = (float(get(k)) for k in ("fl_x", "fl_y", "cx", "cy"))
        size = _size([get("w"), get("h")], path, f"camera {name!r}")
        if "distortion_params" in fr or (
            "distortion_params" in meta and not any(k in fr for k in ("k1", "k2", "k3", "k4", "p1", "p2"))
        ):
            dp = _array(get("distortion_params"), (6,), path, f"camera {name!r}: distortion_params")
            k1, k2, k3, k4, p1, p2 = dp
        else:
            k1, k2, k3, k4, p1, p2 = (float(get(k, 0.0, required=False)) for k in ("k1", "k2", "k3", "k4", "p1", "p2"))
        M = _array(_need(fr, "transform_matrix", path, where), None, path, f"{where}: transform_matrix")
        if M.shape not in ((4, 4), (3, 4)):
            raise DatasetError(path, f"{where}: transform_matrix must be 4x4 or 3x4, got {M.shape}")
        R_c2w = nearest_rotation(M[:3, :3], path, f"camera {name!r}") @ GL_TO_CV
        R = R_c2w.T
        t = -R @ M[:3, 3]
        K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
        if model == "OPENCV_FISHEYE":
            if p1 or p2:
                raise DatasetError(path, f"camera {name!r}: a fisheye camera has no p1/p2")
            dist, fisheye = [k1, k2, k3, k4], True
        else:
            if k4:
                raise DatasetError(
                    path, f"camera {name!r}: nerfstudio's k4 (an r^8 radial term) has no COLMAP equivalent"
                )
            dist, fisheye = [k1, k2, p1, p2, k3], False
        cams[name] = camera_from_opencv(
            name, K, dist, R, t, size, path=path, fisheye=fisheye, opencv_pixels=False, scale=scale
        )
    return dict(sorted(cams.items(), key=lambda kv: natural_key(kv[0])))


# ------------------------------------------------------------------ COLMAP
def read_colmap(path, units=None) -> dict[str, Camera]:
    """A COLMAP model folder (every camera in it), through meshtrack.data.dataset.read_calibration."""
    from meshtrack.data.dataset import read_calibration

    path = Path(path)
    scale = _scale(units, "m", path, "COLMAP")
    cams = read_calibration(path)
    if scale != 1.0:
        cams = {
            n: Camera(name=n, model=c.model, width=c.width, height=c.height, params=c.params, R=c.R, t=c.t * scale)
            for n, c in cams.items()
        }
    return cams


# ------------------------------------------------------------------ entry points
READERS = {
    "colmap": read_colmap,
    "toml": read_toml,
    "easymocap": read_easymocap,
    "panoptic": read_panoptic,
    "actorshq": read_actorshq,
    "nerfstudio": read_nerfstudio,
}


def detect_format(path) -> str:
    """The format of a calibration file or folder, from its name and content."""
    path = Path(path)
    if path.is_dir():
        if ((path / "cameras.txt").is_file() and (path / "images.txt").is_file()) or (
            (path / "cameras.bin").is_file() and (path / "images.bin").is_file()
        ):
            return "colmap"
        for fname, fmt in (
            ("intri.yml", "easymocap"),
            ("transforms.json", "nerfstudio"),
            ("calibration.csv", "actorshq"),
        ):
            if (path / fname).is_file():
                return fmt
        raise DatasetError(
            path,
            "is not a calibration folder meshtrack knows (a COLMAP model, "
            "intri.yml/extri.yml, transforms.json or calibration.csv)",
        )
    if not path.is_file():
        raise DatasetError(path, "does not exist")
    suffix = path.suffix.lower()
    if suffix == ".toml":
        return "toml"
    if suffix in (".yml", ".yaml"):
        return "easymocap"
    if suffix == ".csv":
        return "actorshq"
    if suffix == ".json":
        data = _read_json(path)
        if isinstance(data, dict) and isinstance(data.get("frames"), list):
            return "nerfstudio"
        if isinstance(data, dict) and isinstance(data.get("cameras"), list):
            return "panoptic"
    raise DatasetError(path, f"cannot tell the calibration format; give it as one of {', '.join(FORMATS)}")


def import_calibration(
    path, format: str = "auto", units: str | None = None, *, image_size=None, check_units: bool = True
) -> dict[str, Camera]:
    """Read any supported calibration into ``{name: Camera}`` in metres.

    ``format`` is one of FORMATS or "auto" (:func:`detect_format`); ``units`` the
    file's length unit (None: the format's own, where it has one); ``image_size``
    (w, h) or ``{name: (w, h)}`` for formats that may not store it (EasyMocap; a TOML
    without a whole ``size``).
    """
    path = Path(path)
    fmt = detect_format(path) if format == "auto" else format
    if fmt not in READERS:
        raise DatasetError(path, f"unknown calibration format {fmt!r}; meshtrack reads {', '.join(FORMATS)}")
    if units is not None and units not in UNITS:
        raise DatasetError(path, f"units must be one of {', '.join(UNITS)}, got {units!r}")
    kwargs = {"image_size": image_size} if fmt in ("easymocap", "toml") else {}
    cams = READERS[fmt](path, units=units, **kwargs)
    if check_units:
        default = {"panoptic": "cm"}.get(fmt, "m")
        check_rig_size(cams, path, units or default)
    return cams


def write_calibration_folder(cameras: dict[str, Camera], folder, binary: bool = False) -> None:
    """Write ``cameras`` as a dataset's ``calibration/`` COLMAP model, atomically."""
    from meshtrack.data.atomic import atomic_dir
    from meshtrack.data.dataset import write_calibration

    with atomic_dir(folder) as tmp:
        write_calibration(Path(tmp), cameras, binary=binary)


def summary(cameras: dict[str, Camera]) -> str:
    """A few lines describing the imported cameras, for the command line."""
    lines = [f"{len(cameras)} camera(s)"]
    for n, c in cameras.items():
        fx, fy = c.focal
        x, y, z = c.center
        lines.append(
            f"  {n}: {c.model} {c.width}x{c.height} f=({fx:.1f}, {fy:.1f}) px, centre ({x:.3f}, {y:.3f}, {z:.3f}) m"
        )
    if len(cameras) > 1:
        C = np.array([c.center for c in cameras.values()])
        span = np.max(np.linalg.norm(C[:, None] - C[None], axis=-1))
        lines.append(f"rig span (largest distance between two camera centres): {span:.3f} m")
    return "\n".join(lines)


def _parse_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)[x,](\d+)", text.strip())
    if not m:
        raise ValueError(f"image size must be WxH, e.g. 1920x1080, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def main(argv=None) -> int:
    import argparse
    import sys

    from meshtrack.errors import MeshtrackError

    p = argparse.ArgumentParser(
        prog="python -m meshtrack.data.calibration_formats",
        description="Import another tool's calibration as a meshtrack (COLMAP) calibration folder.",
    )
    p.add_argument("format", choices=("auto", *FORMATS))
    p.add_argument("file", type=Path, help="calibration file (or folder)")
    p.add_argument(
        "out_dir",
        type=Path,
        help="folder to write the COLMAP model into (must not exist or be empty), e.g. datasets/<seq>/calibration",
    )
    p.add_argument(
        "--units",
        choices=tuple(UNITS),
        default=None,
        help="unit of the file's translations (default: the format's own)",
    )
    p.add_argument(
        "--image-size",
        type=_parse_size,
        default=None,
        help="WxH of the frames, for files without a (whole) image size (EasyMocap, Pose2Sim conversions)",
    )
    p.add_argument("--binary", action="store_true", help="write the COLMAP model in binary")
    p.add_argument("--no-unit-check", action="store_true", help="skip the rig-size check")
    a = p.parse_args(argv)
    try:
        cams = import_calibration(a.file, a.format, a.units, image_size=a.image_size, check_units=not a.no_unit_check)
        write_calibration_folder(cams, a.out_dir, binary=a.binary)
    except (MeshtrackError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(summary(cams))
    print(f"wrote {a.out_dir}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
