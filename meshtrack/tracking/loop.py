"""The tracking loop of the paper's Fig. 3, shared by RAWFL, Step A and Step B.

For every pair of frames t, t+1 (paper Section 3.2 steps 1-8, Section 3.4 I-XI):

1/I.   projectively texture the model at t from the images I_t (texture
       coordinates, visibility and blending weights fixed for this pair);
2/II.  render the textured, currently deformed model into every camera (T_k),
       with a background that matches I_{t+1} off the model: both images masked to grey outside
       their silhouettes (``track.background: mask``, the default) or the camera's clean plate
       (``plate``, the paper's);
3/III. optical flow T_k -> I_{t+1}^k (the first iteration, where the model is
       still at its pose of t, may take the cached frame-to-frame flow I_t -> I_{t+1});
4/IV.  scene flow of every vertex visible in >= 2 cameras;
5/V.   filter it (silhouette consistency at t+1, geodesic Gaussian, invalid -> 0);
       RAWFL skips this and moves along the unfiltered flow;
6/VI-IX. deform: Step A moves every vertex by its filtered displacement; Step B
       moves the markers' targets by theirs and reconstructs the mesh with the
       Laplacian scheme (meshtrack.tracking.deformation.LaplacianDeformer);
7/X.   repeat from 2 until the silhouette overlap error E_ov(t+1) is below
       ``tr_ov``, stops improving by ``min_improvement`` (relative), or after
       ``max_iterations``; the iterate with the lowest E_ov is kept;
8/XI.  d(t+1) = d(t) + d_ACCUM, i.e. the kept iterate is the model at t+1.

Everything is vectorised over vertices and pixels; the per-iteration cost is
the flows plus about a second at the paper's scale (bench/bench_track.py).

    tracker = Tracker(cameras, faces, frames, flow=FlowProvider("dis"), params=TrackParams())
    result = tracker.run(aligned_scan_vertices, deformation=StepA())
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals
from meshtrack.data.motion import Motion
from meshtrack.errors import MeshtrackError
from meshtrack.evaluation.metrics import overlap_error
from meshtrack.imaging.flow import MASK_MARGIN, aperture_filter, aperture_tau, compute_flow
from meshtrack.imaging.render import MeshScene, Render
from meshtrack.imaging.sampling import crop_box, signed_distance
from meshtrack.parallel import thread_map
from meshtrack.tracking.projective_texture import ProjectiveTexture
from meshtrack.tracking.rim_constraints import (
    coverage_constraints,
    merge_constraints,
    outside_constraints,
    part_rigid_displacements,
    rigid_step,
    rim_constraints,
)
from meshtrack.tracking.sceneflow import scene_flow
from meshtrack.tracking.sceneflow_filter import MeshGaussian, filter_displacements
from meshtrack.tracking.shading import Shading, pixel_normals

log = logging.getLogger("meshtrack.tracking.loop")

VARIANTS = ("rawfl", "step_a", "step_b")
MASK_GREY = 128.0
"""Background grey of both flow images with ``background: mask``."""


# ------------------------------------------------------------------ parameters
@dataclass
class TrackParams:
    """The tracking loop's parameters (config section ``track``; see schema.yaml)."""

    tr_ov: float = 0.02
    max_iterations: int = 6
    min_improvement: float = 0.01
    keep_best: bool = True
    predict: float = 1.0
    predict_variants: tuple = ("step_b",)
    cached_flow_first_iteration: bool = True
    background: str = "mask"
    background_margin_px: int = 3
    texture_alpha: float = 4.0
    texture_band_px: float = 2.0
    texture_bake_px: float = 0.0
    flow_mask_dilation_px: int = 24
    roi: bool = True
    sceneflow_weights: str = "cosine"
    gauss_newton: int = 2
    min_condition: float = 0.01
    min_views: int = 2
    filter_sigma: float = 0.03
    filter_method: str = "dijkstra"
    filter_tolerance_px: float = 2.0
    filter_camera_tolerance: int = 1
    filter_max_step_m: float = 0.0
    filter_fill_invalid: bool = True
    filter_robust: float = 3.0
    silhouette_weight: float = 0.5
    silhouette_band_px: float = 1.5
    silhouette_max_px: float = 8.0
    silhouette_max_cos: float = 0.5
    silhouette_pull: float = 0.5
    silhouette_pull_min_px: float = 1.0
    silhouette_cover: float = 0.0
    silhouette_carried: bool = True
    filter_accept_closer: bool = True
    coarse_iterations: int = 3
    coarse_max_px: float = 24.0
    coarse_min_px: float = 2.0
    coarse_variants: tuple = ("step_b",)
    coarse_parts: int = 12
    coarse_part_min_rows: int = 30
    reference_every: int = 1
    reference_variants: tuple = ("step_b",)
    reference_max_rise: float = 0.1
    reference_gain_sigma_px: float = 0.0
    relight_enabled: bool = True
    relight_variants: tuple = ("rawfl", "step_a", "step_b")
    relight_sigma_px: float = 2.0
    relight_ridge: float = 0.001
    relight_forget: float = 0.95
    aperture_prior_m: float = 0.01
    aperture_noise: float = 2.0
    aperture_window_px: float = 3.0
    aperture_presmooth_px: float = 1.0
    aperture_spread_m: float = 0.05
    aperture_variants: tuple = ("step_a", "step_b")
    nthreads: int = 0

    @classmethod
    def paper(cls, **overrides) -> TrackParams:
        """The paper's loop, without meshtrack's additions (config/faithful.yaml): no
        prediction, the rendering over the clean plate, the silhouette test in all cameras
        with 1 px of slack, no bound on a displacement, invalid displacements zeroed, no
        silhouette rim or pull rows, no coarse step, the flow as measured (no aperture filter)."""
        base = dict(
            predict=0.0,
            predict_variants=(),
            background="plate",
            filter_tolerance_px=1.0,
            filter_camera_tolerance=0,
            filter_max_step_m=0.0,
            filter_fill_invalid=False,
            filter_robust=0.0,
            filter_accept_closer=False,
            silhouette_weight=0.0,
            silhouette_pull=0.0,
            coarse_iterations=0,
            reference_every=0,
            relight_enabled=False,
            aperture_prior_m=0.0,
        )
        return cls(**{**base, **overrides})

    @classmethod
    def from_config(cls, section: dict) -> TrackParams:
        flat = {}
        for key, value in section.items():
            if isinstance(value, dict):
                for k2, v2 in value.items():
                    flat[f"{key}_{k2}"] = v2
            else:
                flat[key] = value
        known = set(cls.__dataclass_fields__)
        for key in (
            "predict_variants",
            "coarse_variants",
            "reference_variants",
            "relight_variants",
            "aperture_variants",
        ):
            if key in flat:
                flat[key] = tuple(flat[key])
        return cls(**{k: v for k, v in flat.items() if k in known})


