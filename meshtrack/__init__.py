"""meshtrack: marker-less deformable mesh tracking from multi-view video.

Subpackages follow the pipeline: data, imaging, alignment, tracking (with geometry), evaluation,
report, export; workflow runs the stages and synthetic makes test sequences. docs/ARCHITECTURE.md
has the module map.
"""
