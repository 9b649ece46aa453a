"""The report page's 3D player: the tracked sequence in a browser, from a copied folder, offline.

:func:`write_player` writes ``player/`` into a report folder:

- ``three.js``: the pinned three.js with its OrbitControls as one classic script
  (the set-up builds it, envs/bootstrap.sh ``player_bundle``: Chromium blocks ES
  modules on file:// pages, classic scripts load), its ``LICENSE`` beside it;
- ``data.js``: ``window.MESHTRACK_PLAYER = {...}``, the mesh frames as 16-bit
  positions over the sequence's bounding box, the faces, per-vertex error (8
  bit) where ground truth exists, per-frame E_ov and mean error, and per capture
  camera the three.js camera (:func:`gl_camera_matrix`, :func:`gl_projection`);
  a script, not a file to fetch, because file:// pages cannot fetch();
- ``frames/<camera>/<frame>.jpg``: the input frames (undistorted for cameras with
  lens distortion, so they fit the pinhole view) shown behind the mesh;
- ``player.js``: the page's code (meshtrack/report/assets/player.js).

URL parameters of index.html select a state (the browser test uses them):
``frame`` (index into the sequence), ``camera`` (a capture camera's name),
``color`` (``shaded``, ``error``, ``displacement``), ``bg`` (0: no frame behind
the mesh), ``width`` (canvas width in CSS pixels).
"""

from __future__ import annotations

import base64
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import atomic_path, write_image
from meshtrack.data.cameras import Camera
from meshtrack.errors import MeshtrackError

ASSETS = Path(__file__).parent / "assets"


def bundle_dir() -> Path:
    """Where the set-up puts the three.js bundle: <environment>/share/meshtrack/player."""
    return Path(sys.prefix) / "share" / "meshtrack" / "player"


def find_bundle() -> tuple[Path | None, str]:
    """(folder holding three.player.js, LICENSE, VERSION) or (None, why not)."""
    d = bundle_dir()
    missing = [n for n in ("three.player.js", "LICENSE", "VERSION") if not (d / n).is_file()]
    if missing:
        return None, (
            f"the three.js bundle is not set up ({d} lacks {', '.join(missing)}); "
            "run envs/bootstrap.sh (make setup) with npm available"
        )
    return d, ""


# ------------------------------------------------------------------ cameras
def gl_camera_matrix(camera: Camera) -> np.ndarray:
    """(4, 4) camera-to-world matrix of the three.js camera at ``camera``'s pose.

    three.js cameras look down -Z with +Y up; OpenCV/COLMAP cameras look down +Z with +Y
    down: the camera axes are flipped in y and z, the centre is -R^T t.
    """
    M = np.eye(4)
    M[:3, :3] = camera.R.T @ np.diag([1.0, -1.0, -1.0])
    M[:3, 3] = camera.center
    return M


