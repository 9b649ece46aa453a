from meshtrack.io import write_json
from meshtrack.mesh import write_ply
from meshtrack.pipeline import run_refine
from meshtrack.runtime import stage

with stage(snakemake.log[0], "refine") as log:
    p = snakemake.params
    out = run_refine(p.dataset, snakemake.input.aligned, p.silhouettes, p.refine, p.flow)
    write_json(snakemake.output.report, out["report"])
    write_ply(snakemake.output.mesh, out["vertices"], out["faces"])
