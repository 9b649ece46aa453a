"""Reading images at points: bilinear samples, a mask's signed distance to its contour, and
the region of interest of a mask (:func:`crop_box`).

Pixel convention (docs/DATASET.md): the centre of pixel (row j, column i) is at
(i + 0.5, j + 0.5); OpenCV's remap puts it at (i, j), so 0.5 is subtracted when
sampling with it.

Sign convention of :func:`signed_distance`: negative inside the mask, positive outside,
+-0.5 at the pixels on either side of the contour. A caller that wants "positive inside"
(the visual hull's carving field) negates it.
"""

from __future__ import annotations

import cv2
import numpy as np

# cv2.remap cannot take maps with SHRT_MAX rows or columns or more: point lists are laid out
# in rows of this width, and remapped this many rows at a time.
_REMAP_ROW = 4096
_REMAP_ROWS = 30000


def crop_box(mask: np.ndarray, margin: int) -> tuple[int, int, int, int] | None:
    """The region of interest of ``mask`` (H, W) bool: the bounding box of its True pixels
    grown by ``margin`` >= 0 pixels on every side and clipped to the image, as (y0, y1, x0, x1)
    (``mask[y0:y1, x0:x1]`` holds every True pixel, and every pixel within ``margin`` of one
    that lies in the image); None for an empty mask."""
    m = np.asarray(mask, dtype=bool)
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if len(rows) == 0:
        return None
    H, W = m.shape
    d = max(int(margin), 0)
    return (
        int(max(rows[0] - d, 0)),
        int(min(rows[-1] + 1 + d, H)),
        int(max(cols[0] - d, 0)),
        int(min(cols[-1] + 1 + d, W)),
    )


def signed_distance(mask: np.ndarray, precise: bool = True) -> np.ndarray:
    """(H, W) float32 signed distance in pixels from each pixel centre to the contour of
    ``mask`` (H, W) bool: negative inside, positive outside, -0.5 / +0.5 at the pixels
    on either side of the contour (the contour runs between pixel centres).

    ``precise``: the exact Euclidean distance transform (cv2.DIST_MASK_PRECISE); False uses
    OpenCV's 5x5 chamfer approximation (cv2.DIST_MASK_5, within about 2 %), which the
    tracker's rim constraints were tuned with.
    """
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    size = cv2.DIST_MASK_PRECISE if precise else 5
    inside = cv2.distanceTransform(m, cv2.DIST_L2, size)
    outside = cv2.distanceTransform(1 - m, cv2.DIST_L2, size)
    return np.where(m > 0, 0.5 - inside, outside - 0.5).astype(np.float32)


def sample_bilinear(
    image: np.ndarray, uv: np.ndarray, fill: float = np.nan, min_support: float | None = None, accept=None
) -> np.ndarray:
    """Bilinear samples of ``image`` (H, W[, C]) at pixel coordinates ``uv`` (N, 2).

    Exact float64 arithmetic in numpy (use it for flows and distances; :func:`sample_image`
    is the faster, 1/32-pixel-quantised OpenCV path for colours).
    Points outside the image ([0, W] x [0, H]) or NaN get ``fill``; between the
    outermost pixel centres and the image border the edge value is used.
    NaN pixels (undefined flow): with ``min_support`` None, a NaN among the four
    neighbours makes the sample NaN; otherwise the NaN neighbours are left out and
    the bilinear weights of the others renormalised, and the sample is NaN only
    when their total weight is below ``min_support`` (in (0, 1]). ``accept``
    (with ``min_support``): a function (rows (n,), cols (n,), point indices (n,))
    -> (n,) bool that can reject further neighbours (e.g. pixels of another surface).
    Returns (N,) or (N, C) float64.
    """
    image = np.asarray(image)
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    H, W = image.shape[:2]
    flat = image.reshape(H * W, -1)
    C = flat.shape[1]
    out = np.full((len(uv), C), fill, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        inside = (uv[:, 0] >= 0) & (uv[:, 0] <= W) & (uv[:, 1] >= 0) & (uv[:, 1] <= H)
    idx = np.flatnonzero(inside)
    if len(idx):
        x = np.clip(uv[idx, 0] - 0.5, 0.0, W - 1.0)
        y = np.clip(uv[idx, 1] - 0.5, 0.0, H - 1.0)
        x0 = np.minimum(np.floor(x).astype(np.int64), max(W - 2, 0))
        y0 = np.minimum(np.floor(y).astype(np.int64), max(H - 2, 0))
        x1 = np.minimum(x0 + 1, W - 1)
        y1 = np.minimum(y0 + 1, H - 1)
        fx = (x - x0)[:, None]
        fy = (y - y0)[:, None]
        if min_support is None:
            top = flat[y0 * W + x0] * (1.0 - fx) + flat[y0 * W + x1] * fx
            bottom = flat[y1 * W + x0] * (1.0 - fx) + flat[y1 * W + x1] * fx
            out[idx] = top * (1.0 - fy) + bottom * fy
        else:
            acc = np.zeros((len(idx), C))
            support = np.zeros((len(idx), C))
            for yy, xx, wgt in (
                (y0, x0, (1 - fx) * (1 - fy)),
                (y0, x1, fx * (1 - fy)),
                (y1, x0, (1 - fx) * fy),
                (y1, x1, fx * fy),
            ):
                val = flat[yy * W + xx].astype(np.float64)
                ok = np.isfinite(val)
                if accept is not None:
                    ok &= np.asarray(accept(yy, xx, idx), dtype=bool)[:, None]
                acc += np.where(ok, val, 0.0) * wgt
                support += ok * wgt
            enough = support >= float(min_support) - 1e-12
            out[idx] = np.where(enough, acc / np.where(enough, support, 1.0), np.nan)
    return out[:, 0] if image.ndim == 2 else out


def sample_image(image: np.ndarray, uv: np.ndarray, clip: bool = False) -> np.ndarray:
    """Bilinear samples of ``image`` (H, W) or (H, W, C) float32 at pixel coordinates ``uv`` (N, 2).

    cv2.remap (multi-threaded; positions quantised to 1/32 pixel, which is immaterial
    for colours and for the hull's distances), edge values replicated beyond the
    outermost pixel centres. The OpenCV positions are ``uv - 0.5`` computed in the
    precision of ``uv`` and then rounded to float32. ``clip``: clamp ``uv`` to the image
    rectangle [0, W] x [0, H] first (points far outside then get the border's value
    whatever their distance); without it callers make sure the points are inside.
    Returns (N,) float32 for an (H, W) image, else (N, C) float32.
    """
    image = np.asarray(image)
    uv = np.asarray(uv)
    n = len(uv)
    if n == 0:
        return np.zeros((0,) + image.shape[2:], dtype=np.float32)
    if clip:
        H, W = image.shape[:2]
        uv = np.column_stack([np.clip(uv[:, 0], 0.0, W), np.clip(uv[:, 1], 0.0, H)])
    rows = -(-n // _REMAP_ROW)
    maps = np.zeros((rows * _REMAP_ROW, 2), dtype=np.float32)
    maps[:n] = uv - 0.5  # DATASET.md pixel centres -> OpenCV's
    maps = maps.reshape(rows, _REMAP_ROW, 2)
    out = np.concatenate(
        [
            cv2.remap(image, maps[r0 : r0 + _REMAP_ROWS], None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            for r0 in range(0, rows, _REMAP_ROWS)
        ]
    )
    out = out.reshape(rows * _REMAP_ROW, -1)[:n]
    return out[:, 0] if image.ndim == 2 else out
