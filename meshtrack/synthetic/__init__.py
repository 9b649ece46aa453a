"""Synthetic benchmark sequences with exact ground truth (the paper's Section 4 set-up).

A human-like template with a skeleton and smooth skinning (body.py), procedural
motions that start from the scan pose (motion.py), a skirt with secondary motion
(cloth.py), solid textures evaluated per ray hit (solid_texture.py), a studio with a
ring of cameras, shading, soft shadows and sensor noise (studio.py), and the
dataset writer tying them together (generate.py).
"""

from .generate import DEFAULTS, Sequence, resolve, synthesize

__all__ = ["DEFAULTS", "Sequence", "resolve", "synthesize"]
