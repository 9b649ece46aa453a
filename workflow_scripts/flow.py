"""rule flow_<seq>: forward optical flow t -> t+1 of one camera with one method."""

from pathlib import Path

import cv2
import numpy as np

from meshtrack.data.dataset import Dataset
from meshtrack.data.flow_exr import write_flow
from meshtrack.errors import MeshtrackError
from meshtrack.imaging.flow import METHODS, compute_flow
from meshtrack.workflow.runtime import Progress, stage

with stage(snakemake.log[0], "flow") as log:
    cv2.setNumThreads(int(snakemake.threads))
    method, cam, params = snakemake.params.method, snakemake.wildcards.cam, snakemake.params.flow
    ds = Dataset(snakemake.params.dataset)
    if cam not in ds.cameras:
        raise MeshtrackError(f"{ds.root}: camera {cam!r} is not in the dataset (cameras: {ds.camera_names})")
    log.info(
        "%s, camera %s: %d frame pairs, method %s (%s input, %d OpenCV threads), params %s",
        ds.root,
        cam,
        len(snakemake.output),
        method,
        "colour" if METHODS[method].colour else "grey",
        cv2.getNumThreads(),
        params,
    )
    progress = Progress(log, len(snakemake.output), "frame pair")
    loaded = (None, None)  # (frame index, image): frame t+1 of one pair is frame t of the next
    for out in snakemake.output:
        t = int(Path(out).stem)
        img0 = loaded[1] if loaded[0] == t else ds.frame(cam, t)
        img1 = ds.frame(cam, t + 1)
        loaded = (t + 1, img1)
        flow = compute_flow(method, img0, img1, params)
        write_flow(out, flow)
        mag = np.linalg.norm(flow, axis=2)
        ok = np.isfinite(mag)
        progress.step(
            f"{cam} {t:06d} -> {t + 1:06d}: median |flow| "
            f"{np.median(mag[ok]) if ok.any() else float('nan'):.2f} px, max "
            f"{mag[ok].max() if ok.any() else float('nan'):.1f} px, {1 - ok.mean():.1%} NaN"
        )
