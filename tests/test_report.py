"""The report: pictures (shading, outlines, Fig.-7 panels), videos, and the whole folder."""

import json
import re

import cv2
import numpy as np
import pytest
from helpers import ball, ring_cameras

from meshtrack.data.dataset import Dataset, silhouette_reader
from meshtrack.evaluation.evaluate import write_per_frame_csv
from meshtrack.export.formats import check_glb
from meshtrack.imaging.render import MeshScene
from meshtrack.report.page import (
    BACKGROUND_RGB,
    CONTOUR_RGB,
    SILHOUETTE_RGB,
    VideoSink,
    build_report,
    choose_frames,
    draw_overlay,
    fig7_panel,
    mask_outline,
    shade_mesh,
)


@pytest.fixture(scope="module")
def scene():
    cams = ring_cameras(2, 160, 120)
    V, F = ball()
    cam = cams["cam00"]
    return cam, V, F, MeshScene(V, F).render(cam)


def test_shading_covers_exactly_the_rendered_mesh(scene):
    cam, V, F, r = scene
    img = shade_mesh(r, V, F, cam)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert (img[~r.mask] == BACKGROUND_RGB).all()
    lit = img[r.mask].astype(int).sum(axis=1)
    assert (lit > sum(BACKGROUND_RGB) + 20).all()  # every mesh pixel stands out from the background
    # the head light: the centre of the ball (facing the camera) is brighter than its rim
    ys, xs = np.nonzero(r.mask)
    cy, cx = int(ys.mean()), int(xs.mean())
    rim = mask_outline(r.mask, 1)
    assert img[cy, cx].astype(int).sum() > img[rim].astype(int).sum(axis=1).mean() + 30


def test_outline_is_the_inner_border_band():
    yy, xx = np.mgrid[:100, :100]
    disk = (yy - 50) ** 2 + (xx - 50) ** 2 <= 30**2
    for t in (1, 3):
        band = mask_outline(disk, t)
        assert band.any() and not (band & ~disk).any()
        d = np.sqrt((yy[band] - 50) ** 2 + (xx[band] - 50) ** 2)
        assert d.min() >= 30 - t - 1.5 and d.max() <= 30.5
    assert not mask_outline(np.zeros((5, 5), bool), 2).any()


def test_overlay_draws_both_outlines_and_keeps_the_rest(scene):
    cam, V, F, r = scene
    frame = np.full((120, 160, 3), 90, dtype=np.uint8)
    video = np.roll(r.mask, 6, axis=1)  # the subject 6 px to the right of the mesh
    out = draw_overlay(frame, r.mask, video, thickness=1)
    mesh_line, sil_line = mask_outline(r.mask, 1), mask_outline(video, 1)
    assert (out[mesh_line] == CONTOUR_RGB).all()
    assert (out[sil_line & ~mesh_line] == SILHOUETTE_RGB).all()
    far = ~(r.mask | video)
    assert (out[far] == 90).all()


def test_fig7_panel_is_three_frames_wide(scene):
    cam, V, F, r = scene
    frame = np.zeros((120, 160, 3), np.uint8)
    p = fig7_panel(frame, shade_mesh(r, V, F, cam), draw_overlay(frame, r.mask))
    assert p.shape == (120, 480, 3)


def test_choose_frames():
    assert choose_frames(10, [], 4) == [0, 3, 6, 9]
    assert choose_frames(10, [2, -1, 2], 4) == [2, 9]
    assert choose_frames(2, [], 5) == [0, 1]
    with pytest.raises(Exception, match="outside"):
        choose_frames(5, [7], 1)


def test_video_sink_writes_every_frame_and_pads_odd_sizes(tmp_path):
    sink = VideoSink(tmp_path / "v.mp4", 25, 81, 61)
    assert sink.path is not None, sink.reason
    for i in range(7):
        sink.write(np.full((61, 81, 3), 30 * i, np.uint8))
    path = sink.close()
    cap = cv2.VideoCapture(str(path))
    n, shape = 0, None
    while True:
        ok, f = cap.read()
        if not ok:
            break
        n, shape = n + 1, f.shape
    assert n == 7 and shape == (62, 82, 3)


