"""Synthetic rigs and appearance: camera heights, irregular spacing, per-camera distance, a cut-off
camera, 4 to 12 cameras, a lighting change over the sequence, flat (richness 0) clothing."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from synthetic_checks import (
    assert_dataset_passes_check,
    assert_gt_flow_explains_the_images,
    assert_gt_vertices_inside_gt_silhouettes,
)
from test_synthetic import tiny_params

from meshtrack.data.dataset import Dataset
from meshtrack.errors import MeshtrackError
from meshtrack.imaging.render import MeshScene
from meshtrack.imaging.silhouettes import CameraSilhouettes, iou
from meshtrack.synthetic import Sequence, resolve, synthesize
from meshtrack.synthetic.solid_texture import BOTTOM, TOP
from meshtrack.synthetic.studio import Studio

HEIGHTS = [0.8, 1.6, 2.4]
RIG = {
    "frames": 5,
    "texture": {"richness": 0.0},
    "cameras": {"heights": HEIGHTS, "spacing": 0.6, "distance_spread": 0.15, "cutoff": {"camera": 0, "zoom": 2.0}},
}
LIGHT = {"frames": 5, "lighting": {"change": {"exposure": 0.3, "azimuth": 40.0}}}
MANY = {"frames": 3, "cameras": {"count": 12}}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """The tiny datasets of this file (4 or 12 cameras of 160x160, 3000 faces), made on first use."""
    cache = {}

    def get(name):
        if name not in cache:
            root = tmp_path_factory.mktemp("rig") / name
            seq = synthesize(root, tiny_params(**{"rig": RIG, "light": LIGHT, "many": MANY}[name]), report=False)
            cache[name] = (Dataset(root), seq)
        return cache[name]

    return get


def _studio_xy(seq, cam):
    return seq.studio.R.T @ (cam.center - seq.studio.t)


def _border(mask: np.ndarray) -> bool:
    return bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


# ------------------------------------------------------------------ every dataset is valid
@pytest.mark.parametrize("name", ["rig", "light", "many"])
def test_datasets_pass_check_gt_vertices_lie_in_the_silhouettes_and_the_flow_explains_them(made, name):
    ds, seq = made(name)
    s = assert_dataset_passes_check(ds, seq)  # every camera sees the scene centre
    assert len(s["cameras"]) == (12 if name == "many" else 4)
    partial = ("cam00",) if name == "rig" else ()  # the cut-off camera sees only part of the subject
    assert_gt_vertices_inside_gt_silhouettes(ds, partial=partial)
    if name != "light":  # the lighting change breaks brightness constancy on purpose
        assert_gt_flow_explains_the_images(ds, seq.p["noise"]["sigma"], textured=seq.p["texture"]["richness"] > 0)


# ------------------------------------------------------------------ the rig
def test_camera_heights_cycle_and_distances_vary(made):
    ds, seq = made("rig")
    meta = json.loads((ds.root / "ground_truth" / "synthetic.json").read_text())
    up, floor = np.asarray(meta["up_world"]), np.asarray(meta["floor_point_world"])
    h = np.array([(c.center - floor) @ up for c in ds.cameras.values()])
    want = np.array([HEIGHTS[k % 3] for k in range(4)])
    assert np.abs(h - want).max() < 0.035  # jitter 0.03 m (measured 0.022)
    r = np.array([np.hypot(*_studio_xy(seq, c)[:2]) for c in ds.cameras.values()])
    assert np.abs(r / 4.0 - 1).max() < 0.15 + 0.01  # distance_spread 0.15 (measured 0.07)
    assert r.std() > 0.05  # measured 0.24 m


def test_irregular_spacing_keeps_cameras_distinct_in_order_and_aimed_at_the_centre():
    def angles(**cams):
        p = resolve(tiny_params(cameras={"count": 12, **cams}))
        st = Studio(p, 3)
        a = np.array([np.arctan2(c.center[1], c.center[0]) for c in st.cameras_studio.values()])
        gaps = np.degrees(np.mod(np.diff(np.concatenate([a, a[:1]])), 2 * np.pi))
        # each optical axis passes the capture centre (0, 0, target_height) within the aim jitter
        miss = [
            np.linalg.norm(np.cross(c.viewing_direction, np.array([0, 0, p["cameras"]["target_height"]]) - c.center))
            for c in st.cameras_studio.values()
        ]
        return gaps, max(miss), st

    even, miss0, st0 = angles()
    odd, miss1, st1 = angles(spacing=0.6)
    assert np.abs(even - 30).max() < 1.0  # today's ring: even (measured 0.72 deg off)
    assert odd.std() > 4.0  # measured 8.7 deg
    assert odd.min() > 0.35 * 30 and abs(odd.sum() - 360) < 1e-6  # distinct, in order (measured min 13.8 deg)
    assert miss0 < 0.06 and miss1 < 0.06  # jitter 0.03 m per axis (measured 0.036)
    # the new draws come from new streams: the world frame and light do not move
    assert np.array_equal(st0.R, st1.R) and np.array_equal(st0.t, st1.t) and np.array_equal(st0.light, st1.light)
    same = Studio(resolve(tiny_params(cameras={"heights": [1.6], "spacing": 0.0, "distance_spread": 0.0})), 3)
    base = Studio(resolve(tiny_params()), 3)
    for n, c in base.cameras.items():
        assert np.array_equal(c.R, same.cameras[n].R) and np.array_equal(c.t, same.cameras[n].t)
        assert np.array_equal(c.params, same.cameras[n].params)
    with pytest.raises(MeshtrackError, match=r"synthetic\.cameras\.cutoff"):
        Studio(resolve(tiny_params(cameras={"cutoff": {"camera": 7}})), 0)
    with pytest.raises(MeshtrackError, match=r"synthetic\.cameras\.spacing"):
        Studio(resolve(tiny_params(cameras={"spacing": 1.0})), 0)


def test_the_cutoff_camera_loses_part_of_the_subject_and_its_gt_stays_consistent(made):
    ds, seq = made("rig")
    touches = {n: [_border(ds.gt_silhouette(n, t)) for t in range(ds.num_frames)] for n in ds.camera_names}
    assert any(touches["cam00"])  # measured: every frame
    assert not any(any(v) for n, v in touches.items() if n != "cam00")
    f = [ds.cameras[n].params[0] for n in ds.camera_names]
    assert f[0] > 1.6 * max(f[1:])  # zoom 2 on a closer or farther camera's framing
    for t in range(ds.num_frames - 1):
        flow = ds.gt_flow("cam00", t)
        sil = ds.gt_silhouette("cam00", t)
        assert np.array_equal(np.isfinite(flow[..., 0]), sil) and np.isfinite(flow[sil]).all()
        assert np.abs(flow[sil]).max() < 40  # zoomed in: measured 24 px per frame at 10 fps


# ------------------------------------------------------------------ appearance
def _garment_pixels(seq, cam, t, image):
    """Chromaticities (n, 3) of the pixels of the top and of the trousers in ``image``."""
    r = MeshScene(seq.gt[t].astype(np.float64), seq.faces).render(cam)
    m = cv2.erode(r.mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    p_rest = np.einsum("nk,nkd->nd", r.bary[m], seq.template.vertices[seq.faces[r.tri[m]]])
    reg = seq.texture.regions(p_rest)
    rgb = image[m].astype(np.float64)
    chroma = rgb / np.maximum(rgb.sum(axis=1, keepdims=True), 1.0)
    return {g: chroma[(reg == g) & (p_rest[:, 2] < 1.4)] for g in (TOP, BOTTOM)}


def test_richness_0_gives_flat_garments_that_background_subtraction_still_finds(made):
    ds, seq = made("rig")
    rich = Sequence(tiny_params(**{**RIG, "texture": {"richness": 0.75}}))
    t = 2
    rich_img = rich.studio.render(
        t, rich.gt[t].astype(np.float64), rich.faces, rich.template.vertices, rich.texture, rich.vertices_studio[t]
    )
    for name in ds.camera_names:
        flat = _garment_pixels(seq, ds.cameras[name], t, ds.frame(name, t))
        textured = _garment_pixels(rich, rich.studio.cameras[name], t, rich_img[name][0])
        assert min(len(flat[TOP]), len(flat[BOTTOM])) > 100  # measured >= 122 pixels
        for g in (TOP, BOTTOM):
            # chromaticity is shading-free: only sensor noise on a flat colour (measured <= 0.0142)
            assert flat[g].std(axis=0).max() < 0.02
        # richness 0.75 for contrast: the top's stripes change its colour (measured 0.135)
        assert textured[TOP].std(axis=0).max() > 5 * flat[TOP].std(axis=0).max()
    ious = []
    for name in ds.camera_names:
        sil = CameraSilhouettes(ds, name, {"source": "background"})  # raises if a mask is empty / full
        ious += [iou(sil(t), ds.gt_silhouette(name, t)) for t in range(ds.num_frames)]
    assert min(ious) > 0.65 and np.mean(ious) > 0.85  # measured min 0.69 (dark trousers on a dark wall), mean 0.88


def test_lighting_change_brightens_the_frames_not_the_plates_and_turns_the_shadow(made):
    ds, seq = made("light")
    st, last = seq.studio, ds.num_frames - 1
    # frame 0 and the clean plates are today's images exactly
    base = Sequence(tiny_params(frames=LIGHT["frames"]))
    out = base.studio.render(
        0, base.gt[0].astype(np.float64), base.faces, base.template.vertices, base.texture, base.vertices_studio[0]
    )
    for name in ds.camera_names:
        assert np.array_equal(ds.frame(name, 0), out[name][0])
        assert np.array_equal(ds.background(name), base.studio.background(name))
    k = np.ones((9, 9), np.uint8)
    shadow_xy = {0: [], last: []}
    for name in ds.camera_names:
        plate = ds.background(name).astype(np.float64).mean(axis=2)
        floor_xy = st.plates[name].floor_xy
        for t in (0, last):
            img = ds.frame(name, t).astype(np.float64).mean(axis=2)
            bg = np.isfinite(floor_xy[..., 0]) & ~(cv2.dilate(ds.gt_silhouette(name, t).astype(np.uint8), k) > 0)
            factor = img[bg].mean() / plate[bg].mean()
            # the floor (lit only from the light's elevation, which stays) brightens by the exposure;
            # the shadow darkens it a little (measured within 0.011)
            assert factor == pytest.approx(1.0 if t == 0 else 1.3, abs=0.02)
            dark = bg & (img < 0.85 * factor * plate)
            shadow_xy[t].append(floor_xy[dark])
    turn = []
    for t in (0, last):
        xy = np.concatenate(shadow_xy[t]).astype(np.float64)
        assert len(xy) > 50
        d = np.median(xy, axis=0) - seq.vertices_studio[t, :, :2].mean(axis=0)
        turn.append(np.arctan2(d[1], d[0]))
        light = st.lighting_at(t)[0]
        away = np.arctan2(-light[1], -light[0])  # the shadow falls away from the light
        assert abs(np.angle(np.exp(1j * (turn[-1] - away)))) < np.deg2rad(20)  # measured 3.6 and 5.5 deg
    turned = np.degrees(np.angle(np.exp(1j * (turn[1] - turn[0]))))
    assert turned == pytest.approx(40.0, abs=15)  # measured 49 (the subject walks meanwhile)
