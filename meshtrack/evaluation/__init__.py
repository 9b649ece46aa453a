"""Judging a tracked motion: the paper's measures, per-frame evaluation, the paper's Table 1 and
the benchmark suite's table.

docs/ARCHITECTURE.md has the module map.
"""
