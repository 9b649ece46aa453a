"""rule flow_epe: end-point error of a method's flows against the dataset's ground truth."""

from pathlib import Path

from meshtrack.data.atomic import write_json
from meshtrack.data.dataset import Dataset
from meshtrack.data.flow_exr import read_flow
from meshtrack.errors import DatasetError
from meshtrack.imaging.flow import OUTLIER_PX, flow_error_stats, summarize_errors
from meshtrack.workflow.runtime import stage

with stage(snakemake.log[0], "flow_epe") as log:
    ds = Dataset(snakemake.params.dataset)
    if not (ds.root / "ground_truth" / "flow").is_dir():
        raise DatasetError(
            ds.root / "ground_truth" / "flow", "ground-truth flow is missing: the flow of this dataset cannot be scored"
        )
    per_cam: dict[str, list[dict]] = {}
    per_frame: dict[str, dict[str, float]] = {}
    for path in snakemake.input.flows:
        path = Path(path)
        cam, t = path.parent.name, int(path.stem)
        est = read_flow(path)
        gt = ds.gt_flow(cam, t)
        if gt.shape != est.shape:
            raise DatasetError(
                ds.root / "ground_truth" / "flow" / cam / f"{t:06d}.exr",
                f"ground-truth flow is {gt.shape[1]}x{gt.shape[0]}, the frames are {est.shape[1]}x{est.shape[0]}",
            )
        s = flow_error_stats(est, gt, ds.gt_silhouette(cam, t))
        per_cam.setdefault(cam, []).append(s)
        per_frame.setdefault(cam, {})[f"{t:06d}"] = summarize_errors([s])["epe"]
    cams = {cam: summarize_errors(stats) for cam, stats in per_cam.items()}
    overall = summarize_errors([s for stats in per_cam.values() for s in stats])
    for cam, s in cams.items():
        log.info(
            "%s: EPE %.3f px, %.2f%% > %g px over %d pixels",
            cam,
            s["epe"],
            100 * s["outliers"],
            OUTLIER_PX,
            s["pixels"],
        )
    log.info(
        "%s overall: EPE %.3f px, %.2f%% > %g px",
        snakemake.params.method,
        overall["epe"],
        100 * overall["outliers"],
        OUTLIER_PX,
    )
    write_json(
        snakemake.output[0],
        {
            "method": snakemake.params.method,
            "dataset": str(ds.root),
            "outlier_px": OUTLIER_PX,
            "region": "ground-truth silhouette of the source frame, where the ground-truth flow is finite",
            "overall": overall,
            "per_camera": cams,
            "per_frame_epe": per_frame,
        },
    )