def _links(html):
    return re.findall(r"(?:href|src)=['\"]([^'\"#]+)['\"]", html)


def test_build_report_writes_a_complete_folder(tmp_path):
    from helpers import make_ball_dataset

    root = tmp_path / "ball"
    make_ball_dataset(root, n_cams=3, frames=4, width=96, height=72)
    ds = Dataset(root)
    gt = np.asarray(ds.gt_vertices)
    verts = gt + np.float32(0.002)
    F = len(verts)
    cols = {
        "frame": np.arange(F, dtype=float),
        "error_mean_mm": np.full(F, 3.46),
        "error_max_mm": np.full(F, 3.46),
        "volume_change_pct": np.zeros(F),
        "mqlt": np.full(F, 0.04),
        "eov_pct": np.full(F, 1.5),
        "truth_eov_pct": np.full(F, 0.75),
    }
    write_per_frame_csv(tmp_path / "pf.csv", cols)
    metrics = {
        "sequence": "ball",
        "method": "brox",
        "variant": "step_b",
        "has_ground_truth": True,
        "error": {"mean_mm": 3.46, "max_mm": 3.46, "peak_mean_mm": 3.46},
        "volume": {"volchg_pct": 0.0},
        "mqlt": {"mean": 0.04, "frame0": 0.04},
        "eov": {"mean_pct": 1.5, "max_pct": 1.5, "truth_max_pct": 0.75},
        "time": {},
    }
    out = tmp_path / "report"
    params = {
        "frames": [1, -1],
        "cameras": ["cam00", "cam02"],
        "video": True,
        "preview_width": 48,
        "glb_normals": True,
        "video_scale": 1.0,
    }
    man = build_report(
        out,
        title="ball: brox / step_b",
        vertices=verts,
        faces=ds.scan[1],
        cameras=ds.cameras,
        frame=ds.frame,
        fps=25,
        metrics=metrics,
        per_frame_csv=tmp_path / "pf.csv",
        params=params,
        silhouette=silhouette_reader(root / "ground_truth" / "silhouettes", ds.cameras),
    )
    # panels: chosen frames x chosen cameras, each three input frames wide
    assert sorted(p["path"] for p in man["panels"]) == [
        f"panels/{t:06d}_{c}.png" for t in (1, 3) for c in ("cam00", "cam02")
    ]
    for p in man["panels"]:
        img = cv2.imread(str(out / p["path"]))
        assert img.shape == (72, 3 * 96, 3)
        left = cv2.cvtColor(img[:, :96], cv2.COLOR_BGR2RGB)
        np.testing.assert_array_equal(left, ds.frame(p["camera"], p["frame"]))
    # one video per camera with every frame; previews
    assert [v["camera"] for v in man["videos"]] == ["cam00", "cam01", "cam02"]
    for v in man["videos"]:
        cap = cv2.VideoCapture(str(out / v["video"]))
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == F
        assert (out / v["preview"]).is_file()
    # exports
    assert check_glb(out / "tracked.glb")["targets"] == F - 1
    z = np.load(out / "tracked.npz")
    np.testing.assert_allclose(z["vertices"], verts)
    assert sorted(p.name for p in (out / "meshes").iterdir()) == [f"{t:06d}.ply" for t in range(F)]
    assert json.loads((out / "metrics.json").read_text())["error"]["mean_mm"] == 3.46
    # the page: every relative link resolves inside the folder, nothing is fetched from the net
    html = (out / "index.html").read_text()
    links = _links(html)
    assert links and not [u for u in links if "://" in u or u.startswith("/")]
    for u in links:
        assert (out / u).exists(), u
    assert "3.46 mm" in html and "Frame 3, camera cam02" in html
    # the true mesh's E_ov, right after the motion's worst frame
    worst, truth = html.index("E_ov worst frame"), html.index("E_ov of the true mesh, worst frame")
    assert worst < truth and "0.75 %" in html[truth : truth + 200]
    listed = {f["path"] for f in json.loads((out / "manifest.json").read_text())["files"]}
    assert {"tracked.glb", "tracked.npz", "index.html", "plots/per_frame.png", "video/cam01.mp4"} <= listed
    for f in listed:
        assert (out / f).exists()
