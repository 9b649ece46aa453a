"""The paper's evaluation measures (Table 1; docs/METHOD.md 1b, 7, 8).

* vertex position error against ground truth: per frame mean and max of |x_t - x*_t|;
* volume by the divergence theorem, ``V = 1/6 sum_f x_a . (x_b x x_c)``, with every hole
  capped by a fan to its boundary loop's centroid (the cap moves with the loop vertices),
  and VOLCHG = mean over frames of |V(t) - V(0)| / |V(0)| * 100 %;
* MQLT: mean over triangles of the Frobenius aspect minus 1,
  ``q_T = (l0^2 + l1^2 + l2^2) / (4 sqrt(3) A_T) - 1`` (0 for an equilateral triangle),
  clamped to [0, q_max] so a degenerate sliver cannot dominate, reported with its frame-0
  baseline;
* silhouette overlap error ``E_ov = sum_k |S_mod xor S_vid| / sum_k |S_vid|``.

Every function works on plain arrays: motion (n_frames, V, 3), faces (T, 3), masks (H, W) bool.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from meshtrack.errors import MeshtrackError
from meshtrack.geometry.laplacian import boundary_edges

#: Clamp of the per-triangle quality q_T = gamma_T - 1 (Verdict returns 1e30 for A = 0).
Q_MAX = 1e3


# ----------------------------------------------------------------------------- errors


def vertex_errors(motion: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-frame, per-vertex distance |x_t(v) - x*_t(v)|: (n_frames, V) float64.

    motion, truth (n_frames, V, 3) (or (V, 3) for one frame, giving (V,)).
    """
    a = np.asarray(motion, dtype=np.float64)
    b = np.asarray(truth, dtype=np.float64)
    if a.shape != b.shape:
        raise MeshtrackError(f"motion {a.shape} and ground truth {b.shape} differ in shape")
    return np.linalg.norm(a - b, axis=-1)


