"""A tracked sequence for other tools: glTF binary, PLY and NPZ, USD, point caches.

docs/ARCHITECTURE.md has the module map.
"""
