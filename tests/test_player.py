"""The report's 3D player: its camera maths and data in Python, the page in headless Chromium.

The browser tests open index.html of a tiny generated report from file:// (no server, no
network) with Debian's chromium driven over the DevTools protocol (tests/browser.py) and
leave their screenshots in the test's temporary folder.
"""

import base64
import json
import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from browser import Browser, chromium_binary
from helpers import make_ball_dataset, ring_cameras

from meshtrack.data.cameras import Camera
from meshtrack.data.dataset import Dataset
from meshtrack.evaluation.evaluate import write_per_frame_csv
from meshtrack.imaging.render import MeshScene
from meshtrack.report.page import build_report
from meshtrack.report.player import clip_range, find_bundle, frame_step, gl_camera_matrix, gl_projection

CLEAR_RGB = np.array([0x1C, 0x1C, 0x20])  # the player's background (assets/player.js CLEAR)


# ------------------------------------------------------------------ camera maths
@pytest.mark.parametrize("params", [[180.0, 180.0, 80.0, 60.0], [210.0, 150.0, 71.3, 66.8]])
def test_gl_camera_projects_like_the_calibrated_camera(params):
    base = ring_cameras(3, 160, 120)["cam01"]
    cam = Camera("c", "PINHOLE", 160, 120, params, base.R, base.t)
    rng = np.random.default_rng(0)
    X = rng.uniform(-0.6, 0.6, (200, 3))
    near, far = clip_range(cam, X.min(0), X.max(0))
    M, P = gl_camera_matrix(cam), gl_projection(cam, near, far)
    clip = np.c_[X, np.ones(len(X))] @ np.linalg.inv(M).T @ P.T
    ndc = clip[:, :3] / clip[:, 3:]
    uv = np.stack([(ndc[:, 0] + 1) / 2 * cam.width, (1 - ndc[:, 1]) / 2 * cam.height], axis=1)
    ref, depth = cam.project(X)
    assert np.abs(uv - ref).max() < 1e-9  # measured 2.8e-14 px
    assert (depth > near).all() and (depth < far).all() and (np.abs(ndc[:, 2]) < 1).all()


def test_frame_step_keeps_data_under_the_budget():
    assert frame_step(24, 1000, 64, 6) == 1
    s = frame_step(500, 20000, 64, 6)  # 500 x 20000 x 6 B x 4/3 = 80 MB
    assert s == 2 and 500 / s * 20000 * 6 * 4 / 3 <= 64e6


def test_without_the_bundle_the_page_says_why(tmp_path, monkeypatch):
    import meshtrack.report.player as player

    monkeypatch.setattr(player, "bundle_dir", lambda: tmp_path / "nothing")
    cams = ring_cameras(2, 32, 24)
    V = np.zeros((2, 3, 3))
    res = player.write_player(tmp_path / "r", V, np.array([[0, 1, 2]]), cams, None, 25, {}, np.array([0, 0, 1.0]), {})
    assert not res["available"] and "envs/bootstrap.sh" in res["reason"] and not (tmp_path / "r").exists()
    assert "No 3D player in this report" in player.player_html(res) and "<script" not in player.player_html(res)


# ------------------------------------------------------------------ a tiny report
@pytest.fixture(scope="module")
def report(tmp_path_factory):
    bundle, why = find_bundle()
    if bundle is None:
        pytest.skip(why)
    tmp = tmp_path_factory.mktemp("player")
    root = tmp / "ball"
    make_ball_dataset(root, n_cams=3, frames=4, width=160, height=120, step=(0.08, 0.0, 0.0))
    ds = Dataset(root)
    gt = np.asarray(ds.gt_vertices, dtype=np.float64)
    rng = np.random.default_rng(1)
    verts = gt + rng.normal(0, 0.002, gt.shape)  # 2 mm of noise: error colours, no visible change
    F = len(verts)
    cols = {
        "frame": np.arange(F, dtype=float),
        "error_mean_mm": np.array([3.1, 3.2, 3.3, 3.4]),
        "error_max_mm": np.full(F, 8.0),
        "volume_change_pct": np.zeros(F),
        "mqlt": np.full(F, 0.04),
        "eov_pct": np.array([1.25, 1.5, 1.75, 2.0]),
    }
    write_per_frame_csv(tmp / "pf.csv", cols)
    metrics = {
        "sequence": "ball",
        "method": "dis",
        "variant": "step_b",
        "has_ground_truth": True,
        "error": {"mean_mm": 3.25},
        "volume": {},
        "mqlt": {},
        "eov": {"mean_pct": 1.6},
        "time": {},
    }
    out = tmp / "report"
    params = {
        "frames": [0],
        "cameras": ["cam00"],
        "video": False,
        "preview_width": 0,
        "glb_normals": False,
        "player": True,
        "player_frame_width": 160,
        "player_max_mb": 64,
    }
    man = build_report(
        out,
        title="ball: dis / step_b",
        vertices=verts.astype(np.float32),
        faces=ds.scan[1],
        cameras=ds.cameras,
        frame=ds.frame,
        fps=25,
        metrics=metrics,
        per_frame_csv=tmp / "pf.csv",
        params=params,
        export_params={"formats": ["npz"]},
        gt_vertices=gt,
    )
    return {"out": out, "manifest": man, "ds": ds, "verts": verts, "gt": gt, "root": root, "tmp": tmp}


