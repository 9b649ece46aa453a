"""Mesh geometry the tracker builds on: cotangent Laplacians, harmonic interpolation, unit
quaternions and geodesic distances.

docs/ARCHITECTURE.md has the module map.
"""
