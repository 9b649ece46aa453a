"""Checks every synthetic dataset must pass (shared by the test_synthetic*.py files)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from meshtrack.data.dataset import Dataset
from meshtrack.data.dataset_check import summarize
from meshtrack.data.mesh import vertex_normals
from meshtrack.imaging.render import MeshScene


def assert_dataset_passes_check(ds: Dataset, seq) -> dict:
    """meshtrack.data.dataset_check's summary of ``ds`` agrees with the Sequence ``seq`` it was made from; returns it."""
    s = summarize(ds, decode_all=True)
    assert s["has_ground_truth"] and s["has_background"] and not s["has_silhouettes"]
    assert s["frames"] == seq.p["frames"] and len(s["cameras"]) == seq.p["cameras"]["count"]
    assert all(c["sees_scene_center"] for c in s["cameras"])
    assert s["scan"]["faces"] == len(seq.faces)
    W, H = seq.p["cameras"]["resolution"]
    assert s["image_sizes"] == [f"{W}x{H}"]
    assert all(
        c["model"] == ("OPENCV" if seq.p["cameras"]["distortion"] == "opencv" else "PINHOLE") for c in s["cameras"]
    )
    assert ds.gt_vertices.dtype == np.float32
    return s


def assert_scan_is_frame0(ds: Dataset) -> np.ndarray:
    """scan.ply moved by ground_truth/synthetic.json's world_from_scan is frame 0's GT exactly;
    returns frame 0's GT vertices (V, 3) float64."""
    import json

    meta = json.loads((Path(ds.root) / "ground_truth" / "synthetic.json").read_text())
    V, _ = ds.scan
    gt0 = np.asarray(ds.gt_vertices[0], dtype=np.float64)
    T = meta["world_from_scan"]
    back = T["scale"] * V @ np.asarray(T["R"]).T + np.asarray(T["t"])
    assert np.abs(back - gt0).max() < 1e-4
    return gt0


def assert_gt_vertices_inside_gt_silhouettes(ds: Dataset, partial: tuple[str, ...] = (), max_px: float = 2.0) -> None:
    """Every frame's GT vertices that project into a camera's image lie on its GT silhouette.

    Cameras in ``partial`` may see only part of the subject (it leaves their view):
    for them the checks that assume a complete view (most vertices inside, the
    silhouette a small part of the image, not filling the visible vertices' box) are skipped.
    ``max_px``: how far (pixels) a vertex may lie off the silhouette: rays through pixel
    centres miss the pointed tip of a thin fan of triangles by up to about 0.5 px / tan of
    its half-angle.
    """
    F = ds.scan[1]
    for t in range(ds.num_frames):
        X = np.asarray(ds.gt_vertices[t], dtype=np.float64)
        scene = MeshScene(X, F)
        n = vertex_normals(X, F)
        for name, cam in ds.cameras.items():
            sil = ds.gt_silhouette(name, t)
            away = cv2.distanceTransform((~sil).astype(np.uint8), cv2.DIST_L2, 5)  # pixels off the silhouette
            uv, depth = cam.project(X)
            inside = cam.in_image(uv, margin=1.0) & (depth > 0)
            ij = np.floor(uv[inside]).astype(int)
            complete = name not in partial
            if complete:
                assert inside.sum() > 0.9 * len(X) and sil.mean() < 0.5
            assert inside.sum() > 0, f"{name} frame {t}: no vertex in view"
            d = away[ij[:, 1], ij[:, 0]]
            # on the silhouette or its boundary pixel; rays through pixel centres may miss
            # a sliver thinner than a pixel (a fingertip at 160 px), never by more than 2 px
            assert (d > 1.0).mean() < 0.005 and d.max() <= max_px, f"{name} frame {t}: {d.max()} px off"
            if complete:
                # and the visible ones are where the silhouette says (not merely inside its bounding box)
                vis = scene.visible(cam, X, n) & inside
                ij = np.floor(uv[vis]).astype(int)
                box = np.zeros_like(sil)
                box[ij[:, 1].min() : ij[:, 1].max() + 1, ij[:, 0].min() : ij[:, 0].max() + 1] = True
                assert sil[box].mean() < 0.8


