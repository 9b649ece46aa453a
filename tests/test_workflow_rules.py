"""The workflow's paths and targets (meshtrack.workflow.config), which rules/*.smk call:
rule-name suffixes, params derived from inputs, and what the default target asks for."""

from __future__ import annotations

import copy

import pytest
from snakemake.utils import validate
from workflow_utils import REPO

from meshtrack.errors import MeshtrackError
from meshtrack.workflow.config import WorkflowConfig, dataset_of, frames_folder, rule_suffixes

SCHEMA = REPO / "config/schema.yaml"


def workflow_config(cfg: dict) -> WorkflowConfig:
    cfg = copy.deepcopy(cfg)
    validate(cfg, str(SCHEMA))  # as the Snakefile does: checks and fills in the defaults
    return WorkflowConfig(cfg, SCHEMA)


def synthetic(frames: int = 3, cameras: int = 2, **extra) -> dict:
    return {"synthetic": {"frames": frames, "cameras": {"count": cameras}}, **extra}


def test_rule_suffixes_turn_dots_and_dashes_into_underscores_and_keep_distinct_names_distinct():
    assert rule_suffixes(["walk", "walk.2", "walk-3", "a_b"]) == {
        "walk": "walk",
        "walk.2": "walk_2",
        "walk-3": "walk_3",
        "a_b": "a_b",
    }
    assert rule_suffixes([]) == {}


@pytest.mark.parametrize("first, second", [("walk-1", "walk_1"), ("walk.1", "walk-1"), ("a.b", "a_b")])
def test_rule_suffixes_refuse_two_sequences_with_the_same_rule_names(first, second):
    with pytest.raises(MeshtrackError) as err:
        rule_suffixes(["other", first, second])
    msg = str(err.value)
    assert repr(first) in msg and repr(second) in msg
    assert "rename one" in msg


def test_a_config_with_colliding_sequence_names_stops_before_the_dag(tmp_path):
    from workflow_utils import run_snakemake, write_config

    cfg = write_config(tmp_path / "config.yaml", {"sequences": {"s-1": synthetic(), "s_1": synthetic()}})
    r = run_snakemake(tmp_path, cfg, "-n", check=False)
    out = r.stdout + r.stderr
    assert r.returncode != 0
    assert "'s-1'" in out and "'s_1'" in out and "Traceback" not in out


def test_params_from_inputs():
    assert dataset_of("datasets/walk/sequence.yaml") == "datasets/walk"
    assert dataset_of("/data/x/sequence.yaml") == "/data/x"
    assert frames_folder(["results/w/silhouettes/cam00/000000.png", "results/w/silhouettes/cam01/000000.png"]) == (
        "results/w/silhouettes"
    )
    assert frames_folder(["results/w/flow/dis/cam00/000000.exr"]) == "results/w/flow/dis"
    assert frames_folder([]) is None


def test_paths_of_a_synthetic_sequence():
    wf = workflow_config({"sequences": {"w": synthetic(frames=3, cameras=2)}})
    assert wf.dataset_dir("w") == "datasets/w"
    assert wf.dataset_marker("w") == "datasets/w/sequence.yaml"
    assert wf.checked("w") == "results/w/check.json"
    assert wf.silhouette_paths("w", frames=["000000"]) == [
        "results/w/silhouettes/cam00/000000.png",
        "results/w/silhouettes/cam01/000000.png",
    ]
    assert len(wf.silhouette_paths("w")) == 6
    assert wf.flow_frames("w") == ["000000", "000001"]
    assert wf.flow_files("w", "dis", "cam01") == [
        "results/w/flow/dis/cam01/000000.exr",
        "results/w/flow/dis/cam01/000001.exr",
    ]
    assert wf.flow_benchmarks("w", "dis") == ["benchmarks/w/flow/dis/cam00.tsv", "benchmarks/w/flow/dis/cam01.tsv"]
    assert wf.has_gt_flow("w")
    # the flow folder and the silhouette folder the track rules pass are those of their inputs
    inputs = wf.track_inputs("w", "dis")
    assert frames_folder(inputs["silhouettes"]) == "results/w/silhouettes"
    assert dataset_of(inputs["dataset"]) == wf.dataset_dir("w")
    assert wf.silhouette_dir("w") == frames_folder(wf.silhouette_files("w"))


def test_rest_mesh_and_cached_flows_follow_the_config():
    wf = workflow_config(
        {
            "sequences": {
                "a": synthetic(refine={"enabled": True}, track={"cached_flow_first_iteration": True}),
                "b": synthetic(refine={"enabled": False}, track={"cached_flow_first_iteration": False}),
            }
        }
    )
    assert wf.rest_mesh("a") == "results/a/align/scan_refined.ply"
    assert wf.rest_mesh("b") == "results/b/align/scan_aligned.ply"
    assert wf.track_flow_inputs("a", "dis") == wf.flow_files("a", "dis")
    assert frames_folder(wf.track_flow_inputs("a", "dis")) == "results/a/flow/dis"
    assert wf.track_flow_inputs("b", "dis") == []


