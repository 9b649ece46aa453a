"""The flow stage through Snakemake on tiny data: files, scores, re-runs, failures."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from meshtrack.data.dataset import Dataset
from meshtrack.data.flow_exr import read_flow
from meshtrack.imaging.flow import METHODS

pytestmark = pytest.mark.slow  # runs snakemake

STEP = (0.02, 0.05, 0.02)  # ball motion per frame (m): 1.5-3 px of flow in both cameras
# EPE inside the GT silhouettes of the 160x120 ball, whose flow averages 3.5 px over a
# static background: measured 0.29 (farneback) to 0.58 (ba) px, outliers > 3 px at most
# 1.4% (tvl1). Zero flow, a wrong sign or a lost object gives over 2 px.
BALL_EPE_BOUND = 0.8
BALL_OUTLIER_BOUND = 0.03


def snakemake(repo, workdir, *args, check=True):
    cmd = [
        str(Path(sys.executable).parent / "snakemake"),
        "-s",
        str(repo / "Snakefile"),
        "--directory",
        str(workdir),
        "--configfile",
        str(workdir / "cfg.yaml"),
        "--cores",
        "2",
        *args,
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir)
    if check and res.returncode != 0:
        raise AssertionError(f"snakemake failed ({res.returncode}):\n{res.stdout[-3000:]}\n{res.stderr[-5000:]}")
    return res


def write_cfg(workdir, data, flow):
    (workdir / "cfg.yaml").write_text(yaml.safe_dump({"sequences": {"ball": {"path": str(data)}}, "flow": flow}))


@pytest.fixture(scope="module")
def run(tmp_path_factory, repo):
    from helpers import make_ball_dataset

    work = tmp_path_factory.mktemp("flowwf")
    data = work / "ball"
    make_ball_dataset(data, n_cams=2, frames=3, step=STEP, gt_flow=True)
    write_cfg(work, data, {"methods": sorted(METHODS)})
    snakemake(repo, work, *flow_targets())
    return work, data


def flow_targets():
    """The flow stage's part of rule all (two cameras are too few for the hull, and so
    for the stages after it)."""
    return [f"results/ball/flow/{m}/epe.json" for m in sorted(METHODS)]


def test_one_flow_file_per_camera_and_frame_pair(run):
    work, data = run
    ds = Dataset(data)
    for method in METHODS:
        for cam in ds.camera_names:
            files = sorted(p.name for p in (work / "results/ball/flow" / method / cam).iterdir())
            assert files == ["000000.exr", "000001.exr"], (method, cam, files)  # none from the last frame
            for f in files:
                flow = read_flow(work / "results/ball/flow" / method / cam / f)
                assert flow.shape == (120, 160, 2)
            log = (work / f"logs/ball/flow/{method}/{cam}.log").read_text()
            assert log.count("frame pair") >= 2 and "2 OpenCV threads" in log  # the rule's threads


def test_scores_against_ground_truth(run):
    work, _ = run
    for method in METHODS:
        e = json.loads((work / f"results/ball/flow/{method}/epe.json").read_text())
        assert e["method"] == method and set(e["per_camera"]) == {"cam00", "cam01"}
        assert e["overall"]["pixels"] == sum(c["pixels"] for c in e["per_camera"].values()) > 1000
        assert 0 < e["overall"]["epe"] < BALL_EPE_BOUND, (method, e["overall"])
        assert e["overall"]["outliers"] < BALL_OUTLIER_BOUND, (method, e["overall"])
        assert set(e["per_frame_epe"]["cam00"]) == {"000000", "000001"}


def test_helper_ground_truth_flow_is_right(run):
    """Frame t+1 sampled at p + gt_flow(p) reproduces frame t on the ball."""
    import cv2

    _, data = run
    ds = Dataset(data)
    for cam in ds.camera_names:
        gt = ds.gt_flow(cam, 0)
        sil = cv2.erode(ds.gt_silhouette(cam, 0).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        assert np.linalg.norm(gt[sil], axis=1).mean() > 1.0
        ys, xs = np.mgrid[0:120, 0:160].astype(np.float32)
        f0, f1 = ds.frame(cam, 0).astype(np.float32), ds.frame(cam, 1).astype(np.float32)
        back = cv2.remap(f1, xs + gt[..., 0], ys + gt[..., 1], cv2.INTER_LINEAR)
        still = cv2.remap(f1, xs, ys, cv2.INTER_LINEAR)
        # the GT warp explains frame t far better than no motion does
        assert np.abs(back - f0)[sil].mean() < 0.4 * np.abs(still - f0)[sil].mean()


def dry_run_jobs(repo, work):
    """(rule, wildcards) of every job a dry run would execute."""
    out = snakemake(repo, work, "-n", *flow_targets()).stdout
    jobs = []
    # jobs of a group (flow jobs form the group "flow") are printed indented
    for block in re.split(r"\n(?=\s*(?:rule|localrule) \S+:)", out)[1:]:
        rule = re.match(r"\s*(?:local)?rule (\S+):", block).group(1)
        wc = re.search(r"^\s+wildcards: (.*)$", block, re.M)
        jobs.append((rule, dict(kv.split("=", 1) for kv in wc.group(1).split(", ")) if wc else {}))
    return jobs, out


def test_changing_one_method_reruns_only_its_flows(run, repo, tmp_path):
    work, data = run
    jobs, out = dry_run_jobs(repo, work)
    assert jobs == [] and "Nothing to be done" in out
    write_cfg(work, data, {"methods": sorted(METHODS), "dis": {"preset": "fast"}})
    try:
        jobs, out = dry_run_jobs(repo, work)
    finally:
        write_cfg(work, data, {"methods": sorted(METHODS)})
    flow_jobs = sorted((w["method"], w["cam"]) for r, w in jobs if r == "flow_ball")
    assert flow_jobs == [("dis", "cam00"), ("dis", "cam01")], out
    assert sorted(r for r, _ in jobs) == ["flow_ball", "flow_ball", "flow_epe"], out
    assert [w["method"] for r, w in jobs if r == "flow_epe"] == ["dis"]


def test_undecodable_frame_fails_clearly_and_leaves_no_flow(repo, tmp_path):
    from helpers import make_ball_dataset

    data = tmp_path / "bad"
    make_ball_dataset(data, n_cams=2, frames=3, step=STEP)
    frame = data / "frames" / "cam01" / "000002.png"
    frame.write_bytes(frame.read_bytes()[:64])  # valid header, truncated data
    write_cfg(tmp_path, data, {"methods": ["dis"]})
    res = snakemake(repo, tmp_path, "results/ball/flow/dis/cam01/000001.exr", check=False)
    assert res.returncode != 0
    # the flow waits for the check stage, which decodes every frame and stops there
    log = (tmp_path / "logs/ball/check.log").read_text()
    assert "000002.png: cannot be decoded" in log and "Traceback" not in log
    assert not (tmp_path / "logs/ball/flow").exists()  # no flow job started
    assert not list((tmp_path / "results/ball").rglob("*.exr"))
    shutil.rmtree(tmp_path / ".snakemake", ignore_errors=True)
