"""Running the real workflow as a subprocess, in a temporary working directory."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = [sys.executable, "-m", "snakemake"]


def write_config(path: Path, config: dict) -> Path:
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def snakemake_command(workdir: Path, configfile: Path, *args: str, cores: int = 2, lock: bool = False) -> list[str]:
    """The command line of :func:`run_snakemake` (``lock``: without --nolock, as a user runs it)."""
    return [
        *SNAKEMAKE,
        "-s",
        str(REPO / "Snakefile"),
        "--directory",
        str(workdir),
        "--configfile",
        str(configfile),
        "--cores",
        str(cores),
        *([] if lock else ["--nolock"]),
        *args,
    ]


SNAKEMAKE_ENV = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")


def run_snakemake(
    workdir: Path,
    configfile: Path,
    *args: str,
    check: bool = True,
    cores: int = 2,
    timeout: float = 1800,
    lock: bool = False,
) -> subprocess.CompletedProcess:
    """snakemake -s <repo>/Snakefile --directory workdir --configfile configfile ARGS."""
    cmd = snakemake_command(workdir, configfile, *args, cores=cores, lock=lock)
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=SNAKEMAKE_ENV)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}")
    return proc
