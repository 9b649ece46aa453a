"""Peak memory of tracking and evaluating N frames: it must not grow with N (issue 15, point 3).

For each frame count (default 100 and 1000) a synthetic walk is generated (default 4
cameras of 160x160, a template of about 2,000 triangles), then, each in a fresh Python
process as the workflow's track and evaluate jobs run: Step A with DIS (or ``--flow
oracle``, the exact flow from the ground truth) by meshtrack.workflow.stages.run_track (the
ground-truth silhouettes and frame-0 scan stand in for the earlier stages; no cached
flows), and the evaluation by meshtrack.evaluation.evaluate.evaluate_motion (with ground truth).
A sampler thread reads VmRSS from /proc/self/status every 20 ms. Printed per frame
count and stage: the RSS before the stage's work (imports, dataset opened), the peak
sampled and the kernel's own peak (VmHWM, bench/common.peak_rss_mb); for the tracking also its RSS at 10, 50 and 90 % of the run (a
leak grows along it), and the size of the motion array (F x V x 3 float32, 12 kB per
frame at 1,000 vertices), the one thing meant to grow with F.

    nice -n 10 .venv/bin/python bench/bench_memory.py                 # 100 and 1,000 frames
    nice -n 10 .venv/bin/python bench/bench_memory.py --frames 30 100 --size 120

Generating 1,000 frames takes about 1.5 minutes and tracking them 3 to 8 on 2 cores.
At this small scale the model drifts off the subject over hundreds of frames (the
error column says so); the memory figures are what matters here.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import (  # bench/: the script's folder
    REPO,
    RssSampler,
    child_env,
    merged_config,
    peak_rss_mb,
    synth_params,
    synthetic_inputs,
)


def child(args) -> None:
    """One stage (``args.stage``: track or evaluate) of the dataset ``args.child`` in this
    process, as the workflow's track and evaluate jobs run; print one JSON line."""
    sampler = RssSampler().start()

    from meshtrack.data.dataset import Dataset, silhouette_reader
    from meshtrack.data.motion import read_motion, write_motion
    from meshtrack.evaluation.evaluate import evaluate_motion
    from meshtrack.workflow.stages import run_track

    data, work = Path(args.child), Path(args.out)
    ds = Dataset(data, check_frames=False)
    V, F = ds.scan
    out = {
        "frames": ds.num_frames,
        "flow": args.flow,
        "vertices": len(V),
        "faces": len(F),
        "cameras": len(ds.camera_names),
        "size": ds.cameras[ds.camera_names[0]].width,
    }
    if args.stage == "track":
        cfg = merged_config([str(REPO / "config/config.yaml")])
        aligned, sil = synthetic_inputs(data, work)
        sampler.enter("track")
        t0 = time.perf_counter()
        res = run_track(
            data, aligned, sil, "dis", cfg["flow"]["dis"], "step_a", cfg["track"], oracle=args.flow == "oracle"
        )
        out["seconds_per_pair"] = (time.perf_counter() - t0) / max(ds.num_frames - 1, 1)
        write_motion(work / "motion.npz", res.motion(F))
        out["track_rss_at_10_50_90_pct_mb"] = sampler.at_fractions("track")
    else:
        sil = data / "ground_truth" / "silhouettes"
        motion = read_motion(work / "motion.npz", n_vertices=len(V))
        cams = [ds.cameras[c] for c in ds.camera_names]
        sampler.enter(args.stage)
        summary, _ = evaluate_motion(motion, cams, silhouette_reader(sil, ds.cameras), gt=ds.gt_frames)
        out.update(error_mm=summary["error"]["mean_mm"], eov_pct=summary["eov"]["mean_pct"])
    sampler.stop()
    out.update(
        baseline_mb=sampler.peak["start"],
        peak_mb=sampler.peak[args.stage],
        maxrss_mb=peak_rss_mb(),
    )
    print(json.dumps(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--size", type=int, default=160, help="image width = height (px)")
    ap.add_argument("--cameras", type=int, default=4)
    ap.add_argument("--faces", type=int, default=2000, help="template triangles")
    ap.add_argument(
        "--flow",
        choices=["dis", "oracle"],
        default="dis",
        help="oracle: the exact flow from the ground truth (the tracking then stays on the subject)",
    )
    ap.add_argument("--workdir", type=Path, help="keep the datasets here (default: a temp folder, removed)")
    ap.add_argument("--json", type=Path, help="also write the rows here")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--stage", choices=["track", "evaluate"], help=argparse.SUPPRESS)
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
            env = child_env()
            row = {}
            for stage in ("track", "evaluate"):
                proc = subprocess.run(
                    [
                        sys.executable,
                        __file__,
                        "--child",
                        str(root),
                        "--out",
                        str(out),
                        "--flow",
                        args.flow,
                        "--stage",
                        stage,
                    ],
                    capture_output=True,
                    text=True,
                    env=env,
                )
                if proc.returncode != 0:
                    raise SystemExit(f"{stage} of {n} frames failed:\n{proc.stderr[-3000:]}")
                r = json.loads(proc.stdout.strip().splitlines()[-1])
                row.update({k: v for k, v in r.items() if k not in ("baseline_mb", "peak_mb", "maxrss_mb")})
                row.update({f"{stage}_{k}": r[k] for k in ("baseline_mb", "peak_mb", "maxrss_mb")})
            rows.append(row)
            print(f"{n} frames: {json.dumps(row)}", flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    print(
        f"\n{rows[0]['cameras']} cameras of {rows[0]['size']}x{rows[0]['size']}, {rows[0]['vertices']} vertices, "
        f"{rows[0]['faces']} triangles; Step A with {args.flow}, then the evaluation, each in a fresh process. "
        "RSS in MB: before the stage (imports, dataset open), peak sampled every 20 ms, peak (VmHWM); "
        "tracking's RSS at 10/50/90 % of its run; the motion array's size"
    )
    print(
        f"{'frames':>6s} {'trk base':>8s} {'peak':>5s} {'maxrss':>6s} {'10/50/90 %':>13s} {'eval base':>9s} "
        f"{'peak':>5s} {'maxrss':>6s} {'motion':>6s} {'s/pair':>6s} {'err mm':>7s} {'Eov %':>6s}"
    )
    for r in rows:
        q = "/".join(f"{x:.0f}" for x in r["track_rss_at_10_50_90_pct_mb"])
        motion = r["frames"] * r["vertices"] * 12 / 2**20
        err = r["error_mm"] if r["error_mm"] is not None else float("nan")
        print(
            f"{r['frames']:6d} {r['track_baseline_mb']:8.0f} {r['track_peak_mb']:5.0f} {r['track_maxrss_mb']:6.0f} "
            f"{q:>13s} {r['evaluate_baseline_mb']:9.0f} {r['evaluate_peak_mb']:5.0f} "
            f"{r['evaluate_maxrss_mb']:6.0f} {motion:6.1f} {r['seconds_per_pair']:6.2f} {err:7.1f} "
            f"{r['eov_pct']:6.1f}"
        )
    if len(rows) > 1:
        a, b = rows[0], rows[-1]
        print(
            f"peak RSS (VmHWM) track {a['track_maxrss_mb']:.0f} MB, evaluate {a['evaluate_maxrss_mb']:.0f} MB "
            f"at {a['frames']} frames; track {b['track_maxrss_mb']:.0f} MB, evaluate "
            f"{b['evaluate_maxrss_mb']:.0f} MB at {b['frames']} frames"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
