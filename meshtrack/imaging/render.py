"""Ray-cast rendering of a mesh state into calibrated cameras (open3d / Embree).

For a mesh state ``vertices (V, 3)`` with fixed ``faces (T, 3)`` and a camera, a
:class:`Render` holds per pixel the triangle id (-1 where the mesh is not hit),
the barycentric weights of that triangle's three vertices, and the depth (camera
z, inf where not hit); its ``mask`` is the rendered silhouette. Rays are the
camera's true rays through every pixel centre (lens distortion included), and
only pixels that can hit the mesh are cast (:meth:`MeshScene.footprint`: tiles near the
projected vertices, inside the mesh's projected bounding box); the others are misses.

    scene = MeshScene(vertices, faces)
    r = scene.render(camera)                     # Render
    vis = scene.visible(camera, vertices, vertex_normals(vertices, faces))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import open3d as o3d

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals

# MeshScene.footprint: tile size (pixels), the bend of a triangle's edges under lens
# distortion (a fraction of its size), and the largest reach (tiles) it handles; meshes of
# larger triangles cast the whole window.
_TILE = 4
_BULGE = 0.05
_MAX_REACH_TILES = 8


@dataclass
class Render:
    """One camera's rendering of a mesh state.

    tri   (H, W) int32: triangle id, -1 where no triangle is hit
    bary  (H, W, 3) float32: weights of the triangle's vertices 0, 1, 2 (0 off the mesh)
    depth (H, W) float32: camera-frame z of the hit, inf off the mesh
    """

    tri: np.ndarray
    bary: np.ndarray
    depth: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool rendered silhouette."""
        return self.tri >= 0

    def interpolate(self, faces: np.ndarray, values: np.ndarray, fill=0.0) -> np.ndarray:
        """Barycentric interpolation of per-vertex ``values`` (V, ...) at every pixel.

        Returns (H, W, ...) with ``fill`` off the mesh.
        """
        values = np.asarray(values)
        out = np.full(self.tri.shape + values.shape[1:], fill, dtype=np.result_type(values, np.float32))
        m = self.mask
        tri = self.tri[m]
        b = self.bary[m]
        corners = values[faces[tri]]  # (n, 3, ...)
        out[m] = np.einsum("nk,nk...->n...", b, corners)
        return out


