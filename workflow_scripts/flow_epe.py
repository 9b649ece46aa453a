"""rule flow_epe: end-point error of a method's flows against the ground truth (meshtrack.workflow.stages.run_flow_epe)."""

from meshtrack.data.atomic import write_json
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_flow_epe

with stage(snakemake.log[0], "flow_epe") as log:
    p = snakemake.params
    write_json(snakemake.output[0], run_flow_epe(p.dataset, snakemake.input.flows, p.method, log))
