"""hull: the visual hull of frame 0 (meshtrack.workflow.stages.run_hull)."""

from meshtrack.data.atomic import write_json
from meshtrack.data.mesh import write_ply
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_hull

with stage(snakemake.log[0], "hull") as log:
    p = snakemake.params
    out = run_hull(p.dataset, p.cameras, snakemake.input.masks, p.hull, log)
    write_ply(snakemake.output.mesh, out["vertices"], out["faces"])
    write_json(snakemake.output.stats, out["stats"])
