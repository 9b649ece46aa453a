"""What the benchmarks share: the repository root and a config as the workflow sees it."""

from __future__ import annotations

import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def cpu_name() -> str:
    """The CPU model of this machine (/proc/cpuinfo), for a benchmark's notes."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or "unknown CPU"


def snakemake_cmd(
    targets: list[str], workdir, cores: int, configfiles: list[str], keep_going: bool = True
) -> list[str]:
    """The command line that runs this checkout's workflow for ``targets`` in ``workdir`` (targets
    first: --configfile takes every argument after it), with this interpreter."""
    import sys

    return [
        sys.executable,
        "-m",
        "snakemake",
        *targets,
        "-s",
        str(REPO / "Snakefile"),
        "-d",
        str(workdir),
        "--cores",
        str(cores),
        *(["--keep-going"] if keep_going else []),
        "--configfile",
        *[str(c) for c in configfiles],
    ]


def merged_config(configfiles: list[str]) -> dict:
    """The configfiles deep-merged in order (as snakemake --configfile A B does), validated
    against config/schema.yaml with its defaults filled in."""
    import yaml
    from snakemake.utils import validate

    from meshtrack.workflow.config import deep_merge

    cfg: dict = {}
    for c in configfiles:
        cfg = deep_merge(cfg, yaml.safe_load(Path(c).read_text()) or {})
    validate(cfg, str(REPO / "config/schema.yaml"))  # fills in the defaults
    return cfg


def synth_params(frames: int, size: int, cameras: int, faces: int, seed: int = 1) -> dict:
    """The synthetic section of a walk of ``frames`` frames seen by ``cameras`` cameras of
    ``size`` x ``size`` pixels, a template of about ``faces`` triangles (the paper's texture)."""
    return {
        "motion": "walk",
        "frames": int(frames),
        "fps": 25,
        "seed": int(seed),
        "template": {"faces": int(faces)},
        "cameras": {"count": int(cameras), "resolution": [size, size]},
        "texture": {"richness": 0.4},
    }


def synthetic_walk(workdir: Path, frames: int, size: int, cameras: int, faces: int) -> Path:
    """The dataset of :func:`synth_params`'s walk in ``workdir`` (named by its size), generated
    only when it is not there yet."""
    import time

    from meshtrack.synthetic import synthesize

    root = Path(workdir) / f"walk_c{cameras}_s{size}_t{faces}_f{frames}"
    if not (root / "sequence.yaml").is_file():
        t0 = time.perf_counter()
        synthesize(root, synth_params(frames, size, cameras, faces), threads=2, report=False)
        print(f"generated in {time.perf_counter() - t0:.0f} s")
    return root


def synthetic_inputs(data: Path, work: Path) -> tuple[Path, Path]:
    """What the tracking stages need of a synthetic dataset ``data``, without running the
    stages before them: the scan aligned perfectly (ground-truth frame 0, written to
    ``work``/aligned.ply) and the silhouettes (the ground-truth ones)."""
    import numpy as np

    from meshtrack.data.dataset import Dataset
    from meshtrack.data.mesh import write_ply

    ds = Dataset(data, check_frames=False)
    aligned = Path(work) / "aligned.ply"
    write_ply(aligned, np.asarray(ds.gt_vertices[0], dtype=np.float64), ds.scan[1])
    return aligned, Path(data) / "ground_truth" / "silhouettes"


def peak_rss_mb() -> float:
    """This process's peak resident set size (MB) as the kernel tracks it: VmHWM of
    /proc/self/status. Not ru_maxrss: Linux carries that over an exec from the forked copy
    of the parent, so a benchmark's child started by a parent holding 500 MB reports at
    least 500 MB whatever it does itself; VmHWM starts again with the new program."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


class RssSampler:
    """Peak VmRSS (MB) of this process per named phase, sampled by a thread every
    ``interval`` seconds (and at every phase change)."""

    def __init__(self, interval: float = 0.02):
        self.interval = interval
        self.phase = "start"
        self.peak: dict[str, float] = {}
        self.series: list[tuple[float, str, float]] = []  # (time, phase, MB) of every sample
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @staticmethod
    def rss_mb() -> float:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
        return float("nan")

    def _run(self):
        while not self._stop.is_set():
            self.sample()
            time.sleep(self.interval)

    def sample(self):
        r = self.rss_mb()
        self.peak[self.phase] = max(self.peak.get(self.phase, 0.0), r)
        self.series.append((time.perf_counter(), self.phase, r))

    def at_fractions(self, phase: str, fractions=(0.1, 0.5, 0.9)) -> list[float]:
        """RSS (MB) at these fractions of the duration of ``phase`` (e.g. how it grows over a run)."""
        pts = [(t, r) for t, ph, r in self.series if ph == phase]
        if not pts:
            return [float("nan")] * len(fractions)
        t0, t1 = pts[0][0], pts[-1][0]
        out = []
        for f in fractions:
            when = t0 + f * (t1 - t0)
            out.append(next(r for t, r in pts if t >= when))
        return out

    def start(self) -> RssSampler:
        self._thread.start()
        return self

    def enter(self, phase: str) -> None:
        self.sample()
        self.phase = phase
        self.sample()

    def stop(self) -> None:
        self.sample()
        self._stop.set()
        self._thread.join()


def child_env() -> dict:
    """The environment of a child process that imports the same meshtrack as this one."""
    import os

    import meshtrack

    here = str(Path(meshtrack.__file__).resolve().parents[1])
    return dict(os.environ, PYTHONPATH=os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]))
