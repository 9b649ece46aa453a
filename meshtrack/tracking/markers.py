"""Automatic marker selection from the Step A motion (paper Section 3.3, eqs. 1 and 2).

For every candidate vertex v_i (one per segmentation patch):

    tsc(v_i) = 1/(NF K) sum_t sum_k (1 - PROJ_sil^k(p_i + d(t, v_i), t))          (eq. 1)
    mov(v_i) = 1/NF sum_t || d(t, v_i) - 1/NV sum_j d(t, v_j) ||                  (eq. 2)

with d(t, v) = x_t(v) - x_0(v) the displacement of Step A since frame 0, NF the number of
frames, K the number of cameras and NV the number of vertices. A candidate becomes a
marker when tsc < TR_TSC and mov < TR_MOV. tsc is a fraction in [0, 1]; mov has the
units of the motion (metres).

No file I/O here: the silhouette test is a function supplied by the caller,
``inside(k, t, points (P, 3)) -> (P,) bool``, which projects the points into camera k
and looks them up in the silhouette of frame t.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from meshtrack.errors import MeshtrackError

InsideFn = Callable[[int, int, np.ndarray], np.ndarray]


def tsc(motion: np.ndarray, candidates: np.ndarray, inside: InsideFn, n_cameras: int) -> np.ndarray:
    """Silhouette-consistency error (eq. 1) of the candidates: (L,) float64 in [0, 1].

    motion (F, V, 3): vertex positions per frame (frame 0 = rest, so p_i + d(t, v_i) =
    motion[t, i]); candidates (L,) int vertex indices; ``inside(k, t, points)`` for
    k < n_cameras. The fraction of (frame, camera) pairs where the candidate projects
    outside the silhouette.
    """
    misses = tsc_misses(motion, candidates, inside, n_cameras)
    return misses.sum(axis=0) / (len(motion) * n_cameras)


def tsc_misses(motion: np.ndarray, candidates: np.ndarray, inside: InsideFn, n_cameras: int) -> np.ndarray:
    """(K, L) int64: in how many frames each candidate projects outside camera k's silhouette
    (eq. 1 camera by camera: which cameras reject the candidates)."""
    motion = np.asarray(motion)
    cand = np.asarray(candidates, dtype=np.int64)
    nf = motion.shape[0]
    if n_cameras < 1:
        raise MeshtrackError("marker selection needs at least one camera")
    miss = np.zeros((n_cameras, len(cand)), dtype=np.int64)
    for t in range(nf):
        pts = np.asarray(motion[t, cand], dtype=np.float64)
        for k in range(n_cameras):
            ok = np.asarray(inside(k, t, pts), dtype=bool)
            if ok.shape != (len(cand),):
                raise MeshtrackError(
                    f"the silhouette test returned shape {ok.shape} for {len(cand)} points (camera {k}, frame {t})"
                )
            miss[k] += ~ok
    return miss


def mov(motion: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Motion-consistency error (eq. 2): (L,) float64, in the units of motion.

    motion (F, V, 3). The mean over frames of the distance between the candidate's
    displacement since frame 0 and the mean displacement of all NV vertices.
    """
    motion = np.asarray(motion)
    cand = np.asarray(candidates, dtype=np.int64)
    nf = motion.shape[0]
    rest = np.asarray(motion[0], dtype=np.float64)
    out = np.zeros(len(cand))
    for t in range(nf):  # one frame at a time: (V, 3) memory
        d_all = np.asarray(motion[t], dtype=np.float64) - rest
        mean = d_all.mean(axis=0)
        out += np.linalg.norm(d_all[cand] - mean, axis=1)
    return out / nf


@dataclass
class MarkerSelection:
    """Result of :func:`select_markers`.

    candidates (L,) int64, tsc (L,), mov (L,), verdict (L,) str ('marker',
    'rejected: tsc', 'rejected: mov', 'rejected: tsc+mov'), accepted (L,) bool,
    markers (N,) int64 = candidates[accepted] (vertex indices, the set Q).
    """

    candidates: np.ndarray
    tsc: np.ndarray
    mov: np.ndarray
    verdict: list[str]
    accepted: np.ndarray
    markers: np.ndarray
    thresholds: dict = field(default_factory=dict)
    shortfall: str | None = None  # why too few passed and how to fix it, when the selection was topped up
    outside_by_camera: np.ndarray | None = (
        None  # (K,) share of the candidates' projections outside camera k's silhouette
    )

    def as_records(self) -> list[dict]:
        """One JSON-ready dict per candidate (vertex, tsc, mov, verdict)."""
        return [
            {"vertex": int(v), "tsc": float(a), "mov": float(b), "verdict": s}
            for v, a, b, s in zip(self.candidates, self.tsc, self.mov, self.verdict)
        ]


