# Helpers shared by every rule file: sequences, their datasets, per-sequence
# stage parameters, and resources. Keep the logic in meshtrack.workflow_config.
from meshtrack.workflow_config import WorkflowConfig

WF = WorkflowConfig(config, workflow.source_path("../config/schema.yaml"))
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


def stage_params(seq, stage):
    """A stage's parameters for a sequence: top-level section with its overrides."""
    return WF.stage_params(seq, stage)


def res(rule_name, key, default):
    """A rule's resource from config.resources.<rule>.<key>, else the measured default."""
    return WF.resource(rule_name, key, default)
