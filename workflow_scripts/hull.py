"""hull: the visual hull of frame 0 (meshtrack.alignment.hull)."""

from meshtrack.alignment.hull import silhouette_consistency, visual_hull
from meshtrack.data.atomic import write_json
from meshtrack.data.dataset import Dataset, read_mask
from meshtrack.data.mesh import write_ply
from meshtrack.workflow.runtime import stage

with stage(snakemake.log[0], "hull") as log:
    ds = Dataset(snakemake.params.dataset, check_frames=False)
    names = list(snakemake.params.cameras)
    cameras = [ds.cameras[n] for n in names]
    masks = [read_mask(p) for p in snakemake.input.masks]
    hull = visual_hull(cameras, masks, snakemake.params.hull, log)
    consistency = silhouette_consistency(hull, cameras, masks)
    for n in names:
        c = consistency[n]
        log.info("camera %s: the hull covers %.1f%% of its silhouette (IoU %.3f)", n, 100 * c["coverage"], c["iou"])
        if c["coverage"] < 0.9:
            log.warning(
                "camera %s: the hull covers only %.0f%% of its silhouette: the other cameras carve "
                "away what it sees, so its calibration or its mask is likely wrong (hull.tolerance "
                "lets the hull ignore it; see align/overlay/%s.png)",
                n,
                100 * c["coverage"],
                n,
            )
    stats = dict(hull.stats, cameras=names, per_camera=consistency)
    log.info(
        "hull: volume %.4f m^3, extent %s m, %d vertices, %d faces",
        stats["volume_m3"],
        [round(x, 3) for x in stats["extent_m"]],
        stats["vertices"],
        stats["faces"],
    )
    write_ply(snakemake.output.mesh, hull.vertices, hull.faces)
    write_json(snakemake.output.stats, stats)
