"""Errors a user can act on: each names the file (or camera) and what is wrong."""

from __future__ import annotations

from pathlib import Path


class MeshtrackError(Exception):
    """Base class of errors meant for the user, not for a traceback."""


class DatasetError(MeshtrackError, ValueError):
    """Something is wrong with an input file: ``DatasetError(path, problem)``."""

    def __init__(self, path: str | Path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")
