"""How ST-AB (Step A, markers, Step B) with DIS scales: seconds per frame pair and peak
memory against cameras, image size, triangles and frames (issue 15, point 6).

One axis is varied at a time around a base point (the paper's scale: 8 cameras of
1004x1004, 26K triangles, 100 frames):

    cameras    4, 8, 12
    size       480, 1004, 2048     (square images, px)
    triangles  8K, 26K, 100K       (the synthetic template's target)
    frames     30, 100, 300

Every point is a synthetic walk (meshtrack.synthetic, seed 1, the paper's texture)
generated in a temp folder, tracked in a fresh Python process with the library's
stage code (meshtrack.workflow.stages.run_track for Step A, run_markers, run_track for
Step B; the config's defaults, config/config.yaml). The inputs the earlier stages
would make are the ground truth's: the silhouettes, and the scan aligned at frame 0
(so no alignment or refinement is timed); there are no cached frame-to-frame flows
(the first iteration computes its flow like the others). On the frames axis every
frame pair is tracked (that is what the axis measures); elsewhere the first
``--pairs`` pairs.

Per point: seconds per frame pair of Step A, of Step B and of ST-AB (both, plus the
marker selection spread over the pairs), the tracker's own per-part clocks (render,
texture, flow, sceneflow, filter, deform, io) per pair of both steps, and the peak
RSS of the process (VmHWM) with its growth over the RSS before tracking. Written
to ``--out``: scaling.csv, scaling.md (the table and the fitted exponents), scaling.png
(log-log, each axis normalised by its base point, with the fitted exponent
d log(y) / d log(x) per axis; the dotted line has slope 1).

    nice -n 10 .venv/bin/python bench/bench_scaling.py --quick     # minutes
    nice -n 10 .venv/bin/python bench/bench_scaling.py             # hours, GBs of data

``--quick``: the base point at the smaller values (4 cameras, 480 px, 8K triangles,
30 frames), each axis at its two smaller values only, 3 frame pairs per point. The
machine may be shared: treat the times as indicative, the exponents as the result.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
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

AXES = {"cameras": (4, 8, 12), "size": (480, 1004, 2048), "triangles": (8000, 26000, 100000), "frames": (30, 100, 300)}
BASE = {"cameras": 8, "size": 1004, "triangles": 26000, "frames": 100}
QUICK_AXES = {k: v[:2] for k, v in AXES.items()}
QUICK_BASE = {k: v[0] for k, v in AXES.items()}
PARTS = ("render", "texture", "flow", "sceneflow", "filter", "deform", "io")


def points(axes: dict, base: dict, frames_at: dict | None = None) -> list[tuple[str, dict]]:
    """(axis, point) for the base point (axis 'base') and every other value of every axis;
    the frames axis has all its values (its points track every pair, the others a few), around
    ``frames_at`` (cameras, size, triangles) if given, else around the base point."""
    out = [("base", dict(base))]
    for axis, values in axes.items():
        around = {**base, **(frames_at or {})} if axis == "frames" else base
        out += [(axis, {**around, axis: v}) for v in values if v != base[axis] or axis == "frames"]
    return out


def point_name(p: dict) -> str:
    return f"c{p['cameras']}_s{p['size']}_t{p['triangles']}_f{p['frames']}"


def child(args) -> None:
    """Step A, markers and Step B of the dataset ``args.child``; one JSON line on stdout."""
    sampler = RssSampler().start()
    import numpy as np

    from meshtrack.data.dataset import Dataset
    from meshtrack.data.motion import write_motion
    from meshtrack.workflow.stages import run_markers, run_track

    cfg = merged_config([str(REPO / "config/config.yaml")])
    data, work = Path(args.child), Path(args.out)
    ds = Dataset(data, check_frames=False)
    n = min(int(args.track_frames), ds.num_frames)
    aligned, sil = synthetic_inputs(data, work)
    out: dict = {"frames_tracked": n, "vertices": int(len(ds.scan[0])), "triangles_actual": int(len(ds.scan[1]))}
    sampler.enter("track")
    t0 = time.perf_counter()
    ra = run_track(data, aligned, sil, "dis", cfg["flow"]["dis"], "step_a", cfg["track"], frames=n)
    t1 = time.perf_counter()
    write_motion(work / "step_a.npz", ra.motion(ds.scan[1]))  # what the markers stage reads
    mk = run_markers(data, aligned, work / "step_a.npz", sil, cfg["markers"])
    (work / "markers.json").write_text(json.dumps(mk["json"]))
    t2 = time.perf_counter()
    rb = run_track(
        data,
        aligned,
        sil,
        "dis",
        cfg["flow"]["dis"],
        "step_b",
        cfg["track"],
        markers_json=work / "markers.json",
        step_b=cfg["step_b"],
        frames=n,
    )
    t3 = time.perf_counter()
    sampler.stop()
    pairs = max(n - 1, 1)
    gt = np.asarray(ds.gt_vertices[n - 1], dtype=np.float64)
    out.update(
        step_a_s=(t1 - t0) / pairs,
        markers_s=(t2 - t1) / pairs,
        step_b_s=(t3 - t2) / pairs,
        st_ab_s=(t3 - t0) / pairs,
        markers=int(mk["json"]["n_markers"]),
        iterations_a=float(np.mean(ra.iterations[1:])),
        iterations_b=float(np.mean(rb.iterations[1:])),
        last_error_mm=float(np.linalg.norm(rb.vertices[-1] - gt, axis=1).mean() * 1000),
        baseline_mb=sampler.peak["start"],
        peak_sampled_mb=sampler.peak["track"],
        maxrss_mb=peak_rss_mb(),
    )
    for part in PARTS:
        out[f"{part}_s"] = (ra.timing.get(part, 0.0) + rb.timing.get(part, 0.0)) / pairs
    print(json.dumps(out))


def measure(p: dict, pairs: int, workdir: Path, log) -> dict:
    """Generate the point's walk (only the frames it tracks: ``pairs`` + 1) and track it in a
    fresh process."""
    from meshtrack.synthetic import synthesize

    made = {**p, "frames": min(p["frames"], pairs + 1)}
    root = workdir / point_name(made)
    if not (root / "sequence.yaml").is_file():
        t0 = time.perf_counter()
        synthesize(root, synth_params(made["frames"], p["size"], p["cameras"], p["triangles"]), threads=2, report=False)
        log(f"{point_name(made)}: generated in {time.perf_counter() - t0:.0f} s")
    out = workdir / f"run_{point_name(made)}"
    out.mkdir(exist_ok=True)
    env = child_env()
    proc = subprocess.run(
        [sys.executable, __file__, "--child", str(root), "--out", str(out), "--track-frames", str(pairs + 1)],
        capture_output=True,
        text=True,
        env=env,
    )
    if proc.returncode != 0:
        raise SystemExit(f"{point_name(p)}: the tracking process failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def exponent(xs, ys) -> float:
    """Least-squares slope of log(y) against log(x) (NaN with fewer than 2 usable points)."""
    import numpy as np

    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    ok = (xs > 0) & (ys > 0) & np.isfinite(ys)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(xs[ok]), np.log(ys[ok]), 1)[0])


def axis_rows(rows: list[dict], axis: str, base: dict) -> list[dict]:
    """The rows of one axis (the base point included), sorted by the axis value."""
    on = [r for r in rows if r["axis"] == axis or (r["axis"] == "base" and axis != "frames")]
    return sorted(on, key=lambda r: r[axis])


def write_outputs(rows: list[dict], axes: dict, base: dict, out: Path, quick: bool) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from meshtrack.data.atomic import atomic_path

    out.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0])
    with atomic_path(out / "scaling.csv") as tmp:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys, lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
    fits = {}
    for axis in axes:
        ar = axis_rows(rows, axis, base)
        xs = [r[axis] for r in ar]
        fits[axis] = {
            "time": exponent(xs, [r["st_ab_s"] for r in ar]),
            "memory": exponent(xs, [r["growth_mb"] for r in ar]),
            **{p: exponent(xs, [r[f"{p}_s"] for r in ar]) for p in ("render", "texture", "flow", "sceneflow")},
        }
    lines = [
        f"# ST-AB (DIS) scaling{' (--quick)' if quick else ''}",
        "",
        f"Base point: {base['cameras']} cameras, {base['size']}x{base['size']} px, {base['triangles']} "
        f"triangles, {base['frames']} frames; one axis varied at a time. Seconds per frame pair; "
        "RSS peak of the tracking process and its growth over the RSS before tracking (imports, dataset "
        "opened).",
        "",
    ]
    fr = [r for r in rows if r["axis"] == "frames"]
    if fr and any(fr[0][k] != base[k] for k in ("cameras", "size", "triangles")):
        lines += [
            f"The frames axis runs at {fr[0]['cameras']} cameras, {fr[0]['size']}x{fr[0]['size']} px and "
            f"{fr[0]['triangles']} triangles (--frames-at), every pair of each of its sequences.",
            "",
        ]
    lines += [
        "| axis | cameras | size | triangles (actual) | frames | pairs | Step A s | Step B s | ST-AB s "
        "| render | texture | flow | sceneflow | filter | deform | io | peak MB | growth MB |",
        "|---|" + "---:|" * 17,
    ]
    for r in rows:
        parts = " | ".join(f"{r[f'{p}_s']:.3f}" for p in PARTS)
        lines.append(
            f"| {r['axis']} | {r['cameras']} | {r['size']} | {r['triangles']} ({r['triangles_actual']}) "
            f"| {r['frames']} | {r['frames_tracked'] - 1} | {r['step_a_s']:.2f} | {r['step_b_s']:.2f} "
            f"| {r['st_ab_s']:.2f} | {parts} | {r['maxrss_mb']:.0f} | {r['growth_mb']:.0f} |"
        )
    lines += [
        "",
        "Fitted exponents d log(y) / d log(x) per axis (1 = linear):",
        "",
        "| axis | values | ST-AB s/pair | memory growth | render | texture | flow | sceneflow |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for axis, f in fits.items():
        lines.append(
            f"| {axis} | {', '.join(str(v) for v in axes[axis])} | {f['time']:.2f} | {f['memory']:.2f} "
            f"| {f['render']:.2f} | {f['texture']:.2f} | {f['flow']:.2f} | {f['sceneflow']:.2f} |"
        )
    lines += [
        "",
        "size is the image side: the pixels grow as its square, so a size exponent of 2 is linear in "
        f"the pixel count (here {fits['size']['time'] / 2:.2f} per pixel for the time, "
        f"{fits['size']['memory'] / 2:.2f} for the memory).",
        "",
    ]
    with atomic_path(out / "scaling.md") as tmp:
        Path(tmp).write_text("\n".join(lines))

    fig, axs = plt.subplots(1, 2, figsize=(11, 4.6))
    for ax, key, label in (
        (axs[0], "st_ab_s", "ST-AB seconds per frame pair"),
        (axs[1], "growth_mb", "peak RSS growth over the baseline (MB)"),
    ):
        lo, hi = math.inf, 0.0
        for axis, marker in zip(axes, "osD^"):
            ar = axis_rows(rows, axis, base)
            b = next(r for r in ar if r[axis] == base[axis])
            x = [r[axis] / base[axis] for r in ar]
            y = [r[key] / b[key] if b[key] > 0 else math.nan for r in ar]
            lo, hi = min(lo, *x), max(hi, *x)
            e = fits[axis]["time" if key == "st_ab_s" else "memory"]
            ax.loglog(x, y, marker=marker, label=f"{axis}: exponent {e:.2f}")
        ax.loglog([lo, hi], [lo, hi], ":", color="grey", label="slope 1 (linear)")
        for axis_ in (ax.xaxis, ax.yaxis):  # plain numbers: the log axes' default labels overlap
            axis_.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            axis_.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xticks([0.3, 0.5, 1.0, 2.0, 3.0])
        ax.set_yticks([0.3, 0.5, 1.0, 2.0, 3.0])
        ax.set_xlabel("axis value / base value")
        ax.set_ylabel(f"{label} / base point's")
        ax.set_title(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(
        f"ST-AB (DIS) around {base['cameras']} cameras, {base['size']} px, {base['triangles']} "
        f"triangles, {base['frames']} frames{' (--quick)' if quick else ''}",
        fontsize=10,
    )
    fig.tight_layout()
    with atomic_path(out / "scaling.png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return fits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the smaller values, 3 frame pairs per point")
    ap.add_argument("--pairs", type=int, help="frame pairs per point off the frames axis (default 10, quick 3)")
    ap.add_argument("--out", type=Path, default=Path("/tmp/bench_scaling"), help="where the CSV, table and plot go")
    ap.add_argument("--workdir", type=Path, help="keep the datasets here (default: a temp folder, removed)")
    ap.add_argument(
        "--frames-at",
        type=int,
        nargs=3,
        metavar=("CAMERAS", "SIZE", "TRIANGLES"),
        help="run the frames axis (every pair of 30, 100, 300 frames) at this smaller scale: the time per "
        "pair and the memory should not depend on the frames, which this shows in a fraction of the time",
    )
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--track-frames", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        args.out = str(args.out)
        child(args)
        return
    axes, base = (QUICK_AXES, QUICK_BASE) if args.quick else (AXES, BASE)
    pairs = args.pairs or (3 if args.quick else 10)
    tmp = None
    if args.workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_scaling_")
        args.workdir = Path(tmp.name)
    args.workdir.mkdir(parents=True, exist_ok=True)

    def log(msg):
        print(msg, flush=True)

    rows = []
    try:
        frames_at = dict(zip(("cameras", "size", "triangles"), args.frames_at)) if args.frames_at else None
        for axis, p in points(axes, base, frames_at):
            n = p["frames"] - 1 if axis == "frames" else min(pairs, p["frames"] - 1)
            t0 = time.perf_counter()
            r = {"axis": axis, **p, **measure(p, n, args.workdir, log)}
            r["growth_mb"] = r["maxrss_mb"] - r["baseline_mb"]
            rows.append(r)
            log(
                f"{axis:9s} {point_name(p)}: ST-AB {r['st_ab_s']:.2f} s/pair over {n} pairs (Step A "
                f"{r['step_a_s']:.2f}, Step B {r['step_b_s']:.2f}), peak RSS {r['maxrss_mb']:.0f} MB "
                f"(+{r['growth_mb']:.0f}), {time.perf_counter() - t0:.0f} s"
            )
    finally:
        if tmp is not None:
            tmp.cleanup()
    fits = write_outputs(rows, axes, base, args.out, args.quick)
    print((args.out / "scaling.md").read_text())
    for axis, f in fits.items():
        if f["time"] > 1.15:
            print(f"note: ST-AB time grows faster than linearly along {axis} (exponent {f['time']:.2f})")
    print(f"written: {args.out / 'scaling.csv'}, {args.out / 'scaling.md'}, {args.out / 'scaling.png'}")


if __name__ == "__main__":
    main()