# ------------------------------------------------------------------ inputs
class FrameSource(Protocol):
    """What the loop reads per frame (K cameras, in the order of ``cameras``)."""

    def images(self, t: int) -> list[np.ndarray]: ...  # K (H, W, 3) uint8 RGB
    def silhouettes(self, t: int) -> list[np.ndarray]: ...  # K (H, W) bool
    def backgrounds(self) -> list[np.ndarray | tuple]: ...  # K plates (H, W, 3) or colours
    def cached_flows(self, t: int) -> list[np.ndarray] | None: ...  # K (H, W, 2): I_t -> I_{t+1}


FlowFn = Callable[..., np.ndarray]
"""flow(k, t, rendered, next_image, mask, state, box=None) -> (h, w, 2) float32: the flow of
camera k from T_k to I_{t+1}^k over the images given, (h, w, 3) each, with the (h, w) bool mask
of the pixels that need it; box (y0, y1, x0, x1): the window of the camera's image they are
(the tracker's region of interest), None for the whole image."""


@dataclass
class FlowProvider:
    """Optical flow of a registered method (meshtrack.imaging.flow) between T_k and I_{t+1}^k."""

    method: str
    params: dict | None = None

    def __call__(self, k, t, rendered, next_image, mask, state, box=None) -> np.ndarray:
        return compute_flow(self.method, rendered, next_image, self.params, mask=mask)


@dataclass
class OracleFlow:
    """Exact flow from the ground truth, for validating the geometry chain apart
    from flow quality: every rendered fragment of the current model (triangle,
    barycentrics) is carried to where that surface point is at t+1 in the ground
    truth ``truth`` (n_frames, V, 3), projected into camera k."""

    truth: np.ndarray
    faces: np.ndarray
    cameras: Sequence[Camera]

    def __call__(self, k, t, rendered, next_image, mask, state, box=None) -> np.ndarray:
        r = state.renders[k]
        cam = self.cameras[k]
        y0, y1, x0, x1 = (0, cam.height, 0, cam.width) if box is None else box
        tri, bary = r.tri[y0:y1, x0:x1], r.bary[y0:y1, x0:x1]
        flow = np.full(tri.shape + (2,), np.nan, dtype=np.float32)
        m = tri >= 0
        pts = np.einsum("nk,nkd->nd", bary[m], np.asarray(self.truth[t + 1], dtype=np.float64)[self.faces[tri[m]]])
        uv, _ = cam.project(pts)
        jj, ii = np.nonzero(m)
        flow[m] = (uv - np.stack([ii + x0 + 0.5, jj + y0 + 0.5], axis=1)).astype(np.float32)
        return flow


# ------------------------------------------------------------------ deformations
class Deformation(Protocol):
    """How a displacement field moves the model (Step A: directly; Step B: Laplacian)."""

    filtered: bool
    name: str  # the variant: rawfl, step_a, step_b

    def start(self, t: int, vertices: np.ndarray) -> None: ...
    def apply(
        self, vertices: np.ndarray, displacement: np.ndarray, valid: np.ndarray, measured: np.ndarray | None = None
    ) -> np.ndarray:
        """valid (V,) bool: the vertices the displacement moves (filtered: measured or
        filled); measured (V,) bool: the ones whose own scene flow passed the filter."""


class RawFlow:
    """RAWFL: move every vertex along its unfiltered scene flow (0 where unsolvable)."""

    filtered = False
    name = "rawfl"

    def start(self, t, vertices):
        pass

    def apply(self, vertices, displacement, valid, measured=None):
        return vertices + np.where(valid[:, None], displacement, 0.0)


class StepA(RawFlow):
    """Step A: move every vertex along its filtered scene flow (paper step 6)."""

    filtered = True
    name = "step_a"


class StepB:
    """Step B: the markers' targets move by their filtered flow; the Laplacian
    scheme reconstructs the whole mesh from them (paper steps VI-IX).

    ``deformer`` is a meshtrack.tracking.deformation.LaplacianDeformer built on the rest mesh
    with the marker indices ``deformer.markers``.
    """

    filtered = True
    name = "step_b"

    def __init__(self, deformer):
        self.deformer = deformer
        self.markers = np.asarray(deformer.markers)

    def start(self, t, vertices):
        pass

    def apply(self, vertices, displacement, valid, measured=None):
        # b_i = p_i + d(t, m_i) + d_ACCUM(m_i): the markers' current positions plus
        # this iteration's filtered displacement (IX resets d_ACCUM to p_REC - p - d(t)).
        # The soft rows: every vertex (its filled displacement where unmeasured), or with
        # the deformer's own_unmeasured only the measured ones (the Laplacian owns the rest).
        targets = vertices[self.markers] + displacement[self.markers]
        dense = vertices + displacement if self.deformer.dense_weight > 0 else None
        return self.deformer.deform(targets, dense_targets=dense, measured=measured).vertices


# ------------------------------------------------------------------ the loop
@dataclass
class IterationState:
    """What one iteration sees: the current model and its renders."""

    t: int
    iteration: int
    vertices: np.ndarray
    renders: list[Render]


@dataclass
class PairResult:
    vertices: np.ndarray
    overlap_error: float
    overlap_start: float
    iterations: int
    seconds: float
    history: list[float] = field(default_factory=list)


