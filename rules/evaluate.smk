# Metrics of a tracked motion. The motion comes from motion_file(): the track
# stage's results/<seq>/<method>/<variant>/motion.npz, or a motion named in
# evaluate.motions (evaluated without running the tracker).
import os

TRACK_VARIANTS = ["rawfl", "step_a", "step_b"]


def evaluate_params(seq):
    """The evaluate section for a sequence, without the motions map (an input, not a parameter)."""
    return {k: v for k, v in stage_params(seq, "evaluate").items() if k != "motions"}


def motion_file(seq, method, variant):
    """The motion.npz of (seq, method, variant): evaluate.motions if it names one, else the track stage's."""
    override = stage_params(seq, "evaluate")["motions"].get(f"{method}/{variant}")
    return override if override else f"results/{seq}/{method}/{variant}/motion.npz"


def motion_available(seq, method, variant):
    """Whether the workflow can provide that motion: configured in evaluate.motions, or some
    rule (the track stage's) produces it. Call it after every rule file is included."""
    if stage_params(seq, "evaluate")["motions"].get(f"{method}/{variant}"):
        return True
    path = motion_file(seq, method, variant)
    return any(r.is_producer(path) for r in workflow.rules)


def silhouette_dir(seq):
    """The folder of <camera>/<frame>.png masks E_ov is measured against (evaluate.silhouettes)."""
    if evaluate_params(seq)["silhouettes"] == "ground_truth":
        return os.path.join(dataset_dir(seq), "ground_truth", "silhouettes")
    return f"results/{seq}/silhouettes"


def silhouette_files(seq):
    base = silhouette_dir(seq)
    return [f"{base}/{cam}/{frame}.png" for cam in WF.cameras(seq) for frame in WF.frames(seq)]


def flow_benchmarks(seq, method):
    """The flow stage's benchmark TSVs of a method, one per camera (rules/flow.smk)."""
    return [f"benchmarks/{seq}/flow/{method}/{cam}.tsv" for cam in WF.cameras(seq)]


rule evaluate:
    """Vertex error, volume change, MQLT, E_ov, iterations and time of one motion."""
    input:
        motion=lambda w: motion_file(w.seq, w.method, w.variant),
        dataset=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
        silhouettes=lambda w: silhouette_files(w.seq),
    output:
        metrics="results/{seq}/{method}/{variant}/metrics.json",
        per_frame="results/{seq}/{method}/{variant}/per_frame.csv",
    wildcard_constraints:
        method=r"[A-Za-z0-9_]+",
        variant="|".join(TRACK_VARIANTS),
    params:
        dataset=lambda w: dataset_dir(w.seq),
        evaluate=lambda w: evaluate_params(w.seq),
        silhouette_dir=lambda w: silhouette_dir(w.seq),
        track_benchmark="benchmarks/{seq}/{method}/{variant}/track.tsv",
        flow_benchmarks=lambda w: flow_benchmarks(w.seq, w.method),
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