def _warp_residuals(ds: Dataset, offsets, min_motion: float = 1.0):
    """Mean |I_t - I_{t+1}(x + flow + offset)| per offset, and with zero flow, over the pixels
    seen in both frames that move by at least ``min_motion`` px (a gesture moves only the arms);
    the residuals of the GT flow itself on all pixels seen in both frames; their count."""
    F = ds.scan[1]
    k = np.ones((3, 3), np.uint8)
    sums = np.zeros(len(offsets) + 1)
    diffs = []
    count = moved = 0
    for t in range(ds.num_frames - 1):
        X1 = np.asarray(ds.gt_vertices[t + 1], dtype=np.float64)
        s0, s1 = MeshScene(np.asarray(ds.gt_vertices[t], dtype=np.float64), F), MeshScene(X1, F)
        for name, cam in ds.cameras.items():
            I0 = ds.frame(name, t).astype(np.float32)
            I1 = ds.frame(name, t + 1).astype(np.float32)
            flow = ds.gt_flow(name, t)
            assert np.array_equal(np.isfinite(flow[..., 0]), ds.gt_silhouette(name, t))
            r0, r1 = s0.render(cam), s1.render(cam)
            # interior pixels, away from silhouette and depth edges, whose point stays visible at t+1
            d1 = np.where(np.isfinite(r1.depth), r1.depth, 1e3).astype(np.float32)
            edge1 = cv2.dilate((cv2.morphologyEx(d1, cv2.MORPH_GRADIENT, k) > 0.05).astype(np.uint8), k) > 0
            d0 = np.where(np.isfinite(r0.depth), r0.depth, 1e3).astype(np.float32)
            ok = cv2.erode(r0.mask.astype(np.uint8), k, iterations=2) > 0
            ok &= ~(cv2.dilate((cv2.morphologyEx(d0, cv2.MORPH_GRADIENT, k) > 0.05).astype(np.uint8), k) > 0)
            H, W = ok.shape
            jj, ii = np.mgrid[0:H, 0:W].astype(np.float32)
            mx, my = np.nan_to_num(ii + flow[..., 0], nan=-9), np.nan_to_num(jj + flow[..., 1], nan=-9)
            m = r0.mask
            Xt1 = np.einsum("nk,nkd->nd", r0.bary[m].astype(np.float64), X1[F[r0.tri[m]]])
            z = np.full((H, W), np.nan, np.float32)
            z[m] = cam.project(Xt1)[1]
            zt = cv2.remap(d1, mx, my, cv2.INTER_NEAREST, borderValue=1e3)
            ok &= np.abs(zt - z) < 0.01
            ok &= cv2.remap((~edge1 & r1.mask).astype(np.uint8), mx, my, cv2.INTER_NEAREST) > 0
            moving = ok & (np.hypot(flow[..., 0], flow[..., 1]) >= min_motion)
            for q, (du, dv) in enumerate(list(offsets) + [(None, None)]):
                if du is None:
                    warped = I1
                else:
                    warped = cv2.remap(I1, mx + du, my + dv, cv2.INTER_LINEAR)
                d = np.abs(warped - I0).mean(axis=2)
                sums[q] += d[moving].sum()
                if q == 0:
                    diffs.append(d[ok])
            count += ok.sum()
            moved += moving.sum()
    return sums / max(moved, 1), np.concatenate(diffs), count


def assert_gt_flow_explains_the_images(
    ds: Dataset, sigma: float, textured: bool = True, photometric: bool = True
) -> None:
    """The GT flow is the motion: at every visible GT vertex's pixel it equals the vertex's
    projected displacement to the next frame (within the flow's change across a pixel), it is
    defined exactly on the GT silhouette, and there is none for the last frame.

    ``photometric``: also, warping frame t+1 back by the GT flow reproduces frame t within the
    sensor noise ``sigma``, and on the pixels that move far better than no flow and (with
    ``textured``; uniform clothing has no gradient to tell) better than the flow shifted by
    half a pixel either way: the pixel-centre convention is right. That needs brightness
    constancy, which a lighting change, or a limb turning by tens of degrees a frame (its
    shading and foreshortening change), breaks on purpose.
    """
    F = ds.scan[1]
    errs = []
    for t in range(ds.num_frames - 1):
        X0 = np.asarray(ds.gt_vertices[t], dtype=np.float64)
        X1 = np.asarray(ds.gt_vertices[t + 1], dtype=np.float64)
        scene, n = MeshScene(X0, F), vertex_normals(X0, F)
        for name, cam in ds.cameras.items():
            uv0, _ = cam.project(X0)
            uv1, _ = cam.project(X1)
            vis = scene.visible(cam, X0, n) & cam.in_image(uv0)
            ij = np.floor(uv0[vis]).astype(int)
            flow = ds.gt_flow(name, t)
            assert np.array_equal(np.isfinite(flow[..., 0]), ds.gt_silhouette(name, t)), f"{name} frame {t}"
            f = flow[ij[:, 1], ij[:, 0]]
            ok = np.isfinite(f[:, 0])  # rim vertices whose pixel centre misses the surface have none
            assert ok.mean() > 0.8, f"{name} frame {t}: GT flow undefined at {1 - ok.mean():.0%} of visible vertices"
            errs.append(np.linalg.norm(f[ok] - (uv1 - uv0)[vis][ok], axis=1))
    e = np.concatenate(errs)
    # measured: median 0.001 px, 90th percentile 0.08-0.27 px (the flow varies within a pixel)
    assert np.median(e) < 0.05 and np.percentile(e, 90) < 0.5, (np.median(e), np.percentile(e, 90))
    assert not (Path(ds.root) / "ground_truth" / "flow" / ds.camera_names[0] / f"{ds.num_frames - 1:06d}.exr").exists()
    if not photometric:
        return
    offsets = [(0, 0), (0.5, 0), (-0.5, 0), (0, 0.5), (0, -0.5)]
    means, d, count = _warp_residuals(ds, offsets)
    assert count > 1000, count
    assert np.median(d) < 2.0 * sigma
    # on the pixels that move: far better than no flow at all, and than half a pixel off
    assert means[0] < 0.4 * means[-1], means
    if textured:
        assert means[0] < means[1:-1].min(), means
