"""The check stage: a dataset's summary, and the sanity tests a tracker needs.

:func:`summarize` returns a JSON-ready dict (cameras, frames, image sizes, scan
size and bounding box, the scene centre and whether every camera sees it, and
the warnings about what the pipeline handles but the user should know) or
raises DatasetError / MeshtrackError naming what is wrong.

The dataset reader (meshtrack.data.dataset) already refuses, whenever any stage
opens a dataset: a bad sequence.yaml, a COLMAP model with wrong parameter
counts or implausible intrinsics, frames, plates and masks of the wrong size or
stored unlike the rest of their camera, a greyscale plate behind colour frames.
The check stage adds what needs decoding or the scan: every frame, plate and
mask decoded (12-bit data in 16-bit PNGs, 0/1 masks), the scan's topology
(:func:`scan_topology`), the cameras' view of the scene.
"""

from __future__ import annotations

import logging

import numpy as np

from meshtrack.data.cameras import mean_up, scene_center
from meshtrack.data.dataset import Dataset, model_camera_names
from meshtrack.data.mesh import edges
from meshtrack.errors import DatasetError
from meshtrack.geometry.laplacian import boundary_edges, connected_components

log = logging.getLogger("meshtrack.data.dataset_check")

SOUP_FRACTION = 0.1  # a scan with more than this fraction of faces sharing no edge is a triangle soup


def scan_topology(V: np.ndarray, F: np.ndarray) -> dict:
    """Counts of what can be wrong with a triangle mesh (vectorised):

    repeated-index faces (a vertex twice), zero-area faces (distinct indices,
    collinear corners), non-manifold edges (used by more than two faces),
    boundary edges (used by one), isolated faces (sharing no edge with another
    face), connected components and their smallest size, unreferenced vertices.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    area2 = np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    scale = max(float(np.ptp(V, axis=0).max()), 1e-12)
    zero_area = (area2 <= 1e-12 * scale * scale) & ~repeated
    good = F[~repeated]
    und = np.sort(np.stack([good, np.roll(good, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    uniq, inv, count = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    per_face = count[inv.ravel()].reshape(-1, 3)
    isolated = (per_face == 1).all(axis=1)
    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    n_comp, labels = connected_components(good, len(V)) if len(good) else (len(V), np.arange(len(V)))
    sizes = np.bincount(labels[used], minlength=n_comp)
    sizes = sizes[sizes > 0]
    nm = uniq[count > 2]
    return {
        "repeated_index_faces": int(repeated.sum()),
        "first_repeated_index_face": int(np.argmax(repeated)) if repeated.any() else None,
        "zero_area_faces": int(zero_area.sum()),
        "non_manifold_edges": int(len(nm)),
        "first_non_manifold_edge": nm[0].tolist() if len(nm) else None,
        "boundary_edges": int(len(boundary_edges(good))) if len(good) else 0,
        "isolated_faces": int(isolated.sum()),
        "components": int(len(sizes)),
        "smallest_component_vertices": int(sizes.min()) if len(sizes) else 0,
        "unreferenced_vertices": int((~used).sum()),
        "first_unreferenced_vertex": int(np.argmax(~used)) if (~used).any() else None,
    }


def check_scan_topology(path, V: np.ndarray, F: np.ndarray) -> tuple[dict, list[str]]:
    """Refuse (DatasetError naming scan.ply) what the pipeline cannot use; return the
    topology and warnings about what it handles (open boundaries, several pieces,
    zero-area slivers)."""
    t = scan_topology(V, F)
    n = len(F)
    if t["repeated_index_faces"]:
        raise DatasetError(
            path,
            f"{t['repeated_index_faces']} of {n} faces use a vertex twice (first: face "
            f"{t['first_repeated_index_face']}): remove these degenerate faces",
        )
    if t["isolated_faces"] > SOUP_FRACTION * n:
        raise DatasetError(
            path,
            f"{t['isolated_faces']} of {n} faces share no edge with another face: a "
            "triangle soup, not a connected surface; merge duplicate vertices "
            "(e.g. trimesh merge_vertices, MeshLab 'Merge Close Vertices')",
        )
    if t["non_manifold_edges"]:
        a, b = t["first_non_manifold_edge"]
        raise DatasetError(
            path,
            f"{t['non_manifold_edges']} edges are shared by more than two faces "
            f"(non-manifold; first: vertices {a}-{b}): volume and boundary caps need "
            "a manifold mesh; repair it (e.g. MeshLab 'Repair non Manifold Edges')",
        )
    if t["unreferenced_vertices"]:
        raise DatasetError(
            path,
            f"{t['unreferenced_vertices']} vertices are used by no face (first: "
            f"{t['first_unreferenced_vertex']}): no marker or Laplacian can move them; "
            "remove unreferenced vertices",
        )
    warnings = []
    if t["zero_area_faces"]:
        warnings.append(
            f"{path}: {t['zero_area_faces']} of {n} faces have zero area (slivers; their Laplacian weights are clamped)"
        )
    if t["boundary_edges"]:
        warnings.append(
            f"{path}: the mesh is open ({t['boundary_edges']} boundary edges); its volume is "
            "measured with the holes capped"
        )
    if t["components"] > 1:
        warnings.append(
            f"{path}: {t['components']} separate pieces (smallest: "
            f"{t['smallest_component_vertices']} vertices); each needs markers of its own"
        )
    return t, warnings


def unlisted_cameras(ds: Dataset) -> list[str]:
    """Cameras of the calibration model that sequence.yaml does not list."""
    listed = set(ds.camera_names)
    return [c for c in model_camera_names(ds.root / "calibration") if c not in listed]


def frame_warnings(ds: Dataset) -> list[str]:
    """What the reader handles but a user should know about the frames' storage."""
    out = []
    heads = ds.frame_header
    grey = [c for c, h in heads.items() if not h.colour]
    if grey and len(grey) < len(heads):
        out.append(
            f"camera(s) {', '.join(grey)} have greyscale frames, the others colour: their "
            "silhouettes use brightness only"
        )
    alpha = [c for c, h in heads.items() if h.alpha]
    if alpha:
        out.append(f"camera(s) {', '.join(alpha)} have an alpha channel in their frames: it is ignored")
    deep = [c for c, h in heads.items() if h.bits == 16]
    if deep:
        out.append(f"camera(s) {', '.join(deep)} have 16-bit frames: read as their top 8 bits")
    return out


