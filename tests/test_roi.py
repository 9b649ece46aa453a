"""The region of interest of the tracker's flows (track.roi) and of the flow stage: crop_box,
the windowed texture rendering, and the flows and tracks with the ROI against the whole image."""

import time

import numpy as np
import pytest

from meshtrack.imaging.sampling import crop_box
from meshtrack.tracking.loop import DatasetFrames, FlowProvider, OracleFlow, StepA, Tracker, TrackParams


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    """The test ball, 4 cameras of 320x240 (the ball covers a small part of every image)."""
    from helpers import make_ball_dataset

    from meshtrack.data.dataset import Dataset

    root = tmp_path_factory.mktemp("roi") / "ball"
    make_ball_dataset(root, n_cams=4, frames=4, width=320, height=240)
    ds = Dataset(root)
    V, F = ds.scan
    return ds, [ds.cameras[c] for c in ds.camera_names], V, F, np.asarray(ds.gt_vertices, dtype=np.float64)


@pytest.mark.parametrize("seed", range(6))
def test_crop_box_holds_the_mask_and_its_margin(seed):
    """Exact invariant: every pixel within ``margin`` (Chebyshev) of a mask pixel that lies in
    the image is inside the box, and the box is the tightest such (its sides touch the margin
    or the image border)."""
    rng = np.random.default_rng(seed)
    H, W = 50, 70
    mask = np.zeros((H, W), bool)
    for _ in range(3):  # blobs, some at the border
        y, x = rng.integers(0, H), rng.integers(0, W)
        mask[max(y - 3, 0) : y + 3, max(x - 4, 0) : x + 4] = True
    margin = int(rng.integers(0, 12))
    y0, y1, x0, x1 = crop_box(mask, margin)
    grown = np.zeros((H + 2 * margin, W + 2 * margin), bool)
    for dy in range(2 * margin + 1):
        for dx in range(2 * margin + 1):
            grown[dy : dy + H, dx : dx + W] |= mask
    grown = grown[margin : margin + H, margin : margin + W]
    inside = np.zeros_like(mask)
    inside[y0:y1, x0:x1] = True
    assert not (grown & ~inside).any()
    rows, cols = np.flatnonzero(grown.any(axis=1)), np.flatnonzero(grown.any(axis=0))
    assert (y0, y1, x0, x1) == (rows[0], rows[-1] + 1, cols[0], cols[-1] + 1)


def test_crop_box_edge_cases():
    assert crop_box(np.zeros((5, 6), bool), 3) is None
    full = np.zeros((5, 6), bool)
    full[0, 0] = full[4, 5] = True
    assert crop_box(full, 2) == (0, 5, 0, 6)
    one = np.zeros((20, 30), bool)
    one[10, 15] = True
    assert crop_box(one, 0) == (10, 11, 15, 16)
    assert crop_box(one, 100) == (0, 20, 0, 30)


def test_windowed_texture_is_the_window_of_the_full_rendering(ball):
    from meshtrack.imaging.render import MeshScene
    from meshtrack.tracking.projective_texture import ProjectiveTexture

    ds, cams, V, F, gt = ball
    renders = MeshScene(gt[0], F).render_all(cams)
    tex = ProjectiveTexture(gt[0], F, cams, [ds.frame(c, 0) for c in ds.camera_names], renders=renders)
    r1 = MeshScene(gt[1], F).render_all(cams)
    for k in range(len(cams)):
        box = crop_box(r1[k].mask, 5)
        y0, y1, x0, x1 = box
        plate = ds.background(ds.camera_names[k])
        full = tex.render(k, r1[k], background=plate, return_weights=True)
        win = tex.render(k, r1[k], background=plate, return_weights=True, box=box)
        for name in ("image", "mask", "textured", "weight"):
            np.testing.assert_array_equal(getattr(win, name), getattr(full, name)[y0:y1, x0:x1])


def _pair_inputs(tracker, t, X):
    from meshtrack.tracking.projective_texture import ProjectiveTexture

    images_t, images_n, sil_n, plates, _, _, _ = tracker._pair_frames(t, time.perf_counter())
    renders = tracker.render(X)
    tex = ProjectiveTexture(X, tracker.faces, tracker.cameras, images_t, renders=renders)
    return tex, renders, images_n, sil_n, plates


def _flows(ds, cams, V, F, X, roi, sil_edit=None, flow=None, **kw):
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    tracker = Tracker(cams, F, frames, flow or FlowProvider("dis"), TrackParams(roi=roi), rest_vertices=V)
    tex, renders, images_n, sil_n, plates = _pair_inputs(tracker, 0, X)
    if sil_edit is not None:
        sil_n = [sil_edit(s.copy()) for s in sil_n]
    from meshtrack.tracking.loop import IterationState

    state = IterationState(t=0, iteration=1, vertices=X, renders=renders)
    boxes = [tracker._roi(r, s) for r, s in zip(renders, sil_n)]
    return tracker._flows(tex, renders, images_n, sil_n, plates, 0, state, **kw), boxes


