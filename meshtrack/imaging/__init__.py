"""Working on images: silhouettes from clean plates, optical flow, rendering a mesh into the
cameras, image sampling and overlays.

docs/ARCHITECTURE.md has the module map.
"""
