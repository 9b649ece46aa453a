"""report: a tracked sequence's report page (meshtrack.workflow.stages.run_report)."""

from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_report

w, p, i = snakemake.wildcards, snakemake.params, snakemake.input
with stage(snakemake.log[0], "report") as log:
    run_report(
        p.dataset,
        i.motion,
        i.metrics,
        i.per_frame,
        p.silhouette_dir,
        snakemake.output[0],
        (w.seq, w.method, p.variant),
        p.report,
        p.export,
        threads=snakemake.threads,
        log=log,
    )
