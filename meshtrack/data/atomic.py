"""File output that never looks complete when it is not.

Every writer in meshtrack writes to a temporary name in the destination folder
and renames it into place when done, so an interrupted or failed stage leaves
no output file (or folder) that looks finished. A killed process cannot clean
up: the next writer of the same path removes what the killed one left
(:func:`remove_stale_temporaries`), e.g. ``datasets/.<seq>.<random>.tmp`` of a
killed synthesize or ``results/<seq>/<method>/.report.<random>.tmp`` of a
killed report. Snakemake never runs two jobs writing the same output at once,
so a temporary of the same output path is always a dead writer's.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temp_pattern(path: Path, folder: bool) -> re.Pattern:
    """The names tempfile gives atomic_dir's (or atomic_path's) temporaries of ``path``:
    '.<name>.<8 random>.tmp' (or '.<stem>.<8 random>.tmp<suffix>'); those of no other path."""
    if folder:
        return re.compile(rf"^\.{re.escape(path.name)}\.[A-Za-z0-9_]{{8}}\.tmp$")
    return re.compile(rf"^\.{re.escape(path.stem)}\.[A-Za-z0-9_]{{8}}\.tmp{re.escape(path.suffix)}$")


def remove_stale_temporaries(path: str | Path, folder: bool) -> list[Path]:
    """Remove the temporaries a killed atomic writer of ``path`` left beside it; returns them."""
    path = Path(path)
    if not path.parent.is_dir():
        return []
    pat = _temp_pattern(path, folder)
    stale = [p for p in path.parent.iterdir() if pat.match(p.name)]
    for p in stale:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
    return stale


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; rename it to ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path, folder=False)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual permissions
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextlib.contextmanager
def atomic_dir(path: str | Path):
    """Yield a temporary folder beside ``path``; move it to ``path`` on success.

    An existing *empty* ``path`` (Snakemake creates output parents) is replaced;
    a non-empty one is an error, so nothing is overwritten by accident.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path, folder=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
        if path.exists():
            if path.is_dir() and not any(path.iterdir()):
                path.rmdir()
            else:
                raise FileExistsError(f"{path} exists and is not empty; not overwriting it")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def write_json(path: str | Path, obj) -> None:
    """Write ``obj`` as indented JSON (numpy scalars and arrays allowed), atomically."""

    def default(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, Path):
            return str(o)
        raise TypeError(f"not JSON serialisable: {type(o)}")

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, default=default, allow_nan=True) + "\n")


def write_npz(path: str | Path, **arrays) -> None:
    """np.savez_compressed, atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)


def write_image(path: str | Path, image: np.ndarray) -> None:
    """Write an 8-bit image (H, W) grey or (H, W, 3) RGB as PNG/JPEG, atomically."""
    import cv2

    image = np.asarray(image)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    path = Path(path)
    with atomic_path(path) as tmp:
        ok, buf = cv2.imencode(path.suffix or ".png", image)
        if not ok:
            raise OSError(f"{path}: could not encode image")
        tmp.write_bytes(buf.tobytes())


def write_mask(path: str | Path, mask: np.ndarray) -> None:
    """Write a boolean (H, W) mask as an 8-bit PNG: 0 background, 255 subject."""
    write_image(path, np.where(np.asarray(mask), 255, 0).astype(np.uint8))
