"""The check stage: a dataset's summary, and the sanity tests a tracker needs.

:func:`summarize` returns a JSON-ready dict (cameras, frames, image sizes, scan
size and bounding box, the scene centre and whether every camera sees it) or
raises DatasetError / MeshtrackError naming what is wrong.
"""
from __future__ import annotations

import numpy as np

from .cameras import mean_up, scene_center
from .dataset import Dataset
from .errors import DatasetError
from .mesh import edges


def summarize(ds: Dataset, decode_all: bool = True, min_cameras: int = 2) -> dict:
    cams = list(ds.cameras.values())
    calib = ds.root / "calibration"
    if len(cams) < min_cameras:
        raise DatasetError(ds.root / "sequence.yaml",
                           f"lists {len(cams)} camera(s); at least {min_cameras} are needed")
    if decode_all:
        ds.validate_all()
    V, F = ds.scan
    centre = scene_center(cams)
    up = mean_up(cams)
    cam_rows, blind = [], []
    for cam in cams:
        uv, depth = cam.project(centre[None])
        sees = bool(depth[0] > 0 and cam.in_image(uv)[0])
        if not sees:
            blind.append(cam.name)
        cam_rows.append({
            "name": cam.name, "model": cam.model, "width": cam.width, "height": cam.height,
            "params": cam.params.tolist(), "center": cam.center.tolist(),
            "distance_to_scene_center": float(np.linalg.norm(cam.center - centre)),
            "scene_center_pixel": uv[0].tolist(), "sees_scene_center": sees,
        })
    if blind:
        raise DatasetError(calib, f"camera(s) {', '.join(blind)} do not see the scene centre "
                                  f"{np.round(centre, 3).tolist()} (where the other cameras' optical axes "
                                  "meet): their poses are probably wrong (check cam_from_world is world "
                                  "to camera, COLMAP convention)")
    e = edges(F)
    elen = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    lo, hi = V.min(axis=0), V.max(axis=0)
    return {
        "dataset": str(ds.root),
        "format": ds.info.format,
        "fps": ds.info.fps,
        "frames": ds.num_frames,
        "subject": ds.info.subject,
        "cameras": cam_rows,
        "image_sizes": sorted({f"{c.width}x{c.height}" for c in cams}),
        "frames_decoded": bool(decode_all),
        "has_background": all(ds.background_path(c) is not None for c in ds.camera_names),
        "has_silhouettes": ds.has_silhouettes,
        "has_ground_truth": ds.has_ground_truth,
        "scan": {
            "vertices": int(len(V)), "faces": int(len(F)),
            "bbox_min": lo.tolist(), "bbox_max": hi.tolist(), "extent": (hi - lo).tolist(),
            "diagonal": float(np.linalg.norm(hi - lo)),
            "mean_edge_length": float(elen.mean()),
        },
        "scene": {"center": centre.tolist(), "up": up.tolist(),
                  "camera_distance_mean": float(np.mean([r["distance_to_scene_center"] for r in cam_rows]))},
    }
