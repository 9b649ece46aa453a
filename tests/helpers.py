"""Tiny test data the tests generate themselves: a textured ball seen by a ring of cameras."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from meshtrack.data.cameras import Camera
from meshtrack.data.dataset import DatasetWriter
from meshtrack.imaging.render import MeshScene
from meshtrack.synthetic.studio import random_rotation


def ring_cameras(
    n=4,
    width=160,
    height=120,
    radius=3.0,
    focal=180.0,
    model="PINHOLE",
    distortion=(),
    height_offset=0.3,
    center=(0.0, 0.0, 0.0),
    up=(0.0, 0.0, 1.0),
):
    """n cameras on a circle around ``center`` (z up), looking at it."""
    center, up = np.asarray(center, float), np.asarray(up, float)
    cams = {}
    for k in range(n):
        a = 2 * np.pi * k / n
        eye = center + radius * np.array([np.cos(a), np.sin(a), 0.0]) + height_offset * up
        cams[f"cam{k:02d}"] = Camera.look_at(
            f"cam{k:02d}", eye, center, up, width, height, focal, model=model, distortion=distortion
        )
    return cams


def ball(radius=0.5, subdivisions=3):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int32)


def solid_texture(points: np.ndarray) -> np.ndarray:
    """RGB in [0, 255] of a 3D checker-and-stripes pattern at rest-frame points (N, 3)."""
    s = np.sin(points * 23.0).sum(axis=-1)
    c = np.floor(points * 8.0).sum(axis=-1) % 2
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


def make_ball_dataset(
    root: Path,
    n_cams=4,
    frames=3,
    width=160,
    height=120,
    model="PINHOLE",
    distortion=(),
    step=(0.03, 0.0, 0.0),
    binary=False,
    silhouettes=False,
    gt_flow=False,
):
    """Write a dataset of a ball translating by ``step`` per frame; returns (cameras, V, F, gt).

    ``gt_flow``: also write ground_truth/flow/<camera>/<frame>.exr for frames 0 .. F-2."""
    cams = ring_cameras(n_cams, width, height, model=model, distortion=distortion)
    V, F = ball()
    gt = np.stack([V + t * np.asarray(step) for t in range(frames)]).astype(np.float32)
    with DatasetWriter(root, cams, fps=25, frames=frames, subject="test ball", binary_calibration=binary) as w:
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


def ball_case(root: Path, frames: int, step=(0.03, 0.0, 0.0)):
    """A 4-camera 200x160 ball dataset (make_ball_dataset) read back: (Dataset, cameras, V, F, gt (F, V, 3))."""
    from meshtrack.data.dataset import Dataset

    make_ball_dataset(root, n_cams=4, frames=frames, width=200, height=160, step=step)
    ds = Dataset(root)
    V, F = ds.scan
    return ds, [ds.cameras[c] for c in ds.camera_names], V, F, np.asarray(ds.gt_vertices, dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# An asymmetric, person-sized subject for silhouettes, visual hull and alignment tests.


def asymmetric_subject(sections: int = 12):
    """A 1.7 m "mannequin" of boxes, capsules and spheres with no symmetry.

    Torso box, offset head with a nose, one arm raised sideways, the other down
    and forward, legs of different thickness, one foot pointing forward. Its own
    frame: y up, feet at y = 0, facing +z. Parts overlap (not booleaned).
    Returns vertices (V, 3) float64, faces (T, 3) int32.
    """

    def box(size, at):
        m = trimesh.creation.box(size)
        m.apply_translation(at)
        return m

    def ball_at(r, at):
        m = trimesh.creation.icosphere(2, radius=r)
        m.apply_translation(at)
        return m

    def limb(start, end, radius):
        """A capsule whose hemisphere centres are ``start`` and ``end``."""
        start, end = np.asarray(start, float), np.asarray(end, float)
        d = end - start
        m = trimesh.creation.capsule(float(np.linalg.norm(d)), radius, count=(sections, sections))
        m.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], d / np.linalg.norm(d)))
        m.apply_translation((start + end) / 2)
        return m

    parts = [
        box((0.38, 0.55, 0.22), (0.0, 1.18, 0.0)),  # torso
        box((0.34, 0.18, 0.24), (0.0, 0.86, 0.0)),  # hips
        ball_at(0.11, (0.02, 1.58, 0.03)),  # head, off-centre
        box((0.04, 0.05, 0.08), (0.02, 1.57, 0.15)),  # nose
        limb((-0.2, 1.40, 0.0), (-0.62, 1.62, 0.02), 0.05),  # arm raised sideways
        limb((0.22, 1.38, 0.02), (0.28, 0.90, 0.22), 0.055),  # arm down and forward
        limb((-0.1, 0.82, 0.0), (-0.1, 0.10, 0.0), 0.075),  # left leg
        limb((0.1, 0.82, -0.02), (0.2, 0.12, -0.06), 0.065),  # right leg, spread backwards
        box((0.1, 0.07, 0.26), (-0.1, 0.035, 0.07)),  # foot pointing forward
    ]
    V, F, off = [], [], 0
    for m in parts:
        V.append(np.asarray(m.vertices))
        F.append(np.asarray(m.faces) + off)
        off += len(m.vertices)
    return np.vstack(V).astype(np.float64), np.vstack(F).astype(np.int32)


def four_cameras(model="PINHOLE", distortion=(), width=200, height=160, heights=(1.5, -1.0), focal=190.0):
    """A ring of 4 cameras at 3 m, alternately at heights[0] and heights[1] (so top and
    bottom of a subject at the origin are seen)."""
    cams = []
    for k in range(4):
        a = 2 * np.pi * k / 4 + 0.3
        eye = [3 * np.cos(a), 3 * np.sin(a), heights[k % 2]]
        cams.append(
            Camera.look_at(
                f"cam{k:02d}", eye, [0, 0, 0], [0, 0, 1], width, height, focal, model=model, distortion=distortion
            )
        )
    return cams


def subject_world(rng=None, center=(0.4, -0.3, 1.2), up=(0.2, 0.3, 0.93)):
    """The subject placed in an arbitrary world frame: standing along ``up`` around ``center``.

    Returns (world vertices (V, 3), faces, up (3,) unit, subject centre (3,)).
    """
    V, F = asymmetric_subject()
    up = np.asarray(up, float)
    up /= np.linalg.norm(up)
    # rotation taking the subject's y axis to ``up``, with a yaw about it
    a = np.cross([0.0, 1.0, 0.0], up)
    s, c = np.linalg.norm(a), float(np.dot([0.0, 1.0, 0.0], up))
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]) / max(s, 1e-12)
    R = np.eye(3) + s * K + (1 - c) * K @ K
    yaw = 0.7
    Ky = np.array([[0, -up[2], up[1]], [up[2], 0, -up[0]], [-up[1], up[0], 0]])
    R = (np.eye(3) + np.sin(yaw) * Ky + (1 - np.cos(yaw)) * Ky @ Ky) @ R
    mid = np.array([0.0, 0.85, 0.0])
    W = (V - mid) @ R.T + np.asarray(center, float)
    return W, F, up, np.asarray(center, float)


def soft_shadow(camera, mask, rng, strength=0.45):
    """A multiplicative darkening (H, W) float32 in (0, 1]: a blurred blob beside the subject."""
    import cv2

    H, W = mask.shape
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return np.ones((H, W), np.float32)
    cx = xs.mean() + rng.uniform(-0.3, 0.3) * (xs.max() - xs.min() + 1)
    cy = ys.max() - 0.1 * (ys.max() - ys.min())
    yy, xx = np.mgrid[0:H, 0:W]
    rx, ry = 0.45 * (xs.max() - xs.min() + 1), 0.12 * (ys.max() - ys.min() + 1)
    blob = (((xx - cx) / rx) ** 2 + ((yy - cy) / ry) ** 2 < 1).astype(np.float32)
    blob = cv2.GaussianBlur(blob, (0, 0), max(rx, ry) / 4)
    return (1.0 - strength * blob / max(blob.max(), 1e-6)).astype(np.float32)


def studio_plate(camera, seed):
    """A clean plate like a studio's: smooth shading plus mid-frequency, muted texture (H, W, 3) uint8."""
    import cv2

    rng = np.random.default_rng(seed)
    H, W = camera.height, camera.width
    base = rng.uniform(60, 190, 3)
    yy, xx = np.mgrid[0:H, 0:W] / max(H, W)
    shade = 0.75 + 0.35 * (xx * rng.uniform(-1, 1) + yy * rng.uniform(-1, 1))
    tex = rng.uniform(-1, 1, (H // 12 + 2, W // 12 + 2, 3)).astype(np.float32)
    tex = cv2.resize(tex, (W, H), interpolation=cv2.INTER_CUBIC)
    img = base * shade[..., None] + 35.0 * tex
    return np.clip(img, 0, 255).astype(np.uint8)


def make_subject_dataset(
    root: Path,
    n_cams=6,
    frames=1,
    width=200,
    height=200,
    focal=240.0,
    noise=2.5,
    shadow=0.35,
    scan_scale=0.97,
    seed=0,
    model="PINHOLE",
    distortion=(),
    silhouettes=False,
    plate_noise=0.5,
):
    """The asymmetric subject in a ring of cameras, with noise and soft shadows.

    The world frame is arbitrary (tilted up axis, offset centre); frames hold
    the subject over a textured plate with Gaussian noise of ``noise`` (0-255
    units) and a soft shadow darkening the plate beside it; ``scan.ply`` is the
    subject in its own frame (random rotation, translation, scale
    ``1 / scan_scale``); ground truth holds the world vertices (frame 0 for
    every frame: the subject stands still) and the true silhouettes.
    Returns a dict with cameras, scan (V, F), world vertices, and the true
    similarity (s, R, t) with world = s R scan + t.
    """
    rng = np.random.default_rng(seed)
    Wv, F, up, center = subject_world()
    cams = ring_cameras(
        n_cams,
        width,
        height,
        radius=3.2,
        focal=focal,
        model=model,
        distortion=distortion,
        height_offset=0.4,
        center=center,
        up=up,
    )
    R = random_rotation(rng)
    t = rng.uniform(-2, 2, 3)
    s = float(scan_scale)
    scan = ((Wv - t) @ R) / s  # world = s R scan + t
    rest = Wv.copy()
    with DatasetWriter(root, cams, fps=25, frames=frames, subject="asymmetric test subject") as w:
        w.write_scan(scan, F)
        w.write_gt_vertices(np.repeat(Wv[None], frames, axis=0).astype(np.float32))
        for k, (name, cam) in enumerate(cams.items()):
            bg = studio_plate(cam, 100 + k)
            noisy_plate = np.clip(bg + rng.normal(0, plate_noise, bg.shape), 0, 255).astype(np.uint8)
            w.write_background(name, noisy_plate)
            for fr in range(frames):
                img, mask = render_textured(rest, Wv, F, cam, bg)
                img = img.astype(np.float32)
                if shadow:
                    dark = soft_shadow(cam, mask, rng, shadow)
                    img[~mask] *= dark[~mask][:, None]
                img += rng.normal(0, noise, img.shape)
                w.write_frame(name, fr, np.clip(img, 0, 255).astype(np.uint8))
                w.write_gt_silhouette(name, fr, mask)
                if silhouettes:
                    w.write_silhouette(name, fr, mask)
    return {"cameras": cams, "scan": (scan, F), "world": Wv, "similarity": (s, R, t)}
