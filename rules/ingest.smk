# Captures: datasets/<seq>/ (a dataset folder, DATASET.md) made from the videos or image
# folders and the calibration of every sequence with a capture entry (meshtrack.data.ingest).
# Its sequence.yaml stands for the whole folder in the DAG; the folder is written atomically.


rule ingest:
    """Decode, check and write a capture as a dataset (frames, calibration, plates, template)."""
    input:
        lambda w: WF.capture_inputs(w.seq),
    output:
        "datasets/{seq}/sequence.yaml",
    wildcard_constraints:
        seq=WF.sequence_pattern(WF.capture_sequences()),
    params:
        root=lambda w, output: dataset_of(output[0]),
        capture=lambda w: stage_params(w.seq, "capture"),
        silhouettes=lambda w: stage_params(w.seq, "silhouettes"),
        hull=lambda w: stage_params(w.seq, "hull"),
    log:
        "logs/{seq}/ingest.log",
    benchmark:
        "benchmarks/{seq}/ingest.tsv"
    threads: res("ingest", "threads", 1)
    resources:
        mem_mb=res("ingest", "mem_mb", 4000),
        runtime=res("ingest", "runtime", 60),
    script:
        "../workflow_scripts/ingest.py"
