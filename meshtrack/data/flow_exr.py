"""Optical-flow fields as OpenEXR files (DATASET.md, "Flow fields").

Two 32-bit FLOAT channels ``u`` and ``v`` of the image's size; the value at row j,
column i carries the pixel centre (i + 0.5, j + 0.5) of frame t to
(i + 0.5 + u, j + 0.5 + v) in frame t + 1. NaN marks pixels without flow.
Written and read back bit-exactly (lossless ZIP compression).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenEXR

from meshtrack.data.atomic import atomic_path
from meshtrack.errors import DatasetError


def write_flow(path: str | Path, flow: np.ndarray) -> None:
    """Write an (H, W, 2) flow field; the file appears complete or not at all."""
    flow = np.asarray(flow)
    if flow.ndim != 3 or flow.shape[2] != 2:
        raise ValueError(f"{path}: flow must be (H, W, 2), got {flow.shape}")
    channels = {
        "u": np.ascontiguousarray(flow[..., 0], dtype=np.float32),
        "v": np.ascontiguousarray(flow[..., 1], dtype=np.float32),
    }
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))


def read_flow(path: str | Path) -> np.ndarray:
    """Read an (H, W, 2) float32 flow field written per DATASET.md."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "flow file is missing")
    try:
        with OpenEXR.File(str(path)) as f:
            ch = f.channels()
            if "u" not in ch or "v" not in ch:
                raise DatasetError(path, f"flow EXR needs channels 'u' and 'v', has {sorted(ch)}")
            u = np.asarray(ch["u"].pixels)
            v = np.asarray(ch["v"].pixels)
    except DatasetError:
        raise
    except Exception as exc:  # OpenEXR raises plain RuntimeErrors
        raise DatasetError(path, f"not a readable OpenEXR file ({exc})") from exc
    if u.dtype != np.float32 or v.dtype != np.float32:
        raise DatasetError(path, f"flow channels must be 32-bit FLOAT, got {u.dtype}/{v.dtype}")
    return np.stack([u, v], axis=-1)
