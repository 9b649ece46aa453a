"""A tracked sequence's report: Fig.-7 panels, overlay videos and an HTML page with a 3D player.

docs/ARCHITECTURE.md has the module map.
"""
