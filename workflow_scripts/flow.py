"""rule flow_<seq>: forward optical flow t -> t+1 of one camera with one method (meshtrack.workflow.stages.run_flow)."""

from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_flow

with stage(snakemake.log[0], "flow") as log:
    p = snakemake.params
    run_flow(
        p.dataset,
        snakemake.wildcards.cam,
        p.method,
        p.flow,
        snakemake.output,
        snakemake.threads,
        log,
        silhouettes_dir=p.silhouettes,
        roi_dilation_px=p.roi_dilation_px,
    )
