from meshtrack.data.atomic import write_json, write_npz
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_markers

with stage(snakemake.log[0], "markers") as log:
    out = run_markers(
        snakemake.params.dataset,
        snakemake.input.aligned,
        snakemake.input.motion,
        snakemake.params.silhouettes,
        snakemake.params.markers,
    )
    write_npz(snakemake.output.segmentation, labels=out["labels"])
    write_json(snakemake.output.markers, out["json"])
