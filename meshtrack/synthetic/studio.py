"""The virtual studio: a ring of cameras, a floor and a wall, a light, and the
images of the subject in it (shaded, shadowed, noisy), with exact ground truth.

Studio frame: z up, the floor is z = 0, the capture area is centred on the
origin. The dataset's world frame is the studio moved by a seeded random rigid
transform (``X_world = R @ X_studio + t``), so no axis of the world is up by
accident; everything is rendered in the world frame with the cameras as written
to the calibration. The ring can be made irregular (``cameras.heights`` cycled
through, ``spacing`` angular jitter, ``distance_spread``; new random streams, so
the default ring is unchanged) and one camera zoomed in (``cameras.cutoff``) so
the subject leaves part of its view.

``lighting.change`` drifts the whole image's exposure (subject and studio)
from 1 to ``1 + exposure`` and turns the light's azimuth (shading, wall light
and shadow) over the sequence; the clean plates keep frame 0's lighting, as a
plate shot before the take.

Per frame and camera, :meth:`Studio.render` ray-casts the subject (only inside
its projected bounding box), evaluates the solid texture at the rest-pose point
of each hit, shades it (Lambert, the light and the current pose's interpolated
normals, plus ambient), composites it over the background plate darkened by the
subject's soft shadow on the floor (an area light sampled from a floor grid),
and adds Gaussian sensor noise. The ground-truth silhouette is the subject's
ray coverage (shadows excluded); the ground-truth forward flow carries each
covered pixel's surface point (same triangle, same barycentrics) to its position
in the next frame and projects it, lens distortion included.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import ndtri

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals
from meshtrack.errors import MeshtrackError
from meshtrack.imaging.render import MeshScene, Render

from .solid_texture import BodyTexture, StudioTexture


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly distributed rotation matrix (3, 3) (from a random unit quaternion)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def camera_to_world(cam: Camera, R: np.ndarray, t: np.ndarray) -> Camera:
    """The same camera after moving the whole scene by ``X' = R X + t``."""
    import pycolmap

    Rc = cam.R @ R.T
    tc = cam.t - Rc @ t
    # through COLMAP's quaternion, so the camera equals the one read back from the calibration
    Rc = pycolmap.Rigid3d(pycolmap.Rotation3d(Rc), tc).matrix()[:, :3]
    return Camera(name=cam.name, model=cam.model, width=cam.width, height=cam.height, params=cam.params, R=Rc, t=tc)


def _rig_settings(p: dict) -> tuple[list[float], float, float, dict | None]:
    """The checked rig variations of ``cameras``: heights, spacing, distance_spread, cutoff."""
    K = int(p["count"])
    heights = p.get("heights")
    if heights is None:
        heights = [float(p["height"])]
    if not isinstance(heights, (list, tuple)) or not heights:
        raise MeshtrackError("config: synthetic.cameras.heights must be null or a non-empty list of heights (m)")
    heights = [float(h) for h in heights]
    spacing, spread = float(p.get("spacing", 0.0)), float(p.get("distance_spread", 0.0))
    if not 0.0 <= spacing < 1.0:
        raise MeshtrackError(f"config: synthetic.cameras.spacing must be in [0, 1), got {spacing}")
    if not 0.0 <= spread < 1.0:
        raise MeshtrackError(f"config: synthetic.cameras.distance_spread must be in [0, 1), got {spread}")
    cut = p.get("cutoff")
    if cut is not None:
        if not isinstance(cut, dict) or set(cut) - {"camera", "zoom"}:
            raise MeshtrackError("config: synthetic.cameras.cutoff must be null or {camera: <index>, zoom: <factor>}")
        cut = {"camera": int(cut.get("camera", 0)), "zoom": float(cut.get("zoom", 2.0))}
        if not 0 <= cut["camera"] < K or cut["zoom"] <= 0:
            raise MeshtrackError(
                f"config: synthetic.cameras.cutoff: camera must be in 0..{K - 1} and zoom > 0, got {cut}"
            )
    return heights, spacing, spread, cut


