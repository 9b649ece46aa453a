# Helpers shared by every rule file: sequences, their datasets, per-sequence
# stage parameters, and resources. Keep the logic in meshtrack.workflow.config.
import sys

from meshtrack.errors import MeshtrackError
from meshtrack.imaging.flow import METHODS as _FLOW_METHODS
from meshtrack.workflow.config import WorkflowConfig

WF = WorkflowConfig(config, workflow.source_path("../config/schema.yaml"))
# Before anything runs: per-sequence overrides, every sequence.yaml (through the dataset
# reader) and every config value naming a method, camera, frame or reference; one line each.
try:
    WF.validate_overrides()
    WF.check_names(_FLOW_METHODS)
except MeshtrackError as _exc:
    sys.exit(f"meshtrack: {_exc}")
SEQS = WF.sequences


wildcard_constraints:
    seq="|".join(WF.escaped_sequences),
    cam=r"[A-Za-z0-9][A-Za-z0-9_.-]*",
    frame=r"\d{6}",


def dataset_dir(seq):
    """The dataset folder of a sequence (datasets/<seq> for synthetic ones)."""
    return WF.dataset_dir(seq)


def dataset_marker(seq):
    """The file that stands for a sequence's dataset in the DAG: its sequence.yaml."""
    return WF.dataset_marker(seq)


def checked(seq):
    """The check stage's summary (rules/check.smk): an input of every rule that reads the
    dataset, so that nothing (flow, silhouettes, ...) starts before the dataset passed the door."""
    return f"results/{seq}/check.json"


def stage_params(seq, stage):
    """A stage's parameters for a sequence: top-level section with its overrides."""
    return WF.stage_params(seq, stage)


def res(rule_name, key, default):
    """A rule's resource from config.resources.<rule>.<key>, else the measured default.

    Every rule declares threads: res("<rule>", "threads", n) and resources
    mem_mb=res("<rule>", "mem_mb", m), runtime=res("<rule>", "runtime", minutes),
    the defaults sized at the paper's scale (bench/size_resources.py turns a
    measured run's benchmarks into them). A default may be a function of the
    wildcards (e.g. runtime growing with WF.num_frames(w.seq)). A rule with many
    small jobs (per camera, per frame chunk) also declares group: "<rule>" so
    that a cluster profile can bundle them (profiles/slurm: group-components).
    """
    return WF.resource(rule_name, key, default)
