"""silhouettes: every frame's silhouette of one camera (meshtrack.workflow.stages.run_silhouettes)."""

from meshtrack.data.atomic import write_json
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_silhouettes

with stage(snakemake.log[0], "silhouettes") as log:
    p = snakemake.params
    stats = run_silhouettes(p.dataset, snakemake.wildcards.cam, p.silhouettes, snakemake.output.masks, log)
    write_json(snakemake.output.stats, stats)