def ring_cameras(p: dict, rng: np.random.Generator, rig_rng: np.random.Generator | None = None) -> dict[str, Camera]:
    """K cameras on a circle around the studio origin, looking at the capture area (studio frame).

    ``rng`` draws today's ring (offset, jitter); ``rig_rng`` (a separate stream,
    so the default ring is unchanged) draws the irregular spacing and the
    per-camera distances. Camera k sits at ``heights[k % len(heights)]``; with
    ``focal`` null each camera frames ``frame_extent`` at the centre from its own
    nominal place; the ``cutoff`` camera's focal is multiplied by its zoom.
    """
    W, H = (int(v) for v in p["resolution"])
    dist, target_h = float(p["distance"]), float(p["target_height"])
    heights, spacing, spread, cut = _rig_settings(p)
    K = int(p["count"])
    rig_rng = rig_rng or np.random.default_rng(0)
    d_angle = rig_rng.uniform(-0.5, 0.5, K) * (spacing * 2 * np.pi / K)  # within half a gap: order kept
    d_dist = rig_rng.uniform(-1, 1, K) * spread
    focal = p.get("focal")
    model, coeffs = "PINHOLE", ()
    if p["distortion"] == "opencv":
        model, coeffs = "OPENCV", tuple(float(c) for c in p["opencv_coeffs"])
    jit = float(p["jitter"])
    offset = rng.uniform(0, 2 * np.pi)
    cams = {}
    for k in range(K):
        height = heights[k % len(heights)]
        dist_k = dist * (1.0 + d_dist[k])
        a = offset + 2 * np.pi * k / K + rng.uniform(-1, 1) * jit / dist
        a += d_angle[k]
        r = dist_k + rng.uniform(-1, 1) * jit
        eye = np.array([r * np.cos(a), r * np.sin(a), height + rng.uniform(-1, 1) * jit])
        target = np.array([0.0, 0.0, target_h]) + rng.uniform(-1, 1, 3) * jit
        if focal is None:
            # frame a field of view 2 * frame_extent wide (the smaller image side) at the ring's centre
            f = 0.5 * min(W, H) * np.hypot(dist_k, height - target_h) / float(p["frame_extent"])
        else:
            f = float(focal)
        if cut is not None and cut["camera"] == k:
            f *= cut["zoom"]
        name = f"cam{k:02d}"
        cams[name] = Camera.look_at(name, eye, target, [0.0, 0.0, 1.0], W, H, float(f), model=model, distortion=coeffs)
    return cams


_GAUSS_TABLE = ndtri((np.arange(65536) + 0.5) / 65536).astype(np.float32)


def _disc_samples(n: int) -> np.ndarray:
    """n points (n, 2) evenly spread over the unit disc (golden-angle spiral)."""
    i = np.arange(n) + 0.5
    r = np.sqrt(i / n)
    a = i * np.pi * (3 - np.sqrt(5))
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


@dataclass
class Plate:
    """One camera's view of the empty studio."""

    image: np.ndarray  # (H, W, 3) float32 0..255, noise-free
    floor_xy: np.ndarray  # (H, W, 2) float32 studio floor coordinates of floor pixels (NaN elsewhere)


