# The last touch of the initial alignment (paper 3.1): the flow-driven Laplacian
# scheme corrects subtle pose differences of the aligned scan at frame 0.
#
#   results/<seq>/align/scan_refined.ply   the model of frame 0 every later stage starts from
#   results/<seq>/align/refine.json        E_ov before/after (and frame-0 error with ground truth)
#
# Which model the later stages start from (refined or aligned): WF.rest_mesh.


rule refine:
    """Flow-driven Laplacian correction of the aligned scan at frame 0 (paper 3.1)."""
    input:
        dataset=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
        aligned="results/{seq}/align/scan_aligned.ply",
        silhouettes=lambda w: silhouette_paths(w.seq, frames=[WF.frames(w.seq)[0]]),
    output:
        mesh="results/{seq}/align/scan_refined.ply",
        report="results/{seq}/align/refine.json",
    params:
        dataset=lambda w, input: dataset_of(input.dataset),
        silhouettes=lambda w, input: frames_folder(input.silhouettes),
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
