"""Ray-cast rendering of a mesh state into calibrated cameras (open3d / Embree).

For a mesh state ``vertices (V, 3)`` with fixed ``faces (T, 3)`` and a camera, a
:class:`Render` holds per pixel the triangle id (-1 where the mesh is not hit),
the barycentric weights of that triangle's three vertices, and the depth (camera
z, inf where not hit); its ``mask`` is the rendered silhouette. Rays are the
camera's true rays through every pixel centre (lens distortion included), and
only pixels inside the projected bounding box of the mesh are cast.

    scene = MeshScene(vertices, faces)
    r = scene.render(camera)                     # Render
    vis = scene.visible(camera, vertices, vertex_normals(vertices, faces))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals

_INVALID = np.uint32(0xFFFFFFFF)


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

    def cast(self, origins: np.ndarray, directions: np.ndarray):
        """Cast rays: t_hit (N,) float32 (in units of |direction|, inf if none),
        triangle ids (N,) int32 (-1 if none), barycentrics (N, 3) float32."""
        n = len(directions)
        rays = np.empty((n, 6), dtype=np.float32)
        rays[:, :3] = origins
        rays[:, 3:] = directions
        res = self._scene.cast_rays(o3d.core.Tensor(rays), nthreads=self.nthreads)
        t_hit = res["t_hit"].numpy()
        prim = res["primitive_ids"].numpy()
        uv = res["primitive_uvs"].numpy()
        hit = prim != _INVALID
        tri = np.where(hit, prim, 0).astype(np.int64).astype(np.int32)
        tri[~hit] = -1
        bary = np.empty((n, 3), dtype=np.float32)
        bary[:, 1] = uv[:, 0]
        bary[:, 2] = uv[:, 1]
        bary[:, 0] = 1.0 - uv[:, 0] - uv[:, 1]
        bary[~hit] = 0.0
        return t_hit, tri, bary

    def window(self, camera: Camera, pad: int = 2) -> tuple[int, int, int, int]:
        """Pixel window (x0, y0, x1, y1) holding the mesh's projection in ``camera``."""
        uv, depth = camera.project(self.vertices[self._used])
        if (depth <= 0).any() or not np.isfinite(uv).all():
            return 0, 0, camera.width, camera.height  # mesh around or behind the camera
        x0 = int(np.clip(np.floor(uv[:, 0].min()) - pad, 0, camera.width))
        y0 = int(np.clip(np.floor(uv[:, 1].min()) - pad, 0, camera.height))
        x1 = int(np.clip(np.ceil(uv[:, 0].max()) + pad, 0, camera.width))
        y1 = int(np.clip(np.ceil(uv[:, 1].max()) + pad, 0, camera.height))
        return x0, y0, x1, y1

    def render(self, camera: Camera) -> Render:
        """Triangle ids, barycentrics and depth of every pixel of ``camera``."""
        return self.render_all([camera])[0]

    def render_all(self, cameras: Sequence[Camera]) -> list[Render]:
        """:meth:`render` of every camera, the rays of all of them cast in one batch."""
        windows = [self.window(cam) for cam in cameras]
        origins, dirs = [], []
        for cam, (x0, y0, x1, y1) in zip(cameras, windows):
            if x1 > x0 and y1 > y0:
                d = cam.pixel_directions[y0:y1, x0:x1].reshape(-1, 3)
                dirs.append(d)
                origins.append(np.broadcast_to(cam.center.astype(np.float32), d.shape))
        hits = self.cast(np.concatenate(origins), np.concatenate(dirs)) if dirs else None
        out, start = [], 0
        for cam, (x0, y0, x1, y1) in zip(cameras, windows):
            H, W = cam.height, cam.width
            tri = np.full((H, W), -1, dtype=np.int32)
            bary = np.zeros((H, W, 3), dtype=np.float32)
            depth = np.full((H, W), np.inf, dtype=np.float32)
            if x1 > x0 and y1 > y0:
                shape = (y1 - y0, x1 - x0)
                end = start + shape[0] * shape[1]
                t_hit, t_id, b = (h[start:end] for h in hits)
                start = end
                tri[y0:y1, x0:x1] = t_id.reshape(shape)
                bary[y0:y1, x0:x1] = b.reshape(shape + (3,))
                depth[y0:y1, x0:x1] = t_hit.reshape(shape)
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
