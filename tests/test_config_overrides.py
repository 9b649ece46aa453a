"""Many sequences in one config: per-sequence stage overrides, their validation, and
that a changed parameter re-runs that stage for that sequence only; resources per rule."""

from __future__ import annotations

import copy
import json

import pytest
from snakemake.utils import validate
from workflow_utils import REPO, run_snakemake, write_config

from meshtrack.errors import MeshtrackError
from meshtrack.workflow.config import WorkflowConfig, deep_merge

SCHEMA = REPO / "config/schema.yaml"


def workflow_config(cfg: dict) -> WorkflowConfig:
    cfg = copy.deepcopy(cfg)
    validate(cfg, str(SCHEMA))  # as the Snakefile does: checks and fills in the defaults
    return WorkflowConfig(cfg, SCHEMA)


def test_override_merges_over_the_top_level_section():
    wf = workflow_config(
        {
            "sequences": {
                "a": {"path": "/d/a"},
                "b": {"path": "/d/b", "check": {"min_cameras": 3}},
                "c": {"path": "/d/c", "check": {"decode_all": True}},
            },
            "check": {"decode_all": False},
        }
    )
    assert wf.sequences == ["a", "b", "c"]
    assert wf.stage_params("a", "check") == {"decode_all": False, "min_cameras": 2}
    assert wf.stage_params("b", "check") == {"decode_all": False, "min_cameras": 3}
    assert wf.stage_params("c", "check") == {"decode_all": True, "min_cameras": 2}
    # merging never leaks one sequence's override into the section or another sequence
    assert wf.config["check"] == {"decode_all": False, "min_cameras": 2}
    assert wf.stage_params("a", "check") == {"decode_all": False, "min_cameras": 2}
    wf.validate_overrides()


def test_deep_merge_merges_nested_sections_and_replaces_the_rest():
    base = {"cameras": {"count": 8, "width": 1004}, "frames": 100, "lights": [1, 2]}
    over = {"cameras": {"count": 4}, "lights": [3]}
    assert deep_merge(base, over) == {"cameras": {"count": 4, "width": 1004}, "frames": 100, "lights": [3]}
    assert base == {"cameras": {"count": 8, "width": 1004}, "frames": 100, "lights": [1, 2]}


@pytest.mark.parametrize(
    "override, message",
    [
        ({"min_cameras": 1}, "sequences.b.check.min_cameras: 1 is less than the minimum of 2"),
        ({"decode_all": "yes"}, "sequences.b.check.decode_all: 'yes' is not of type 'boolean'"),
        ({"decode": False}, "sequences.b.check.decode: unknown key (did you mean 'decode_all'?)"),
    ],
)
def test_bad_override_names_sequence_stage_and_key(override, message):
    wf = workflow_config({"sequences": {"a": {"path": "/d/a"}, "b": {"path": "/d/b", "check": override}}})
    assert wf.stage_params("a", "check")["min_cameras"] == 2  # the other sequence is fine
    with pytest.raises(MeshtrackError, match="sequences.b.check"):
        wf.stage_params("b", "check")
    with pytest.raises(MeshtrackError) as err:
        wf.validate_overrides()
    assert message in str(err.value)


def test_resources_from_config_else_the_rules_default():
    wf = workflow_config({"sequences": {"a": {"path": "/d/a"}}, "resources": {"check": {"mem_mb": 4000, "threads": 2}}})
    assert wf.resource("check", "mem_mb", 1000) == 4000
    assert wf.resource("check", "threads", 1) == 2
    assert wf.resource("check", "runtime", 10) == 10
    assert wf.resource("hull", "mem_mb", 3000) == 3000
    wf.check_resource_rules(["check", "hull", "all"])
    with pytest.raises(MeshtrackError, match="resources.chek: there is no rule 'chek'"):
        workflow_config(
            {"sequences": {"a": {"path": "/d/a"}}, "resources": {"chek": {"mem_mb": 1}}}
        ).check_resource_rules(["check", "all"])
    with pytest.raises(Exception, match="memory"):  # the schema knows threads, mem_mb, runtime only
        workflow_config({"sequences": {"a": {"path": "/d/a"}}, "resources": {"check": {"memory": 1}}})


# ---------------------------------------------------------------- through snakemake
def _jobs_to_run(proc) -> dict[str, set[str]]:
    """rule -> wildcards of the jobs a dry-run would run."""
    jobs, rule = {}, None
    for line in (proc.stdout + proc.stderr).splitlines():
        s = line.strip()
        if s.startswith("rule ") and s.endswith(":"):
            rule = s[5:-1]
        elif s.startswith("wildcards:") and rule:
            jobs.setdefault(rule, set()).add(s.split(":", 1)[1].strip())
    return jobs


@pytest.mark.slow
def test_a_changed_parameter_reruns_that_stage_for_that_sequence_only(ball_dataset, tmp_path):
    seqs = {name: {"path": str(ball_dataset)} for name in ("a", "b", "c")}  # one dataset, three sequences
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": seqs})
    run_snakemake(tmp_path, cfg)
    for name in seqs:
        assert json.loads((tmp_path / f"results/{name}/check.json").read_text())["frames_decoded"]
    assert "Nothing to be done" in run_snakemake(tmp_path, cfg, "-n").stdout

    # a per-sequence override re-runs that sequence's stage, nothing else
    seqs["b"]["check"] = {"decode_all": False}
    write_config(cfg, {"sequences": seqs})
    dry = run_snakemake(tmp_path, cfg, "-n")
    assert _jobs_to_run(dry).get("check") == {"seq=b"}, dry.stdout
    assert "params have changed since last execution" in dry.stdout.lower()
    run_snakemake(tmp_path, cfg)
    assert not json.loads((tmp_path / "results/b/check.json").read_text())["frames_decoded"]
    assert json.loads((tmp_path / "results/a/check.json").read_text())["frames_decoded"]

    # a top-level change re-runs the stage of every sequence that does not override the key
    write_config(cfg, {"sequences": seqs, "check": {"decode_all": False}})
    assert _jobs_to_run(run_snakemake(tmp_path, cfg, "-n")).get("check") == {"seq=a", "seq=c"}

    # -R forces one stage (and what depends on it) again, for every sequence
    forced = run_snakemake(tmp_path, cfg, "-n", "-R", "check")
    assert _jobs_to_run(forced).get("check") == {"seq=a", "seq=b", "seq=c"}


@pytest.mark.slow
def test_bad_override_fails_before_anything_runs(ball_dataset, tmp_path):
    cfg = write_config(
        tmp_path / "cfg.yaml",
        {
            "sequences": {
                "a": {"path": str(ball_dataset)},
                "b": {"path": str(ball_dataset), "check": {"min_cameras": 1}},
            }
        },
    )
    proc = run_snakemake(tmp_path, cfg, check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "sequences.b.check.min_cameras: 1 is less than the minimum of 2" in out
    assert not (tmp_path / "results").exists()
    # a stage name that does not exist is caught by the schema
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"a": {"path": str(ball_dataset), "chek": {}}}})
    proc = run_snakemake(tmp_path, cfg, "-n", check=False)
    assert proc.returncode != 0 and "chek" in proc.stdout + proc.stderr
    # so is a resources entry for a rule that does not exist
    cfg = write_config(
        tmp_path / "cfg.yaml", {"sequences": {"a": {"path": str(ball_dataset)}}, "resources": {"chek": {"mem_mb": 100}}}
    )
    proc = run_snakemake(tmp_path, cfg, "-n", check=False)
    assert proc.returncode != 0 and "resources.chek: there is no rule 'chek'" in proc.stdout + proc.stderr
