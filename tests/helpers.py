"""Tiny test data the tests generate themselves: a textured ball seen by a ring of cameras."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from meshtrack.cameras import Camera
from meshtrack.dataset import DatasetWriter
from meshtrack.render import MeshScene


def ring_cameras(n=4, width=160, height=120, radius=3.0, focal=180.0, model="PINHOLE",
                 distortion=(), height_offset=0.3, center=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)):
    """n cameras on a circle around ``center`` (z up), looking at it."""
    center, up = np.asarray(center, float), np.asarray(up, float)
    cams = {}
    for k in range(n):
        a = 2 * np.pi * k / n
        eye = center + radius * np.array([np.cos(a), np.sin(a), 0.0]) + height_offset * up
        cams[f"cam{k:02d}"] = Camera.look_at(f"cam{k:02d}", eye, center, up, width, height, focal,
                                             model=model, distortion=distortion)
    return cams


def ball(radius=0.5, subdivisions=3):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int32)


def solid_texture(points: np.ndarray) -> np.ndarray:
    """RGB in [0, 255] of a 3D checker-and-stripes pattern at rest-frame points (N, 3)."""
    s = np.sin(points * 23.0).sum(axis=-1)
    c = (np.floor(points * 8.0).sum(axis=-1) % 2)
    r = 128 + 90 * np.tanh(s)
    g = 60 + 140 * c
    b = 128 - 80 * np.tanh(s) * c
    return np.stack([r, g, b], axis=-1)


def render_textured(rest_vertices, vertices, faces, camera, background):
    scene = MeshScene(vertices, faces)
    r = scene.render(camera)
    rest_points = r.interpolate(faces, rest_vertices)
    img = background.astype(np.float64).copy()
    img[r.mask] = solid_texture(rest_points[r.mask])
    return np.clip(img, 0, 255).astype(np.uint8), r.mask


def background_plate(camera, seed):
    rng = np.random.default_rng(seed)
    import cv2

    noise = rng.uniform(0, 255, (camera.height // 8 + 1, camera.width // 8 + 1, 3)).astype(np.float32)
    return cv2.resize(noise, (camera.width, camera.height), interpolation=cv2.INTER_CUBIC).clip(0, 255).astype(np.uint8)


def forward_flow(vertices_t, vertices_t1, faces, camera):
    """Ground-truth forward flow (H, W, 2) float32 of a mesh moving from vertices_t
    to vertices_t1 (same faces), per DATASET.md: each pixel centre on the mesh is
    carried to the projection of its surface point at t + 1; the background is
    static (0). Points hidden at t + 1 keep their true motion."""
    r = MeshScene(vertices_t, faces).render(camera)
    flow = np.zeros((camera.height, camera.width, 2), np.float32)
    X1 = r.interpolate(faces, np.asarray(vertices_t1, np.float64))[r.mask]
    uv1, _ = camera.project(X1)
    j, i = np.nonzero(r.mask)
    flow[j, i] = uv1 - np.stack([i + 0.5, j + 0.5], axis=1)
    return flow


def make_ball_dataset(root: Path, n_cams=4, frames=3, width=160, height=120, model="PINHOLE",
                      distortion=(), step=(0.03, 0.0, 0.0), binary=False, silhouettes=False,
                      gt_flow=False):
    """Write a dataset of a ball translating by ``step`` per frame; returns (cameras, V, F, gt).

    ``gt_flow``: also write ground_truth/flow/<camera>/<frame>.exr for frames 0 .. F-2."""
    cams = ring_cameras(n_cams, width, height, model=model, distortion=distortion)
    V, F = ball()
    gt = np.stack([V + t * np.asarray(step) for t in range(frames)]).astype(np.float32)
    with DatasetWriter(root, cams, fps=25, frames=frames, subject="test ball",
                       binary_calibration=binary) as w:
        w.write_scan(V, F)
        w.write_gt_vertices(gt)
        for k, (name, cam) in enumerate(cams.items()):
            bg = background_plate(cam, k)
            w.write_background(name, bg)
            for t in range(frames):
                img, mask = render_textured(V, gt[t], F, cam, bg)
                w.write_frame(name, t, img)
                w.write_gt_silhouette(name, t, mask)
                if silhouettes:
                    w.write_silhouette(name, t, mask)
                if gt_flow and t + 1 < frames:
                    w.write_gt_flow(name, t, forward_flow(gt[t], gt[t + 1], F, cam))
    return cams, V, F, gt
