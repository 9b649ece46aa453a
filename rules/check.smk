rule check:
    """Summarise a dataset (cameras, frames, scan, calibration sanity) or fail clearly."""
    input:
        marker=lambda w: dataset_marker(w.seq),
    output:
        "results/{seq}/check.json",
    params:
        dataset=lambda w, input: dataset_of(input.marker),
        check=lambda w: stage_params(w.seq, "check"),
    log:
        "logs/{seq}/check.log",
    benchmark:
        "benchmarks/{seq}/check.tsv"
    threads: res("check", "threads", 1)
    resources:
        mem_mb=res("check", "mem_mb", 1000),
        runtime=res("check", "runtime", 10),
    script:
        "../workflow_scripts/check.py"