def summarize(ds: Dataset, decode_all: bool = True, min_cameras: int = 2) -> dict:
    cams = list(ds.cameras.values())
    calib = ds.root / "calibration"
    if len(cams) < min_cameras:
        raise DatasetError(ds.root / "sequence.yaml", f"lists {len(cams)} camera(s); at least {min_cameras} are needed")
    if decode_all:
        ds.validate_all()
    V, F = ds.scan
    topology, warnings = check_scan_topology(ds.root / "scan.ply", V, F)
    warnings = frame_warnings(ds) + warnings
    unlisted = unlisted_cameras(ds)
    if unlisted:
        warnings.append(
            f"{ds.root / 'sequence.yaml'} lists {len(ds.camera_names)} of the "
            f"{len(ds.camera_names) + len(unlisted)} cameras of calibration/: "
            f"{', '.join(unlisted)} not listed, so not used; add them to cameras: if they "
            "should be"
        )
    for w in warnings:
        log.warning("%s", w)
    centre = scene_center(cams)
    up = mean_up(cams)
    cam_rows, blind = [], []
    for cam in cams:
        uv, depth = cam.project(centre[None])
        sees = bool(depth[0] > 0 and cam.in_image(uv)[0])
        if not sees:
            blind.append(cam.name)
        cam_rows.append(
            {
                "name": cam.name,
                "model": cam.model,
                "width": cam.width,
                "height": cam.height,
                "params": cam.params.tolist(),
                "center": cam.center.tolist(),
                "distance_to_scene_center": float(np.linalg.norm(cam.center - centre)),
                "scene_center_pixel": uv[0].tolist(),
                "sees_scene_center": sees,
            }
        )
    if blind:
        raise DatasetError(
            calib,
            f"camera(s) {', '.join(blind)} do not see the scene centre "
            f"{np.round(centre, 3).tolist()} (where the other cameras' optical axes "
            "meet): their poses are probably wrong (check cam_from_world is world "
            "to camera, COLMAP convention)",
        )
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
            "vertices": int(len(V)),
            "faces": int(len(F)),
            "bbox_min": lo.tolist(),
            "bbox_max": hi.tolist(),
            "extent": (hi - lo).tolist(),
            "diagonal": float(np.linalg.norm(hi - lo)),
            "mean_edge_length": float(elen.mean()),
            "topology": topology,
        },
        "warnings": warnings,
        "unlisted_cameras": unlisted,
        "scene": {
            "center": centre.tolist(),
            "up": up.tolist(),
            "camera_distance_mean": float(np.mean([r["distance_to_scene_center"] for r in cam_rows])),
        },
    }
