"""export: the tracked sequence for other tools (meshtrack.workflow.stages.run_export)."""

from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_export

w, p = snakemake.wildcards, snakemake.params
with stage(snakemake.log[0], "export") as log:
    name = (w.seq, w.method, p.variant)
    run_export(p.dataset, snakemake.input.motion, snakemake.output[0], name, p.export, p.glb_normals, log)