def error_split(motion: np.ndarray, truth: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One frame's vertex errors split along the true surface's normal: (normal, tangential),
    each (V,) float64, |d . n| and |d - (d . n) n| for d = x - x* and n the true mesh's unit
    vertex normal. The silhouettes see the normal part where the surface is on a rim; the
    tangential part, the surface sliding along itself, only the texture can see.

    motion, truth (V, 3); faces (T, 3)."""
    from meshtrack.data.mesh import vertex_normals

    a = np.asarray(motion, dtype=np.float64)
    b = np.asarray(truth, dtype=np.float64)
    if a.shape != b.shape:
        raise MeshtrackError(f"motion {a.shape} and ground truth {b.shape} differ in shape")
    d = a - b
    n = vertex_normals(b, faces)
    along = np.einsum("ij,ij->i", d, n)
    return np.abs(along), np.linalg.norm(d - along[:, None] * n, axis=1)


def position_error(motion: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and max vertex error per frame: ((n_frames,), (n_frames,)) float64, in motion units.

    One frame at a time (memory (V,), not (n_frames, V)): ``truth`` may be a memory-mapped
    ground truth of any length of sequence."""
    if np.ndim(motion) == 2:
        e = vertex_errors(motion, truth)
        return np.array([e.mean()]), np.array([e.max()])
    if np.shape(motion) != np.shape(truth):
        raise MeshtrackError(f"motion {np.shape(motion)} and ground truth {np.shape(truth)} differ in shape")
    mean, mx = np.zeros(len(motion)), np.zeros(len(motion))
    for t in range(len(motion)):
        e = vertex_errors(motion[t], truth[t])
        mean[t], mx[t] = e.mean(), e.max()
    return mean, mx


# ----------------------------------------------------------------------------- volume


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume 1/6 sum x_a . (x_b x x_c) of a closed mesh (positive if the faces
    are counter-clockwise seen from outside)."""
    X = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6.0)


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """The mesh's boundary loops, each an ordered (n_i,) int64 array of vertices.

    A loop runs along its boundary half-edges as they are oriented in their faces
    (a -> b). Vertices where several loops touch are handled (each outgoing half-edge
    is used once).
    """
    be = boundary_edges(faces)
    out = defaultdict(list)
    for a, b in be:
        out[int(a)].append(int(b))
    loops = []
    for start in list(out.keys()):  # walks the boundary vertices only, once
        while out[start]:
            loop = [start]
            v = out[start].pop()
            while v != start:
                loop.append(v)
                if not out[v]:
                    raise MeshtrackError(
                        "the mesh boundary is not a set of closed loops (non-manifold edges); cannot cap its holes"
                    )
                v = out[v].pop()
            loops.append(np.asarray(loop, dtype=np.int64))
    return loops


class CappedVolume:
    """Volume of a mesh whose holes are capped, for any vertex positions of one topology.

    Built once from faces (T, 3) and the vertex count: every boundary loop gets an extra
    vertex at its centroid (recomputed from the loop vertices for each frame, so the caps
    move with them) and a fan of triangles oriented against the loop's half-edges, so the
    capped mesh is closed and consistently oriented.
    """

    def __init__(self, faces: np.ndarray, n_vertices: int):
        F = np.asarray(faces, dtype=np.int64)
        self.faces = F
        self.n_vertices = int(n_vertices)
        self.loops = boundary_loops(F)
        caps, rows, cols, vals = [], [], [], []
        for k, loop in enumerate(self.loops):
            c = self.n_vertices + k
            nxt = np.roll(loop, -1)
            # loop half-edge a -> b lies in a mesh face; the cap triangle holds b -> a
            caps.append(np.stack([nxt, loop, np.full(len(loop), c)], axis=1))
            rows += [k] * len(loop)
            cols += loop.tolist()
            vals += [1.0 / len(loop)] * len(loop)
        self.cap_faces = np.concatenate(caps) if caps else np.zeros((0, 3), np.int64)
        self._avg = sp.csr_matrix((vals, (rows, cols)), shape=(len(self.loops), self.n_vertices))
        self._all = np.concatenate([F, self.cap_faces])

    def __call__(self, vertices: np.ndarray) -> np.ndarray | float:
        """Signed volume of vertices (V, 3) -> float, or of a motion (n_frames, V, 3) -> (n_frames,)
        (converted to float64 one frame at a time)."""
        X = np.asarray(vertices)
        if X.ndim == 2:
            return self._one(np.asarray(X, dtype=np.float64))
        return np.array([self._one(np.asarray(x, dtype=np.float64)) for x in X])

    def _one(self, X: np.ndarray) -> float:
        if X.shape != (self.n_vertices, 3):
            raise MeshtrackError(f"vertices must be ({self.n_vertices}, 3), got {X.shape}")
        Xc = np.vstack([X, self._avg @ X]) if len(self.loops) else X
        Xc = Xc - X.mean(axis=0)  # closed: origin-free; centring keeps precision
        return signed_volume(Xc, self._all)


def volume_change(motion: np.ndarray, faces: np.ndarray) -> dict:
    """Volume per frame and its change against frame 0 (docs/METHOD.md 8).

    motion (n_frames, V, 3). Returns ``volume`` (n_frames,) (capped, made positive: if V(0) < 0 the
    faces are inward-oriented and every volume's sign is flipped, ``flipped`` says so),
    ``change_pct`` (n_frames,) = |V(t) - V(0)| / |V(0)| * 100, ``volchg`` = mean of change_pct over
    the frames (the paper's VOLCHG, frame 0 included), ``holes`` = number of capped loops.
    """
    M = np.asarray(motion)  # any dtype: CappedVolume takes one frame at a time in float64
    if M.ndim != 3 or M.shape[2] != 3:
        raise MeshtrackError(f"motion must be (n_frames, V, 3), got {M.shape}")
    cv = CappedVolume(faces, M.shape[1])
    vol = np.asarray(cv(M), dtype=np.float64)
    flipped = bool(vol[0] < 0)
    if flipped:
        vol = -vol
    if vol[0] == 0:
        raise MeshtrackError("the mesh encloses no volume at frame 0")
    change = np.abs(vol - vol[0]) / abs(vol[0]) * 100.0
    return {
        "volume": vol,
        "change_pct": change,
        "volchg": float(change.mean()),
        "flipped": flipped,
        "holes": len(cv.loops),
    }


# ----------------------------------------------------------------------------- quality


def triangle_quality(vertices: np.ndarray, faces: np.ndarray, q_max: float = Q_MAX) -> np.ndarray:
    """Frobenius aspect minus 1 per triangle: (T,) float64 in [0, q_max].

    ``(l0^2 + l1^2 + l2^2) / (4 sqrt(3) A) - 1``: 0 for equilateral, growing with
    degeneracy (Pebay & Baker 2003 / Verdict tri_aspect_frobenius). Zero-area triangles
    get q_max.
    """
    X = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    l2 = np.sum((b - a) ** 2, 1) + np.sum((c - b) ** 2, 1) + np.sum((a - c) ** 2, 1)
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = l2 / (4.0 * np.sqrt(3.0) * area) - 1.0
    g = np.where(np.isfinite(g), g, q_max)
    return np.clip(g, 0.0, q_max)


def mesh_quality(motion: np.ndarray, faces: np.ndarray, q_max: float = Q_MAX) -> dict:
    """MQLT per frame (docs/METHOD.md 7): ``mqlt`` (n_frames,) mean q_T, ``median`` (n_frames,) median q_T,
    ``mean`` (the paper's MQLT: mean over frames), ``baseline`` = MQLT of frame 0 and
    ``delta`` = mean - baseline."""
    M = np.asarray(motion)  # triangle_quality converts each frame to float64
    if M.ndim == 2:
        M = M[None]
    per, med = np.zeros(len(M)), np.zeros(len(M))
    for t, x in enumerate(M):  # one frame at a time: (T,) memory
        q = triangle_quality(x, faces, q_max)
        per[t], med[t] = q.mean(), np.median(q)
    return {
        "mqlt": per,
        "median": med,
        "mean": float(per.mean()),
        "baseline": float(per[0]),
        "delta": float(per.mean() - per[0]),
    }


# ----------------------------------------------------------------------------- silhouettes


def overlap_counts(model: Sequence[np.ndarray], video: Sequence[np.ndarray]) -> tuple[int, int]:
    """(sum_k |S_mod xor S_vid|, sum_k |S_vid|) over the cameras' masks (H_k, W_k) bool."""
    if len(model) != len(video):
        raise MeshtrackError(f"{len(model)} model silhouettes but {len(video)} video silhouettes")
    xor, ref = 0, 0
    for k, (a, b) in enumerate(zip(model, video)):
        a = np.asarray(a, dtype=bool)
        b = np.asarray(b, dtype=bool)
        if a.shape != b.shape:
            raise MeshtrackError(
                f"camera {k}: model silhouette {a.shape} and video silhouette {b.shape} differ in size"
            )
        xor += int(np.count_nonzero(a ^ b))
        ref += int(np.count_nonzero(b))
    return xor, ref


def overlap_error(model: Sequence[np.ndarray], video: Sequence[np.ndarray]) -> float:
    """Relative silhouette overlap error E_ov = sum_k |S_mod xor S_vid| / sum_k |S_vid|.

    model, video: one (H_k, W_k) bool mask per camera. 0 for identical masks; 2 for
    disjoint masks of equal area. Raises MeshtrackError if every video mask is empty.
    """
    xor, ref = overlap_counts(model, video)
    if ref == 0:
        raise MeshtrackError("the video silhouettes are empty in every camera: E_ov is undefined")
    return xor / ref


def overlap_by_camera(model: Sequence[np.ndarray], video: Sequence[np.ndarray], names: Sequence[str]) -> dict:
    """E_ov camera by camera: {name: {xor_pixels, silhouette_pixels, relative (|S_mod xor S_vid| /
    |S_vid|), iou}, "total": E_ov over all cameras (:func:`overlap_error`)}.

    Which cameras disagree with a model: one whose relative error stands out has a wrong
    pose or wrong silhouettes (or drags the model, see meshtrack.alignment.hull.camera_outliers)."""
    if not (len(model) == len(video) == len(names)):
        raise MeshtrackError(f"{len(model)} model silhouettes, {len(video)} video silhouettes, {len(names)} cameras")
    rows = {}
    for name, a, b in zip(names, model, video):
        x, sp = overlap_counts([a], [b])
        u = int(np.count_nonzero(np.asarray(a, dtype=bool) | np.asarray(b, dtype=bool)))
        rows[name] = {"xor_pixels": x, "silhouette_pixels": sp, "relative": x / max(sp, 1), "iou": (u - x) / max(u, 1)}
    rows["total"] = sum(r["xor_pixels"] for r in rows.values()) / max(
        sum(r["silhouette_pixels"] for r in rows.values()), 1
    )
    return rows


# ----------------------------------------------------------------------------- summary


def motion_metrics(motion: np.ndarray, faces: np.ndarray, truth: np.ndarray | None = None) -> dict:
    """All geometric measures of a motion (n_frames, V, 3) at once.

    Returns per-frame arrays ``mean_error``, ``max_error`` (n_frames,) (only with truth),
    ``volume``, ``volume_change_pct``, ``mqlt``, ``mqlt_median`` (n_frames,) and the summary
    ``error`` (mean over frames of the mean error), ``error_peak`` (max over frames of the
    mean error), ``error_max`` (max vertex error anywhere), ``volchg`` (%), ``mqlt_mean``,
    ``mqlt_baseline``, ``mqlt_delta``, ``holes``, ``volume_flipped``.
    """
    M = np.asarray(motion)  # each measure converts one frame at a time to float64
    vc = volume_change(M, faces)
    mq = mesh_quality(M, faces)
    out = {
        "volume": vc["volume"],
        "volume_change_pct": vc["change_pct"],
        "volchg": vc["volchg"],
        "holes": vc["holes"],
        "volume_flipped": vc["flipped"],
        "mqlt": mq["mqlt"],
        "mqlt_median": mq["median"],
        "mqlt_mean": mq["mean"],
        "mqlt_baseline": mq["baseline"],
        "mqlt_delta": mq["delta"],
    }
    if truth is not None:
        mean, mx = position_error(M, truth)
        out.update(
            mean_error=mean,
            max_error=mx,
            error=float(mean.mean()),
            error_peak=float(mean.max()),
            error_max=float(mx.max()),
        )
    return out