def test_report_writes_the_player_and_its_data_decodes(report):
    out, man = report["out"], report["manifest"]
    assert man["player"]["available"] and man["player"]["three"] == "0.187.0"
    html = (out / "index.html").read_text()
    for src in ("player/three.js", "player/data.js", "player/player.js"):
        assert f'src="{src}"' in html and (out / src).is_file()
    text = (out / "player" / "data.js").read_text()
    d = json.loads(re.fullmatch(r"window\.MESHTRACK_PLAYER = (.*);\n", text, re.S).group(1))
    V = d["vertices"]
    q = np.frombuffer(base64.b64decode(d["positions"]), "<u2").reshape(d["frames"], V, 3)
    back = np.asarray(d["box_lo"]) + q * np.asarray(d["box_scale"])
    box = np.ptp(report["verts"].reshape(-1, 3), axis=0)
    # float32 input, then 16 bit over the box: within box/131070 per axis plus float32 rounding
    worst = np.abs(back - report["verts"]).max(axis=(0, 1))
    print("decoded positions: worst error per axis", worst, "box", box)
    assert (worst <= box / 131070 + 1e-7).all()  # measured 9.4e-6 m of a 1.24 m box
    faces = np.frombuffer(base64.b64decode(d["indices"]), "<u4").reshape(-1, 3)
    np.testing.assert_array_equal(faces, report["ds"].scan[1])
    err = np.frombuffer(base64.b64decode(d["error"]), np.uint8).reshape(d["frames"], V)
    ref = np.linalg.norm(report["verts"] - report["gt"], axis=2) * 1000
    assert np.abs(err / 255 * d["error_max_mm"] - ref).max() <= d["error_max_mm"] / 255  # quantisation
    assert d["eov_pct"] == [1.25, 1.5, 1.75, 2.0] and d["error_mean_mm"] == [3.1, 3.2, 3.3, 3.4]
    assert sorted(p.name for p in (out / "player" / "frames" / "cam02").iterdir()) == [f"{i:06d}.jpg" for i in range(4)]


# ------------------------------------------------------------------ in the browser
@pytest.fixture(scope="module")
def browser(report):
    if chromium_binary() is None:
        pytest.skip(
            "Debian's chromium is not installed (make test installs it when run as root: "
            "MESHTRACK_EXTRA_PKGS in the Makefile)"
        )
    b = Browser(report["tmp"] / "chromium-profile", width=1000, height=900)
    yield b
    b.close()


READY = "window.meshtrackPlayer && window.meshtrackPlayer.ready"


def _open(browser, report, query: str):
    browser.errors.clear()
    url = (report["out"] / "index.html").resolve().as_uri() + query
    browser.open(url, READY)
    return url


def _mesh_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of a screenshot that are not the player's flat background."""
    return np.abs(img.astype(int) - CLEAR_RGB).sum(axis=2) > 30


def _iou(a, b):
    return (a & b).sum() / max(1, (a | b).sum())


def _shots(report) -> Path:
    d = report["tmp"] / "screenshots"
    d.mkdir(exist_ok=True)
    return d


