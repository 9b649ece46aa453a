"""align: the similarity taking the scan onto the subject of frame 0 (meshtrack.alignment.align)."""

import json
from pathlib import Path

from meshtrack.alignment.align import DEFAULTS, align_scan, disagreeing_cameras, fit_verdict, overlap_errors
from meshtrack.alignment.hull import camera_outliers
from meshtrack.data.atomic import write_json
from meshtrack.data.dataset import Dataset, read_mask
from meshtrack.data.mesh import read_mesh, write_ply
from meshtrack.defaults import with_defaults
from meshtrack.evaluation.metrics import signed_volume
from meshtrack.workflow.runtime import stage

with stage(snakemake.log[0], "align") as log:
    ds = Dataset(snakemake.params.dataset, check_frames=False)
    names = list(snakemake.params.cameras)
    cameras = [ds.cameras[n] for n in names]
    masks = [read_mask(p) for p in snakemake.input.masks]
    V, F = ds.scan
    HV, HF = read_mesh(snakemake.input.hull)
    hull_stats = json.loads(open(snakemake.input.hull_stats).read())
    log.info(
        "scan %d vertices, %d faces; hull %d faces, volume %.4f m^3", len(V), len(F), len(HF), hull_stats["volume_m3"]
    )
    a = align_scan(V, F, HV, HF, cameras, masks, snakemake.params.align, log, scan_path=ds.root / "scan.ply")
    errors, _ = overlap_errors(a.vertices, F, cameras, masks)
    log.info("aligned: scale %.5f, overlap error (XOR / silhouette area, all cameras) %.4f", a.scale, errors["total"])
    for n in names:
        log.info("camera %s: overlap error %.4f, IoU %.4f", n, errors[n]["relative"], errors[n]["iou"])
    # a poor fit stops before the overlays exist: point at the silhouette the stage read
    see = str(Path(snakemake.input.masks[0]).parent.parent / "{camera}" / "000000.png")
    outliers = None
    if errors["total"] > with_defaults(DEFAULTS, snakemake.params.align)["max_overlap_error"] or disagreeing_cameras(
        {n: errors[n]["relative"] for n in names}
    ):
        # the joint fit is dragged by a bad camera: the leave-one-out hulls say which one it is
        outliers = camera_outliers(cameras, masks, snakemake.params.hull)
        log.info("silhouette consistency: %s", outliers["line"])
    verdict = fit_verdict(errors, names, snakemake.params.align, see, log, outliers)
    out = a.to_dict()
    out.update(
        {
            "overlap_error": errors["total"],
            "per_camera": {n: errors[n] for n in names},
            "poor_fit": verdict["poor_fit"],
            "disagreeing_cameras": verdict["disagreeing_cameras"],
            "silhouette_consistency": outliers,
            "hull": {k: hull_stats[k] for k in ("volume_m3", "extent_m", "resolution", "faces")},
            # enclosed volume of the aligned scan (meaningful when the scan is closed)
            "scan_volume_m3": abs(signed_volume(a.vertices, F)),
        }
    )
    write_ply(snakemake.output.scan, a.vertices, F)
    write_json(snakemake.output.transform, out)
