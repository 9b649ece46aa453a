"""The last touch of the initial alignment (paper 3.1): "we run our flow-based
Laplacian deformation scheme to correct for subtle pose differences".

The similarity of the align stage puts the scan on the subject of frame 0, but
the subject holds the scan's pose only roughly: an arm a few degrees off stays
off. Here the model is deformed at frame 0 itself, with the machinery of
Step B, until its renderings agree with the frame-0 images:

1. texture the model from the frame-0 images (Carranza weights);
2. render it into every camera k *from the other cameras' images only*: where
   the model's geometry is off, camera j's colours land in the wrong place of
   camera k, so the rendering disagrees with I_0^k (with camera k's own image
   included the rendering would reproduce I_0^k whatever the geometry);
3. flow rendering -> I_0^k, scene flow, the silhouette filter (and rim rows,
   which pull the outline onto the silhouettes);
4. the Laplacian scheme moves the mesh (the segmentation candidates are the
   markers, every vertex softly constrained) so the scan's shape is kept;
5. repeat while the silhouette overlap error E_ov(0) improves.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from meshtrack.data.cameras import Camera
from meshtrack.data.mesh import vertex_normals
from meshtrack.evaluation.metrics import overlap_error
from meshtrack.imaging.render import MeshScene
from meshtrack.imaging.sampling import signed_distance
from meshtrack.tracking.deformation import LaplacianDeformer
from meshtrack.tracking.projective_texture import ProjectiveTexture
from meshtrack.tracking.rim_constraints import rim_constraints
from meshtrack.tracking.sceneflow import scene_flow
from meshtrack.tracking.sceneflow_filter import MeshGaussian, filter_displacements

log = logging.getLogger("meshtrack.alignment.refine")


@dataclass
class RefineResult:
    vertices: np.ndarray  # (V, 3) the refined model at frame 0
    overlap_before: float
    overlap_after: float
    history: list  # E_ov per iteration (index 0: before)
    iterations: int


def refine_alignment(
    vertices: np.ndarray,
    faces: np.ndarray,
    cameras: Sequence[Camera],
    images: Sequence[np.ndarray],
    silhouettes: Sequence[np.ndarray],
    plates: Sequence,
    flow: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    markers: np.ndarray,
    params: dict,
) -> RefineResult:
    """Refine the aligned scan ``vertices`` (V, 3) against frame 0.

    images, silhouettes, plates: per camera, frame 0's images (H, W, 3), its
    silhouettes (H, W) bool and the clean plates; flow(img0, img1, mask) ->
    (H, W, 2); markers (N,) vertex indices; params: the refine section (see
    config/schema.yaml).
    """
    V0 = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int32)
    cams = list(cameras)
    deformer = LaplacianDeformer(
        V0, F, markers, weights=float(params["marker_weight"]), dense_weight=float(params["dense_weight"])
    )
    gauss = MeshGaussian(V0, F, sigma=float(params["filter_sigma"]))
    sdf = [signed_distance(s, precise=False) for s in silhouettes]

    def render(X):
        scene = MeshScene(X, F)
        return [scene.render(c) for c in cams]

    Y = V0
    renders = render(Y)
    e0 = overlap_error([r.mask for r in renders], silhouettes)
    best_e, best_Y = e0, Y
    history = [e0]
    it = 0
    for it in range(1, int(params["iterations"]) + 1):
        tex = ProjectiveTexture(Y, F, cams, images, renders=renders)
        flows = []
        for k, _cam in enumerate(cams):
            T = tex.render(k, renders[k], background=plates[k], leave_out=True)
            flows.append(flow(T.image, images[k], T.mask | silhouettes[k]))
        lines = None
        if float(params["silhouette_weight"]) > 0:
            lines = rim_constraints(
                Y, vertex_normals(Y, F), cams, renders, sdf, weight=float(params["silhouette_weight"])
            )
        sf = scene_flow(Y, F, cams, flows, renders=renders, gauss_newton=2, lines=lines)
        fr = filter_displacements(
            Y,
            sf.displacement,
            sf.valid,
            cams,
            silhouettes,
            gauss,
            tolerance_px=float(params["tolerance_px"]),
            camera_tolerance=int(params["camera_tolerance"]),
        )
        # the step is damped: the leave-one-out flows see the error, not a motion
        f = float(params["step"]) * fr.displacement
        Y_new = deformer.deform(Y[deformer.markers] + f[deformer.markers], dense_targets=Y + f).vertices
        renders_new = render(Y_new)
        e = overlap_error([r.mask for r in renders_new], silhouettes)
        history.append(e)
        log.info(
            "refine iteration %d: E_ov %.4f -> %.4f (%d of %d vertices moved)",
            it,
            history[-2],
            e,
            int(fr.moved.sum()),
            len(Y),
        )
        improved = e < best_e * (1.0 - float(params["min_improvement"]))
        if e < best_e:
            best_e, best_Y = e, Y_new
        if not improved:
            break
        Y, renders = Y_new, renders_new
    return RefineResult(vertices=best_Y, overlap_before=e0, overlap_after=best_e, history=history, iterations=it)