class Studio:
    """Cameras, world transform, light and background; renders frames (module docstring)."""

    def __init__(self, p: dict, seed: int):
        self.p = p
        rng = np.random.default_rng([int(seed), 11])
        cams = ring_cameras(p["cameras"], rng, np.random.default_rng([int(seed), 11, 1]))
        w = p["world"]
        if w["random_transform"]:
            self.R = random_rotation(rng)
            self.t = rng.uniform(-1, 1, 3) * float(w["offset"])
        else:
            self.R, self.t = np.eye(3), np.zeros(3)
            rng.normal(size=4), rng.uniform(size=3)  # keep the stream aligned
        bg = p["background"]
        for name, c in cams.items():
            inside = np.hypot(*c.center[:2]) < float(bg["wall_radius"])
            if not (inside and 0.0 < c.center[2] < float(bg["wall_height"])):
                raise MeshtrackError(
                    f"config: synthetic.cameras put {name} at {np.round(c.center, 2).tolist()} (m), "
                    "outside the studio (above the floor, under background.wall_height, inside "
                    "background.wall_radius): check cameras.heights / distance / distance_spread"
                )
        self.cameras_studio = cams
        self.cameras = {n: camera_to_world(c, self.R, self.t) for n, c in cams.items()}
        lp = p["lighting"]
        el = np.deg2rad(lp["elevation"])
        az = rng.uniform(0, 2 * np.pi) if lp["azimuth"] is None else np.deg2rad(lp["azimuth"])
        self.light = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # towards the light
        self._elevation, self._azimuth = el, az
        ch = lp.get("change") or {}
        self.change_exposure = float(ch.get("exposure", 0.0))
        self.change_azimuth = np.deg2rad(float(ch.get("azimuth", 0.0)))
        if self.change_exposure <= -1.0:
            raise MeshtrackError(
                "config: synthetic.lighting.change.exposure must be > -1 "
                f"(the last frame's exposure is 1 + exposure), got {self.change_exposure}"
            )
        self.frames = int(p["frames"])
        self.light_world = self.R @ self.light
        self.ambient = float(lp["ambient"])
        self.gain = 255.0 * float(lp["exposure"])
        self.seed = int(seed)
        self.studio_texture = StudioTexture(seed)
        self.plates = {n: self._plate(c) for n, c in self.cameras.items()}

    # ------------------------------------------------------------------ frames
    def to_world(self, X: np.ndarray) -> np.ndarray:
        return X @ self.R.T + self.t

    def lighting_at(self, t: int) -> tuple[np.ndarray, float]:
        """Frame ``t``'s light direction (studio frame, towards the light) and exposure factor.

        ``lighting.change`` ramps smoothly (half a cosine, no jerk at either end) from
        frame 0's light and exposure 1 to the azimuth turned by ``change.azimuth``
        degrees and exposure ``1 + change.exposure`` at the last frame.
        """
        if self.change_exposure == 0.0 and self.change_azimuth == 0.0:
            return self.light, 1.0
        s = 0.5 - 0.5 * np.cos(np.pi * min(max(int(t), 0), self.frames - 1) / max(self.frames - 1, 1))
        light = self.light
        if self.change_azimuth != 0.0:
            az, el = self._azimuth + self.change_azimuth * s, self._elevation
            light = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        return light, float(1.0 + self.change_exposure * s)

    def _plate(self, cam: Camera, light: np.ndarray | None = None) -> Plate:
        """The empty studio seen by ``cam`` under ``light`` (studio frame; default frame 0's)."""
        light = self.light if light is None else light
        bg = self.p["background"]
        Rw, Hc = float(bg["wall_radius"]), float(bg["wall_height"])
        d = cam.pixel_directions.reshape(-1, 3).astype(np.float64) @ self.R  # studio directions
        o = self.R.T @ (cam.center - self.t)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = np.where(d[:, 2] < 0, -o[2] / d[:, 2], np.inf)
            a = d[:, 0] ** 2 + d[:, 1] ** 2
            b = 2 * (o[0] * d[:, 0] + o[1] * d[:, 1])
            c = o[0] ** 2 + o[1] ** 2 - Rw**2
            t_wall = (-b + np.sqrt(np.maximum(b * b - 4 * a * c, 0))) / (2 * np.maximum(a, 1e-12))
            t_ceil = np.where(d[:, 2] > 0, (Hc - o[2]) / d[:, 2], np.inf)
        t_wall = np.where(o[2] + t_wall * d[:, 2] <= Hc, t_wall, np.inf)
        which = np.argmin(np.stack([t_floor, t_wall, t_ceil]), axis=0)
        tt = np.choose(which, [t_floor, t_wall, t_ceil])
        X = o + tt[:, None] * d
        col = np.empty((len(d), 3))
        amb = self.ambient
        fl = which == 0
        col[fl] = self.studio_texture.floor(X[fl]) * (amb + (1 - amb) * max(light[2], 0.0))
        wl = which == 1
        n_wall = -np.stack([X[wl, 0], X[wl, 1], np.zeros(wl.sum())], axis=1) / Rw
        lit = amb + (1 - amb) * 0.6 * np.clip(n_wall @ light, 0, 1)
        col[wl] = self.studio_texture.wall(X[wl], Rw) * lit[:, None]
        ce = which == 2
        col[ce] = 0.82
        img = (col * self.gain).reshape(cam.height, cam.width, 3).astype(np.float32)
        fxy = np.full((len(d), 2), np.nan, dtype=np.float32)
        fxy[fl] = X[fl, :2]
        return Plate(image=img, floor_xy=fxy.reshape(cam.height, cam.width, 2))

    def background(self, name: str) -> np.ndarray:
        """The clean plate written to the dataset: the empty studio with its own sensor noise."""
        k = list(self.cameras).index(name)
        rng = np.random.default_rng([self.seed, 304, k])
        return self._noisy(self.plates[name].image.copy(), rng)

    def _noisy(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``img`` (float32, overwritten) plus Gaussian noise of sigma ``noise.sigma``, as uint8.

        The noise is drawn by inverse transform sampling from 16-bit uniform
        integers (exact Gaussian quantiles, tails cut at 4.3 sigma): three times
        faster than numpy's normal generator at 1004x1004.
        """
        sigma = float(self.p["noise"]["sigma"])
        if sigma > 0:
            img += _GAUSS_TABLE[rng.integers(0, 65536, img.shape, dtype=np.uint16)] * np.float32(sigma)
        np.rint(img, out=img)
        np.clip(img, 0, 255, out=img)
        return img.astype(np.uint8)

    # ------------------------------------------------------------------ shadow
    def shadow_map(self, scene: MeshScene, vertices_studio: np.ndarray, light: np.ndarray | None = None):
        """Soft shadow of the subject on the floor under ``light`` (studio frame; default frame 0's):
        (occlusion (h, w) float32, x0, y0, cell) or None."""
        sp = self.p["lighting"]
        l = self.light if light is None else light
        if sp["shadow_strength"] <= 0 or l[2] <= 0.05:
            return None
        X = vertices_studio
        P = X[:, :2] - (X[:, 2:3] / l[2]) * l[None, :2]
        lo = np.minimum(P.min(axis=0), X[:, :2].min(axis=0))
        hi = np.maximum(P.max(axis=0), X[:, :2].max(axis=0))
        soft = np.tan(np.deg2rad(sp["shadow_softness"]))
        margin = 0.05 + soft * float(X[:, 2].max())
        lo, hi = lo - margin, hi + margin
        cell = max(float(sp["shadow_cell"]), float(np.max(hi - lo)) / 400.0)
        nx, ny = np.ceil((hi - lo) / cell).astype(int) + 1
        gx, gy = np.meshgrid(lo[0] + cell * np.arange(nx), lo[1] + cell * np.arange(ny))
        pts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 1e-3)], axis=1)
        # directions towards points of a disc-shaped light of angular radius `softness`
        e1 = np.cross(l, [0.0, 0.0, 1.0]) if abs(l[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(l, e1)
        disc = _disc_samples(int(sp["shadow_samples"])) * soft
        dirs = l[None] + disc[:, :1] * e1[None] + disc[:, 1:] * e2[None]
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        occ = np.zeros(len(pts), dtype=np.float32)
        o_w = self.to_world(pts).astype(np.float32)
        for dvec in dirs:
            d_w = np.broadcast_to((self.R @ dvec).astype(np.float32), o_w.shape)
            t_hit, _, _ = scene.cast(o_w, d_w)
            occ += np.isfinite(t_hit)
        occ = (occ / len(dirs)).reshape(ny, nx)
        occ = cv2.GaussianBlur(occ, (0, 0), 1.0)
        return occ, float(lo[0]), float(lo[1]), cell

    def _shadowed_plate(self, name: str, shadow, image: np.ndarray | None = None) -> np.ndarray:
        """A float32 copy of the camera's plate (or of ``image``, the plate under another
        light) with the shadow applied (only where the shadow grid projects)."""
        plate = self.plates[name]
        img = plate.image.copy() if image is None else image
        if shadow is None:
            return img
        occ, x0, y0, cell = shadow
        cam = self.cameras[name]
        h, w = occ.shape
        corners = np.array(
            [[x0, y0, 0.0], [x0 + w * cell, y0, 0.0], [x0, y0 + h * cell, 0.0], [x0 + w * cell, y0 + h * cell, 0.0]]
        )
        uv, depth = cam.project(self.to_world(corners))
        if (depth <= 0).any() or not np.isfinite(uv).all():
            c0, r0, c1, r1 = 0, 0, cam.width, cam.height
        else:
            c0, r0 = np.clip(np.floor(uv.min(axis=0)).astype(int) - 8, 0, [cam.width, cam.height])
            c1, r1 = np.clip(np.ceil(uv.max(axis=0)).astype(int) + 8, 0, [cam.width, cam.height])
        if c1 <= c0 or r1 <= r0:
            return img
        fxy = plate.floor_xy[r0:r1, c0:c1]
        mx = np.nan_to_num((fxy[..., 0] - x0) / cell, nan=-10.0)
        my = np.nan_to_num((fxy[..., 1] - y0) / cell, nan=-10.0)
        o = cv2.remap(occ, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        img[r0:r1, c0:c1] *= (1.0 - float(self.p["lighting"]["shadow_strength"]) * o)[..., None]
        return img

    # ------------------------------------------------------------------ the subject
    def render(
        self,
        t: int,
        vertices: np.ndarray,
        faces: np.ndarray,
        rest: np.ndarray,
        texture: BodyTexture,
        vertices_studio: np.ndarray,
        scene: MeshScene | None = None,
    ):
        """Frame ``t`` of every camera for world ``vertices (V, 3)``.

        Returns {camera: (image (H, W, 3) uint8, render)}; ``render`` is the
        :class:`~meshtrack.imaging.render.Render` (its mask is the ground-truth silhouette).
        """
        scene = scene or MeshScene(vertices, faces)
        normals = vertex_normals(vertices, faces)
        light, exposure = self.lighting_at(t)
        turned = light is not self.light  # the light's azimuth changes over the sequence
        light_world = self.R @ light if turned else self.light_world
        gain = self.gain * exposure
        shadow = self.shadow_map(scene, vertices_studio, light)
        out = {}
        for k, (name, cam) in enumerate(self.cameras.items()):
            r = scene.render(cam)
            # the studio under this frame's light (the clean plates keep frame 0's)
            img = self._shadowed_plate(name, shadow, self._plate(cam, light).image if turned else None)
            if exposure != 1.0:
                img *= np.float32(exposure)
            m = r.mask
            if m.any():
                tri = r.tri[m]
                b = r.bary[m]
                corners = faces[tri]
                p_rest = np.einsum("nk,nkd->nd", b, rest[corners])
                n = np.einsum("nk,nkd->nd", b, normals[corners])
                n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
                lam = np.clip(n @ light_world, 0.0, 1.0)
                shade = self.ambient + (1.0 - self.ambient) * lam
                img[m] = texture.albedo(p_rest) * (shade * gain)[:, None].astype(np.float32)
            rng = np.random.default_rng([self.seed, 303, int(t), k])
            out[name] = (self._noisy(img, rng), r)
        return out


def forward_flow(render: Render, cam: Camera, faces: np.ndarray, next_vertices: np.ndarray) -> np.ndarray:
    """Ground-truth flow (H, W, 2) float32 of ``render``'s hits to the next frame; NaN off the subject."""
    flow = np.full(render.tri.shape + (2,), np.nan, dtype=np.float32)
    m = render.mask
    if m.any():
        jj, ii = np.nonzero(m)
        X = np.einsum("nk,nkd->nd", render.bary[m].astype(np.float64), next_vertices[faces[render.tri[m]]])
        uv, _ = cam.project(X)
        flow[jj, ii, 0] = uv[:, 0] - (ii + 0.5)
        flow[jj, ii, 1] = uv[:, 1] - (jj + 0.5)
    return flow
