"""Calibration and alignment overlays: a mesh's silhouette contour drawn over a frame.

    img = contour_overlay(frame, rendered_mask, video_mask)

The model's outline (the rendered silhouette of, e.g., the aligned scan) is
drawn in green, the video silhouette's outline in magenta: where calibration
and alignment are right the two coincide; a camera whose outlines disagree
while the others agree has a wrong pose or a wrong mask.
"""

from __future__ import annotations

import cv2
import numpy as np

MODEL_COLOR = (40, 255, 40)
VIDEO_COLOR = (255, 0, 255)


def _contours(mask: np.ndarray):
    contours, _ = cv2.findContours(np.ascontiguousarray(mask, dtype=np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    return contours


def contour_overlay(
    image: np.ndarray,
    model_mask: np.ndarray,
    video_mask: np.ndarray | None = None,
    label: str | None = None,
    thickness: int | None = None,
) -> np.ndarray:
    """(H, W, 3) uint8 RGB: ``image`` with the outlines of ``model_mask`` (and ``video_mask``)."""
    out = np.ascontiguousarray(image, dtype=np.uint8).copy()
    if out.ndim == 2:
        out = cv2.cvtColor(out, cv2.COLOR_GRAY2RGB)
    H, W = out.shape[:2]
    th = thickness or max(1, round(max(H, W) / 500))
    if video_mask is not None:
        cv2.drawContours(out, _contours(video_mask), -1, VIDEO_COLOR, th, lineType=cv2.LINE_AA)
    cv2.drawContours(out, _contours(model_mask), -1, MODEL_COLOR, th, lineType=cv2.LINE_AA)
    if label:
        scale = max(0.35, H / 1400)
        org = (int(6 * scale / 0.35), int(16 * scale / 0.35))
        cv2.putText(out, label, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3 * th, cv2.LINE_AA)
        cv2.putText(out, label, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), th, cv2.LINE_AA)
    return out
