"""align: the similarity taking the scan onto the subject of frame 0 (meshtrack.workflow.stages.run_align)."""

from meshtrack.data.atomic import write_json
from meshtrack.data.mesh import write_ply
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_align

with stage(snakemake.log[0], "align") as log:
    p, i = snakemake.params, snakemake.input
    out = run_align(p.dataset, p.cameras, i.masks, i.hull, i.hull_stats, p.align, p.hull, log)
    write_ply(snakemake.output.scan, out["vertices"], out["faces"])
    write_json(snakemake.output.transform, out["json"])