@pytest.mark.slow
def test_page_opens_from_file_without_errors_and_draws(browser, report):
    _open(browser, report, "")
    assert browser.errors == []
    img = browser.screenshot("#mt-canvas", _shots(report) / "free_orbit.png")
    assert img.shape == (
        int(round(browser.evaluate("document.getElementById('mt-canvas').clientHeight"))),
        int(round(browser.evaluate("document.getElementById('mt-canvas').clientWidth"))),
        3,
    )
    mask = _mesh_mask(img)
    print(f"free orbit: mesh covers {mask.mean():.3f} of the canvas, std {img[mask].std():.1f}")
    assert 0.02 < mask.mean() < 0.6  # the ball drawn, not blank, not everything (measured 0.062)
    assert img[mask].std() > 10  # shaded, not one flat colour (measured 22.4)
    label = browser.evaluate("document.getElementById('mt-label').textContent")
    assert label == "frame 0 / 3 \u00b7 E_ov 1.25 % \u00b7 mean vertex error 3.10 mm"
    assert browser.evaluate("document.querySelectorAll('button.mt-cam').length") == 4  # free + 3 cameras
    # the slider moves the frame and the label follows
    browser.evaluate(
        "(() => { const s = document.getElementById('mt-slider'); s.value = '2';"
        " s.dispatchEvent(new Event('input')); })()"
    )
    browser.wait_for("document.getElementById('mt-label').textContent.startsWith('frame 2 / 3')")
    assert "E_ov 1.75 %" in browser.evaluate("document.getElementById('mt-label').textContent")
    assert browser.errors == []
    # a copy of the folder elsewhere plays the same (everything is relative, nothing fetched)
    copy = report["tmp"] / "copied" / "report"
    shutil.copytree(report["out"], copy)
    browser.errors.clear()
    browser.open((copy / "index.html").resolve().as_uri() + "?frame=1", READY)
    assert browser.evaluate("document.getElementById('mt-label').textContent").startswith("frame 1 / 3")
    again = browser.screenshot("#mt-canvas", _shots(report) / "free_orbit_copied_frame1.png")
    assert _mesh_mask(again).mean() > 0.02 and browser.errors == []
    shutil.rmtree(copy.parent)


@pytest.mark.slow
def test_frames_differ_where_the_mesh_moved_and_nowhere_else(browser, report):
    ds, verts = report["ds"], report["verts"]
    cam = ds.cameras["cam01"]  # the ball moves across this camera's view
    shots = {}
    for t in (0, 3):
        _open(browser, report, f"?frame={t}&camera=cam01&bg=0&width={cam.width}")
        shots[t] = browser.screenshot("#mt-canvas", _shots(report) / f"cam01_frame{t}.png")
        assert shots[t].shape == (cam.height, cam.width, 3)
    assert browser.errors == []
    changed = np.abs(shots[0].astype(int) - shots[3].astype(int)).sum(axis=2) > 30
    m0, m3 = (MeshScene(verts[t], ds.scan[1]).render(cam).mask for t in (0, 3))
    k = np.ones((5, 5), np.uint8)
    near_mesh = cv2.dilate((m0 | m3).astype(np.uint8), k) > 0
    moved = cv2.erode((m0 ^ m3).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    print(
        f"frames 0/3: xor {moved.sum()} px, changed there {changed[moved].mean():.4f}, changed away from "
        f"the mesh {changed[~near_mesh].mean():.5f} ({changed[~near_mesh].sum()} px), changed in all "
        f"{changed.sum()} px"
    )
    assert moved.sum() > 200  # the ball moved by ~14 px (measured 998 px of xor)
    assert changed[moved].mean() > 0.97  # where it moved, the picture changed (measured 1.0)
    assert changed[~near_mesh].mean() < 0.001  # away from it, nothing did (measured 0.0)


@pytest.mark.slow
def test_camera_button_view_lines_up_with_the_silhouette(browser, report):
    ds = report["ds"]
    cam = ds.cameras["cam02"]
    _open(browser, report, f"?frame=2&bg=0&width={cam.width}")
    browser.evaluate("document.querySelector('button.mt-cam[data-camera=cam02]').click()")
    browser.wait_for(
        "window.meshtrackPlayer.state.camera === 2 && document.getElementById('mt-canvas').clientHeight === 120"
    )
    browser.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))", await_promise=True)
    img = browser.screenshot("#mt-canvas", _shots(report) / "cam02_button_frame2.png")
    assert img.shape == (cam.height, cam.width, 3)
    sil = cv2.imread(str(report["root"] / "ground_truth" / "silhouettes" / "cam02" / "000002.png"), 0) > 127
    own = MeshScene(report["verts"][2], ds.scan[1]).render(cam).mask
    iou, iou_own = _iou(_mesh_mask(img), sil), _iou(_mesh_mask(img), own)
    print(f"IoU player vs silhouette {iou:.4f}, vs meshtrack's renderer {iou_own:.4f}")
    assert iou > 0.95  # measured 0.981
    assert iou_own > 0.95  # measured 0.980
    assert browser.errors == []