def test_evaluate_motions_override_and_report_targets():
    wf = workflow_config(
        {
            "sequences": {"w": synthetic(evaluate={"motions": {"mine/step_b": "elsewhere/motion.npz"}})},
            "report": {"methods": ["mine", "dis"]},
        }
    )
    assert wf.motion_file("w", "mine", "step_b") == "elsewhere/motion.npz"
    assert wf.motion_file("w", "dis", "step_b") == "results/w/dis/step_b/motion.npz"
    assert "motions" not in wf.evaluate_params("w")
    assert "methods" not in wf.report_params("w")
    variant = wf.report_variant("w")

    def nothing_is_produced(path):
        return False

    assert wf.motion_available("w", "mine", "step_b", nothing_is_produced)
    assert not wf.motion_available("w", "dis", "step_b", nothing_is_produced)
    targets = wf.report_targets(lambda path: path.startswith("results/"))
    assert f"results/w/dis/{variant}/metrics.json" in targets and "results/w/dis/report" in targets


def test_table1_rows_name_their_evaluations():
    wf = workflow_config({"sequences": {"w": synthetic()}, "table1": {"methods": ["dis"], "reference": "dis"}})
    rows = wf.table1_rows("w")
    assert [(r["method"], r["variant"]) for r in rows] == [("dis", "rawfl"), ("dis", "step_a"), ("dis", "step_b")]
    assert rows[0]["metrics"] == "results/w/dis/rawfl/metrics.json"
    assert rows[2]["per_frame"] == "results/w/dis/step_b/per_frame.csv"


def test_sequence_pattern_matches_only_the_given_sequences():
    import re

    wf = workflow_config({"sequences": {"a.b": synthetic()}})
    pattern = wf.sequence_pattern(["a.b"])
    assert re.fullmatch(pattern, "a.b") and not re.fullmatch(pattern, "aXb")
    assert re.fullmatch(wf.sequence_pattern([]), "a.b") is None


def test_max_frames_limits_one_methods_flows_tracking_inputs_and_flow_rules():
    """flow.max_frames {brox: 3} on a 6-frame sequence: brox's flows are pairs 0-1 only, its
    tracking reads 3 frames' silhouettes; dis keeps all 6 frames; a limit beyond the sequence
    (per-sequence override) is the whole sequence."""
    wf = workflow_config(
        {
            "sequences": {"w": synthetic(frames=6), "long": synthetic(frames=6, flow={"max_frames": {"brox": 50}})},
            "flow": {"max_frames": {"brox": 3}},
        }
    )
    assert wf.method_frames("w", "brox") == 3 and wf.method_frames("w", "dis") == 6
    assert wf.method_frames("long", "brox") == 6  # 50 > 6 frames: the whole sequence
    assert wf.flow_frames("w", "brox") == ["000000", "000001"]
    assert wf.flow_frames("w", "dis") == wf.flow_frames("w") == [f"{t:06d}" for t in range(5)]
    assert wf.flow_files("w", "brox", "cam00") == [
        "results/w/flow/brox/cam00/000000.exr",
        "results/w/flow/brox/cam00/000001.exr",
    ]
    assert len(wf.flow_files("w", "dis")) == 2 * 5
    brox = wf.track_inputs("w", "brox")
    assert len(brox["silhouettes"]) == 2 * 3 and brox["silhouettes"][-1] == "results/w/silhouettes/cam01/000002.png"
    assert len(wf.track_inputs("w", "dis")["silhouettes"]) == 2 * 6
    # one flow rule for the whole-sequence methods, one for the limited one
    groups = wf.flow_rule_groups("w", ["brox", "dis", "lk"])
    assert groups == [("", ["dis", "lk"], wf.flow_frames("w")), ("__brox", ["brox"], ["000000", "000001"])]
    assert wf.flow_rule_groups("long", ["brox", "dis"]) == [("", ["brox", "dis"], wf.flow_frames("long"))]


@pytest.mark.parametrize(
    "max_frames, problem",
    [
        ({"brox": 1}, "1 is less than the minimum of 2"),
        ({"borx": 3}, "did you mean 'brox'"),
        ({"dis": "5"}, "not of type"),
    ],
)
def test_max_frames_is_validated(max_frames, problem):
    from meshtrack.workflow.config import config_problem

    line = config_problem({"sequences": {"w": synthetic()}, "flow": {"max_frames": max_frames}}, SCHEMA)
    assert line is not None and line.startswith("config: flow.max_frames") and problem in line, line
    wf = workflow_config({"sequences": {"w": synthetic()}})
    over = WorkflowConfig({**wf.config, "sequences": {"w": synthetic(flow={"max_frames": max_frames})}}, SCHEMA)
    with pytest.raises(MeshtrackError, match=r"sequences\.w\.flow\.max_frames"):
        over.validate_overrides()
