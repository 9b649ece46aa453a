"""Projective multi-view texturing of the model (Carranza et al. 2003; docs/METHOD.md 1a).

At the start of every frame pair t -> t+1 the model at t is textured from the
images I_t^k of all K cameras. Texture coordinates (each vertex's projection
into every camera), visibility and blending weights are computed once, from the
model at t, and held fixed for all deformation iterations between t and t+1
(paper, Step A 1). A :class:`ProjectiveTexture` holds them; its :meth:`render`
draws the *currently deformed* mesh into a camera with that texture (Step A 2):

    tex = ProjectiveTexture(vertices_t, faces, cameras, images_t, renders=renders_t)
    out = tex.render(k, scene.render(cameras[k]), background=plates[k])
    out.image   # (H, W, 3) float32 in [0, 255]: T_k, composited over the plate
                # (round and cast to uint8 for flow methods that want 8-bit input)
    out.mask    # (H, W) bool: rendered silhouette of the deformed mesh

The lookup is per fragment (ray hit), never per-vertex colour: a 26K-triangle
body covers 10-20 pixels per triangle at 1004^2, so per-vertex colours would blur
away the texture that optical flow needs (``bake_px`` bakes it instead on a lattice of
points about a pixel apart on the surface, for textures drawn again; :class:`_BakedTexture`).
Every fragment of the deformed mesh is
a fixed point of the surface (its triangle and barycentric coordinates), so the
fixed per-vertex data of the triangle's corners, interpolated barycentrically,
give its texture coordinates uv_j in every camera j, its depth z_j in camera j
at time t and its viewing angle theta_j at t. Every image I_j^t is sampled
bilinearly at uv_j and the samples are blended by the Carranza weights.

Visibility. Per vertex (``visible``, ``weights``, ``n_views``: for the scene flow
and for diagnostics): the vertex faces camera j, nothing occludes it
(MeshScene.visible, a ray test), and, with ``band_px`` > 0, it does not project
within ``band_px`` pixels of the boundary of the model's silhouette at t in
camera j (there the image colour is often the background's). Per fragment (what
the rendering uses): the fragment faces camera j, and z_j matches the depth map
of the rendering at t (a shadow-map test, tolerance ``depth_tol``). Cameras that saw
it in their silhouette band are only used when no camera saw it outside its band
(so the rim of T_k keeps the colours I_t^k had there instead of a hole), and
cameras that pass the depth test only with a tolerance widened for grazing
angles only when no camera passes it otherwise. The
Carranza weights of a fragment are evaluated over the cameras that see it;
interpolating per-vertex weights instead would drop a camera over every triangle
with a corner hidden from it, and near each self-occlusion edge T_k would no
longer reproduce I_t^k. Fragments that no camera saw at t (surface revealed by
the motion) get the ``fill`` colour and are reported by ``TexturedRender.textured``.

Pixel convention (DATASET.md): the centre of pixel (row j, column i) is at
(i + 0.5, j + 0.5); the images are sampled with meshtrack.imaging.sampling.sample_image.

Background: T_k has to show the same background as I_{t+1}^k, or the flow
latches onto the silhouette edge (docs/METHOD.md 1a). Pass the camera's clean plate
(``background=plate``), or a fixed colour (``background=(r, g, b)``) and apply
:func:`mask_image` with the same colour to I_{t+1}^k (outside its silhouette).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals
from meshtrack.imaging.render import MeshScene, Render
from meshtrack.imaging.sampling import crop_box, sample_image
from meshtrack.parallel import thread_map

# Fragments processed at a time by ProjectiveTexture.fragment_weights.
_FRAGMENT_BLOCK = 4096


def _in_blocks(n: int, work: Callable[[int, int], None], nthreads: int) -> None:
    """``work(s, e)`` for every block [s, e) of ``_FRAGMENT_BLOCK`` of n fragments, on ``nthreads``
    threads (meshtrack.parallel.thread_map; 0: every core). Each block writes its own rows of the
    caller's arrays, so the result is the same as one block after the other; numpy lets go of
    the GIL in the arithmetic on a block's arrays, which is most of a block's time."""
    thread_map(lambda s: work(s, min(s + _FRAGMENT_BLOCK, n)), range(0, n, _FRAGMENT_BLOCK), nthreads)


# Most subdivisions of a triangle's edge in a baked texture (_BakedTexture).
_BAKE_MAX_N = 32


# ---------------------------------------------------------------------------- images
def mask_image(image: np.ndarray, silhouette: np.ndarray, color=(0, 0, 0)) -> np.ndarray:
    """``image`` (H, W, 3) with every pixel outside ``silhouette`` (H, W) bool set to ``color``.

    Apply it to I_{t+1}^k when T_k is composited over the same fixed colour, so
    both images of the flow pair have the same background. Same dtype as ``image``.
    """
    out = np.array(image, copy=True)
    out[~np.asarray(silhouette, dtype=bool)] = np.asarray(color, dtype=out.dtype)
    return out


# ---------------------------------------------------------------------------- weights
def blending_weights(
    vertices: np.ndarray, normals: np.ndarray, cameras: Sequence[Camera], visible: np.ndarray, alpha: float = 4.0
) -> np.ndarray:
    """View-independent Carranza blending weights (K, V) float32 (docs/METHOD.md 1a).

    theta_k = angle between the normal n_i and the direction from x_i to camera
    k's centre (clamped to >= 1e-3 rad);
    omega_k = 1 / (1 + max_j(1/theta_j) - 1/theta_k)^alpha over the cameras where
    the vertex is ``visible`` (K, V) bool (0 elsewhere), normalised to sum to 1
    over k. The best-facing camera gets omega = 1; ``alpha`` sets how fast the
    others fall off. Vertices visible in no camera get all-zero weights.
    """
    visible = np.asarray(visible, dtype=bool)
    centres = np.stack([c.center for c in cameras])  # (K, 3)
    d = centres[:, None, :] - vertices[None, :, :]  # (K, V, 3)
    d /= np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-30)
    cos = np.einsum("kvi,vi->kv", d, normals)
    theta = np.maximum(np.arccos(np.clip(cos, -1.0, 1.0)), 1e-3)
    inv = np.where(visible, 1.0 / theta, -np.inf)
    best = inv.max(axis=0)  # (V,)
    with np.errstate(invalid="ignore", over="ignore"):
        omega = np.where(visible, (1.0 + best[None] - inv) ** (-float(alpha)), 0.0)
    total = omega.sum(axis=0)
    w = np.divide(omega, total[None], out=np.zeros_like(omega), where=total[None] > 0)
    return w.astype(np.float32)


def silhouette_band(mask: np.ndarray, band_px: float) -> np.ndarray:
    """(H, W) bool: pixels of ``mask`` within ``band_px`` pixels of its boundary.

    The distances are taken in the mask's bounding box grown by more than ``band_px``
    (every zero pixel within ``band_px`` of the mask lies in it): the same band as over
    the whole image, for the mask's share of the time."""
    out = np.zeros(mask.shape, dtype=bool)
    box = crop_box(mask, int(np.ceil(band_px)) + 2) if band_px > 0 else None
    if box is None:
        return out
    y0, y1, x0, x1 = box
    m = mask[y0:y1, x0:x1]
    dist = cv2.distanceTransform(m.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    out[y0:y1, x0:x1] = m & (dist <= band_px)
    return out


# ---------------------------------------------------------------------------- texture
@dataclass
class TexturedRender:
    """One camera's textured rendering T_k of the deformed mesh.

    image    (H, W, 3) float32 in [0, 255]: T_k, composited over the background
    mask     (H, W) bool: rendered silhouette of the deformed mesh
    textured (H, W) bool: pixels of the mesh that got texture from some camera
             (mask & ~textured: fragments seen by no camera at t, filled with ``fill``)
    weight   (H, W, K) float32 or None: the normalised per-fragment blending
             weights (only with ``return_weights=True``); they sum to 1 on ``textured``
    render   the Render it was drawn from

    Drawn with a ``box`` (ProjectiveTexture.render), every (H, W) array is that window's.
    """

    image: np.ndarray
    mask: np.ndarray
    textured: np.ndarray
    weight: np.ndarray | None
    render: Render


class ProjectiveTexture:
    """Texture coordinates, visibility and blending weights of the model at time t.

    vertices (V, 3) float64 and faces (T, 3) int32: the model at t;
    cameras: K Camera; images: K arrays (H_k, W_k, 3) (uint8 or float, 0-255), I_t^k;
    renders: optional K Render of this mesh state (MeshScene(vertices, faces).render
    of each camera), reused if the caller has them already;
    alpha: fall-off exponent of the blending weights;
    band_px: width in pixels of the band inside the silhouette boundary of the
    rendering at t that counts as invisible (0 disables);
    depth_tol, rel_depth_tol: shadow-map tolerance of the per-fragment test,
    max(depth_tol, rel_depth_tol * z) metres; slope_px: the fallback tolerance
    (used for a fragment only when no camera passes the first) adds
    slope_px * (z / f) * tan(theta), the depth change over slope_px pixels of a
    surface seen at angle theta (tan clamped at theta = 84 deg; the depth map is
    read at the nearest pixel centre);
    ray_tol: occlusion tolerance (metres) of the per-vertex ray test;
    min_weight: normalised weights below it are dropped (and the rest renormalised),
    which saves sampling cameras that would contribute next to nothing;
    bake_px > 0: from the second time :meth:`render` draws a camera on, it looks the
    colours up in a texture baked on the surface (:class:`_BakedTexture`, a lattice of
    points about ``bake_px`` pixels apart in every drawn triangle, each textured as a
    fragment is) instead of texturing every fragment; the first drawing of each camera,
    which a texture used once (a frame pair of one iteration) is all there is, textures
    every fragment, since baking costs a little more than that. 0 textures every fragment;
    nthreads: threads of the renderer and of the fragments' texturing, which runs in blocks
    of fragments on that many threads (0: every core; the result does not depend on it).

    Attributes: uv (K, V, 2) float32 pixel coordinates (DATASET.md convention,
    distortion included); depth (K, V) float32 camera-frame z; cos (K, V) float32
    cosine of the angle between the normal and the direction to the camera;
    visible (K, V) bool; weights (K, V) float32 per-vertex Carranza weights (each
    column sums to 1 where n_views > 0); n_views (V,) int; depth_maps: K (H, W)
    float32 depth at t, NaN off the model; band_masks: K (H, W) bool silhouette bands.
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        cameras: Sequence[Camera],
        images: Sequence[np.ndarray],
        renders: Sequence[Render] | None = None,
        alpha: float = 4.0,
        band_px: float = 2.0,
        depth_tol: float = 0.01,
        rel_depth_tol: float = 0.005,
        slope_px: float = 1.0,
        ray_tol: float = 1e-3,
        min_weight: float = 1e-3,
        normals: np.ndarray | None = None,
        nthreads: int = 0,
        bake_px: float = 0.0,
    ):
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int32)
        self.cameras = list(cameras)
        K = len(self.cameras)
        if len(images) != K:
            raise ValueError(f"{K} cameras but {len(images)} images")
        self.images = []
        for cam, img in zip(self.cameras, images):
            img = np.asarray(img)
            if img.ndim != 3 or img.shape[2] != 3 or img.shape[:2] != (cam.height, cam.width):
                raise ValueError(
                    f"camera {cam.name}: image of shape {img.shape}, expected ({cam.height}, {cam.width}, 3)"
                )
            self.images.append(np.ascontiguousarray(img, dtype=np.float32))
        self.alpha = float(alpha)
        self.band_px = float(band_px)
        self.depth_tol = float(depth_tol)
        self.rel_depth_tol = float(rel_depth_tol)
        self.slope_px = float(slope_px)
        self.min_weight = float(min_weight)
        self.bake_px = float(bake_px)
        self.nthreads = int(nthreads)  # the fragment blocks' threads (0: every core), as the renderer's
        self._bake = None  # _BakedTexture, made at the first baked render
        self._drawn = np.zeros(K, dtype=bool)  # cameras render() has drawn exactly

        scene = None
        if renders is None:
            scene = MeshScene(self.vertices, self.faces, nthreads)
            renders = scene.render_all(self.cameras)
        elif len(renders) != K:
            raise ValueError(f"{K} cameras but {len(renders)} renders")
        masks = [r.mask for r in renders]
        self._sizes = np.array([[c.width, c.height] for c in self.cameras], dtype=np.int64)
        ends = np.cumsum(self._sizes[:, 0] * self._sizes[:, 1])
        self._offsets = np.concatenate([[0], ends[:-1]])
        # the depth maps and bands, each a view of one flat array the fragments index
        self._depth_flat = np.full(int(ends[-1]), np.nan, dtype=np.float32)
        self._band_flat = np.zeros(int(ends[-1]), dtype=bool)
        self.depth_maps, self.band_masks = [], []
        for cam, r, m, s, e in zip(self.cameras, renders, masks, self._offsets, ends):
            d = self._depth_flat[s:e].reshape(cam.height, cam.width)
            np.copyto(d, r.depth, where=m)
            self.depth_maps.append(d)
            self._band_flat[s:e] = silhouette_band(m, self.band_px).ravel()
            self.band_masks.append(self._band_flat[s:e].reshape(cam.height, cam.width))

        self._focal = np.array([np.mean(c.focal) for c in self.cameras], dtype=np.float32)

        normals = vertex_normals(self.vertices, self.faces) if normals is None else normals
        self.normals = np.asarray(normals, dtype=np.float64)  # (V, 3) of the state textured
        V = len(self.vertices)
        self.uv = np.empty((K, V, 2), dtype=np.float32)
        self.depth = np.empty((K, V), dtype=np.float32)
        self.cos = np.empty((K, V), dtype=np.float32)
        self.visible = np.zeros((K, V), dtype=bool)
        if scene is None:
            scene = MeshScene(self.vertices, self.faces, nthreads)
        visible = scene.visible_all(self.cameras, self.vertices, normals, tol=ray_tol)
        for k, cam in enumerate(self.cameras):
            uv, z = cam.project(self.vertices)
            self.uv[k] = uv
            self.depth[k] = z
            d = cam.center - self.vertices
            self.cos[k] = np.einsum("ij,ij->i", normals, d) / np.maximum(np.linalg.norm(d, axis=1), 1e-30)
            vis = visible[k]
            if self.band_px > 0:
                idx = np.flatnonzero(vis)
                px = np.floor(uv[idx]).astype(np.int64)
                px[:, 0] = np.clip(px[:, 0], 0, cam.width - 1)
                px[:, 1] = np.clip(px[:, 1], 0, cam.height - 1)
                vis[idx] = masks[k][px[:, 1], px[:, 0]] & ~self.band_masks[k][px[:, 1], px[:, 0]]
            self.visible[k] = vis
        # Per-vertex data the fragments interpolate, laid out (V, 4 K) for one gather per corner.
        self._vdata = np.ascontiguousarray(
            np.stack([self.uv[..., 0], self.uv[..., 1], self.depth, self.cos], axis=0).transpose(2, 0, 1),
            dtype=np.float32,
        ).reshape(V, 4 * K)
        self._fdata = self._vdata[self.faces]  # (T, 3, 4 K): one gather per fragment
        w = blending_weights(self.vertices, normals, self.cameras, self.visible, self.alpha)
        if self.min_weight > 0:
            w[w < self.min_weight] = 0.0
            s = w.sum(axis=0)
            w = np.divide(w, s[None], out=np.zeros_like(w), where=s[None] > 0)
        self.weights = w.astype(np.float32)
        self.n_views = self.visible.sum(axis=0)

    # ------------------------------------------------------------------ rendering
    def fragment_weights(self, render: Render) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-fragment blending of a rendering of the deformed mesh.

        Every fragment (pixel hit) is a fixed point of the surface: its triangle
        and barycentric coordinates, applied to the mesh at t, give where it was
        at t. Interpolating the fixed per-vertex data of the triangle's corners
        gives its texture coordinates uv_j, its depth z_j in camera j (exact:
        depth is affine in the point) and the cosine of its viewing angle. It is
        visible in camera j when it faces j and z_j matches the depth map of
        the rendering at t (see the module docstring for the band and grazing
        fallbacks); the Carranza weights (docs/METHOD.md 1a) are then evaluated over
        the cameras that see it.

        Returns pixel indices (N,) into the flattened image, the fragments'
        normalised weights (N, K) float32, their texture coordinates (N, K, 2)
        float32 (meaningful where the weight is > 0), and textured (N,) bool
        (seen by at least one camera at t).
        """
        pix = np.flatnonzero(render.mask.ravel())
        tri = render.tri.ravel()[pix]
        bary = render.bary.reshape(-1, 3)[pix]  # (N, 3) float32
        N, K = len(pix), len(self.cameras)
        w = np.empty((N, K), dtype=np.float32)
        uv = np.empty((N, K, 2), dtype=np.float32)

        # Blocks of fragments keep the temporaries in cache (twice as fast as one pass).
        def block(s, e):
            w[s:e], uv[s:e, :, 0], uv[s:e, :, 1] = self._fragment_block(tri[s:e], bary[s:e])

        _in_blocks(N, block, self.nthreads)
        return pix, w, uv, w.sum(axis=1) > 0

    def _fragment_block(self, tri: np.ndarray, bary: np.ndarray, exclude: int | None = None):
        """Weights (n, K) and texture coordinates u, v (n, K) of n fragments
        (camera ``exclude`` contributes nothing)."""
        N, K = len(tri), len(self.cameras)
        # Interpolate u, v, z, cos of the triangle's corners: (4, N, K), each (N, K) contiguous.
        f = np.einsum("nc,ncj->nj", bary, self._fdata[tri])
        u, v, z, cos = np.ascontiguousarray(f.reshape(N, 4, K).transpose(1, 0, 2))
        if exclude is not None:
            cos[:, exclude] = -1.0
        # Candidate (fragment, camera) pairs, as linear indices into (N, K): facing, in front, inside.
        lin = np.flatnonzero(cos > 0)
        kk = lin % K
        uu, vv, zz = u.ravel()[lin], v.ravel()[lin], z.ravel()[lin]
        Wk, Hk = self._sizes[kk, 0], self._sizes[kk, 1]
        with np.errstate(invalid="ignore"):
            inside = (zz > 0) & (uu >= 0) & (vv >= 0) & (uu < Wk) & (vv < Hk)
        lin, kk, uu, vv, zz, Wk = lin[inside], kk[inside], uu[inside], vv[inside], zz[inside], Wk[inside]
        cc = cos.ravel()[lin]
        flat = self._offsets[kk] + vv.astype(np.int64) * Wk + uu.astype(np.int64)
        dz = np.abs(self._depth_flat[flat] - zz)  # NaN off the model at t: never seen
        tol = np.maximum(self.depth_tol, self.rel_depth_tol * zz)
        # The depth change over ``slope_px`` pixels of a surface seen at angle theta (the
        # depth map is read at the nearest pixel centre): the tolerance at grazing angles.
        c1 = np.clip(cc, 0.1, 1.0)
        slope = (self.slope_px / self._focal[kk]) * zz * np.sqrt(1.0 - c1 * c1) / c1
        # Visibility levels, best first: 0 depth test passed outside the silhouette band,
        # 1 passed in the band, 2 passed only with the grazing-angle tolerance. Each
        # fragment uses the cameras of its best level.
        with np.errstate(invalid="ignore"):
            lv = np.where(dz <= tol, 0, np.where(dz <= tol + slope, 2, 3)).astype(np.int8)
        if self.band_px > 0:
            lv[(lv == 0) & self._band_flat[flat]] = 1
        level = np.full(N * K, 3, dtype=np.int8)
        level[lin] = lv
        best_level = level.reshape(N, K).min(axis=1)
        keep = (lv == best_level[lin // K]) & (lv < 3)
        lin, cc = lin[keep], cc[keep]
        # Carranza weights over the cameras that see the fragment.
        inv_seen = 1.0 / np.maximum(np.arccos(np.minimum(cc, 1.0)), np.float32(1e-3))
        inv = np.full(N * K, -np.inf, dtype=np.float32)
        inv[lin] = inv_seen
        best = inv.reshape(N, K).max(axis=1)
        w = np.zeros(N * K, dtype=np.float32)
        w[lin] = (1.0 + best[lin // K] - inv_seen) ** np.float32(-self.alpha)
        w = w.reshape(N, K)
        total = w.sum(axis=1, keepdims=True)
        w = np.divide(w, total, out=np.zeros_like(w), where=total > 0)
        if self.min_weight > 0:
            w[w < self.min_weight] = 0.0
            total = w.sum(axis=1, keepdims=True)
            w = np.divide(w, total, out=np.zeros_like(w), where=total > 0)
        return w, u, v

    def _colors(self, tri: np.ndarray, bary: np.ndarray, exclude: int | None = None):
        """The texture of points of the surface at t (triangle ids (N,), barycentrics (N, 3)):
        colours (N, 3) float32 (0 where no camera saw the point), textured (N,) bool and the
        weights (N, K) float32; camera ``exclude`` contributes nothing."""
        N, K = len(tri), len(self.cameras)
        # Weights and texture coordinates per block of points (cache-sized temporaries),
        # then one bilinear lookup per camera over every point it textures.
        w_all = np.empty((N, K), dtype=np.float32)
        uv = np.empty((K, N, 2), dtype=np.float32)

        def block(s, e):
            w_all[s:e], u, v = self._fragment_block(tri[s:e], bary[s:e], exclude)
            uv[:, s:e, 0], uv[:, s:e, 1] = u.T, v.T

        _in_blocks(N, block, self.nthreads)
        color = np.zeros((N, 3), dtype=np.float32)
        for j in range(K):
            sel = np.flatnonzero(w_all[:, j] > 0)
            if len(sel):
                color[sel] += w_all[sel, j, None] * sample_image(self.images[j], uv[j, sel])
        return color, w_all.sum(axis=1) > 0, w_all

    def render(
        self,
        k: int,
        render: Render,
        background=None,
        fill=(128.0, 128.0, 128.0),
        return_weights: bool = False,
        leave_out: bool = False,
        box: tuple[int, int, int, int] | None = None,
    ) -> TexturedRender:
        """T_k: the deformed mesh of ``render`` (its rendering into camera ``k``), textured.

        background: (H, W, 3) image (the camera's clean plate), a colour (3,), or
        None (black). fill: colour of fragments no camera saw at t. Per fragment,
        T_k = sum_j w_j I_j^t(uv_j) with the normalised blending weights w_j.
        leave_out: texture from the other cameras only (camera k's own image
        excluded): what the others predict camera k sees through the model, so
        that the flow to I^k measures where the model's geometry is off.
        box: (y0, y1, x0, x1) (meshtrack.imaging.sampling.crop_box): draw only that window;
        every array returned is then the window's (identical to the same window of the
        full-size result), and fragments outside it are not drawn.
        With ``bake_px`` > 0 the colours come from the baked texture when camera ``k``
        has been drawn before, except with ``return_weights`` or ``leave_out``.
        """
        cam = self.cameras[k]
        H, W = cam.height, cam.width
        if render.tri.shape != (H, W):
            raise ValueError(f"camera {cam.name}: rendering of shape {render.tri.shape}, expected ({H}, {W})")
        y0, y1, x0, x1 = (0, H, 0, W) if box is None else box
        h, w = y1 - y0, x1 - x0
        if background is None:
            background = (0.0, 0.0, 0.0)
        bg = np.asarray(background)
        if bg.ndim == 3:
            if bg.shape != (H, W, 3):
                raise ValueError(f"camera {cam.name}: background of shape {bg.shape}, expected ({H}, {W}, 3)")
            image = bg[y0:y1, x0:x1].astype(np.float32)  # the window only, whatever the plate's dtype
        else:
            image = np.empty((h, w, 3), dtype=np.float32)
            image[:] = bg.astype(np.float32).reshape(3)
        mask = render.tri[y0:y1, x0:x1] >= 0
        pix = np.flatnonzero(mask.ravel())  # into the window
        tri = render.tri[y0:y1, x0:x1][mask]
        bary = render.bary[y0:y1, x0:x1][mask]
        if self.bake_px > 0 and self._drawn[k] and not (return_weights or leave_out):
            if self._bake is None:
                self._bake = _BakedTexture(self, self.bake_px)
            color, textured = self._bake.lookup(tri, bary)
            w_all = None
        else:
            color, textured, w_all = self._colors(tri, bary, k if leave_out else None)
            self._drawn[k] |= not leave_out
        color[~textured] = np.asarray(fill, dtype=np.float32)
        flat = image.reshape(-1, 3)
        flat[pix] = color
        tex_mask = np.zeros(h * w, dtype=bool)
        tex_mask[pix[textured]] = True
        weight = None
        if return_weights:
            weight = np.zeros((h * w, len(self.cameras)), dtype=np.float32)
            weight[pix] = w_all
            weight = weight.reshape(h, w, -1)
        return TexturedRender(image=image, mask=mask, textured=tex_mask.reshape(h, w), weight=weight, render=render)

    def render_all(
        self, vertices: np.ndarray, backgrounds=None, fill=(128.0, 128.0, 128.0), nthreads: int = 0
    ) -> list[TexturedRender]:
        """T_k for every camera of the mesh state ``vertices`` (V, 3) (same faces).

        backgrounds: one entry per camera (plate or colour), a single colour for
        all, or None.
        """
        scene = MeshScene(vertices, self.faces, nthreads)
        K = len(self.cameras)
        per_camera = (
            isinstance(backgrounds, (list, tuple))
            and len(backgrounds) == K
            and not all(np.isscalar(b) for b in backgrounds)
        )
        if not per_camera:
            backgrounds = [backgrounds] * K
        return [
            self.render(k, r, background=backgrounds[k], fill=fill)
            for k, r in enumerate(scene.render_all(self.cameras))
        ]


class _BakedTexture:
    """The texture of a ProjectiveTexture baked on the surface (``bake_px``, a meshtrack addition).

    A texture's colours are fixed (frame t's for its pair, frame 0's for the reference pass),
    so they are worth computing once per point of the surface rather than once per fragment
    of every rendering. Triangle f carries the lattice of barycentric points
    (n - i - j, i, j) / n, 0 <= i, j, i + j <= n, with n = ceil(L_f / bake_px) (at most
    _BAKE_MAX_N), L_f the longest projected edge of f in the cameras that see a corner of it
    at t (that it faces, if none does): the points are about ``bake_px`` pixels apart where
    f is drawn largest. Each point is textured exactly as a fragment there would be
    (ProjectiveTexture._colors), the first time a fragment of its triangle is drawn; a
    fragment then takes the linear interpolation of the three lattice points around it
    (one gather instead of the visibility tests and up to K bilinear lookups), over those
    of them some camera saw (textured when they hold at least half its weight).
    """

    def __init__(self, tex: ProjectiveTexture, spacing_px: float):
        self.tex = tex
        faces = tex.faces
        # the longest projected edge of every triangle in every camera
        uv = tex.uv[:, faces]  # (K, T, 3, 2)
        edge = np.sqrt(((uv - np.roll(uv, 1, axis=2)) ** 2).sum(axis=3)).max(axis=2)  # (K, T)
        edge = np.where(np.isfinite(edge), edge, 0.0)
        seen = tex.visible[:, faces].any(axis=2)
        facing = (tex.cos[:, faces] > 0).any(axis=2)
        length = np.where(
            seen.any(axis=0), np.where(seen, edge, 0.0).max(axis=0), np.where(facing, edge, 0.0).max(axis=0)
        )
        self.n = np.clip(np.ceil(length / spacing_px), 1, _BAKE_MAX_N).astype(np.int32)
        count = (self.n + 1) * (self.n + 2) // 2
        self.start = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int32)
        self.color = np.zeros((int(count.sum()), 3), dtype=np.float32)
        self.seen = np.zeros(len(self.color), dtype=bool)
        self.baked = np.zeros(len(faces), dtype=bool)

    def _bake(self, tris: np.ndarray) -> None:
        """Texture the lattice points of the triangles ``tris`` (unique, not baked yet)."""
        n = self.n[tris].astype(np.int64)
        count = (n + 1) * (n + 2) // 2
        t = np.repeat(tris, count)
        q = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)  # point in its triangle
        nn = np.repeat(n, count)
        # point q of a triangle of n: row i holds n + 1 - i points, q = i (n + 1) - i (i - 1) / 2 + j
        b = 2 * nn + 3
        i = np.floor((b - np.sqrt(b * b - 8.0 * q)) / 2).astype(np.int64)
        i -= (i * (nn + 1) - i * (i - 1) // 2) > q  # guard the square root's rounding
        i += ((i + 1) * (nn + 1) - (i + 1) * i // 2) <= q
        j = q - (i * (nn + 1) - i * (i - 1) // 2)
        bary = np.stack([nn - i - j, i, j], axis=1).astype(np.float32) / nn[:, None].astype(np.float32)
        idx = self.start[t] + q
        self.color[idx], self.seen[idx], _ = self.tex._colors(t.astype(np.int32), bary)
        self.baked[tris] = True

    def lookup(self, tri: np.ndarray, bary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Colours (N, 3) float32 (0 where untextured) and textured (N,) bool of fragments
        (triangle ids (N,), barycentrics (N, 3))."""
        new = np.unique(tri[~self.baked[tri]])
        if len(new):
            self._bake(new)
        n = self.n[tri]
        nf = n.astype(np.float32)
        s, r = (np.maximum(bary[:, c] * nf, np.float32(0)) for c in (1, 2))
        i = np.minimum(s.astype(np.int32), n - 1)  # s, r >= 0: the cast floors them
        j = np.minimum(r.astype(np.int32), n - 1 - i)
        fs, fr = s - i, r - j
        # the lower cell (i, j), (i, j + 1), (i + 1, j), or the upper one with (i + 1, j + 1) first
        up = (fs + fr > 1) & (i + j < n - 1)
        p00 = self.start[tri] + i * (n + 1) - i * (i - 1) // 2 + j
        p10 = p00 + (n + 1 - i)
        corners = (np.where(up, p10 + 1, p00), p00 + 1, p10)
        one = np.float32(1)
        weights = (np.where(up, fs + fr - one, one - fs - fr), np.where(up, one - fs, fr), np.where(up, one - fr, fs))
        color = np.zeros((len(tri), 3), dtype=np.float32)
        total = np.zeros(len(tri), dtype=np.float32)  # of the seen corners; all three sum to 1
        for c, w in zip(corners, weights):
            w = np.maximum(w, 0) * self.seen[c]
            color += w[:, None] * self.color[c]
            total += w
        np.divide(color, total[:, None], out=color, where=total[:, None] > 0)
        return color, total >= 0.5
