"""The synthesize rule through Snakemake, and the shipped configs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from workflow_utils import run_snakemake, write_config

from meshtrack.data.dataset import Dataset
from meshtrack.data.dataset_check import summarize
from meshtrack.synthetic import resolve
from meshtrack.workflow.config import WorkflowConfig

pytestmark = pytest.mark.slow  # runs snakemake

REPO = Path(__file__).resolve().parents[1]


def test_snakemake_synthesizes_the_tiny_dataset(tmp_path):
    cfg = tmp_path / "tiny.yaml"
    shutil.copy(REPO / "config" / "tiny.yaml", cfg)
    run_snakemake(tmp_path, cfg, "datasets/tiny/sequence.yaml")
    ds = Dataset(tmp_path / "datasets" / "tiny")
    s = summarize(ds)
    assert s["frames"] == 6 and [c["name"] for c in s["cameras"]] == ["cam00", "cam01", "cam02", "cam03"]
    assert s["image_sizes"] == ["160x160"] and s["has_ground_truth"]
    assert (tmp_path / "logs/tiny/synthesize.log").is_file() and (tmp_path / "benchmarks/tiny/synthesize.tsv").is_file()
    assert "Traceback" not in (tmp_path / "logs/tiny/synthesize.log").read_text()
    # nothing left beside the dataset (the writer's temporary folder is gone)
    assert sorted(p.name for p in (tmp_path / "datasets").iterdir()) == ["tiny"]
    dry = run_snakemake(tmp_path, cfg, "-n", "datasets/tiny/sequence.yaml")
    assert "Nothing to be done" in dry.stdout + dry.stderr
    # a changed setting re-synthesizes, replacing the old dataset
    changed = yaml.safe_load(cfg.read_text())
    changed["sequences"]["tiny"]["synthetic"]["noise"] = {"sigma": 3.5}
    cfg2 = write_config(tmp_path / "changed.yaml", changed)
    run_snakemake(tmp_path, cfg2, "datasets/tiny/sequence.yaml")
    meta = json.loads((tmp_path / "datasets/tiny/ground_truth/synthetic.json").read_text())
    assert meta["params"]["noise"]["sigma"] == 3.5
    Dataset(tmp_path / "datasets" / "tiny")


def test_bad_synthetic_settings_are_rejected_before_anything_runs(tmp_path):
    cfg = write_config(tmp_path / "bad.yaml", {"sequences": {"s": {"synthetic": {"cameras": {"count": 1}}}}})
    proc = run_snakemake(tmp_path, cfg, "datasets/s/sequence.yaml", check=False)
    assert proc.returncode != 0 and "count" in proc.stdout + proc.stderr
    assert not (tmp_path / "datasets").exists()


@pytest.mark.parametrize("name", ["config.yaml", "tiny.yaml", "paper.yaml"])
def test_shipped_configs_plan_and_describe_their_sequences(tmp_path, name):
    path = REPO / "config" / name
    proc = run_snakemake(tmp_path, path, "-n")
    assert "synthesize" in proc.stdout + proc.stderr
    cfg = yaml.safe_load(path.read_text())
    from snakemake.utils import validate

    validate(cfg, str(REPO / "config" / "schema.yaml"))  # fills in the defaults, as the Snakefile does
    wf = WorkflowConfig(cfg, REPO / "config" / "schema.yaml")
    for seq in wf.sequences:
        p = resolve(wf.stage_params(seq, "synthetic"))
        assert wf.cameras(seq) == [f"cam{k:02d}" for k in range(p["cameras"]["count"])]
        assert wf.num_frames(seq) == p["frames"]
    clothing = {seq: resolve(wf.stage_params(seq, "synthetic"))["clothing"] for seq in wf.sequences}
    if name == "paper.yaml":
        for seq in wf.sequences:
            p = resolve(wf.stage_params(seq, "synthetic"))
            assert p["cameras"]["count"] == 8 and p["cameras"]["resolution"] == [1004, 1004]
            assert p["fps"] == 25 and p["frames"] >= 100 and p["template"]["faces"] == 26000
    if name != "tiny.yaml":
        assert sorted(clothing.values()) == ["none", "skirt"]  # a walk and a skirt sequence
