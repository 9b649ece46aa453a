from meshtrack.data.atomic import write_json
from meshtrack.data.mesh import write_ply
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_refine

with stage(snakemake.log[0], "refine") as log:
    p = snakemake.params
    out = run_refine(p.dataset, snakemake.input.aligned, p.silhouettes, p.refine, p.flow)
    write_json(snakemake.output.report, out["report"])
    write_ply(snakemake.output.mesh, out["vertices"], out["faces"])