def gl_projection(camera: Camera, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL projection of ``camera``'s pinhole part (fx, fy, cx, cy, size).

    Maps the three.js camera frame to clip space so that a point projecting to COLMAP
    pixel (u, v) (image corner at 0, pixel centres at +0.5) lands at
    x_ndc = 2u/W - 1, y_ndc = 1 - 2v/H; depth in [near, far] maps to [-1, 1].
    """
    if not 0 < near < far:
        raise MeshtrackError(f"camera {camera.name}: bad clipping range near={near}, far={far}")
    fx, fy = camera.focal
    cx, cy = camera.principal_point
    W, H = camera.width, camera.height
    P = np.zeros((4, 4))
    P[0, 0], P[0, 2] = 2 * fx / W, 1 - 2 * cx / W
    P[1, 1], P[1, 2] = 2 * fy / H, 2 * cy / H - 1
    P[2, 2], P[2, 3] = -(far + near) / (far - near), -2 * far * near / (far - near)
    P[3, 2] = -1.0
    return P


def clip_range(camera: Camera, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """Near and far planes that hold the box [lo, hi] (3,) seen from ``camera``, with margin."""
    corners = np.stack(np.meshgrid(*zip(lo, hi), indexing="ij"), axis=-1).reshape(-1, 3)
    depth = camera.world_to_cam(corners)[:, 2]
    size = float(np.linalg.norm(hi - lo)) or 1.0
    far = max(float(depth.max()), 0.0) + size
    near = max(float(depth.min()) - size, far * 1e-4)
    return near, far


# ------------------------------------------------------------------ data
def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes()).decode("ascii")


def frame_step(n_frames: int, n_vertices: int, max_mb: float, per_vertex_bytes: int) -> int:
    """Every how many frames the player keeps so data.js (base64, 4/3 of the bytes) stays under max_mb."""
    per_frame = n_vertices * per_vertex_bytes * 4 / 3
    fit = max(1, int(max_mb * 1e6 // per_frame))
    return max(1, math.ceil(n_frames / fit))


def _floats(a) -> list:
    return [None if not np.isfinite(x) else round(float(x), 4) for x in np.asarray(a, dtype=np.float64)]


def _check_player_input(vertices: np.ndarray, faces: np.ndarray, gt_vertices) -> None:
    """MeshtrackError unless faces index the vertices and the ground truth (if any) has the motion's shape."""
    V = vertices.shape[1]
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= V:
        raise MeshtrackError(f"player: faces must be (T, 3) indices into {V} vertices")
    if gt_vertices is not None and np.shape(gt_vertices) != vertices.shape:
        raise MeshtrackError(f"player: ground truth {np.shape(gt_vertices)} does not match the motion {vertices.shape}")


def _kept_frames(n_frames: int, n_vertices: int, max_mb: float, has_gt: bool) -> tuple[int, np.ndarray]:
    """The frame step under the data budget and the frames the player keeps (always the last one)."""
    F = n_frames
    step = frame_step(F, n_vertices, max_mb, 6 + (1 if has_gt else 0))
    keep = np.arange(0, F, step)
    if keep[-1] != F - 1 and step > 1:
        keep = np.append(keep, F - 1)
    return step, keep


def _mesh_data(vertices, faces, keep, step, fps, up, columns, gt_vertices) -> tuple[dict, np.ndarray, np.ndarray]:
    """data.js's mesh part: 16-bit positions over the sequence's box (error <= box / 131070 per axis),
    the view's centre and radius, the per-frame columns and, with ground truth, 8-bit per-vertex errors.

    Returns (data, lo, hi): lo and hi (3,) are the box of the kept frames.
    """
    F, V = vertices.shape[:2]
    has_gt = gt_vertices is not None
    v = vertices[keep]
    lo, hi = v.reshape(-1, 3).min(axis=0), v.reshape(-1, 3).max(axis=0)
    scale = np.where(hi > lo, (hi - lo) / 65535.0, 1.0)
    q = np.rint((v - lo) / scale).clip(0, 65535).astype(np.uint16)
    disp = np.linalg.norm(v - v[:1], axis=2)

    def column(key):  # a per-frame CSV column at the kept frames (rows are frames 0..F-1)
        c = columns.get(key)
        return _floats(np.asarray(c)[keep]) if c is not None and len(c) == F else None

    data = {
        "title": "",
        "fps": fps / step,
        "step": int(step),
        "frames": len(keep),
        "frame_index": keep.tolist(),
        "total_frames": int(F),
        "vertices": int(V),
        "faces": int(len(faces)),
        "box_lo": lo.tolist(),
        "box_scale": scale.tolist(),
        "positions": _b64(q),
        "indices": _b64(faces.astype(np.uint32)),
        "up": (np.asarray(up, float) / np.linalg.norm(up)).tolist(),
        "center": ((lo + hi) / 2).tolist(),
        "radius": float(np.linalg.norm(hi - lo) / 2) or 1.0,
        "displacement_max_m": float(disp.max()),
        "eov_pct": column("eov_pct"),
        "error_mean_mm": column("error_mean_mm") if has_gt else None,
        "error": None,
        "error_max_mm": None,
        "cameras": [],
    }
    if has_gt:
        err = np.linalg.norm(v - np.asarray(gt_vertices, dtype=np.float64)[keep], axis=2) * 1000.0
        emax = float(err.max()) or 1.0
        data["error"] = _b64(np.rint(err / emax * 255).astype(np.uint8))
        data["error_max_mm"] = emax
    return data, lo, hi


def _camera_data(name: str, cam: Camera, lo: np.ndarray, hi: np.ndarray) -> dict:
    """data.js's entry of one camera: size, clipping range and its three.js matrices (column-major)."""
    near, far = clip_range(cam, lo, hi)
    return {
        "name": name,
        "width": cam.width,
        "height": cam.height,
        "near": near,
        "far": far,
        # three.js Matrix4.fromArray reads column-major
        "matrix_world": gl_camera_matrix(cam).T.ravel().tolist(),
        "projection": gl_projection(cam, near, far).T.ravel().tolist(),
        "frames": None,
    }


def _write_camera_frames(dest: Path, name: str, cam: Camera, frame, keep: np.ndarray, width: int) -> str:
    """The kept input frames of one camera as JPEGs at most ``width`` wide (undistorted); what they are."""
    import cv2

    w = min(width, cam.width)
    h = max(1, int(round(cam.height * w / cam.width)))
    pin = None if cam.is_undistorted else cam.undistorted()
    for i, t in enumerate(keep):
        img = frame(name, int(t))
        if pin is not None:
            img = cam.undistort_image(img, pin)
        if w != cam.width:
            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        write_image(dest / "frames" / name / f"{i:06d}.jpg", img)
    return (
        f"input frames of camera {name} behind the player's mesh ({w}x{h} JPEG"
        + (", undistorted" if pin is not None else "")
        + ")"
    )


def _copy_scripts(bundle: Path, dest: Path, add) -> str:
    """Copy three.js (with its licence) and the player's code into ``dest``; three.js's version."""
    shutil.copyfile(bundle / "three.player.js", dest / "three.js")
    shutil.copyfile(bundle / "LICENSE", dest / "three.LICENSE")
    three = (bundle / "VERSION").read_text().strip()
    add(dest / "three.js", f"three.js {three} with OrbitControls, one classic script (MIT, three.LICENSE)")
    shutil.copyfile(ASSETS / "player.js", dest / "player.js")
    add(dest / "player.js", "the player's code")
    return three


def write_player(
    out: str | Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    cameras: dict[str, Camera],
    frame,
    fps: float,
    columns: dict[str, np.ndarray],
    up: np.ndarray,
    params: dict,
    gt_vertices: np.ndarray | None = None,
    log=None,
) -> dict:
    """Write ``out``/player/ (module docstring) and return what the page needs to know.

    vertices (F, V, 3) metres; faces (T, 3); frame(cam, t) -> (H, W, 3) uint8; columns:
    the per-frame CSV's columns (``eov_pct``, ``error_mean_mm`` when there); up (3,):
    world up for the orbit view; gt_vertices (F, V, 3) or None: colour by per-vertex
    error; params: the report section (``player_frame_width``, ``player_max_mb``).
    Returns {"available": bool, "reason", "files": [...], "step", "frames", "three"}.
    """
    out = Path(out)
    bundle, reason = find_bundle()
    if bundle is None:
        if log:
            log.warning("report: no 3D player: %s", reason)
        return {"available": False, "reason": reason, "files": []}
    vertices = np.asarray(vertices, dtype=np.float64)
    F, V = vertices.shape[:2]
    faces = np.asarray(faces)
    _check_player_input(vertices, faces, gt_vertices)
    has_gt = gt_vertices is not None
    step, keep = _kept_frames(F, V, float(params.get("player_max_mb", 64)), has_gt)
    dest = out / "player"
    dest.mkdir(parents=True, exist_ok=True)
    files = []

    def add(path: Path, what: str):
        files.append({"path": str(path.relative_to(out)), "what": what})

    data, lo, hi = _mesh_data(vertices, faces, keep, step, fps, up, columns, gt_vertices)
    width = int(params.get("player_frame_width", 640))
    for name, cam in cameras.items():  # cameras and the frames behind the mesh
        c = _camera_data(name, cam, lo, hi)
        if width:
            what = _write_camera_frames(dest, name, cam, frame, keep, width)
            c["frames"] = f"player/frames/{name}/"
            add(dest / "frames" / name, what)
        data["cameras"].append(c)

    with atomic_path(dest / "data.js") as tmp:
        tmp.write_text("window.MESHTRACK_PLAYER = " + json.dumps(data, separators=(",", ":")) + ";\n", encoding="utf-8")
    add(
        dest / "data.js",
        f"the player's mesh frames ({len(keep)} of {F}"
        + (f", every {step}th" if step > 1 else "")
        + ", 16-bit positions, base64 in a script)",
    )
    three = _copy_scripts(bundle, dest, add)
    if log and step > 1:
        log.info("report: the player shows every %dth frame (%d of %d; report.player_max_mb)", step, len(keep), F)
    return {
        "available": True,
        "reason": "",
        "files": files,
        "step": int(step),
        "frames": len(keep),
        "three": three,
        "has_error": has_gt,
    }


def player_html(player: dict) -> str:
    """The page's player section: canvas, controls, scripts (relative paths)."""
    if not player.get("available"):
        import html

        return f"<p>No 3D player in this report: {html.escape(player.get('reason', ''))}.</p>"
    note = (
        f" The player shows every {player['step']}th frame ({player['frames']} frames; report.player_max_mb)."
        if player.get("step", 1) > 1
        else ""
    )
    err_opt = "<option value='error'>per-vertex error</option>" if player.get("has_error") else ""
    return f"""<div id="player"><div id="mt-view"><img id="mt-bg" alt=""><canvas id="mt-canvas"></canvas></div>
<div id="mt-controls"><button id="mt-play" type="button">play</button>
<input id="mt-slider" type="range" min="0" value="0" step="1"> <span id="mt-label"></span></div>
<div id="mt-cams"><button type="button" data-camera="" class="mt-cam">free orbit</button></div>
<div id="mt-options"><label>colour <select id="mt-color"><option value="shaded">shaded</option>{err_opt}
<option value="displacement">displacement from frame 0</option></select></label>
<label><input id="mt-bgbox" type="checkbox" checked> input frame behind the mesh</label>
<label>mesh opacity <input id="mt-opacity" type="range" min="0.1" max="1" step="0.05" value="1"></label>
<span id="mt-legend"></span></div></div>
<p style="font-size:13px;color:#555">Drag to orbit, scroll to zoom, right-drag to pan. A camera button
shows the mesh from that capture camera's calibrated pose and intrinsics over its input frame (the
Fig. 7 overlay, live).{note} three.js {player["three"]} (MIT, <a href="player/three.LICENSE">licence</a>).</p>
<script src="player/three.js"></script><script src="player/data.js"></script><script src="player/player.js"></script>
"""


PLAYER_CSS = """
#player{max-width:960px}#mt-view{position:relative;background:#1c1c20;line-height:0}
#mt-bg{position:absolute;left:0;top:0;width:100%;height:100%;display:none}
#mt-canvas{position:relative;display:block}
#mt-controls,#mt-cams,#mt-options{margin:6px 0;font-size:14px;display:flex;flex-wrap:wrap;align-items:center;
gap:4px 12px}#mt-slider{flex:1;min-width:120px}#mt-label,#mt-legend,#mt-options label{white-space:nowrap}
#mt-cams{gap:4px}
#mt-cams button.on{background:#2a6;color:#fff}#mt-legend span{display:inline-block;width:120px;height:10px;
vertical-align:middle;margin:0 6px}
"""
