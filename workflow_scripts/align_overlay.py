"""align_overlay: frame 0 of one camera with the aligned scan's contour (meshtrack.workflow.stages.run_align_overlay)."""

from meshtrack.data.atomic import write_image
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_align_overlay

with stage(snakemake.log[0], "align_overlay") as log:
    i = snakemake.input
    image = run_align_overlay(snakemake.params.dataset, snakemake.wildcards.cam, i.scan, i.mask, log)
    write_image(snakemake.output[0], image)
