rule hull:
    """Visual hull of frame 0 by voxel carving, meshed with marching cubes."""
    input:
        marker=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
        masks=lambda w: [f"results/{w.seq}/silhouettes/{c}/000000.png" for c in WF.cameras(w.seq)],
    output:
        mesh="results/{seq}/hull/000000.ply",
        stats="results/{seq}/hull/000000.json",
    params:
        dataset=lambda w, input: dataset_of(input.marker),
        cameras=lambda w: WF.cameras(w.seq),
        hull=lambda w: stage_params(w.seq, "hull"),
    log:
        "logs/{seq}/hull.log",
    benchmark:
        "benchmarks/{seq}/hull.tsv"
    threads: res("hull", "threads", 2)
    resources:
        mem_mb=res("hull", "mem_mb", 3000),
        runtime=res("hull", "runtime", 20),
    script:
        "../workflow_scripts/hull.py"
