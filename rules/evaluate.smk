# Metrics of a tracked motion. The motion comes from motion_file(): the track
# stage's results/<seq>/<method>/<variant>/motion.npz, or a motion named in
# evaluate.motions (evaluated without running the tracker).


rule evaluate:
    """Vertex error, volume change, MQLT, E_ov, iterations and time of one motion."""
    input:
        motion=lambda w: motion_file(w.seq, w.method, w.variant),
        dataset=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
        silhouettes=lambda w: WF.silhouette_files(w.seq),
    output:
        metrics="results/{seq}/{method}/{variant}/metrics.json",
        per_frame="results/{seq}/{method}/{variant}/per_frame.csv",
    wildcard_constraints:
        method=r"[A-Za-z0-9_]+",
        variant="|".join(TRACK_VARIANTS),
    params:
        dataset=lambda w, input: dataset_of(input.dataset),
        evaluate=lambda w: WF.evaluate_params(w.seq),
        silhouette_dir=lambda w, input: frames_folder(input.silhouettes),
        track_benchmark="benchmarks/{seq}/{method}/{variant}/track.tsv",
        flow_benchmarks=lambda w: WF.flow_benchmarks(w.seq, w.method),
    log:
        "logs/{seq}/{method}/{variant}/evaluate.log",
    benchmark:
        "benchmarks/{seq}/{method}/{variant}/evaluate.tsv"
    threads: res("evaluate", "threads", 2)
    resources:
        mem_mb=res("evaluate", "mem_mb", 3000),
        runtime=res("evaluate", "runtime", 60),
    script:
        "../workflow_scripts/evaluate.py"
