"""The motions that look like real takes: run, jump, wave, reach, crouch, the straight walk,
and abrupt starts (blend 0, blend_scope arms)."""

from __future__ import annotations

import numpy as np
import pytest
import test_synthetic as ts  # its template(), tiny_params() and dataset checks, reused
from synthetic_checks import assert_gt_flow_explains_the_images, assert_scan_is_frame0

from meshtrack.data.dataset import Dataset
from meshtrack.data.mesh import edges
from meshtrack.synthetic import Sequence, synthesize
from meshtrack.synthetic import motion as motion_mod
from meshtrack.synthetic.animation import animate
from meshtrack.synthetic.body import J

FPS = 50.0
NEW = ("run", "jump", "wave", "reach", "crouch")


def _soles(tpl, an):
    """Lowest point (F,) of each foot."""
    return {s: an.vertices[:, tpl.labels == J[f"{s}_ankle"], 2].min(axis=1) for s in "lr"}


@pytest.fixture(scope="module")
def moves():
    tpl = ts.template()
    return tpl, {m: animate(tpl, m, 100, FPS, {"blend": 0.0}) for m in NEW}


def test_run_is_3_m_s_with_a_flight_phase_and_planted_feet(moves):
    tpl, an = moves
    a = an["run"]
    pel = a.joints[:, J["pelvis"], :3, 3]
    speed = np.linalg.norm(pel[-1, :2] - pel[0, :2]) / (a.times[-1] - a.times[0])
    assert speed == pytest.approx(3.0, rel=0.1)  # measured 3.00 m/s
    assert np.abs(pel[:, 0]).max() < 0.02  # straight: 0.010 m of sway
    sole = _soles(tpl, a)
    both = np.minimum(sole["l"], sole["r"])
    assert (both > 0.03).sum() >= 10 and both.max() > 0.08  # measured 30 frames of 100, 0.118 m
    for s in "lr":
        st = sole[s] < 0.04
        assert st.sum() >= 20 and np.abs(sole[s][st]).max() < 0.04  # stance soles on the floor: -0.003..0.030 m
        foot = a.vertices[:, tpl.labels == J[f"{s}_ankle"], :2].mean(axis=1)
        slide = np.linalg.norm(np.diff(foot, axis=0), axis=1)[(sole[s][1:] < 0.01) & (sole[s][:-1] < 0.01)] * FPS
        assert np.median(slide) < 0.1  # flat-foot stance barely slides: 0.01 m/s


def test_jump_leaves_the_floor_with_the_whole_body(moves):
    tpl, an = moves
    low = an["jump"].vertices[:, :, 2].min(axis=1)
    assert low.max() > 0.25  # lowest vertex at the apex: 0.347 m
    assert low.min() > -0.01 and (low < 0.01).sum() > 30  # and it lands: 74 frames of 100 on the floor
    pel = an["jump"].joints[:, J["pelvis"], 2, 3]
    assert pel.min() < 0.95 - 0.15  # the crouch: pelvis at 0.77 m


@pytest.mark.parametrize("motion,speed,top", [("wave", 2.0, 1.75), ("reach", 2.0, 1.85)])
def test_arm_gestures_are_fast_and_overhead(moves, motion, speed, top):
    _, an = moves
    G = an[motion].joints
    for s in "lr":
        w = G[:, J[f"{s}_wrist"], :3, 3]
        assert np.linalg.norm(np.diff(w, axis=0), axis=1).max() * FPS > speed  # wave 3.1 / 3.9, reach ~4.8 m/s
        assert w[:, 2].max() > top  # wave 1.82 / 1.86 m, reach 1.94 m


def test_crouch_squats_with_knees_bent_to_about_100_degrees(moves):
    _, an = moves
    G = an["crouch"].joints
    pel = G[:, J["pelvis"], :3, 3]
    assert pel[0, 2] - pel[:, 2].min() > 0.25  # drops 0.320 m
    assert pel[:, 1].min() < -0.1  # hips back 0.14 m
    rel = np.einsum("fji,fjk->fik", G[:, J["l_hip"], :3, :3], G[:, J["l_knee"], :3, :3])
    knee = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert 85 < knee.max() < 115  # 97 degrees