def select_markers(
    motion: np.ndarray,
    candidates: np.ndarray,
    inside: InsideFn,
    n_cameras: int,
    tr_tsc: float,
    tr_mov: float,
    min_markers: int = 1,
    param_prefix: str = "markers.",
    components: np.ndarray | None = None,
    too_few: str = "best",
) -> MarkerSelection:
    """Marker selection: candidates with tsc < tr_tsc and mov < tr_mov (paper 3.3).

    motion (F, V, 3), candidates (L,) int, ``inside(k, t, points (P, 3)) -> (P,) bool``.
    When fewer than ``min_markers`` survive, ``too_few`` says what happens: ``best``
    keeps the best-scoring rejected candidates (the lowest sum of tsc / tr_tsc and
    mov / tr_mov) up to ``min_markers`` (all of them if there are fewer), with the
    verdict 'marker: best of the rest', and records in ``shortfall`` how many each
    criterion rejected and which thresholds would have kept ``min_markers``; ``error``
    raises MeshtrackError with that text (``param_prefix`` names the config section in
    the advice).

    components (V,) int: connected-component label of every vertex. Step B needs a
    marker on every piece of the mesh (a piece without one has nothing to drive
    it); where all candidates of a piece fail, the one that fails least (the
    lowest sum of tsc / tr_tsc and mov / tr_mov) is kept, with the verdict
    'marker: best of its component'.
    """
    if too_few not in ("best", "error"):
        raise MeshtrackError(f"{param_prefix}too_few must be best or error, got {too_few!r}")
    cand = np.asarray(candidates, dtype=np.int64)
    misses = tsc_misses(motion, cand, inside, n_cameras)
    t = misses.sum(axis=0) / (len(motion) * n_cameras)
    m = mov(motion, cand)
    bad_t = ~(t < tr_tsc)
    bad_m = ~(m < tr_mov)
    ok = ~bad_t & ~bad_m
    verdict = [
        "marker" if a else "rejected: tsc+mov" if (bt and bm) else "rejected: tsc" if bt else "rejected: mov"
        for a, bt, bm in zip(ok, bad_t, bad_m)
    ]
    score = t / max(tr_tsc, 1e-12) + m / max(tr_mov, 1e-12)  # how badly a candidate fails
    if components is not None and len(cand):
        comp = np.asarray(components)[cand]
        covered = np.unique(comp[ok])
        for c in np.setdiff1d(np.unique(comp), covered):
            idx = np.flatnonzero(comp == c)
            best = idx[np.argmin(score[idx])]
            ok[best] = True
            verdict[best] = "marker: best of its component"
    n = int(ok.sum())
    shortfall = None
    if n < min_markers:
        shortfall = _shortfall(t, m, bad_t, bad_m, n, min_markers, tr_tsc, tr_mov, param_prefix)
        if too_few == "error":
            raise MeshtrackError(shortfall)
        rest = np.flatnonzero(~ok)
        for i in rest[np.argsort(score[rest], kind="stable")][: min_markers - n]:
            ok[i] = True
            verdict[i] = "marker: best of the rest"
    return MarkerSelection(
        candidates=cand,
        tsc=t,
        mov=m,
        verdict=verdict,
        accepted=ok,
        markers=cand[ok],
        thresholds={"tr_tsc": tr_tsc, "tr_mov": tr_mov},
        shortfall=shortfall,
        outside_by_camera=misses.sum(axis=1) / max(misses.shape[1] * len(motion), 1),
    )


def _shortfall(t, m, bad_t, bad_m, n: int, min_markers: int, tr_tsc: float, tr_mov: float, param_prefix: str) -> str:
    """How many candidates each criterion rejected, and which thresholds would keep ``min_markers``."""
    L = len(t)
    msg = (
        f"only {n} of {L} marker candidates pass (at least {min_markers} needed): "
        f"tsc >= {param_prefix}tr_tsc={tr_tsc:g} rejected {int(bad_t.sum())}, "
        f"mov >= {param_prefix}tr_mov={tr_mov:g} rejected {int(bad_m.sum())} "
        f"({int((bad_t & bad_m).sum())} by both)."
    )
    if min_markers > L:
        msg += (
            f" There are fewer candidates than that: raise the number of patches of "
            f"the segmentation or lower {param_prefix}min_markers."
        )
    else:
        # the smallest pair of thresholds (each at one of the candidates' values) that
        # keeps min_markers, giving priority to the criterion that rejected more
        need_t, need_m = _thresholds_for(t, m, min_markers)
        msg += (
            f" To keep {min_markers}, raise {param_prefix}tr_tsc to more than "
            f"{need_t:.4g} and {param_prefix}tr_mov to more than {need_m:.4g} "
            f"(or lower {param_prefix}min_markers); if many are rejected by tsc, "
            f"check the silhouettes and the Step A motion first."
        )
    return msg


def _thresholds_for(t: np.ndarray, m: np.ndarray, n: int) -> tuple[float, float]:
    """Thresholds (tsc, mov) at which at least n candidates pass, scaling both criteria
    alike: candidates ranked by max(tsc / median tsc, mov / median mov)."""
    st = max(float(np.median(t)), 1e-12)
    sm = max(float(np.median(m)), 1e-12)
    score = np.maximum(t / st, m / sm)
    keep = np.argsort(score, kind="stable")[:n]
    return float(t[keep].max()), float(m[keep].max())
