from meshtrack.data.atomic import write_json
from meshtrack.data.dataset import Dataset
from meshtrack.data.dataset_check import summarize
from meshtrack.workflow.runtime import stage

with stage(snakemake.log[0], "check") as log:
    p = snakemake.params.check
    ds = Dataset(snakemake.params.dataset)
    summary = summarize(ds, decode_all=p["decode_all"], min_cameras=p["min_cameras"])
    log.info(
        "%d cameras (%s), %d frames, scan %d vertices / %d faces",
        len(summary["cameras"]),
        ", ".join(summary["image_sizes"]),
        summary["frames"],
        summary["scan"]["vertices"],
        summary["scan"]["faces"],
    )
    write_json(snakemake.output[0], summary)
