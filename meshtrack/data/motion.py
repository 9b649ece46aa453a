"""A tracked motion and its file, motion.npz (docs/FORMATS.md).

The track stage writes it (:func:`write_motion`, atomically); evaluation, markers, export
and the report read it (:func:`read_motion`, which checks it and names the file in a
DatasetError when it is malformed).

    motion = read_motion("results/walk/brox/step_b/motion.npz", n_vertices=len(scan_vertices))
    motion.vertices   # (n_frames, V, 3) float32, metres
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import write_npz
from meshtrack.errors import DatasetError

_TIME = "time_"  # prefix of the per-part seconds' keys


@dataclass
class Motion:
    """A tracked sequence as motion.npz holds it.

    vertices (n_frames, V, 3) float32 metres; faces (T, 3) int32; overlap_error (n_frames,)
    float64 (E_ov of each frame's model) and iterations (n_frames,) of the tracking loop (NaN
    where a file lacks them); seconds (n_frames,) float64 per frame pair or None; times:
    seconds per part of the tracker over the run ({part: seconds}, the file's ``time_<part>``
    numbers); extra: any other arrays in the file.
    """

    vertices: np.ndarray
    faces: np.ndarray
    overlap_error: np.ndarray
    iterations: np.ndarray
    seconds: np.ndarray | None = None
    times: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.vertices)


def read_motion(path: str | Path, n_vertices: int | None = None) -> Motion:
    """Read and check a motion.npz; DatasetError naming the file if it is malformed.

    ``n_vertices``: the scan's vertex count, checked when given.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "motion file is missing")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as exc:
        raise DatasetError(path, f"cannot be read as an NPZ archive ({exc})") from exc
    for key in ("vertices", "faces"):
        if key not in data:
            raise DatasetError(path, f"lacks the array {key!r} (has {sorted(data)})")
    V, Fc = data.pop("vertices"), data.pop("faces")
    if V.ndim != 3 or V.shape[2] != 3 or len(V) == 0:
        raise DatasetError(path, f"vertices must be (n_frames, V, 3), got {V.shape}")
    if Fc.ndim != 2 or Fc.shape[1] != 3 or len(Fc) == 0:
        raise DatasetError(path, f"faces must be (T, 3), got {Fc.shape}")
    if Fc.min() < 0 or Fc.max() >= V.shape[1]:
        raise DatasetError(path, f"faces index vertices outside 0..{V.shape[1] - 1}")
    if n_vertices is not None and V.shape[1] != n_vertices:
        raise DatasetError(path, f"has {V.shape[1]} vertices per frame but the scan has {n_vertices}")
    bad = ~np.isfinite(V).all(axis=(1, 2))
    if bad.any():
        raise DatasetError(path, f"frame {int(np.flatnonzero(bad)[0])} holds NaN or infinite positions")
    n_frames = len(V)

    def per_frame(key, default):
        a = data.pop(key, None)
        if a is None:
            return default
        a = np.asarray(a, dtype=np.float64).reshape(-1)
        if len(a) != n_frames:
            raise DatasetError(path, f"{key} has {len(a)} entries for {n_frames} frames")
        return a

    nan = np.full(n_frames, np.nan)
    overlap_error = per_frame("overlap_error", nan.copy())
    iterations = per_frame("iterations", nan.copy())
    seconds = per_frame("seconds", None)
    times = {}
    for key in [k for k in data if k.startswith(_TIME) and data[k].shape == ()]:
        times[key[len(_TIME) :]] = float(data.pop(key))
    return Motion(
        vertices=V.astype(np.float32, copy=False),
        faces=Fc.astype(np.int32),
        overlap_error=overlap_error,
        iterations=iterations,
        seconds=seconds,
        times=times,
        extra=data,
    )


def motion_arrays(motion: Motion) -> dict[str, np.ndarray]:
    """The arrays of motion.npz, in the file's order and types: vertices float32, faces int32,
    overlap_error float64, iterations int32 (float64 if any is NaN), seconds float64 (when
    given), ``time_<part>`` () float64, then ``extra``."""
    it = np.asarray(motion.iterations)
    out = {
        "vertices": np.asarray(motion.vertices).astype(np.float32, copy=False),
        "faces": np.asarray(motion.faces, dtype=np.int32),
        "overlap_error": np.asarray(motion.overlap_error).astype(np.float64),
        "iterations": it.astype(np.int32) if np.isfinite(it).all() else it.astype(np.float64),
    }
    if motion.seconds is not None:
        out["seconds"] = np.asarray(motion.seconds).astype(np.float64)
    for k, v in motion.times.items():
        out[f"{_TIME}{k}"] = np.float64(v)
    out.update(motion.extra)
    return out


def write_motion(path: str | Path, motion: Motion) -> None:
    """Write ``motion`` as motion.npz (compressed), atomically: a reader never sees half a file."""
    write_npz(path, **motion_arrays(motion))