@dataclass
class TrackResult:
    """vertices (n_frames, V, 3) float32; overlap_error (n_frames,) E_ov of each frame's model
    against that frame's silhouettes; iterations (n_frames,) int (0 at frame 0);
    seconds (n_frames,) per frame pair (0 at frame 0); timing: seconds per part over the run."""

    vertices: np.ndarray
    overlap_error: np.ndarray
    iterations: np.ndarray
    seconds: np.ndarray
    timing: dict

    def motion(self, faces: np.ndarray) -> Motion:
        """The run as a :class:`meshtrack.data.motion.Motion` of the mesh ``faces`` (T, 3)
        (meshtrack.data.motion.write_motion writes it as motion.npz)."""
        return Motion(
            vertices=self.vertices,
            faces=np.asarray(faces, dtype=np.int32),
            overlap_error=self.overlap_error,
            iterations=self.iterations,
            seconds=self.seconds,
            times=dict(self.timing),
        )


def reference_gain(current: np.ndarray, reference: np.ndarray, mask: np.ndarray, sigma_px: float) -> np.ndarray:
    """(H, W, 3) per-pixel colour gain that gives the reference rendering ``reference`` the
    low frequencies of ``current`` (both (H, W, 3), 0-255, the same mesh state drawn with two
    textures) over ``mask`` (H, W) bool: the ratio of their Gaussian blurs (``sigma_px``)
    normalised by the blurred mask, clipped to [0.5, 2]. The light on a surface point
    changes as the body turns, so the texture of frame 0 differs from frame t+1 by a smooth
    shading field (13.6 grey levels on the suite's walk after 30 frames, which biased the
    reference flow by 0.55 px on the true pose; 0.17 px with the gain at 3 px). An error of a
    pixel or two along the surface, what the reference pass is there to see, hardly changes
    a blur that wide."""
    import cv2

    m = mask.astype(np.float32)
    w = cv2.GaussianBlur(m, (0, 0), sigma_px) + 1e-6
    a = cv2.GaussianBlur(np.asarray(current, np.float32) * m[..., None], (0, 0), sigma_px) / w[..., None]
    b = cv2.GaussianBlur(np.asarray(reference, np.float32) * m[..., None], (0, 0), sigma_px) / w[..., None]
    return np.clip((a + 1.0) / (b + 1.0), 0.5, 2.0)


# The luma weights of RGB (ITU-R BT.601): the grey of the light estimate and of the residual.
_GREY = np.array([0.299, 0.587, 0.114], np.float32)


def release(renders: list[Render]) -> None:
    """Empty a set of renders the loop is done with, which frames further up may still name:
    the renders of a state are handed down from run() through track_pair to the iterations,
    and a set is 160 MB at the paper's scale (8 cameras of 1004x1004: triangle ids,
    barycentrics, depth), so a state the loop leaves is freed in place, not when every
    caller has returned."""
    renders.clear()


