"""Accuracy and speed of every optical-flow method at the paper's resolution.

    .venv/bin/python bench/bench_flow.py [--size 1004] [--methods brox,dis] [--threads 2]

A textured RGB pair with a known smooth non-rigid flow (up to --max-disp px,
sensor noise --noise, images rounded to uint8 like dataset frames) from
meshtrack.imaging.flow.synthetic_pair, in two cases: "textured" (band-limited texture
everywhere) and "flat patches" (plus large uniformly coloured ellipses, the
paper's hard case of untextured clothing), and "textured, masked": flow
requested only inside a person-sized ellipse (a quarter of the image), scored
there. Prints a markdown table: EPE and share of pixels with error > 3 px over
the image (less a 16 px border) or the mask, EPE inside the flat patches, and
seconds of one compute_flow call with --threads OpenCV threads, also per
megapixel of the whole image. Timings on a shared machine are noisy.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from meshtrack.imaging.flow import METHODS, compute_flow, flow_error_stats, summarize_errors, synthetic_pair


def flat_region(clean: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels of the noise-free image whose 7x7 neighbourhood is uniform."""
    g = cv2.cvtColor(clean, cv2.COLOR_RGB2GRAY)
    mean = cv2.blur(g, (7, 7))
    var = cv2.blur(g * g, (7, 7)) - mean * mean
    return var < 0.25


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=1004, help="image side (px); the paper's cameras are 1004x1004")
    ap.add_argument("--methods", default=",".join(METHODS), help="comma-separated methods")
    ap.add_argument("--max-disp", type=float, default=12.0, help="largest displacement (px)")
    ap.add_argument("--noise", type=float, default=2.0, help="Gaussian sensor noise (intensity sigma)")
    ap.add_argument("--flat-patches", type=int, default=15, help="uniform ellipses in the hard case")
    ap.add_argument("--threads", type=int, default=2, help="cv2.setNumThreads")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    cv2.setNumThreads(a.threads)
    methods = [m for m in a.methods.split(",") if m]
    n = a.size
    border = np.zeros((n, n), bool)
    border[16:-16, 16:-16] = True
    mp = n * n / 1e6
    rows = []
    # a person-sized silhouette: an upright ellipse over about a quarter of the image
    person = np.zeros((n, n), np.uint8)
    cv2.ellipse(person, (n // 2, n // 2), (n // 6, int(n * 0.45)), 0, 0, 360, 1, -1)
    person = person > 0
    for case, patches, mask in (
        ("textured", 0, None),
        ("flat patches", a.flat_patches, None),
        ("textured, masked", 0, person),
    ):
        clean, _, _ = synthetic_pair(n, n, a.max_disp, seed=a.seed, flat_patches=patches)
        i0, i1, gt = synthetic_pair(n, n, a.max_disp, seed=a.seed, flat_patches=patches, noise=a.noise)
        i0, i1 = np.rint(i0).astype(np.uint8), np.rint(i1).astype(np.uint8)
        flat = flat_region(clean) & border if patches else None
        for m in methods:
            t0 = time.perf_counter()
            flow = compute_flow(m, i0, i1, mask=mask)
            dt = time.perf_counter() - t0
            s = summarize_errors([flow_error_stats(flow, gt, border if mask is None else mask)])
            sf = summarize_errors([flow_error_stats(flow, gt, flat)]) if flat is not None else None
            rows.append((case, m, s["epe"], sf["epe"] if sf else float("nan"), 100 * s["outliers"], dt, dt / mp))
            print(f"  {case:12s} {m:10s} EPE {s['epe']:.3f} px  {dt:.2f} s", flush=True)
    print(
        f"\n{n}x{n}, person mask {100 * person.mean():.0f}% of the image, flow up to {a.max_disp:g} px, noise sigma {a.noise:g}, {a.threads} OpenCV threads "
        f"(flat patches: {a.flat_patches} uniform ellipses covering "
        f"{100 * flat_region(synthetic_pair(n, n, a.max_disp, seed=a.seed, flat_patches=a.flat_patches)[0]).mean():.0f}% "
        f"of the image)\n"
    )
    print("| case | method | EPE px | EPE in flat patches px | > 3 px % | s | s / MP |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for case, m, epe, epef, out, dt, spm in rows:
        print(
            f"| {case} | {m} | {epe:.3f} | {'' if np.isnan(epef) else f'{epef:.3f}'} | {out:.2f} | {dt:.2f} | {spm:.2f} |"
        )


if __name__ == "__main__":
    main()
