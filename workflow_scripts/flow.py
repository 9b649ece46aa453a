"""rule flow_<seq>: forward optical flow t -> t+1 of one camera with one method."""
from pathlib import Path

import cv2
import numpy as np

from meshtrack.dataset import Dataset
from meshtrack.errors import MeshtrackError
from meshtrack.exr import write_flow
from meshtrack.flow import compute_flow, METHODS
from meshtrack.runtime import Progress, stage

with stage(snakemake.log[0], "flow") as log:
    cv2.setNumThreads(int(snakemake.threads))
    method, cam = snakemake.params.method, snakemake.wildcards.cam
    params = snakemake.params.flow
    ds = Dataset(snakemake.params.dataset)
    if cam not in ds.cameras:
        raise MeshtrackError(f"{ds.root}: camera {cam!r} is not in the dataset (cameras: {ds.camera_names})")
    m = METHODS[method]
    log.info("%s, camera %s: %d frame pairs, method %s (%s input, %d threads), params %s", ds.root, cam,
             len(snakemake.output), method, "colour" if m.colour else "grey", snakemake.threads, params)
    progress = Progress(log, len(snakemake.output), "frame pair")
    cache = {}
    for out in snakemake.output:
        t = int(Path(out).stem)
        img0 = cache.pop(t, None)
        if img0 is None:
            img0 = ds.frame(cam, t)
        img1 = ds.frame(cam, t + 1)
        cache = {t + 1: img1}
        flow = compute_flow(method, img0, img1, params)
        write_flow(out, flow)
        mag = np.linalg.norm(flow, axis=2)
        finite = np.isfinite(mag)
        progress.step(f"{cam} {t:06d} -> {t + 1:06d}, median |flow| {np.median(mag[finite]) if finite.any() else float('nan'):.2f} px,"
                      f" max {mag[finite].max() if finite.any() else float('nan'):.1f} px, {(~finite).mean():.1%} NaN")