class Tracker:
    """The loop of the paper's Fig. 3 over a sequence (module docstring).

    cameras: K Camera; faces (T, 3); frames: a FrameSource; flow: a FlowFn
    (FlowProvider of a registered method, or OracleFlow); params: TrackParams;
    rest_vertices (V, 3): the rest mesh (aligned scan) on which the filter's
    geodesic kernel is built once.
    """

    def __init__(
        self,
        cameras: Sequence[Camera],
        faces: np.ndarray,
        frames: FrameSource,
        flow: FlowFn,
        params: TrackParams,
        rest_vertices: np.ndarray,
    ):
        self.cameras = list(cameras)
        self.faces = np.asarray(faces, dtype=np.int32)
        self.frames = frames
        self.flow = flow
        self.p = params
        self.timing = dict.fromkeys(("render", "texture", "flow", "sceneflow", "filter", "deform", "io"), 0.0)
        self._gauss = None
        self._rest = np.asarray(rest_vertices, dtype=np.float64)
        self._tex_ref = None
        self._tex0 = None  # the texture of frame 0 (reference pass, light estimate)
        self._shading = None  # the light estimate (track.relight) of the variant being run
        self._parts = None
        self._aperture_on = False  # track.aperture applies to the variant being tracked

    @property
    def parts(self) -> np.ndarray:
        """(V,) the part of every vertex for the per-part coarse step: the rest mesh cut into
        ``coarse_parts`` connected patches (meshtrack.tracking.segmentation.segment), once."""
        if self._parts is None:
            from meshtrack.tracking.segmentation import segment

            self._parts = segment(self._rest, self.faces, int(self.p.coarse_parts)).labels
        return self._parts

    @property
    def gauss(self) -> MeshGaussian:
        if self._gauss is None:
            self._gauss = MeshGaussian(self._rest, self.faces, sigma=self.p.filter_sigma, method=self.p.filter_method)
        return self._gauss

    def _tick(self, part: str, t0: float) -> float:
        t1 = time.perf_counter()
        self.timing[part] += t1 - t0
        return t1

    def render(self, vertices: np.ndarray) -> list[Render]:
        return MeshScene(vertices, self.faces, self.p.nthreads).render_all(self.cameras)

    def _aperture(self, k: int, flow: np.ndarray, image: np.ndarray, vertices: np.ndarray) -> np.ndarray:
        """Camera k's flow through the aperture filter (``track.aperture``, a meshtrack addition;
        meshtrack.imaging.flow.aperture_filter) with ``image`` its source, unchanged when the
        filter is off. The prior's ``prior_m`` and the neighbourhood's ``spread_m`` metres are
        taken to pixels at the depth of the model's centroid ``vertices``, so the filter is the
        same at any image size."""
        p = self.p
        if not self._aperture_on:
            return flow
        cam = self.cameras[k]
        _, z = cam.project(np.asarray(vertices, dtype=np.float64).mean(axis=0, keepdims=True))
        if not (np.isfinite(z[0]) and z[0] > 0):
            return flow
        px_per_m = float(np.mean(cam.focal)) / float(z[0])
        tau = aperture_tau(p.aperture_noise, px_per_m * p.aperture_prior_m, p.aperture_window_px)
        spread = px_per_m * p.aperture_spread_m
        return aperture_filter(flow, image, tau, p.aperture_presmooth_px, p.aperture_window_px, spread)

    def _aperture_cached(self, flows: list[np.ndarray], images_t: list[np.ndarray], vertices) -> list[np.ndarray]:
        """The flow stage's flows of frame t (``images_t`` their sources) through
        :meth:`_aperture`, each on the box of its finite pixels (plus the filter's reach)."""
        if not self._aperture_on:
            return flows
        reach = int(np.ceil(3 * (self.p.aperture_window_px + self.p.aperture_presmooth_px))) + 1
        out = []
        for k, fl in enumerate(flows):
            box = crop_box(np.isfinite(fl).all(axis=2), reach)
            fl = np.array(fl, dtype=np.float32)
            if box is not None:
                y0, y1, x0, x1 = box
                fl[y0:y1, x0:x1] = self._aperture(k, fl[y0:y1, x0:x1], images_t[k][y0:y1, x0:x1], vertices)
            out.append(fl)
        return out

    def _masked(self, image: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """``image`` with the grey of MASK_GREY outside ``mask`` grown by background_margin_px,
        in the image's dtype (a frame stays 8-bit, a quarter of a float32 copy; _flows hands the
        flow float32 windows)."""
        import cv2

        d = int(self.p.background_margin_px)
        m = mask.astype(np.uint8)
        if d > 0:
            m = cv2.dilate(m, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * d + 1, 2 * d + 1)))
        return np.where(m[..., None] > 0, image, image.dtype.type(MASK_GREY))

    def _flow_mask(self, rendered_mask: np.ndarray, sil_next: np.ndarray) -> np.ndarray:
        import cv2

        m = (rendered_mask | sil_next).astype(np.uint8)
        d = int(self.p.flow_mask_dilation_px)
        if d > 0:
            m = cv2.dilate(m, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * d + 1, 2 * d + 1)))
        return m > 0

    def _silhouette_rows(
        self,
        Y: np.ndarray,
        renders: list[Render],
        sdf_n,
        rim_weight: float,
        pull_weight: float,
        max_px: float,
        cover_weight: float = 0.0,
        flows2d: np.ndarray | None = None,
    ):
        """The silhouette rows of the state Y (meshtrack.tracking.rim_constraints): rim rows of weight
        ``rim_weight`` reaching ``max_px``, pull rows of weight ``pull_weight`` and coverage rows of
        weight ``cover_weight`` from the video contour beyond ``max_px``; where a vertex has
        several, coverage rows take precedence over pull rows and pull rows over rim rows; a
        weight of 0 leaves that kind out (None: none). With ``flows2d`` (K, V, 2), the flows
        sampled at the vertices, rim and pull rows are measured where each camera's flow
        carries the vertex (rim_constraints.carried)."""
        p = self.p
        rows = None
        normals = vertex_normals(Y, self.faces) if rim_weight > 0 or cover_weight > 0 else None
        if rim_weight > 0:
            rows = rim_constraints(
                Y,
                normals,
                self.cameras,
                renders,
                sdf_n,
                weight=rim_weight,
                band_px=p.silhouette_band_px,
                max_px=max_px,
                max_cos=p.silhouette_max_cos,
                flows2d=flows2d,
            )
        if pull_weight > 0:
            pull = outside_constraints(
                Y,
                self.cameras,
                sdf_n,
                weight=pull_weight,
                min_px=p.silhouette_pull_min_px,
                camera_tolerance=p.filter_camera_tolerance,
                flows2d=flows2d,
            )
            rows = pull if rows is None else merge_constraints(rows, pull)
        if cover_weight > 0:
            cover = coverage_constraints(
                Y,
                normals,
                self.cameras,
                renders,
                sdf_n,
                weight=cover_weight,
                min_px=max_px,
                band_px=p.silhouette_band_px,
                max_cos=p.silhouette_max_cos,
            )
            rows = cover if rows is None else merge_constraints(rows, cover)
        return rows

    def _coarse(self, Y: np.ndarray, renders: list[Render], e: float, sil_n, sdf_n):
        """The coarse step before the flow iterations (an addition to the paper): up to
        ``coarse_iterations`` rigid motions of the whole model, each the least-squares fit of
        its silhouette rows (rim rows reaching ``coarse_max_px``, pull rows; those asking for
        less than ``coarse_min_px`` left out) in every camera
        (silhouette_fit.rigid_step), kept while E_ov falls. A take-off or a landing moves
        the body by more than the flow can bridge; the silhouettes see it at once."""
        p = self.p
        return self._descend(
            Y, renders, e, sil_n, sdf_n, lambda Y, rows: rigid_step(Y, self.cameras, rows, min_px=p.coarse_min_px)
        )

    def _descend(self, Y: np.ndarray, renders: list[Render], e: float, sil_n, sdf_n, move, keep_renders=True):
        """Up to ``coarse_iterations`` moves of the model by ``move(Y, rows)`` (the new vertices
        from the coarse step's silhouette rows of Y, or None: nothing to move), each kept only
        while E_ov falls: the acceptance shared by the rigid and the per-part coarse steps.
        Without ``keep_renders`` a state's renders are let go once its rows are made (the
        caller's own are left alone) and the returned renders are None."""
        p = self.p
        start = renders
        for _ in range(int(p.coarse_iterations)):
            t0 = time.perf_counter()
            rows = self._silhouette_rows(Y, renders, sdf_n, 1.0, 1.0, p.coarse_max_px)
            if not keep_renders and renders is not start:
                release(renders)
            Y_new = move(Y, rows)
            if Y_new is None:
                break
            self._tick("deform", t0)
            renders_new, e_new = self._rendered(Y_new, sil_n)
            if not e_new < e:
                break
            Y, renders, e = Y_new, renders_new, e_new
        return Y, renders if keep_renders else None, e

    def _coarse_parts(self, Y: np.ndarray, renders: list[Render], e: float, sil_n, sdf_n, deformation: Deformation):
        """The per-part coarse step after the rigid one (an addition to the paper): up to
        ``coarse_iterations`` steps in which every part of :attr:`parts` with at least
        ``coarse_part_min_rows`` silhouette rows (those of _coarse) takes its own rigid fit of its
        own rows (rim_constraints.part_rigid_displacements; the others keep still); the
        piecewise-rigid field, blended across the part boundaries by the filter's geodesic
        Gaussian, moves the model through ``deformation`` (Step B: the Laplacian keeps its
        shape); kept while E_ov falls. A limb that swings by more than the flow can bridge moves
        apart from the body, which the rigid step cannot follow. Returns (vertices, None, E_ov):
        its renders are not kept."""
        p = self.p

        def move(Y, rows):
            d = part_rigid_displacements(
                Y, self.cameras, rows, self.parts, min_rows=p.coarse_part_min_rows, min_px=p.coarse_min_px
            )
            if not np.any(d):
                return None
            return deformation.apply(Y, self.gauss.smooth(d), np.ones(len(Y), dtype=bool))

        return self._descend(Y, renders, e, sil_n, sdf_n, move, keep_renders=False)

    def _flows(
        self,
        tex: ProjectiveTexture,
        renders: list[Render],
        images_n,
        sil_n,
        plates,
        t: int,
        state: IterationState,
        textured_only: bool = False,
        shading: ProjectiveTexture | None = None,
        exposure: float = 1.0,
        drawn: dict | None = None,
    ) -> list[np.ndarray]:
        """The flow of every camera from the textured rendering of the state (``tex`` drawn
        on ``renders``) to the frame t+1; with ``textured_only`` NaN where no camera saw the
        surface when ``tex`` was taken (its fill colour would be matched otherwise); with
        ``shading`` (the texture of frame t) the rendering's low frequencies are matched to
        that texture's first (reference_gain). With the light estimate (track.relight) the
        rendering is relit from the normals of ``tex``'s state to those of ``state``, times
        ``exposure`` (frame t+1's over the texture's frame; meshtrack.tracking.shading). ``drawn``
        ({camera: TexturedRender}): drawings of ``tex`` on these ``renders`` already made."""
        masked = self.p.background == "mask"
        relit = self._shading is not None and bool(self._shading.m.any() or exposure != 1.0)
        if relit:
            n_src = tex.normals
            n_cur = vertex_normals(state.vertices, self.faces)
        flows = []
        for k, cam in enumerate(self.cameras):
            t0 = time.perf_counter()
            box = self._roi(renders[k], sil_n[k])
            flow = np.full((cam.height, cam.width, 2), np.nan, dtype=np.float32)
            if box is None:  # neither the model nor the silhouette in this camera: no flow
                flows.append(flow)
                self._tick("texture", t0)
                continue
            y0, y1, x0, x1 = box
            T = drawn.get(k) if drawn else None
            if T is None:
                T = tex.render(k, renders[k], background=plates[k], box=box)
            image = T.image
            if relit and T.mask.any():
                tri, bary = renders[k].tri[y0:y1, x0:x1], renders[k].bary[y0:y1, x0:x1]
                g = self._shading.gain(
                    pixel_normals(tri, bary, self.faces, n_cur, T.mask),
                    pixel_normals(tri, bary, self.faces, n_src, T.mask),
                    exposure,
                )
                image = image.copy()
                image[T.mask] *= g[:, None]
            if shading is not None:
                S = shading.render(k, renders[k], background=plates[k], box=box)
                gain = reference_gain(S.image, T.image, T.textured & S.textured, self.p.reference_gain_sigma_px)
                image = np.where(T.mask[..., None], image * gain, image).astype(np.float32)
            image = self._masked(image, T.mask) if masked else image
            t0 = self._tick("texture", t0)
            fmask = self._flow_mask(T.mask, sil_n[k][y0:y1, x0:x1])
            nxt = images_n[k][y0:y1, x0:x1]
            fl = self.flow(k, t, image, nxt.astype(np.float32) if masked else nxt, fmask, state, box=box)
            fl = self._aperture(k, fl, image, state.vertices)
            if textured_only:
                fl = np.where((T.mask & ~T.textured)[..., None], np.float32(np.nan), fl)
            flow[y0:y1, x0:x1] = fl
            flows.append(flow)
            self._tick("flow", t0)
        return flows

    def _roi(self, rendered: Render, sil_next: np.ndarray) -> tuple[int, int, int, int] | None:
        """The region of interest of a camera's flow (``track.roi``, a meshtrack addition): the
        bounding box of the union of the rendered and the video silhouette of t+1, grown by the
        flow mask's dilation and by the flow's context margin (meshtrack.imaging.flow.MASK_MARGIN),
        so that everything the flow sees, and the flow mask, lie inside it (the flows are those of
        the whole image); None when the union is empty. The whole image without ``track.roi``."""
        if not self.p.roi:
            H, W = rendered.tri.shape
            return 0, H, 0, W
        return crop_box((rendered.tri >= 0) | sil_next, int(self.p.flow_mask_dilation_px) + MASK_MARGIN)

    def _step(self, Y, renders, flows, deformation, sil_n, sdf_n, weights):
        """One deformation iteration from the flows of the state Y: scene flow (with the
        silhouette rows), the filter and the deformation; returns the new vertices (the caller
        renders them with :meth:`_rendered` once it has let go of what it no longer needs: a
        set of renders is 160 MB at the paper's scale)."""
        p = self.p
        t0 = time.perf_counter()

        def lines(flows2d):
            return self._silhouette_rows(
                Y,
                renders,
                sdf_n,
                p.silhouette_weight,
                p.silhouette_pull,
                p.silhouette_max_px,
                p.silhouette_cover,
                flows2d=flows2d if p.silhouette_carried else None,
            )

        sf = scene_flow(
            Y,
            self.faces,
            self.cameras,
            flows,
            weights=weights,
            min_views=p.min_views,
            min_condition=p.min_condition,
            gauss_newton=p.gauss_newton,
            renders=renders,
            nthreads=p.nthreads,
            lines=lines,
        )
        t0 = self._tick("sceneflow", t0)
        if deformation.filtered:
            fr = filter_displacements(
                Y,
                sf.displacement,
                sf.valid,
                self.cameras,
                sil_n,
                self.gauss,
                tolerance_px=p.filter_tolerance_px,
                camera_tolerance=p.filter_camera_tolerance,
                max_step_m=p.filter_max_step_m,
                fill_invalid=p.filter_fill_invalid,
                robust=p.filter_robust,
                closer_sdf=sdf_n if p.filter_accept_closer else None,
            )
            disp, valid, measured = fr.displacement, fr.moved, fr.valid
        else:
            disp, valid = sf.displacement, sf.valid
            measured = valid
        t0 = self._tick("filter", t0)
        Y_new = deformation.apply(Y, disp, valid, measured)
        self._tick("deform", t0)
        return Y_new

    def _rendered(self, Y: np.ndarray, sil_n) -> tuple[list[Render], float]:
        """The renders of the state Y and its E_ov against the silhouettes ``sil_n``."""
        t0 = time.perf_counter()
        renders = self.render(Y)
        self._tick("render", t0)
        return renders, overlap_error([r.mask for r in renders], sil_n)

    def _pair_frames(self, t: int, t0: float):
        """The inputs of pair t -> t+1: images of t, images (masked with background "mask") and
        silhouettes of t+1, the plates, the flow stage's cached flows of t (None unless they apply)
        and the signed distances of t+1's silhouettes (None when nothing uses them).

        Returns (images_t, images_n, sil_n, plates, cached, sdf_n, t0) with t0 after the "io" tick.
        """
        p = self.p
        images_t = self.frames.images(t)
        images_n = self.frames.images(t + 1)
        sil_n = self.frames.silhouettes(t + 1)
        plates = self.frames.backgrounds()
        masked = p.background == "mask"
        # the flow stage's frame-to-frame flows see the plates: only for background plate
        cached = self.frames.cached_flows(t) if p.cached_flow_first_iteration and not masked else None
        if masked:
            images_n = [self._masked(img, s) for img, s in zip(images_n, sil_n)]
        t0 = self._tick("io", t0)
        need_sdf = (
            p.silhouette_weight > 0
            or p.silhouette_pull > 0
            or p.silhouette_cover > 0
            or p.filter_accept_closer
            or p.coarse_iterations > 0
        )
        sdf_n = [signed_distance(s, precise=False) for s in sil_n] if need_sdf else None
        return images_t, images_n, sil_n, plates, cached, sdf_n, t0

    def _start_pose(self, X_t, X_prev, deformation: Deformation, renders_t, sil_n, sdf_n, cached):
        """Where the iterations of a pair start: X_t, or the constant-velocity prediction or the
        rigid coarse step's pose when its silhouettes fit frame t+1 better; and, with
        ``coarse_parts``, the per-part coarse step's pose as a second start when its silhouettes
        fit better still (the caller iterates from both and keeps the better end).

        Returns (Y, renders, e_start, cached, alt): cached is None once the model has left its
        pose of t; alt is (Y, E_ov) of the second start (its renders are not kept), or None.
        """
        p = self.p
        Y, renders = X_t, renders_t
        e_start = overlap_error([r.mask for r in renders], sil_n)
        if p.predict > 0 and X_prev is not None and deformation.name in p.predict_variants:
            Y_pred = X_t + p.predict * (X_t - X_prev)
            renders_pred, e_pred = self._rendered(Y_pred, sil_n)
            if e_pred < e_start:
                release(renders)  # X_t's: the texture has what it needs of them
                Y, renders, e_start = Y_pred, renders_pred, e_pred
                cached = None  # the model has left its pose of t
            del renders_pred  # not through the coarse step when it lost
        alt = None
        if p.coarse_iterations > 0 and e_start > p.tr_ov and deformation.name in p.coarse_variants:
            Yc, renders_c, e_c = self._coarse(Y, renders, e_start, sil_n, sdf_n)
            if p.coarse_parts > 1 and e_c > p.tr_ov:
                # the parts from the rigid step's pose and from the start (once when the rigid
                # step did not move): a limb far off drags the rigid fit of the whole model away
                # from where the rest of it is. Only the better end's vertices are kept: its
                # renders are drawn again when its iterations start (a set of renders is
                # 160 MB at the paper's scale, and the first end's would be alive through the
                # second descent and the first start's iterations)
                for Ys, renders_s, e_s in [(Yc, renders_c, e_c)] + ([(Y, renders, e_start)] if Yc is not Y else []):
                    Yp, _, e_p = self._coarse_parts(Ys, renders_s, e_s, sil_n, sdf_n, deformation)
                    if e_p < min(e_c, e_start) and (alt is None or e_p < alt[1]):
                        alt = (Yp, e_p)
            if e_c < e_start:
                release(renders)
                Y, renders, e_start = Yc, renders_c, e_c
                cached = None
        return Y, renders, e_start, cached, alt

    def _iterate(self, t, tex, Y, renders, e_start, cached, deformation, images_n, sil_n, sdf_n, plates):
        """The flow-and-deform iterations of pair t from Y until E_ov is below tr_ov or stops improving.

        Returns (best, history, it): best = (E_ov, vertices, renders, iteration) of the kept state
        (the last one unless keep_best), history the E_ov of the start and of every iteration.
        """
        p = self.p
        best = (e_start, Y, renders, 0)
        history = [e_start]
        e_prev = e_start
        it = 0
        weights = tex.weights if p.sceneflow_weights == "texture" else p.sceneflow_weights
        for it in range(1, p.max_iterations + 1):
            state = IterationState(t=t, iteration=it, vertices=Y, renders=renders)
            if it == 1 and cached is not None:
                flows = cached
            else:
                flows = self._flows(tex, renders, images_n, sil_n, plates, t, state)
            Y_new = self._step(Y, renders, flows, deformation, sil_n, sdf_n, weights)
            del state, flows
            if renders is not best[2]:
                release(renders)  # Y is left and is not the best state
            renders_new, e = self._rendered(Y_new, sil_n)
            history.append(e)
            if e < best[0] or not p.keep_best:
                release(best[2])  # the start's may still be named by the callers
                best = (e, Y_new, renders_new, it)
            Y, renders = Y_new, renders_new
            if e < p.tr_ov:
                break
            if e_prev - e < p.min_improvement * e_prev:
                break
            e_prev = e
        return best, history, it

    def _residual(self, tex: ProjectiveTexture, renders: list[Render], images_n, sil_n, plates) -> float:
        """How well a state explains frame t+1 in one figure: the mean absolute grey difference
        between ``tex`` (the texture of frame t) drawn on ``renders`` over the background and the
        image of t+1, over the union of the model's and the video's silhouettes in every camera.
        Where the model covers background, or the subject shows through where the model is not,
        the two differ as much as the subject does from its background; inside both, as much as
        the texture is out of place. It judges between the ends of a pair's two starts."""
        total, count = 0.0, 0
        for k in range(len(self.cameras)):
            box = self._roi(renders[k], sil_n[k])
            if box is None:
                continue
            y0, y1, x0, x1 = box
            t0 = time.perf_counter()
            T = tex.render(k, renders[k], background=plates[k], box=box)
            union = T.mask | sil_n[k][y0:y1, x0:x1]
            diff = (T.image[union] - np.asarray(images_n[k][y0:y1, x0:x1][union], np.float32)) @ _GREY
            total += float(np.abs(diff).sum())
            count += int(union.sum())
            self._tick("texture", t0)
        return total / max(count, 1)

    def _update_shading(self, t: int, Y: np.ndarray, renders: list[Render], images_n, sil_n, plates) -> dict:
        """Add the kept model of frame t+1 to the light estimate (meshtrack.tracking.shading):
        per camera, the image of t+1 over the texture of frame 0 drawn on the model, both
        low-passed by relight_sigma_px inside the pixels the texture, the model and the
        silhouette share (2 px in from their edge), every second pixel.

        Returns those drawings ({camera: TexturedRender} on ``renders``), which the reference
        pass, drawing the same texture on the same renders, uses instead of drawing it again."""
        import cv2

        t0 = time.perf_counter()
        sigma = float(self.p.relight_sigma_px)
        n0 = self._tex0.normals
        n1 = vertex_normals(Y, self.faces)
        ratios, ref_n, cur_n = [], [], []
        drawn = {}
        for k in range(len(self.cameras)):
            box = self._roi(renders[k], sil_n[k])
            if box is None:
                continue
            y0, y1, x0, x1 = box
            T = drawn[k] = self._tex0.render(k, renders[k], background=plates[k], box=box)
            inside = (T.textured & sil_n[k][y0:y1, x0:x1]).astype(np.uint8)
            m = cv2.erode(inside, np.ones((5, 5), np.uint8)).astype(bool)
            m[1::2, :] = False
            m[:, 1::2] = False
            if not m.any():
                continue
            inside = inside.astype(np.float32)
            a = np.asarray(T.image, np.float32) @ _GREY
            b = np.asarray(images_n[k][y0:y1, x0:x1], np.float32) @ _GREY
            wsum = cv2.GaussianBlur(inside, (0, 0), sigma)
            la = cv2.GaussianBlur(a * inside, (0, 0), sigma) / np.maximum(wsum, 1e-6)
            lb = cv2.GaussianBlur(b * inside, (0, 0), sigma) / np.maximum(wsum, 1e-6)
            m &= la > 8.0  # a ratio over a near-black texture says nothing
            tri, bary = renders[k].tri[y0:y1, x0:x1], renders[k].bary[y0:y1, x0:x1]
            ratios.append(lb[m] / la[m])
            ref_n.append(pixel_normals(tri, bary, self.faces, n0, m))
            cur_n.append(pixel_normals(tri, bary, self.faces, n1, m))
        if ratios:
            self._shading.update(t + 1, np.concatenate(ratios), np.concatenate(ref_n), np.concatenate(cur_n))
            log.debug(
                "pair %d: light m %s, exposure %.3f",
                t,
                np.array2string(self._shading.m, precision=3),
                self._shading.exposure_of(t + 1),
            )
        self._tick("texture", t0)
        return drawn

    def _reference_pass(self, t, it, best, history, tex, deformation, images_n, sil_n, sdf_n, plates, drawn=None):
        """The reference pass (an addition to the paper): the flow from the model drawn with the
        texture of frame 0 to frame t+1 measures where each surface point is now, not only how it
        moved since t, so drift along the surface does not accumulate. One step from ``best``, kept
        unless E_ov rises more than reference_max_rise; its E_ov is appended to ``history``.
        ``drawn``: the light estimate's drawings of the texture of frame 0 on ``best``'s renders.

        Returns the kept state (E_ov, vertices, renders, iteration).
        """
        p = self.p
        e_b, Y_b, renders_b, _ = best
        state = IterationState(t=t, iteration=it + 1, vertices=Y_b, renders=renders_b)
        flows = self._flows(
            self._tex_ref,
            renders_b,
            images_n,
            sil_n,
            plates,
            t,
            state,
            textured_only=True,
            shading=tex if p.reference_gain_sigma_px > 0 else None,
            exposure=self._shading.exposure_of(t + 1) if self._shading is not None else 1.0,
            drawn=drawn,
        )
        Y_r = self._step(Y_b, renders_b, flows, deformation, sil_n, sdf_n, "cosine")
        del state, flows
        renders_r, e_r = self._rendered(Y_r, sil_n)
        history.append(e_r)
        kept = e_r <= max(e_b * (1.0 + p.reference_max_rise), p.tr_ov)
        if log.isEnabledFor(logging.DEBUG):
            log.debug(
                "pair %d: reference pass E_ov %.4f -> %.4f, mean step %.2f mm, %s",
                t,
                e_b,
                e_r,
                1000 * np.linalg.norm(Y_r - Y_b, axis=1).mean(),
                "kept" if kept else "dropped",
            )
        return (e_r, Y_r, renders_r, it + 1) if kept else best

    def track_pair(
        self,
        t: int,
        X_t: np.ndarray,
        deformation: Deformation,
        renders_t: list[Render] | None = None,
        X_prev: np.ndarray | None = None,
    ) -> tuple[PairResult, list[Render]]:
        """Track frame t -> t+1 from the model X_t (V, 3); returns the result and the
        renders of the kept model (they are the renders at t+1 of the next pair).
        ``renders_t``, the renders of X_t (made here when None), are emptied (:func:`release`)
        once the pair has left X_t.

        With ``params.predict`` > 0 and the model of t-1 ``X_prev``, the iterations
        start from the constant-velocity prediction X_t + predict (X_t - X_prev)
        when its silhouettes fit frame t+1 better than X_t's: the flow then only
        has to measure the change of velocity, which matters for fast limbs."""
        p = self.p
        start = time.perf_counter()
        images_t, images_n, sil_n, plates, cached, sdf_n, t0 = self._pair_frames(t, start)
        if renders_t is None:
            renders_t = self.render(X_t)
            t0 = self._tick("render", t0)
        tex = ProjectiveTexture(
            X_t,
            self.faces,
            self.cameras,
            images_t,
            renders=renders_t,
            alpha=p.texture_alpha,
            band_px=p.texture_band_px,
            bake_px=p.texture_bake_px,
            nthreads=p.nthreads,
        )
        t0 = self._tick("texture", t0)
        deformation.start(t, X_t)
        self._aperture_on = p.aperture_prior_m > 0 and deformation.name in p.aperture_variants
        Y, renders, e_start, cached, alt = self._start_pose(X_t, X_prev, deformation, renders_t, sil_n, sdf_n, cached)
        if cached is not None:
            cached = self._aperture_cached(cached, images_t, X_t)
        frames_n = (images_n, sil_n, sdf_n, plates)
        best, history, it = self._iterate(t, tex, Y, renders, e_start, cached, deformation, *frames_n)
        if alt is not None:
            # the per-part pose is a second start, not a verdict: the silhouettes alone cannot tell
            # two crossing legs apart, and a part that fits them better can be the wrong leg; the
            # flow iterations from each start have the texture's say too, and the end whose
            # texture and silhouettes explain frame t+1 better (_residual) is kept: E_ov alone
            # would keep the wrong leg where it covers the silhouettes a little better
            Y_alt, e_alt = alt
            renders_alt, _ = self._rendered(Y_alt, sil_n)
            best_p, history_p, it_p = self._iterate(t, tex, Y_alt, renders_alt, e_alt, None, deformation, *frames_n)
            del renders_alt  # best_p names them if no iteration improved on the start
            r, r_p = (self._residual(tex, b[2], images_n, sil_n, plates) for b in (best, best_p))
            log.debug(
                "pair %d: E_ov %.4f, residual %.2f from the start; %.4f, %.2f from the parts' start",
                t,
                best[0],
                r,
                best_p[0],
                r_p,
            )
            if r_p < r:
                release(best[2])
                best, history, it, e_start = best_p, history_p, it_p, e_alt
            else:
                release(best_p[2])
        drawn = None
        if self._shading is not None:
            drawn = self._update_shading(t, best[1], best[2], images_n, sil_n, plates)
        if self._tex_ref is not None and (t + 1) % p.reference_every == 0:  # run() builds it for the variants
            # the reference texture is the texture of frame 0 that the light estimate drew
            best = self._reference_pass(t, it, best, history, tex, deformation, *frames_n, drawn=drawn)
        e_best, Y_best, renders_best, _ = best
        res = PairResult(
            vertices=Y_best,
            overlap_error=e_best,
            overlap_start=e_start,
            iterations=it,
            seconds=time.perf_counter() - start,
            history=history,
        )
        return res, renders_best

    def run(
        self,
        X0: np.ndarray,
        deformation: Deformation,
        n_frames: int,
        progress: Callable[[int, PairResult], None] | None = None,
    ) -> TrackResult:
        """Track frames 0..n_frames-1 from the model X0 (V, 3) at frame 0."""
        X0 = np.asarray(X0, dtype=np.float64)
        n_frames, V = int(n_frames), len(X0)
        out = np.empty((n_frames, V, 3), dtype=np.float32)
        out[0] = X0
        e_ov = np.zeros(n_frames)
        iters = np.zeros(n_frames, dtype=np.int32)
        secs = np.zeros(n_frames)
        renders = self.render(X0)
        e_ov[0] = overlap_error([r.mask for r in renders], self.frames.silhouettes(0))
        # the texture of frame 0 of this run: the reference pass's and the light estimate's
        self._tex_ref = self._tex0 = self._shading = None
        p = self.p
        use_ref = p.reference_every > 0 and deformation.name in p.reference_variants
        if p.relight_enabled and deformation.name in p.relight_variants:
            self._shading = Shading(ridge=p.relight_ridge, forget=p.relight_forget)
        if use_ref or self._shading is not None:
            self._tex0 = ProjectiveTexture(
                X0,
                self.faces,
                self.cameras,
                self.frames.images(0),
                renders=renders,
                alpha=self.p.texture_alpha,
                band_px=self.p.texture_band_px,
                bake_px=self.p.texture_bake_px,
                nthreads=self.p.nthreads,
            )
        self._tex_ref = self._tex0 if use_ref else None
        X, X_prev = X0, None
        for t in range(n_frames - 1):
            res, renders = self.track_pair(t, X, deformation, renders, X_prev)
            X_prev, X = X, res.vertices
            if not np.isfinite(X).all():
                raise MeshtrackError(f"tracking diverged at frame {t + 1}: non-finite vertex positions")
            out[t + 1] = X
            e_ov[t + 1], iters[t + 1], secs[t + 1] = res.overlap_error, res.iterations, res.seconds
            if progress is not None:
                progress(t + 1, res)
        return TrackResult(vertices=out, overlap_error=e_ov, iterations=iters, seconds=secs, timing=dict(self.timing))


