# Optical flow (meshtrack.imaging.flow): forward flow frame t -> t+1 of every camera, one job
# per (sequence, method, camera), and its end-point error against ground truth.
#
#   results/<seq>/flow/<method>/<camera>/<frame>.exr   frames 0 .. F-2 (rule flow_<seq>; N-2 for a method flow.max_frames limits)
#   results/<seq>/flow/<method>/epe.json               sequences with GT flow (rule flow_epe)
#
# A job writes every frame pair of its camera, so its outputs are enumerated per
# sequence: one rule per sequence (named flow_<suffix>, SUFFIX of rules/common.smk), all
# alike, and one more per method that flow.max_frames limits (flow_<suffix>__<method>: its
# frame pairs only; WF.flow_rule_groups). Downstream rules ask for flow_files(seq, method[, cam])
# rather than naming these rules.


for _seq in SEQS:
    for _group, _methods, _frames in WF.flow_rule_groups(_seq, FLOW_METHODS):

        rule:
            name:
                f"flow_{SUFFIX[_seq]}{_group}"
            input:
                marker=lambda w: dataset_marker(w.seq),
                check=lambda w: checked(w.seq),
                silhouettes=lambda w: (
                    WF.method_silhouette_paths(w.seq, w.method, [w.cam])
                    if stage_params(w.seq, "flow")["roi_dilation_px"] > 0
                    else []
                ),
            output:
                expand("results/{{seq}}/flow/{{method}}/{{cam}}/{frame}.exr", frame=_frames),
            wildcard_constraints:
                seq=WF.sequence_pattern([_seq]),
                method="|".join(_methods),
            params:
                dataset=lambda w, input: dataset_of(input.marker),
                method=lambda w: w.method,
                flow=lambda w: stage_params(w.seq, "flow")[w.method],
                silhouettes=lambda w, input: frames_folder(input.silhouettes),
                roi_dilation_px=lambda w: stage_params(w.seq, "flow")["roi_dilation_px"],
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
        dataset=lambda w, input: dataset_of(input.dataset),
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
