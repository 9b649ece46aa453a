# Synthetic sequences: datasets/<seq>/ (a complete dataset, ground truth included)
# for every sequence with a synthetic entry. Its sequence.yaml stands for the
# whole folder in the DAG (dataset_marker); the folder is written atomically.


rule synthesize:
    """Render a synthetic sequence (template, motion, cameras, images, ground truth)."""
    output:
        "datasets/{seq}/sequence.yaml",
    wildcard_constraints:
        seq=WF.sequence_pattern(WF.synthetic_sequences()),
    params:
        root=lambda w, output: dataset_of(output[0]),
        synthetic=lambda w: stage_params(w.seq, "synthetic"),
    log:
        "logs/{seq}/synthesize.log",
    benchmark:
        "benchmarks/{seq}/synthesize.tsv"
    threads: res("synthesize", "threads", 2)
    resources:
        mem_mb=res("synthesize", "mem_mb", 3000),
        runtime=res("synthesize", "runtime", 60),
    script:
        "../workflow_scripts/synthesize.py"
