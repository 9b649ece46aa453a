"""evaluate: the metrics of one tracked motion (meshtrack.workflow.stages.run_evaluate)."""

from meshtrack.evaluation.evaluate import write_metrics_json, write_per_frame_csv
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_evaluate

w, p = snakemake.wildcards, snakemake.params
with stage(snakemake.log[0], "evaluate") as log:
    summary, columns = run_evaluate(
        p.dataset,
        snakemake.input.motion,
        p.silhouette_dir,
        (w.seq, w.method, w.variant),
        p.evaluate,
        p.track_benchmark,
        p.flow_benchmarks,
        snakemake.threads,
        log,
    )
    write_per_frame_csv(snakemake.output.per_frame, columns)
    write_metrics_json(snakemake.output.metrics, summary)
