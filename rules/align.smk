rule align:
    """Similarity registration of the scan to frame 0: coarse start, ICP with scale, silhouettes."""
    input:
        marker=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
        hull="results/{seq}/hull/000000.ply",
        hull_stats="results/{seq}/hull/000000.json",
        masks=lambda w: [f"results/{w.seq}/silhouettes/{c}/000000.png" for c in WF.cameras(w.seq)],
    output:
        scan="results/{seq}/align/scan_aligned.ply",
        transform="results/{seq}/align/transform.json",
    params:
        dataset=lambda w, input: dataset_of(input.marker),
        cameras=lambda w: WF.cameras(w.seq),
        align=lambda w: stage_params(w.seq, "align"),
        hull=lambda w: stage_params(w.seq, "hull"),
    log:
        "logs/{seq}/align.log",
    benchmark:
        "benchmarks/{seq}/align.tsv"
    threads: res("align", "threads", 2)
    resources:
        mem_mb=res("align", "mem_mb", 3000),
        runtime=res("align", "runtime", 30),
    script:
        "../workflow_scripts/align.py"


rule align_overlay:
    """Frame 0 of one camera with the aligned scan's silhouette contour drawn over it."""
    input:
        marker=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
        scan="results/{seq}/align/scan_aligned.ply",
        mask="results/{seq}/silhouettes/{cam}/000000.png",
    output:
        "results/{seq}/align/overlay/{cam}.png",
    params:
        dataset=lambda w, input: dataset_of(input.marker),
        align=lambda w: stage_params(w.seq, "align"),
    log:
        "logs/{seq}/align_overlay/{cam}.log",
    benchmark:
        "benchmarks/{seq}/align_overlay/{cam}.tsv"
    threads: res("align_overlay", "threads", 1)
    resources:
        mem_mb=res("align_overlay", "mem_mb", 1000),
        runtime=res("align_overlay", "runtime", 5),
    script:
        "../workflow_scripts/align_overlay.py"
