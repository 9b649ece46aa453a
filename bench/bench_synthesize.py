"""Synthesis benchmark at the paper's scale: time and peak memory per frame.

    .venv/bin/python bench/bench_synthesize.py [--frames 10] [--sequence walk] [--config config/paper.yaml]
                                               [--threads 2] [--keep DIR]

Synthesizes the first ``--frames`` frames of a sequence of ``--config`` (default:
the paper-scale walk: 8 cameras of 1004x1004, about 26K triangles) with the
real writer into a temporary folder, and prints the one-off set-up (template,
motion, studio plates) and the per-frame cost of each step: rendering 8 cameras
(ray casting, texture, shading, shadow, noise), ground-truth flow, encoding and
writing (PNG frames, PNG silhouettes, EXR flows). The sequence's full length is
extrapolated from the per-frame figures (the cost per frame does not grow with
the frame index). Peak memory is the process's maximum resident set size.
Timings on a shared machine are noisy: CPU seconds are printed beside wall seconds.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as workflow_scripts/synthesize.py
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from common import peak_rss_mb  # bench/: the script's folder

from meshtrack.data.dataset import Dataset, DatasetWriter
from meshtrack.imaging.render import MeshScene
from meshtrack.synthetic.generate import Sequence, resolve
from meshtrack.synthetic.studio import forward_flow
from meshtrack.workflow.config import deep_merge


class Clock:
    def __init__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def lap(self):
        w, c = time.perf_counter(), time.process_time()
        out = (w - self.wall, c - self.cpu)
        self.wall, self.cpu = w, c
        return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default=str(REPO / "config" / "paper.yaml"))
    ap.add_argument("--sequence", default="walk")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--keep", default=None, help="write the dataset here instead of a temporary folder")
    args = ap.parse_args()
    cfg = yaml.safe_load(Path(args.config).read_text())
    entry = cfg["sequences"][args.sequence]
    params = deep_merge(cfg.get("synthetic", {}), entry.get("synthetic", {}))
    full_frames = int(resolve(params)["frames"])
    params["frames"] = min(args.frames, full_frames)
    F = params["frames"]

    clock = Clock()
    seq = Sequence(params)
    t_setup = clock.lap()
    p = seq.p
    cams = seq.studio.cameras
    W, H = p["cameras"]["resolution"]
    print(
        f"sequence {args.sequence} of {args.config}: {len(cams)} cameras {W}x{H}, template "
        f"{len(seq.template.vertices)} vertices / {len(seq.faces)} triangles, motion {p['motion']}, "
        f"clothing {p['clothing']}; timing {F} of {full_frames} frames"
    )
    print(
        f"set-up (template, motion{' + cloth' if p['clothing'] == 'skirt' else ''}, studio plates): "
        f"{t_setup[0]:.1f} s wall, {t_setup[1]:.1f} s CPU; peak RSS so far {peak_rss_mb():.0f} MB"
    )

    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_synth_")) / "walk"
    if tmp.exists():
        shutil.rmtree(tmp)
    steps = {"render 8 cameras": [], "ground-truth flow": [], "encode + write": []}
    gt64 = seq.gt.astype(np.float64)
    faces, rest = seq.faces, seq.template.vertices
    cover = []
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=args.threads)
    with DatasetWriter(tmp, cams, fps=p["fps"], frames=F, subject=seq.subject()) as w:
        w.write_scan(seq.scan_vertices, faces)
        w.write_gt_vertices(seq.gt)
        for name in cams:
            w.write_background(name, seq.studio.background(name))
        clock.lap()
        for t in range(F):
            scene = MeshScene(gt64[t], faces)
            frame = seq.studio.render(t, gt64[t], faces, rest, seq.texture, seq.vertices_studio[t], scene)
            steps["render 8 cameras"].append(clock.lap())
            flows = {}
            if t + 1 < F:
                for name, (_, r) in frame.items():
                    flows[name] = forward_flow(r, cams[name], faces, gt64[t + 1])
            steps["ground-truth flow"].append(clock.lap())
            futs = []
            for name, (img, r) in frame.items():
                cover.append(r.mask.mean())
                futs.append(pool.submit(w.write_frame, name, t, img))
                futs.append(pool.submit(w.write_gt_silhouette, name, t, r.mask))
                if name in flows:
                    futs.append(pool.submit(w.write_gt_flow, name, t, flows[name]))
            for f in futs:
                f.result()
            steps["encode + write"].append(clock.lap())
    pool.shutdown()
    size = sum(f.stat().st_size for f in tmp.rglob("*") if f.is_file())
    Dataset(tmp)
    print(f"subject covers {100 * np.mean(cover):.1f} % of each image on average")
    print("| step, per frame | median wall s | median CPU s |")
    print("|---|---|---|")
    tot_w = tot_c = 0.0
    for name, ts in steps.items():
        ts = ts[:-1] if name == "ground-truth flow" and len(ts) > 1 else ts
        a = np.array(ts)
        mw, mc = np.median(a[:, 0]), np.median(a[:, 1])
        tot_w, tot_c = tot_w + mw, tot_c + mc
        print(f"| {name} | {mw:.3f} | {mc:.3f} |")
    print(f"| total per frame | {tot_w:.3f} | {tot_c:.3f} |")
    print(
        f"peak RSS {peak_rss_mb():.0f} MB; dataset {size / 1e6:.0f} MB for {F} frames ({size / 1e6 / F:.1f} MB per frame)"
    )
    print(
        f"extrapolated to all {full_frames} frames: set-up {t_setup[0]:.0f} s + {full_frames} x {tot_w:.2f} s "
        f"= {t_setup[0] + full_frames * tot_w:.0f} s wall, about {size / F * full_frames / 1e9:.1f} GB"
    )
    if not args.keep:
        shutil.rmtree(tmp.parent)


if __name__ == "__main__":
    main()
