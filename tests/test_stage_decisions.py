"""The decisions the stages take, moved out of the workflow scripts: when the align stage runs
the leave-one-out hulls, and how the flow_epe stage aggregates its end-point errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshtrack.alignment.align import needs_consistency_check
from meshtrack.imaging.flow import epe_report, flow_error_stats


def errors(total: float, **relative: float) -> dict:
    return {"total": total, **{n: {"relative": r, "iou": 1 - r} for n, r in relative.items()}}


@pytest.mark.parametrize(
    "errs, expected",
    [
        (errors(0.05, a=0.05, b=0.05, c=0.05), False),  # a good fit, cameras agree
        (errors(0.20, a=0.20, b=0.20, c=0.20), True),  # above the default max_overlap_error 0.15
        (errors(0.10, a=0.05, b=0.05, c=0.40), True),  # camera c stands out (> 0.1 and > 3x the median)
        (errors(0.10, a=0.05, b=0.05, c=0.09), False),  # c is worse, but below the floor 0.1
    ],
)
def test_the_align_stage_checks_silhouette_consistency_on_a_poor_fit_or_disagreeing_cameras(errs, expected):
    names = [n for n in errs if n != "total"]
    assert needs_consistency_check(errs, names) is expected


def test_the_overlap_error_bound_comes_from_the_align_section():
    errs = errors(0.20, a=0.20, b=0.20)
    assert needs_consistency_check(errs, ["a", "b"], {"max_overlap_error": 0.15})
    assert not needs_consistency_check(errs, ["a", "b"], {"max_overlap_error": 0.25})


def stats(pixels: int, missing: int, epe_sum: float, outliers: int) -> dict:
    return {"pixels": pixels, "missing": missing, "epe_sum": epe_sum, "outliers": outliers}


def test_epe_report_aggregates_per_camera_per_frame_and_overall():
    scored = [
        ("cam1", 0, stats(10, 0, 10.0, 1)),  # EPE 1.0
        ("cam1", 1, stats(10, 2, 24.0, 4)),  # EPE 3.0 over the 8 finite estimates
        ("cam0", 0, stats(20, 0, 10.0, 0)),  # EPE 0.5
    ]
    r = epe_report(scored)
    assert list(r["per_camera"]) == ["cam1", "cam0"]  # in the order they come
    assert r["per_camera"]["cam1"] == {"epe": 34.0 / 18, "outliers": 5 / 20, "pixels": 20, "missing": 2}
    assert r["per_camera"]["cam0"] == {"epe": 0.5, "outliers": 0.0, "pixels": 20, "missing": 0}
    assert r["per_frame_epe"] == {"cam1": {"000000": 1.0, "000001": 3.0}, "cam0": {"000000": 0.5}}
    assert r["overall"] == {"epe": 44.0 / 38, "outliers": 5 / 40, "pixels": 40, "missing": 2}


def test_epe_report_of_known_flows():
    gt = np.zeros((4, 5, 2))
    est = gt.copy()
    est[..., 0] = 1.0  # 1 px off everywhere
    est[0, 0] = np.nan  # one pixel without an estimate
    region = np.ones((4, 5), bool)
    r = epe_report([("c", 3, flow_error_stats(est, gt, region))])
    assert r["overall"]["pixels"] == 20 and r["overall"]["missing"] == 1
    assert r["overall"]["epe"] == pytest.approx(1.0)
    assert r["overall"]["outliers"] == pytest.approx(1 / 20)  # the missing pixel counts as an outlier
    assert r["per_frame_epe"] == {"c": {"000003": pytest.approx(1.0)}}


def test_epe_report_of_nothing_is_nan():
    r = epe_report([])
    assert r["per_camera"] == {} and r["per_frame_epe"] == {}
    assert math.isnan(r["overall"]["epe"]) and r["overall"]["pixels"] == 0