# ------------------------------------------------------------------ reading frames
class DatasetFrames:
    """A FrameSource over a Dataset, silhouette masks and (optionally) cached flows.

    silhouette(camera, t) -> (H, W) bool and flow(camera, t) -> (H, W, 2) are
    callables (e.g. reading results/<seq>/silhouettes and results/<seq>/flow);
    the last two frames read are kept, since every frame is the next frame of
    one pair and the current frame of the following one.
    """

    def __init__(
        self,
        dataset,
        silhouette: Callable[[str, int], np.ndarray],
        flow: Callable[[str, int], np.ndarray] | None = None,
        cameras: Sequence[str] | None = None,
    ):
        self.ds = dataset
        self.names = list(cameras or dataset.camera_names)
        self._sil = silhouette
        self._flow = flow
        self._cache: dict = {}
        self._plates = None

    def _cached(self, key, make):
        if key not in self._cache:
            if len(self._cache) >= 4:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = make()
        return self._cache[key]

    def _per_camera(self, read: Callable[[str], np.ndarray]) -> list[np.ndarray]:
        """``read(camera)`` for every camera, in the cameras' order, on threads (decoding an image
        lets go of the GIL; meshtrack.parallel.thread_map); the first error is raised."""
        return thread_map(read, self.names)

    def images(self, t):
        return self._cached(("img", t), lambda: self._per_camera(lambda c: self.ds.frame(c, t)))

    def silhouettes(self, t):
        return self._cached(("sil", t), lambda: self._per_camera(lambda c: self._sil(c, t)))

    def backgrounds(self):
        if self._plates is None:
            plates = [self.ds.background(c) for c in self.names]
            self._plates = [p if p is not None else (0.0, 0.0, 0.0) for p in plates]
        return self._plates

    def cached_flows(self, t):
        if self._flow is None:
            return None
        return self._per_camera(lambda c: self._flow(c, t))
