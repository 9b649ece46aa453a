import json
import shutil

import pytest
from workflow_utils import run_snakemake, write_config

pytestmark = pytest.mark.slow  # runs snakemake


def test_check_rule_summarises_the_dataset(ball_dataset, tmp_path):
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"ball": {"path": str(ball_dataset)}}})
    run_snakemake(tmp_path, cfg, "results/ball/check.json")
    summary = json.loads((tmp_path / "results/ball/check.json").read_text())
    assert summary["frames"] == 3 and len(summary["cameras"]) == 4
    assert all(c["sees_scene_center"] for c in summary["cameras"])
    assert summary["scan"]["faces"] == 1280 and summary["has_ground_truth"]
    assert summary["scan"]["extent"] == pytest.approx([1.0, 1.0, 1.0], abs=0.05)
    assert (tmp_path / "logs/ball/check.log").is_file() and (tmp_path / "benchmarks/ball/check.tsv").is_file()
    # planning again finds nothing to do
    dry = run_snakemake(tmp_path, cfg, "-n", "results/ball/check.json")
    assert "Nothing to be done" in dry.stdout + dry.stderr


def test_check_fails_clearly_and_leaves_no_output(ball_dataset, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(ball_dataset, bad)
    (bad / "frames" / "cam02" / "000001.png").unlink()
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"bad": {"path": str(bad)}}})
    proc = run_snakemake(tmp_path, cfg, "results/bad/check.json", check=False)
    assert proc.returncode != 0
    log = (tmp_path / "logs/bad/check.log").read_text()
    assert "frames/cam02/000001.png: frame is missing" in log
    assert "Traceback" not in log
    assert not (tmp_path / "results/bad/check.json").exists()


def test_check_detects_a_camera_looking_away(ball_dataset, tmp_path):
    """A pose given camera-to-world instead of world-to-camera: the camera misses the scene."""
    import numpy as np

    from meshtrack.data.dataset import Dataset, write_calibration

    bad = tmp_path / "flipped"
    shutil.copytree(ball_dataset, bad)
    cams = Dataset(bad).cameras
    c = cams["cam01"]
    c.R, c.t = c.R.T, -c.R.T @ c.t  # inverted pose
    shutil.rmtree(bad / "calibration")
    write_calibration(bad / "calibration", cams)
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"flipped": {"path": str(bad)}}})
    proc = run_snakemake(tmp_path, cfg, "results/flipped/check.json", check=False)
    assert proc.returncode != 0
    assert "cam01 do not see the scene centre" in (tmp_path / "logs/flipped/check.log").read_text()
    assert np.isfinite(c.R).all()


def test_config_rejects_unknown_keys(tmp_path, ball_dataset):
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"ball": {"path": str(ball_dataset)}}, "chek": {}})
    proc = run_snakemake(tmp_path, cfg, "-n", check=False)
    assert proc.returncode != 0 and "chek" in proc.stdout + proc.stderr
