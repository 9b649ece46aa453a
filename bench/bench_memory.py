"""Peak memory of tracking and evaluating N frames: it must not grow with N (issue 15, point 3).

For each frame count (default 100 and 1000) a synthetic walk is generated in a temp
folder (default 4 cameras of 160x160, a template of about 2,000 triangles), then a
fresh Python process tracks it with Step A and DIS (or --flow oracle; meshtrack.pipeline.run_track, the
track stage's code; the ground-truth silhouettes stand in for the silhouettes stage's,
no cached flows) and evaluates the motion (meshtrack.evaluate.evaluate_motion, the
evaluate stage's code, with ground truth). A sampler thread reads VmRSS from
/proc/self/status every 20 ms; printed per run: the peak RSS before tracking (imports
and the dataset opened), of the tracking and of the evaluation, ru_maxrss, the
growth over the baseline and seconds per frame pair.

    nice -n 10 .venv/bin/python bench/bench_memory.py                 # 100 and 1,000 frames
    nice -n 10 .venv/bin/python bench/bench_memory.py --frames 30 100 --size 120

Generating 1,000 frames takes about 4 minutes and tracking them about 8 on 2 cores. The
motion array (F x V x 3 float32, 12 kB per frame at 1,000 vertices) is the only thing
meant to grow with F; ``growth - motion`` in the table is the rest.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import REPO, RssSampler, merged_config, synth_params, synthetic_inputs  # bench/: the script's folder


def child(args) -> None:
    """Track and evaluate the dataset ``args.child`` in this process; print one JSON line."""
    import resource

    sampler = RssSampler().start()

    from meshtrack.dataset import Dataset
    from meshtrack.evaluate import evaluate_motion, load_motion, silhouette_reader
    from meshtrack.io import write_npz
    from meshtrack.pipeline import run_track

    cfg = merged_config([str(REPO / "config/config.yaml")])
    data = Path(args.child)
    work = Path(args.out)
    ds = Dataset(data, check_frames=False)
    V, F = ds.scan
    aligned, sil = synthetic_inputs(data, work)
    sampler.enter("track")
    t0 = time.perf_counter()
    res = run_track(data, aligned, sil, "dis", cfg["flow"]["dis"], "step_a", cfg["track"],
                    oracle=args.flow == "oracle")
    seconds = time.perf_counter() - t0
    write_npz(work / "motion.npz", **res.to_npz_dict(F))
    sampler.enter("track_end")
    track_maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    del res
    motion = load_motion(work / "motion.npz", n_vertices=len(V))
    cams = [ds.cameras[c] for c in ds.camera_names]
    sampler.enter("evaluate")
    summary, _ = evaluate_motion(motion, cams, silhouette_reader(sil, ds.cameras), gt=ds.gt_vertices)
    sampler.stop()
    print(json.dumps({"frames": ds.num_frames, "flow": args.flow, "vertices": len(V), "faces": len(F),
                      "cameras": len(cams), "size": cams[0].width,
                      "baseline_mb": sampler.peak["start"], "track_mb": sampler.peak["track"],
                      "track_maxrss_mb": track_maxrss, "evaluate_mb": sampler.peak["evaluate"],
                      "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "seconds_per_pair": seconds / max(ds.num_frames - 1, 1),
                      "error_mm": summary["error"]["mean_mm"], "eov_pct": summary["eov"]["mean_pct"]}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--size", type=int, default=160, help="image width = height (px)")
    ap.add_argument("--cameras", type=int, default=4)
    ap.add_argument("--faces", type=int, default=2000, help="template triangles")
    ap.add_argument("--flow", choices=["dis", "oracle"], default="dis",
                    help="oracle: the exact flow from the ground truth (the tracking then stays on the subject)")
    ap.add_argument("--workdir", type=Path, help="keep the datasets here (default: a temp folder, removed)")
    ap.add_argument("--json", type=Path, help="also write the rows here")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args)
        return
    import logging

    from meshtrack.synthetic import synthesize

    logging.basicConfig(level=logging.WARNING)
    tmp = None
    if args.workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_memory_")
        args.workdir = Path(tmp.name)
    rows = []
    try:
        for n in args.frames:
            root = args.workdir / f"walk{n}"
            if not (root / "sequence.yaml").is_file():
                t0 = time.perf_counter()
                synthesize(root, synth_params(n, args.size, args.cameras, args.faces, seed=3), threads=2, report=False)
                print(f"{n} frames generated in {time.perf_counter() - t0:.0f} s", flush=True)
            out = args.workdir / f"run{n}"
            out.mkdir(exist_ok=True)
            env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
            proc = subprocess.run([sys.executable, __file__, "--child", str(root), "--out", str(out),
                                   "--flow", args.flow],
                                  check=True, capture_output=True, text=True, env=env)
            row = json.loads(proc.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(f"{n} frames tracked: {json.dumps(row)}", flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    print(f"\n{rows[0]['cameras']} cameras of {rows[0]['size']}x{rows[0]['size']}, {rows[0]['vertices']} vertices, "
          f"{rows[0]['faces']} triangles; Step A with {args.flow}, then the evaluation (RSS in MB)")
    print(f"{'frames':>6s} {'base':>6s} {'track':>6s} {'eval':>6s} {'maxrss':>7s} {'growth':>7s} "
          f"{'motion':>7s} {'s/pair':>7s} {'err mm':>7s}")
    for r in rows:
        peak = max(r["track_mb"], r["evaluate_mb"])
        motion = r["frames"] * r["vertices"] * 12 / 2**20
        print(f"{r['frames']:6d} {r['baseline_mb']:6.0f} {r['track_mb']:6.0f} {r['evaluate_mb']:6.0f} "
              f"{r['maxrss_mb']:7.0f} {peak - r['baseline_mb']:7.0f} {motion:7.1f} {r['seconds_per_pair']:7.2f} "
              f"{r['error_mm'] if r['error_mm'] is not None else float('nan'):7.1f}")
    if len(rows) > 1:
        a, b = rows[0], rows[-1]
        print(f"peak RSS (sampled every 20 ms / ru_maxrss): {max(a['track_mb'], a['evaluate_mb']):.0f} / "
              f"{a['maxrss_mb']:.0f} MB at {a['frames']} frames, {max(b['track_mb'], b['evaluate_mb']):.0f} / "
              f"{b['maxrss_mb']:.0f} MB at {b['frames']} frames")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
