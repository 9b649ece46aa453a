"""Accuracy and speed of the tracking stages (RAWFL, Step A, Step B) at any scale.

Runs the pipeline (snakemake, this repository's Snakefile) in a work directory for
the given config, sequences, flow methods and variants, then prints per run:
frames, mean / last-frame / peak vertex error (mm, against ground truth), volume
change (%), MQLT (its frame-0 baseline beside it), E_ov (%), iterations per frame
pair, seconds per frame pair, and the time breakdown per frame pair (render,
texture, flow, scene flow, filter, deform: the tracker's own clocks in
motion.npz), plus the peak memory of the track job (its benchmark file).

    .venv/bin/python bench/bench_track.py --configfile config/paper.yaml \
        --workdir /tmp/paper --sequences walk skirt --methods dis --variants step_a step_b

At the paper's scale (config/paper.yaml: 8 cameras of 1004x1004, ~26K triangles,
100 frames) generating both sequences takes about 10 minutes and Step A plus
Step B with DIS about 20 minutes per sequence on 2 cores; brox is about five
times slower. ``--no-run`` only prints what an earlier run left in the work
directory. ``--frames N`` tracks only the first N frames (a quick figure at the
paper's scale): snakemake makes the inputs (silhouettes, flows, refined scan),
then the library's run_track / run_markers track Step A, select the markers and
track Step B in this process, with the configs' parameters (deep-merged with each
sequence's overrides, schema defaults filled in). The machine may be shared:
treat times as indicative.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
from pathlib import Path

import numpy as np
from common import REPO, merged_config, peak_rss_mb, snakemake_cmd  # bench/ is the script's folder

PARTS = ("render", "texture", "flow", "sceneflow", "filter", "deform")


def run_pipeline(args, targets: list[str]) -> None:
    configs = [str(Path(c).resolve()) for c in args.configfile]
    cmd = snakemake_cmd(targets, args.workdir, args.cores, configs, keep_going=False)
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def track_first_frames(args, seq: str, method: str, variants: list[str], n: int) -> list[dict]:
    """Step A (and RAWFL), markers and Step B of the first n frames, in this process."""
    from meshtrack.data.dataset import Dataset
    from meshtrack.evaluation.metrics import motion_metrics
    from meshtrack.workflow.config import WorkflowConfig
    from meshtrack.workflow.stages import run_markers, run_track

    wf = WorkflowConfig(merged_config(args.configfile), REPO / "config/schema.yaml")
    cfg = {st: wf.stage_params(seq, st) for st in ("flow", "track", "markers", "step_b", "refine")}
    W = args.workdir.resolve()
    data = W / wf.dataset_dir(seq) if wf.is_synthetic(seq) else Path(wf.dataset_dir(seq))
    res = W / "results" / seq
    scan = res / "align" / ("scan_refined.ply" if cfg["refine"]["enabled"] else "scan_aligned.ply")
    ds = Dataset(data, check_frames=False)
    n = min(n, ds.num_frames)
    gt = np.asarray(ds.gt_vertices)[:n] if ds.has_ground_truth else None
    faces = ds.scan[1]
    out_dir = W / "bench_track" / seq / method
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []

    def row(variant, r):
        m = motion_metrics(r.vertices, faces, gt)
        pairs = max(n - 1, 1)
        e = m["mean_error"] * 1000 if gt is not None else None
        return {
            "run": f"{seq}/{method}/{variant} [{n} frames]",
            "frames": n,
            "error": {
                "mean_mm": None if e is None else float(e.mean()),
                "last_frame_mean_mm": None if e is None else float(e[-1]),
                "peak_mean_mm": None if e is None else float(e.max()),
            },
            "volchg_pct": float(m["volchg"]),
            "mqlt": float(m["mqlt_mean"]),
            "mqlt0": float(m["mqlt_baseline"]),
            "eov_pct": float(np.mean(r.overlap_error) * 100),
            "iterations": float(np.mean(r.iterations[1:])),
            "seconds": float(np.sum(r.seconds[1:]) / pairs),
            "breakdown": {k: float(v) / pairs for k, v in r.timing.items() if k in PARTS},
            "track_rss_mb": peak_rss_mb(),
        }

    common = dict(flows_dir=res / "flow" / method, frames=n)
    if "rawfl" in variants:
        rows.append(
            row(
                "rawfl",
                run_track(
                    data, scan, res / "silhouettes", method, cfg["flow"][method], "rawfl", cfg["track"], **common
                ),
            )
        )
    ra = run_track(data, scan, res / "silhouettes", method, cfg["flow"][method], "step_a", cfg["track"], **common)
    if "step_a" in variants:
        rows.append(row("step_a", ra))
    if "step_b" in variants:
        np.savez(out_dir / "step_a.npz", vertices=ra.vertices, overlap_error=ra.overlap_error)
        mk = run_markers(data, scan, out_dir / "step_a.npz", res / "silhouettes", cfg["markers"])
        (out_dir / "markers.json").write_text(json.dumps(mk["json"]))
        print(
            f"{seq}/{method}: {mk['json']['n_markers']} markers (tsc and mov on {mk['json']['frames_judged']} frames)",
            flush=True,
        )
        rows.append(
            row(
                "step_b",
                run_track(
                    data,
                    scan,
                    res / "silhouettes",
                    method,
                    cfg["flow"][method],
                    "step_b",
                    cfg["track"],
                    markers_json=out_dir / "markers.json",
                    step_b=cfg["step_b"],
                    **common,
                ),
            )
        )
    return rows


def job_peak_rss_mb(tsv: Path) -> float | None:
    if not tsv.exists():
        return None
    rows = list(csv.DictReader(tsv.open(), delimiter="\t"))
    vals = [float(r["max_rss"]) for r in rows if r.get("max_rss") not in (None, "", "-")]
    return max(vals) if vals else None


def summarise(workdir: Path, seq: str, method: str, variant: str) -> dict | None:
    res = workdir / "results" / seq / method / variant
    if not (res / "motion.npz").exists() or not (res / "metrics.json").exists():
        return None
    m = json.loads((res / "metrics.json").read_text())
    with np.load(res / "motion.npz") as z:
        pairs = max(len(z["seconds"]) - 1, 1)
        breakdown = {p: float(z[f"time_{p}"]) / pairs for p in PARTS if f"time_{p}" in z.files}
        seconds = float(np.sum(z["seconds"][1:])) / pairs
        iters = float(np.mean(z["iterations"][1:])) if len(z["iterations"]) > 1 else 0.0
    track_tsv = workdir / "benchmarks" / seq / method / variant / "track.tsv"
    return {
        "run": f"{seq}/{method}/{variant}",
        "frames": m["frames"],
        "error": m["error"],
        "volchg_pct": m["volume"]["volchg_pct"],
        "mqlt": m["mqlt"]["mean"],
        "mqlt0": m["mqlt"]["frame0"],
        "eov_pct": m["eov"]["mean_pct"],
        "iterations": iters,
        "seconds": seconds,
        "breakdown": breakdown,
        "track_rss_mb": job_peak_rss_mb(track_tsv),
    }


def fmt(x, spec=".1f") -> str:
    return "-" if x is None else format(x, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--configfile", nargs="+", default=[str(REPO / "config/paper.yaml")])
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/bench_track"))
    ap.add_argument("--sequences", nargs="+", default=["walk", "skirt"])
    ap.add_argument("--methods", nargs="+", default=["dis"])
    ap.add_argument(
        "--variants", nargs="+", default=["rawfl", "step_a", "step_b"], choices=["rawfl", "step_a", "step_b"]
    )
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--no-run", action="store_true", help="only summarise an earlier run")
    ap.add_argument("--frames", type=int, help="track only the first N frames (in this process)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()
    args.workdir.mkdir(parents=True, exist_ok=True)
    runs = [(s, m, v) for s in args.sequences for m in args.methods for v in args.variants]
    if args.frames:
        import logging

        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
        wf_cfg = merged_config(args.configfile)
        scan = "scan_refined" if wf_cfg["refine"]["enabled"] else "scan_aligned"
        # the inputs: the scan at frame 0 (silhouettes on the way) and every flow (epe.json needs
        # them all; the bench is for synthetic sequences, whose ground truth it scores against)
        run_pipeline(
            args,
            [f"results/{s}/align/{scan}.ply" for s in args.sequences]
            + [f"results/{s}/flow/{m}/epe.json" for s in args.sequences for m in args.methods],
        )
        rows = [
            r
            for s in args.sequences
            for m in args.methods
            for r in track_first_frames(args, s, m, args.variants, args.frames)
        ]
    else:
        if not args.no_run:
            run_pipeline(args, [f"results/{s}/{m}/{v}/metrics.json" for s, m, v in runs])
        rows = [r for r in (summarise(args.workdir, *run) for run in runs) if r is not None]
    head = (
        f"{'run':24s} {'frames':>6s} {'err mm':>7s} {'last':>7s} {'peak':>7s} {'VOLCHG%':>8s} "
        f"{'MQLT':>6s} {'(f0)':>6s} {'Eov%':>5s} {'it':>4s} {'s/pair':>7s} {'RSS MB':>7s}  breakdown s/pair"
    )
    print(head)
    for r in rows:
        e = r["error"]
        parts = " ".join(f"{k} {v:.2f}" for k, v in r["breakdown"].items())
        print(
            f"{r['run']:24s} {r['frames']:6d} {fmt(e['mean_mm']):>7s} {fmt(e['last_frame_mean_mm']):>7s} "
            f"{fmt(e['peak_mean_mm']):>7s} {fmt(r['volchg_pct'], '.2f'):>8s} {fmt(r['mqlt'], '.3f'):>6s} "
            f"{fmt(r['mqlt0'], '.3f'):>6s} {fmt(r['eov_pct'], '.2f'):>5s} {r['iterations']:4.1f} "
            f"{r['seconds']:7.2f} {fmt(r['track_rss_mb'], '.0f'):>7s}  {parts}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
