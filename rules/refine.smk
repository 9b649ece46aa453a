# The last touch of the initial alignment (paper 3.1): the flow-driven Laplacian
# scheme corrects subtle pose differences of the aligned scan at frame 0.
#
#   results/<seq>/align/scan_refined.ply   the model of frame 0 every later stage starts from
#   results/<seq>/align/refine.json        E_ov before/after (and frame-0 error with ground truth)


def rest_mesh(seq):
    """The model of frame 0 the tracking stages start from: refined, or the aligned scan."""
    if stage_params(seq, "refine")["enabled"]:
        return f"results/{seq}/align/scan_refined.ply"
    return f"results/{seq}/align/scan_aligned.ply"


rule refine:
    input:
        dataset=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
        aligned="results/{seq}/align/scan_aligned.ply",
        silhouettes=lambda w: silhouette_paths(w.seq, frames=[WF.frames(w.seq)[0]]),
    output:
        mesh="results/{seq}/align/scan_refined.ply",
        report="results/{seq}/align/refine.json",
    params:
        dataset=lambda w: dataset_dir(w.seq),
        silhouettes=lambda w: f"results/{w.seq}/silhouettes",
        refine=lambda w: stage_params(w.seq, "refine"),
        flow=lambda w: stage_params(w.seq, "flow")[stage_params(w.seq, "refine")["method"]],
    log:
        "logs/{seq}/refine.log",
    benchmark:
        "benchmarks/{seq}/refine.tsv"
    threads: res("refine", "threads", 2)
    resources:
        mem_mb=res("refine", "mem_mb", 4000),
        runtime=res("refine", "runtime", 30),
    script:
        "../workflow_scripts/refine.py"
