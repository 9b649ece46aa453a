"""ingest: a capture (videos or image folders, a calibration) as a dataset folder (meshtrack.data.ingest)."""

from meshtrack.data.ingest import ingest
from meshtrack.workflow.runtime import stage

with stage(snakemake.log[0], "ingest") as log:
    r = ingest(
        snakemake.params.root,
        snakemake.params.capture,
        silhouettes=snakemake.params.silhouettes,
        hull=snakemake.params.hull,
    )
    log.info(
        "wrote %s: %d cameras, %d frames at %g fps, template %s (%d vertices)",
        snakemake.params.root,
        len(r["cameras"]),
        r["frames"],
        r["fps"],
        r["template"]["source"],
        r["template"]["vertices"],
    )
