"""Putting the scan on the subject in frame 0 (paper Section 3.1): the visual hull, the initial
alignment and its flow-based refinement.

docs/ARCHITECTURE.md has the module map.
"""
