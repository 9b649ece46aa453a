"""Marker selection (eqs. 1 and 2) on constructed motions."""

import numpy as np
import pytest

from meshtrack.errors import MeshtrackError
from meshtrack.tracking.markers import mov, select_markers, tsc

NF, NV = 6, 40


def motion_with_outliers():
    """All vertices translate together by 0.1 m per frame; vertex 3 additionally moves
    0.05 m per frame along y and vertex 7 oscillates +-0.2 m along z."""
    rng = np.random.default_rng(0)
    rest = rng.uniform(-1, 1, (NV, 3))
    t = np.arange(NF)[:, None, None]
    M = rest[None] + 0.1 * t * np.array([1.0, 0, 0])
    M = np.repeat(M, 1, axis=0).copy()
    M[:, 3, 1] += 0.05 * np.arange(NF)
    M[:, 7, 2] += 0.2 * (-1.0) ** np.arange(NF) * (np.arange(NF) > 0)
    return M


def test_mov_equals_hand_computed_values():
    M = motion_with_outliers()
    cands = np.array([0, 3, 7])
    got = mov(M, cands)
    # the mean displacement includes the outliers' share: 1/NV of their extra motion
    t = np.arange(NF)
    dev3 = np.stack([np.zeros(NF), 0.05 * t * (1 - 1 / NV), np.zeros(NF)], 1)
    z7 = 0.2 * (-1.0) ** t * (t > 0)
    exp0 = np.mean(np.linalg.norm(np.stack([np.zeros(NF), -0.05 * t / NV, -z7 / NV], 1), axis=1))
    exp3 = np.mean(np.linalg.norm(dev3 + np.stack([np.zeros(NF), np.zeros(NF), -z7 / NV], 1), axis=1))
    exp7 = np.mean(np.linalg.norm(np.stack([np.zeros(NF), -0.05 * t / NV, z7 * (1 - 1 / NV)], 1), axis=1))
    assert got == pytest.approx([exp0, exp3, exp7], abs=1e-12)


def test_rigid_translation_has_zero_mov():
    rest = np.random.default_rng(1).uniform(-1, 1, (NV, 3))
    M = rest[None] + np.linspace(0, 2, NF)[:, None, None] * np.array([0.3, -0.2, 1.0])
    assert np.abs(mov(M, np.arange(NV))).max() < 1e-12


def test_tsc_counts_frames_and_cameras_outside():
    M = motion_with_outliers()
    K = 4

    def inside(k, t, pts):  # camera k sees the half-space x < 0.2 k + 0.1 t
        return pts[:, 0] < 0.2 * k + 0.1 * t - 0.5

    cands = np.arange(NV)
    got = tsc(M, cands, inside, K)
    exp = np.zeros(NV)
    for t in range(NF):
        for k in range(K):
            exp += ~(M[t, :, 0] < 0.2 * k + 0.1 * t - 0.5)
    assert np.allclose(got, exp / (NF * K))
    assert got.min() >= 0 and got.max() <= 1


def test_select_markers_verdicts():
    M = motion_with_outliers()
    cands = np.array([0, 1, 2, 3, 7, 9])

    def inside(k, t, pts):  # vertex 9 leaves camera 1's silhouette
        ok = np.ones(len(pts), bool)
        if k == 1:
            ok &= ~np.all(np.isclose(pts, M[t, 9]), axis=1)
        return ok

    sel = select_markers(M, cands, inside, 3, tr_tsc=0.2, tr_mov=0.02, min_markers=3)
    v = dict(zip(sel.candidates.tolist(), sel.verdict))
    assert v[0] == v[1] == v[2] == "marker"
    assert v[3] == "rejected: mov" and v[7] == "rejected: mov"
    assert v[9] == "rejected: tsc"
    assert sel.tsc[cands.tolist().index(9)] == pytest.approx(1 / 3)
    assert np.array_equal(sel.markers, [0, 1, 2])
    rec = sel.as_records()
    assert rec[5] == {
        "vertex": 9,
        "tsc": pytest.approx(1 / 3),
        "mov": pytest.approx(sel.mov[5]),
        "verdict": "rejected: tsc",
    }


def test_too_few_markers_error_names_criteria_and_fix():
    M = motion_with_outliers()
    cands = np.arange(10)

    def inside(k, t, pts):
        return pts[:, 1] < 0.0  # about half the candidates are outside always

    n_in = int((M[0, cands, 1] < 0).sum())
    with pytest.raises(MeshtrackError) as err:
        select_markers(M, cands, inside, 2, tr_tsc=0.1, tr_mov=1.0, min_markers=n_in + 2, too_few="error")
    msg = str(err.value)
    assert f"only {n_in} of 10" in msg
    assert f"tr_tsc=0.1 rejected {10 - n_in}" in msg and "tr_mov=1 rejected 0" in msg
    assert "raise markers.tr_tsc" in msg and "min_markers" in msg
    with pytest.raises(MeshtrackError, match="fewer candidates"):
        select_markers(M, cands, inside, 2, tr_tsc=2.0, tr_mov=2.0, min_markers=11, too_few="error")


