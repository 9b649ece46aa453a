"""silhouettes: every frame's silhouette of one camera (meshtrack.imaging.silhouettes)."""

from pathlib import Path

import numpy as np

from meshtrack.data.atomic import write_json, write_mask
from meshtrack.data.dataset import Dataset
from meshtrack.errors import MeshtrackError
from meshtrack.imaging.silhouettes import CameraSilhouettes
from meshtrack.workflow.runtime import Progress, stage

with stage(snakemake.log[0], "silhouettes") as log:
    cam = snakemake.wildcards.cam
    ds = Dataset(snakemake.params.dataset)
    if cam not in ds.cameras:
        raise MeshtrackError(f"camera {cam!r} is not in {ds.root / 'sequence.yaml'} (cameras: {ds.camera_names})")
    outputs = {int(Path(p).stem): p for p in snakemake.output.masks}
    if sorted(outputs) != list(range(ds.num_frames)):
        raise MeshtrackError(
            f"{ds.root / 'sequence.yaml'} says {ds.num_frames} frames but the workflow "
            f"expected {len(outputs)}: the dataset changed since the run was planned; "
            "run again"
        )
    sil = CameraSilhouettes(ds, cam, snakemake.params.silhouettes)
    if sil.from_dataset:
        log.info("camera %s: using the dataset's own silhouettes", cam)
    else:
        t = sil.thresholds
        log.info(
            "camera %s: thresholds chroma %.2f, brightness %.2f (%s; noise: chroma mode %.2f, "
            "spread %.2f; brightness spread %.2f)",
            cam,
            t.chroma,
            t.brightness,
            "estimated" if t.estimated else "from config",
            t.chroma_mode,
            t.chroma_spread,
            t.brightness_spread,
        )
    progress = Progress(log, ds.num_frames)
    areas = []
    for frame in range(ds.num_frames):
        mask = sil(frame)
        write_mask(outputs[frame], mask)
        areas.append(float(mask.mean()))
        if frame % 25 == 24 or frame == ds.num_frames - 1:
            progress.step(f"silhouette covers {areas[-1]:.1%}", n=frame + 1 - progress.done)
    write_json(
        snakemake.output.stats,
        {
            "camera": cam,
            "source": "dataset" if sil.from_dataset else "background subtraction",
            "thresholds": None if sil.thresholds is None else sil.thresholds.to_dict(),
            "area_fraction": {"min": min(areas), "mean": float(np.mean(areas)), "max": max(areas), "per_frame": areas},
        },
    )