def test_straight_walk_crosses_the_centre_at_mid_sequence():
    F, fps, v = 25, 25.0, 1.4
    seq = Sequence(
        ts.tiny_params(
            motion="walk",
            frames=F,
            fps=fps,
            blend=0.0,
            walk={"radius": 0, "centered": True, "heading": 30.0, "speed": v, "step_length": None, "gait": "planted"},
        )
    )
    pel = seq.animation.joints[:, J["pelvis"], :3, 3] @ seq.place_R.T + seq.place_t  # studio frame
    assert np.linalg.norm(pel[F // 2, :2]) < 0.03  # centred: 0.004 m (sway) at mid-sequence
    d = np.array([np.cos(np.deg2rad(30)), np.sin(np.deg2rad(30))])
    along, across = pel[:, :2] @ d, pel[:, :2] @ [-d[1], d[0]]
    assert np.abs(across).max() < 0.03  # lateral sway 0.015 m
    assert (along[-1] - along[0]) / ((F - 1) / fps) == pytest.approx(v, rel=0.03)  # 1.400 m/s
    assert motion_mod.step_length({"speed": v, "step_length": None}, seq.template.shape, False) > 0.7  # 0.71 m
    sole = _soles(seq.template, seq.animation)
    low = np.minimum(sole["l"], sole["r"])
    assert -0.01 < low.min() and low.max() < 0.03  # a sole always on the floor: -0.003..0.014 m


def test_arms_only_blend_starts_the_body_at_full_speed():
    tpl = ts.template()
    t = np.array([0.0, 0.02, 0.3, 0.5])
    prm = {"blend": 0.3, "blend_scope": "arms"}
    local, root = motion_mod.pose("run", t, tpl.shape, prm)
    full, froot = motion_mod.pose("run", t, tpl.shape, {"blend": 0.0})
    arms = [J[n] for n in motion_mod.ARM_JOINTS]
    legs = [J[n] for n in ("l_hip", "l_knee", "r_hip", "r_knee", "spine1")]
    assert np.allclose(root, froot) and root[1, 1] / 0.02 == pytest.approx(3.0, rel=0.01)  # moving at frame 0
    assert np.allclose(local[0][arms], np.eye(3)) and np.allclose(local[:, legs], full[:, legs])
    assert np.allclose(local[2:][:, arms], full[2:][:, arms])  # the arms are in the run after 0.3 s
    assert not np.allclose(local[0][legs], np.eye(3), atol=1e-3)


@pytest.fixture(scope="module", params=NEW)
def abrupt(request, tmp_path_factory):
    root = tmp_path_factory.mktemp("motion") / request.param
    # at 25 fps (tiny's 10 fps would move a reaching hand 0.5 m a frame, its shading changing with it)
    seq = synthesize(root, ts.tiny_params(motion=request.param, frames=4, fps=25.0, blend=0.0), report=False)
    return root, seq


def test_abrupt_start_frame0_is_the_scan_but_not_the_rest_pose(abrupt):
    root, seq = abrupt
    ds = Dataset(root)
    V, F = ds.scan
    gt0 = assert_scan_is_frame0(ds)  # the scan is frame 0
    e = edges(F)
    rest = seq.template.vertices
    change = np.abs(
        np.linalg.norm(gt0[e[:, 0]] - gt0[e[:, 1]], axis=1) - np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
    ).max()
    assert change > 5e-3  # frame 0 is a posed body: 15..64 mm
    assert np.abs(ds.gt_vertices[1] - ds.gt_vertices[0]).max() > 0.01  # already moving (25 fps): crouch 0.015 m


def test_abrupt_datasets_pass_check_project_inside_the_silhouettes_and_the_flow_explains_them(abrupt):
    root, seq = abrupt
    ts.test_dataset_passes_check((Dataset(root), seq))
    ts.test_gt_vertices_project_inside_the_gt_silhouettes((Dataset(root), seq))
    # the gestures turn a forearm by tens of degrees a frame: its shading and foreshortening change,
    # so only the geometric check applies there (warp residual 12 vs 25 grey levels without flow)
    assert_gt_flow_explains_the_images(
        Dataset(root), seq.p["noise"]["sigma"], photometric=seq.p["motion"] not in ("wave", "reach")
    )


@pytest.mark.slow
def test_skirt_stays_bounded_when_the_motion_starts_abruptly():
    tpl = ts.template("skirt")
    for m in ("walk", "run", "jump"):
        an = animate(tpl, m, 25, 25.0, {"blend": 0.0})
        dev = np.linalg.norm(an.vertices - an.rigid, axis=2)
        step = np.linalg.norm(np.diff(an.vertices - an.rigid, axis=0), axis=2)
        assert np.isfinite(an.vertices).all() and dev.max() < 0.25 and step.max() < 0.12, m
        # walk 0.149 / 0.036, run 0.214 / 0.108, jump 0.181 / 0.111 m