def test_too_few_markers_by_default_keeps_the_best_of_the_rest_and_says_why():
    """Marker selection never ends a run: with too few passing, the best-scoring rejected
    candidates (lowest tsc / tr_tsc + mov / tr_mov) make up min_markers, and the advice the
    error would have given is kept in ``shortfall``."""
    M = motion_with_outliers()
    cands = np.arange(10)

    def inside(k, t, pts):
        return pts[:, 1] < 0.0  # about half the candidates are outside always

    n_in = int((M[0, cands, 1] < 0).sum())
    sel = select_markers(M, cands, inside, 2, tr_tsc=0.1, tr_mov=1.0, min_markers=n_in + 2)
    assert len(sel.markers) == n_in + 2
    passed = [c for c, v in zip(sel.candidates, sel.verdict) if v == "marker"]
    added = [i for i, v in enumerate(sel.verdict) if v == "marker: best of the rest"]
    assert len(passed) == n_in and len(added) == 2
    score = sel.tsc / 0.1 + sel.mov / 1.0
    rejected = [i for i, v in enumerate(sel.verdict) if v.startswith("rejected")]
    assert max(score[added]) <= min(score[rejected])  # the best of the rest, exactly
    assert sel.shortfall.startswith(f"only {n_in} of 10") and "raise markers.tr_tsc" in sel.shortfall
    everything = select_markers(M, cands, inside, 2, tr_tsc=0.1, tr_mov=1.0, min_markers=11)
    assert len(everything.markers) == 10 and "fewer candidates" in everything.shortfall
    assert select_markers(M, cands, inside, 2, tr_tsc=2.0, tr_mov=2.0, min_markers=3).shortfall is None
    with pytest.raises(MeshtrackError, match="too_few must be best or error"):
        select_markers(M, cands, inside, 2, tr_tsc=0.1, tr_mov=1.0, too_few="maybe")


def test_inside_shape_is_checked():
    M = motion_with_outliers()
    with pytest.raises(MeshtrackError, match="shape"):
        tsc(M, [0, 1], lambda k, t, p: np.ones(3, bool), 1)


def test_advised_thresholds_keep_the_minimum():
    import re

    M = motion_with_outliers()
    rng = np.random.default_rng(3)
    cands = np.arange(NV)

    def inside(k, t, pts):  # a noisy silhouette test
        return rng.random(len(pts)) < 0.8

    with pytest.raises(MeshtrackError) as err:
        select_markers(M, cands, inside, 3, tr_tsc=0.05, tr_mov=0.001, min_markers=15, too_few="error")
    nums = re.search(r"tr_tsc to more than ([0-9.e+-]+) and markers\.tr_mov to more than ([0-9.e+-]+)", str(err.value))
    t_need, m_need = float(nums.group(1)), float(nums.group(2))
    rng = np.random.default_rng(3)  # the same silhouette answers again
    sel = select_markers(M, cands, inside, 3, tr_tsc=t_need * 1.001, tr_mov=m_need * 1.001, min_markers=15)
    assert len(sel.markers) >= 15


def test_every_component_keeps_its_least_bad_candidate():
    """Vertices 3 and 7 (both rejected by mov; 3 departs less) form a piece of their own:
    Step B needs a marker there, so the better of the two is kept, the other stays out."""
    M = motion_with_outliers()
    cands = np.array([0, 1, 2, 3, 7])
    comp = np.zeros(NV, int)
    comp[[3, 7]] = 1

    def inside(k, t, pts):
        return np.ones(len(pts), bool)

    sel = select_markers(M, cands, inside, 3, tr_tsc=0.2, tr_mov=0.02, components=comp)
    v = dict(zip(sel.candidates.tolist(), sel.verdict))
    assert sel.mov[3] < sel.mov[4]
    assert v[3] == "marker: best of its component" and v[7] == "rejected: mov"
    assert np.array_equal(sel.markers, [0, 1, 2, 3])
    # without component labels the paper's verdicts stand
    assert np.array_equal(select_markers(M, cands, inside, 3, tr_tsc=0.2, tr_mov=0.02).markers, [0, 1, 2])


def test_frames_after_step_a_lost_the_subject_are_not_judged():
    from meshtrack.workflow.stages import judged_frames

    eov = np.array([0.01, 0.05, 0.2, 0.6, 0.3, 0.9])
    assert judged_frames(eov, 0.5, 6) == 3  # frames 0..2; frame 3 is the first past 0.5
    assert judged_frames(eov, None, 6) == 6  # the paper: all frames
    assert judged_frames(eov, 1.0, 6) == 6
    assert judged_frames(np.array([0.0, 0.7, 0.8]), 0.5, 3) == 2  # never fewer than two frames
    assert judged_frames(None, 0.5, 4) == 4  # a motion without E_ov (made elsewhere)