@pytest.mark.slow
def test_frame_behind_the_mesh_and_colour_by_error(browser, report):
    ds = report["ds"]
    cam = ds.cameras["cam01"]
    _open(browser, report, f"?frame=1&camera=cam01&width={cam.width}")
    overlay = browser.screenshot("#mt-canvas", _shots(report) / "cam01_frame1_overlay.png")
    mask = MeshScene(report["verts"][1], ds.scan[1]).render(cam).mask
    off = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) == 0
    frame = ds.frame("cam01", 1)
    # outside the mesh the input frame shows through (JPEG: small differences; measured 2.7)
    through = np.abs(overlay[off].astype(int) - frame[off].astype(int)).mean()
    print(f"frame behind the mesh: mean |screenshot - input frame| off the mesh {through:.2f}")
    assert through < 6
    _open(browser, report, f"?frame=1&camera=cam01&bg=0&color=error&width={cam.width}")
    coloured = browser.screenshot("#mt-canvas", _shots(report) / "cam01_frame1_error.png")
    assert re.fullmatch(r"0 mm[\d.]+ mm", browser.evaluate("document.getElementById('mt-legend').textContent"))
    _open(browser, report, f"?frame=1&camera=cam01&bg=0&width={cam.width}")
    shaded = browser.screenshot("#mt-canvas", _shots(report) / "cam01_frame1_shaded.png")
    inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    # shaded is grey-blue (channels close); the error ramp (viridis) is colourful (measured 9.3 and 58.3)
    chroma = lambda im: (im[inner].max(axis=1).astype(int) - im[inner].min(axis=1)).mean()  # noqa: E731
    print(f"chroma shaded {chroma(shaded):.1f}, by error {chroma(coloured):.1f}")
    assert chroma(shaded) < 30 < chroma(coloured)
    assert browser.errors == []


@pytest.mark.slow
def test_distorted_camera_view_lines_up_with_the_undistorted_silhouette(browser, tmp_path):
    """A camera with lens distortion: the player shows its pinhole part over the undistorted frame."""
    root = tmp_path / "ball"
    make_ball_dataset(
        root, n_cams=2, frames=2, width=160, height=120, model="OPENCV", distortion=(-0.25, 0.08, 0.002, -0.001)
    )
    ds = Dataset(root)
    gt = np.asarray(ds.gt_vertices, dtype=np.float64)
    write_per_frame_csv(tmp_path / "pf.csv", {"frame": np.arange(2.0), "eov_pct": np.ones(2)})
    out = tmp_path / "report"
    build_report(
        out,
        title="distorted",
        vertices=gt.astype(np.float32),
        faces=ds.scan[1],
        cameras=ds.cameras,
        frame=ds.frame,
        fps=25,
        metrics={"has_ground_truth": False},
        per_frame_csv=tmp_path / "pf.csv",
        params={"frames": [0], "cameras": ["cam00"], "video": False, "player_frame_width": 160},
        export_params={"formats": ["npz"]},
    )
    cam = ds.cameras["cam01"]
    browser.errors.clear()
    browser.open((out / "index.html").resolve().as_uri() + f"?frame=1&camera=cam01&bg=0&width={cam.width}", READY)
    img = browser.screenshot("#mt-canvas", tmp_path / "distorted_cam01.png")
    sil = cv2.imread(str(root / "ground_truth" / "silhouettes" / "cam01" / "000001.png"), 0)
    undist = cam.undistort_image(sil, cam.undistorted()) > 127
    iou, iou_raw = _iou(_mesh_mask(img), undist), _iou(_mesh_mask(img), sil > 127)
    print(f"distorted camera: IoU vs undistorted silhouette {iou:.4f}, vs the distorted one {iou_raw:.4f}")
    # measured 0.968 (and 0.968 against the distorted mask: the ball sits at the image centre, where
    # this distortion moves its outline by under a pixel; this checks the undistorted path runs and fits)
    assert iou > 0.95
    assert browser.errors == []
