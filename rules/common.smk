# Shared by every file in rules/: the sequences, their datasets, per-sequence stage parameters,
# the DAG's paths and resources. Each function here is a thin wrapper; the logic (tested)
# is in meshtrack.workflow.config. The rule files define no functions of their own.
import sys

from meshtrack.errors import MeshtrackError
from meshtrack.imaging.flow import METHODS as FLOW_METHODS
from meshtrack.workflow.config import (
    TRACK_VARIANTS,
    WorkflowConfig,
    dataset_of,
    frames_folder,
    rule_suffixes,
)

WF = WorkflowConfig(config, workflow.source_path("../config/schema.yaml"))
# Before anything runs: per-sequence overrides, every sequence.yaml (through the dataset
# reader), every config value naming a method, camera, frame or reference, and the names
# of the per-sequence rules; one line each.
try:
    WF.validate_overrides()
    WF.check_names(FLOW_METHODS)
    SUFFIX = rule_suffixes(WF.sequences)  # per-sequence rules: flow_<suffix>, silhouettes_<suffix>
except MeshtrackError as _exc:
    sys.exit(f"meshtrack: {_exc}")
SEQS = WF.sequences


wildcard_constraints:
    seq="|".join(WF.escaped_sequences),
    cam=r"[A-Za-z0-9][A-Za-z0-9_.-]*",
    frame=r"\d{6}",


def dataset_dir(seq):
    """The dataset folder of a sequence (datasets/<seq> for synthetic ones and captures)."""
    return WF.dataset_dir(seq)


def dataset_marker(seq):
    """The file that stands for a sequence's dataset in the DAG: its sequence.yaml."""
    return WF.dataset_marker(seq)


def checked(seq):
    """The check stage's summary: an input of every rule that reads the dataset."""
    return WF.checked(seq)


def stage_params(seq, stage):
    """A stage's parameters for a sequence: top-level section with its overrides."""
    return WF.stage_params(seq, stage)


def res(rule_name, key, default):
    """A rule's resource: config.resources.<rule>.<key>, else the measured default."""
    return WF.resource(rule_name, key, default)


def is_produced(path):
    """Whether some rule of the workflow makes ``path`` (call it after every rule file is included)."""
    return any(r.is_producer(path) for r in workflow.rules)


def motion_file(seq, method, variant):
    """The motion.npz of (seq, method, variant): evaluate.motions, else the track stage's."""
    return WF.motion_file(seq, method, variant)


def silhouette_paths(seq, cams=None, frames=None):
    """The silhouettes stage's PNGs of a sequence (all cameras and frames unless given)."""
    return WF.silhouette_paths(seq, cams, frames)


def flow_files(seq, method, cam=None):
    """Every flow file of a method for a sequence (or one camera of it)."""
    return WF.flow_files(seq, method, cam)


def flow_targets():
    """What the default target asks of the flow stage."""
    return WF.flow_targets()


def report_targets():
    """What the default target asks of the evaluate and report stages."""
    return WF.report_targets(is_produced)
