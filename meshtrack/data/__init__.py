"""Data in and out of the pipeline: the dataset format and its check, cameras and other tools'
calibrations, capture ingest, meshes, flow fields, tracked motions, and file writes that never look
complete when they are not.

docs/ARCHITECTURE.md has the module map.
"""
