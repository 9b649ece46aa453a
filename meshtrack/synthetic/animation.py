"""The subject in motion: skeleton poses, skinning and the skirt's secondary motion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import motion as motion_mod
from .body import Template
from .cloth import skirt_vertices


@dataclass
class Animation:
    """A motion of the template, in the body frame (see body.py).

    times    (F,) float64 seconds
    vertices (F, V, 3) float64   with the skirt's secondary motion
    rigid    (F, V, 3) float64   linear blend skinning alone (= vertices without a skirt)
    joints   (F, J, 4, 4) float64 global joint transforms
    """

    times: np.ndarray
    vertices: np.ndarray
    rigid: np.ndarray
    joints: np.ndarray


def joint_function(tpl: Template, motion: str, motion_params: dict | None = None):
    """``joints_at(t (N,)) -> (N, J, 4, 4)`` global joint transforms of ``motion``."""

    def joints_at(t):
        local, root = motion_mod.pose(motion, t, tpl.shape, motion_params)
        return tpl.skeleton.forward(local, root)

    return joints_at


def animate(
    tpl: Template, motion: str, frames: int, fps: float, motion_params: dict | None = None, cloth: dict | None = None
) -> Animation:
    """Frames ``0 .. frames-1`` at ``fps`` of ``motion``; frame 0 is the rest pose exactly."""
    times = np.arange(int(frames), dtype=np.float64) / float(fps)
    joints_at = joint_function(tpl, motion, motion_params)
    verts, rigid = skirt_vertices(tpl, times, joints_at, cloth)
    return Animation(times=times, vertices=verts, rigid=rigid, joints=joints_at(times))