def test_roi_flows_are_the_full_image_flows(ball):
    """The ROI holds the flow mask grown by the flow's own context margin, so DIS sees the
    same pixels: the flows agree bit for bit (measured: max difference 0), in every camera,
    while every ROI is smaller than the image."""
    ds, cams, V, F, gt = ball
    full, _ = _flows(ds, cams, V, F, gt[0], roi=False)
    crop, boxes = _flows(ds, cams, V, F, gt[0], roi=True)
    for k, cam in enumerate(cams):
        y0, y1, x0, x1 = boxes[k]
        assert (y1 - y0) * (x1 - x0) < cam.width * cam.height
        assert np.isfinite(crop[k]).any()
        np.testing.assert_array_equal(crop[k], full[k])
    # the reference pass's NaNs (textured_only) too
    full, _ = _flows(ds, cams, V, F, gt[0], roi=False, textured_only=True)
    crop, _ = _flows(ds, cams, V, F, gt[0], roi=True, textured_only=True)
    for a, b in zip(crop, full):
        np.testing.assert_array_equal(a, b)


def test_roi_oracle_flow_is_the_full_image_one(ball):
    ds, cams, V, F, gt = ball
    oracle = OracleFlow(gt, F, cams)
    full, _ = _flows(ds, cams, V, F, gt[0], roi=False, flow=oracle)
    crop, _ = _flows(ds, cams, V, F, gt[0], roi=True, flow=oracle)
    for a, b in zip(crop, full):
        np.testing.assert_array_equal(a, b)


def test_roi_at_the_image_border_and_empty(ball):
    """A silhouette touching the image corner (the ROI clipped there), and a camera where
    neither the model nor the silhouette is (no ROI: NaN flow, as the whole-image path)."""
    ds, cams, V, F, gt = ball

    def corner(s):
        s[:30, :40] = True
        return s

    full, _ = _flows(ds, cams, V, F, gt[0], roi=False, sil_edit=corner)
    crop, boxes = _flows(ds, cams, V, F, gt[0], roi=True, sil_edit=corner)
    assert all(b[0] == 0 and b[2] == 0 for b in boxes)
    for a, b in zip(crop, full):
        np.testing.assert_array_equal(a, b)
    far = gt[0] + np.array([0.0, 0.0, 50.0])  # the ball far above every camera's view
    empty = lambda s: np.zeros_like(s)  # noqa: E731
    full, _ = _flows(ds, cams, V, F, far, roi=False, sil_edit=empty)
    crop, boxes = _flows(ds, cams, V, F, far, roi=True, sil_edit=empty)
    assert boxes == [None] * len(cams)
    for a, b in zip(crop, full):
        assert a.shape == b.shape and np.isnan(a).all() and np.isnan(b).all()


def test_roi_tracks_as_the_whole_image(ball):
    """Step A with DIS over 3 pairs, ROI on and off: the same vertices (measured: 0 mm)."""
    ds, cams, V, F, gt = ball
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    out = {}
    for roi in (False, True):
        p = TrackParams(roi=roi, filter_sigma=0.05, cached_flow_first_iteration=False)
        out[roi] = Tracker(cams, F, frames, FlowProvider("dis"), p, rest_vertices=V).run(gt[0], StepA(), 4).vertices
    d = np.linalg.norm(out[True] - out[False], axis=2) * 1000
    assert d.max() < 1e-6, d.max()


def test_flow_stage_roi(ball, tmp_path):
    """The flow stage inside the grown union of the silhouettes of t and t+1: NaN exactly
    outside it, and inside the silhouette of t close to the whole-image flow: DIS sees less
    context (measured with the default 24 px: mean difference 0.04-0.06 px per pair, max
    0.17 px; the mean end-point error against the true flow, 0.12-0.16 px per camera, moves
    by less than 0.01 px)."""
    import cv2

    from meshtrack.data.atomic import write_mask
    from meshtrack.data.flow_exr import read_flow
    from meshtrack.workflow.stages import run_flow

    ds, cams, V, F, gt = ball
    cam = ds.camera_names[0]
    sil = tmp_path / "silhouettes"
    for t in range(ds.num_frames):
        write_mask(sil / cam / f"{t:06d}.png", ds.gt_silhouette(cam, t))
    paths = {roi: [tmp_path / f"roi{roi}" / f"{t:06d}.exr" for t in range(ds.num_frames - 1)] for roi in (0, 24)}
    for roi, out in paths.items():
        run_flow(ds.root, cam, "dis", {}, out, silhouettes_dir=sil, roi_dilation_px=roi)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (49, 49))
    for t in range(ds.num_frames - 1):
        full, crop = read_flow(paths[0][t]), read_flow(paths[24][t])
        s0 = ds.gt_silhouette(cam, t)
        grown = cv2.dilate((s0 | ds.gt_silhouette(cam, t + 1)).astype(np.uint8), k) > 0
        assert np.isfinite(full).all()
        np.testing.assert_array_equal(np.isfinite(crop).all(axis=2), grown)
        d = np.linalg.norm(crop[s0] - full[s0], axis=1)
        assert d.mean() < 0.15 and d.max() < 0.5, (d.mean(), d.max())
