# Optical flow (meshtrack.imaging.flow): forward flow frame t -> t+1 of every camera, one job
# per (sequence, method, camera), and its end-point error against ground truth.
#
#   results/<seq>/flow/<method>/<camera>/<frame>.exr   frames 0 .. F-2 (rule flow_<seq>)
#   results/<seq>/flow/<method>/epe.json               sequences with GT flow (rule flow_epe)
#
# A job writes every frame pair of its camera, so its outputs are enumerated per
# sequence: one rule per sequence (named flow_<seq>), all alike. Downstream rules ask
# for flow_files(seq, method[, cam]) rather than naming these rules.
import re as _re
from pathlib import Path as _Path

from meshtrack.imaging.flow import METHODS as FLOW_METHODS


def flow_frames(seq):
    """The frames (6-digit strings) a forward flow starts from: 0 .. F-2."""
    return WF.frames(seq)[:-1]


def flow_files(seq, method, cam=None):
    """Every flow file of a method for a sequence (or one camera of it)."""
    cams = [cam] if cam is not None else WF.cameras(seq)
    return [f"results/{seq}/flow/{method}/{c}/{f}.exr" for c in cams for f in flow_frames(seq)]


def flow_methods(seq):
    """The methods rule all computes for a sequence (config flow.methods)."""
    return list(stage_params(seq, "flow")["methods"])


def has_gt_flow(seq):
    """Synthetic sequences ship ground-truth flow; a dataset on disk if it has
    ground_truth/flow/."""
    return WF.is_synthetic(seq) or (_Path(dataset_dir(seq)) / "ground_truth" / "flow").is_dir()


def flow_targets():
    """What rule all asks of this stage: epe.json where ground truth exists, else the flows."""
    out = []
    for seq in SEQS:
        if len(flow_frames(seq)) == 0:
            continue
        for method in flow_methods(seq):
            out += [f"results/{seq}/flow/{method}/epe.json"] if has_gt_flow(seq) else flow_files(seq, method)
    return out


def _flow_method_params(w):
    return stage_params(w.seq, "flow")[w.method]


_flow_rule_names = set()
for _seq in SEQS:
    if len(flow_frames(_seq)) == 0:
        continue  # a single frame has no frame pair
    _name = "flow_" + _re.sub(r"\W", "_", _seq)
    while _name in _flow_rule_names:
        _name += "_"
    _flow_rule_names.add(_name)

    rule:
        name:
            _name
        input:
            lambda w: dataset_marker(w.seq),
            check=lambda w: checked(w.seq),
        output:
            expand("results/{{seq}}/flow/{{method}}/{{cam}}/{frame}.exr", frame=flow_frames(_seq)),
        wildcard_constraints:
            seq=_re.escape(_seq),
            method="|".join(FLOW_METHODS),
        params:
            dataset=lambda w: dataset_dir(w.seq),
            method=lambda w: w.method,
            flow=_flow_method_params,
        log:
            "logs/{seq}/flow/{method}/{cam}.log",
        benchmark:
            "benchmarks/{seq}/flow/{method}/{cam}.tsv"
        group:
            "flow"
        threads: res("flow", "threads", 2)
        resources:
            mem_mb=res("flow", "mem_mb", 2000),
            runtime=res("flow", "runtime", 240),
        script:
            "../workflow_scripts/flow.py"


rule flow_epe:
    """End-point error of a method's flows inside the GT silhouettes, per camera and overall."""
    input:
        flows=lambda w: flow_files(w.seq, w.method),
        dataset=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
    output:
        "results/{seq}/flow/{method}/epe.json",
    wildcard_constraints:
        method="|".join(FLOW_METHODS),
    params:
        dataset=lambda w: dataset_dir(w.seq),
        method=lambda w: w.method,
    log:
        "logs/{seq}/flow/{method}/epe.log",
    benchmark:
        "benchmarks/{seq}/flow/{method}/epe.tsv"
    threads: res("flow_epe", "threads", 1)
    resources:
        mem_mb=res("flow_epe", "mem_mb", 1000),
        runtime=res("flow_epe", "runtime", 30),
    script:
        "../workflow_scripts/flow_epe.py"