class MeshScene:
    """A mesh state loaded into an Embree BVH, ready to cast rays against.

    Build one per mesh state (construction is a few milliseconds for 26K
    triangles); ``nthreads=0`` lets open3d use every core.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, nthreads: int = 0):
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int32)
        self.nthreads = int(nthreads)
        self._scene = o3d.t.geometry.RaycastingScene(nthreads=self.nthreads)
        self._scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(self.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(self.faces, dtype=np.uint32)),
        )
        self._used = np.unique(self.faces)
        self._corners = [np.ascontiguousarray(self.faces[:, i]) for i in range(3)]

    def cast(self, origins: np.ndarray, directions: np.ndarray):
        """Cast rays: t_hit (N,) float32 (in units of |direction|, inf if none),
        triangle ids (N,) int32 (-1 if none), barycentrics (N, 3) float32."""
        rays = np.empty((len(directions), 6), dtype=np.float32)
        rays[:, :3] = origins
        rays[:, 3:] = directions
        return self._cast_rays(rays)

    def _cast_rays(self, rays: np.ndarray):
        """:meth:`cast` of rays (N, 6) float32 (origin, direction)."""
        res = self._scene.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=self.nthreads)
        t_hit = res["t_hit"].numpy()
        # open3d's invalid id 0xFFFFFFFF read as int32 is -1; the others are < 2^31
        tri = res["primitive_ids"].numpy().view(np.int32)
        uv = res["primitive_uvs"].numpy()
        bary = np.empty((len(rays), 3), dtype=np.float32)
        bary[:, 1:] = uv
        bary[:, 0] = 1.0 - uv[:, 0] - uv[:, 1]
        bary[tri < 0] = 0.0
        return t_hit, tri, bary

    def window(self, camera: Camera, pad: int = 2) -> tuple[int, int, int, int]:
        """Pixel window (x0, y0, x1, y1) holding the mesh's projection in ``camera``."""
        return self._window(camera, *camera.project(self.vertices[self._used]), pad)

    @staticmethod
    def _window(camera: Camera, uv: np.ndarray, depth: np.ndarray, pad: int = 2) -> tuple[int, int, int, int]:
        if (depth <= 0).any() or not np.isfinite(uv).all():
            return 0, 0, camera.width, camera.height  # mesh around or behind the camera
        x0 = int(np.clip(np.floor(uv[:, 0].min()) - pad, 0, camera.width))
        y0 = int(np.clip(np.floor(uv[:, 1].min()) - pad, 0, camera.height))
        x1 = int(np.clip(np.ceil(uv[:, 0].max()) + pad, 0, camera.width))
        y1 = int(np.clip(np.ceil(uv[:, 1].max()) + pad, 0, camera.height))
        return x0, y0, x1, y1

    def footprint(self, camera: Camera) -> tuple[tuple[int, int, int, int], np.ndarray | None]:
        """The pixels whose rays can hit the mesh in ``camera``: its :meth:`window` and, inside
        it, a (y1 - y0, x1 - x0) bool mask, or None for the whole window (the mesh around or
        behind the camera, or triangles larger than _MAX_REACH_TILES tiles).

        A ray through a pixel centre hits a triangle only where the centre lies in the
        triangle's projection, within reach = e + g pixels of each of its corners along
        either axis (e the largest extent of any projected triangle, g = 1 pixel of slack,
        plus _BULGE e for the bend of the edges when the lens is distorted). The mask is the
        _TILE x _TILE tiles holding a vertex's projection, grown by the tiles within reach:
        casting its rays alone gives the same rendering as casting the window's, and it
        leaves out most of the window's misses (a meshtrack addition).
        """
        uv, depth = camera.project(self.vertices)
        used = uv[self._used]
        win = self._window(camera, used, depth[self._used])
        x0, y0, x1, y1 = win
        if x1 <= x0 or y1 <= y0 or (depth[self._used] <= 0).any() or not np.isfinite(used).all():
            return win, None
        extent = 0.0
        for w in (np.ascontiguousarray(uv[:, 0]), np.ascontiguousarray(uv[:, 1])):
            a, b, c = w[self._corners[0]], w[self._corners[1]], w[self._corners[2]]
            extent = max(extent, float(np.abs(a - b).max()), float(np.abs(b - c).max()), float(np.abs(a - c).max()))
        reach = extent * (1.0 + (0.0 if camera.is_undistorted else _BULGE)) + 1.0
        # a pixel centre within ``reach`` of a vertex: its column within reach + 1 of the vertex's
        r = int(np.ceil((reach + 1.0) / _TILE))
        if r > _MAX_REACH_TILES:
            return win, None
        h, w = y1 - y0, x1 - x0
        ix = np.clip(np.floor(used[:, 0]).astype(np.int64) - x0, 0, w - 1) // _TILE
        iy = np.clip(np.floor(used[:, 1]).astype(np.int64) - y0, 0, h - 1) // _TILE
        tiles = np.zeros((-(-h // _TILE), -(-w // _TILE)), dtype=np.uint8)
        tiles[iy, ix] = 1
        tiles = cv2.dilate(tiles, np.ones((2 * r + 1, 2 * r + 1), dtype=np.uint8))
        mask = np.repeat(np.repeat(tiles.astype(bool), _TILE, axis=0), _TILE, axis=1)[:h, :w]
        return win, mask

    def render(self, camera: Camera) -> Render:
        """Triangle ids, barycentrics and depth of every pixel of ``camera``."""
        return self.render_all([camera])[0]

    def render_all(self, cameras: Sequence[Camera]) -> list[Render]:
        """:meth:`render` of every camera, the rays of all of them cast in one batch (only
        those of each camera's :meth:`footprint`)."""
        pixels = []  # per camera, the flat indices of the pixels cast
        for cam in cameras:
            (x0, y0, x1, y1), mask = self.footprint(cam)
            if mask is None:
                mask = np.ones((max(y1 - y0, 0), max(x1 - x0, 0)), dtype=bool)
            rows, cols = np.nonzero(mask)
            pixels.append((rows + y0) * cam.width + (cols + x0))
        ends = np.cumsum([len(p) for p in pixels])
        rays = np.empty((int(ends[-1]) if len(ends) else 0, 6), dtype=np.float32)
        for cam, idx, end in zip(cameras, pixels, ends):
            rays[end - len(idx) : end, :3] = cam.center.astype(np.float32)
            rays[end - len(idx) : end, 3:] = cam.pixel_directions.reshape(-1, 3)[idx]
        hits = self._cast_rays(rays) if len(rays) else None
        out = []
        for cam, idx, end in zip(cameras, pixels, ends):
            H, W = cam.height, cam.width
            tri = np.full((H, W), -1, dtype=np.int32)
            bary = np.zeros((H, W, 3), dtype=np.float32)
            depth = np.full((H, W), np.inf, dtype=np.float32)
            if len(idx):
                t_hit, t_id, b = (h[end - len(idx) : end] for h in hits)
                tri.ravel()[idx] = t_id
                bary.reshape(-1, 3)[idx] = b
                depth.ravel()[idx] = t_hit
            out.append(Render(tri=tri, bary=bary, depth=depth))
        return out

    def visible(
        self, camera: Camera, points: np.ndarray, normals: np.ndarray | None = None, tol: float = 1e-3
    ) -> np.ndarray:
        """(N,) bool: points on the mesh seen by ``camera``.

        A point is visible when it projects into the image in front of the
        camera, nothing on the mesh lies between it and the camera centre
        (a ray towards the point hits no surface more than ``tol`` metres before
        it), and, if ``normals`` are given, it faces the camera.
        """
        return self.visible_all([camera], points, normals, tol)[0]

    def visible_all(
        self, cameras: Sequence[Camera], points: np.ndarray, normals: np.ndarray | None = None, tol: float = 1e-3
    ) -> np.ndarray:
        """(K, N) bool: :meth:`visible` in every camera, the rays of all of them cast in one batch."""
        points = np.asarray(points, dtype=np.float64)
        ok = np.zeros((len(cameras), len(points)), dtype=bool)
        origins, dirs, dists = [], [], []
        for k, cam in enumerate(cameras):
            c = cam.center
            d = points - c
            uv, depth = cam.project(points)
            ok[k] = (depth > 0) & cam.in_image(uv)
            if normals is not None:
                ok[k] &= np.einsum("ij,ij->i", normals, -d) > 0
            idx = np.flatnonzero(ok[k])
            dirs.append(d[idx].astype(np.float32))
            origins.append(np.broadcast_to(c.astype(np.float32), (len(idx), 3)))
            dists.append(np.linalg.norm(d[idx], axis=1))
        if ok.any():
            t_hit, _, _ = self.cast(np.concatenate(origins), np.concatenate(dirs))
            ok[ok] = t_hit >= 1.0 - tol / np.concatenate(dists)
        return ok

    def vertex_visibility(self, cameras: list[Camera], tol: float = 1e-3) -> np.ndarray:
        """(K, V) bool visibility of every vertex of this state in every camera."""
        return self.visible_all(cameras, self.vertices, vertex_normals(self.vertices, self.faces), tol)


def render_all(vertices: np.ndarray, faces: np.ndarray, cameras: list[Camera], nthreads: int = 0) -> list[Render]:
    """Render one mesh state into every camera."""
    return MeshScene(vertices, faces, nthreads).render_all(cameras)
