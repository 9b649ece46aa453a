"""Which part of the tracker fails: the suite's sequences tracked with the ground-truth flow.

For each sequence, Step A and Step B are tracked in this process with the oracle
flow (meshtrack.tracking.loop.OracleFlow: every camera's flow from the exact motion of
the ground truth), everything else as configured, and printed beside what the
suite's own run with the configured flow method measured. Where the oracle holds
and the real flow does not, the flow is what fails; where even the oracle loses
the subject, the tracker's filtering or deformation does. Step B uses the
markers the suite's run selected (results/<seq>/<method>/markers/markers.json).

Needs a finished suite run in the work directory (make suite, or
bench/bench_suite.py), whose silhouettes, refined scans and markers it reuses.

    .venv/bin/python bench/bench_oracle.py --frames 20 --sequences walk_brisk jump
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from common import REPO, merged_config  # bench/ is the script's folder


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configfile", nargs="+", default=[str(REPO / "config/suite.yaml")])
    ap.add_argument("--workdir", type=Path, default=REPO)
    ap.add_argument("--sequences", nargs="+", default=None)
    ap.add_argument("--frames", type=int, default=None, help="track only the first N frames")
    ap.add_argument("--method", default=None, help="the suite run's flow method (default: report.methods[0])")
    args = ap.parse_args(argv)

    from meshtrack.data.dataset import Dataset
    from meshtrack.workflow.config import WorkflowConfig
    from meshtrack.workflow.stages import run_track

    cfg = merged_config([str(Path(c).resolve()) for c in args.configfile])
    wf = WorkflowConfig(cfg, REPO / "config/schema.yaml")
    method = args.method or cfg["report"]["methods"][0]
    W = args.workdir.resolve()
    print(
        f"| sequence | variant | frames | oracle mean mm | oracle last mm | oracle max vertex mm | oracle E_ov max % "
        f"| {method} mean mm (same frames) | {method} max vertex mm |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for seq in args.sequences or list(cfg["sequences"]):
        p = {st: wf.stage_params(seq, st) for st in ("flow", "track", "step_b", "refine")}
        data = W / wf.dataset_dir(seq) if wf.is_synthetic(seq) else Path(wf.dataset_dir(seq))
        res = W / "results" / seq
        scan = res / "align" / ("scan_refined.ply" if p["refine"]["enabled"] else "scan_aligned.ply")
        ds = Dataset(data, check_frames=False)
        if not ds.has_ground_truth:
            print(f"| {seq} | - | - | no ground truth: no oracle |", flush=True)
            continue
        n = ds.num_frames if args.frames is None else min(args.frames, ds.num_frames)
        gt = np.asarray(ds.gt_vertices)[:n]
        for variant in ("step_a", "step_b"):
            kw = {}
            if variant == "step_b":
                kw = {"markers_json": res / method / "markers" / "markers.json", "step_b": p["step_b"]}
            t0 = time.perf_counter()
            r = run_track(
                data,
                scan,
                res / "silhouettes",
                method,
                p["flow"][method],
                variant,
                p["track"],
                oracle=True,
                frames=n,
                **kw,
            )
            e = np.linalg.norm(r.vertices - gt, axis=2) * 1000
            mine = res / method / variant / "motion.npz"
            real = "- | -"
            if mine.exists():
                with np.load(mine) as z:
                    er = np.linalg.norm(z["vertices"][:n] - gt, axis=2) * 1000
                real = f"{er.mean():.1f} | {er.max():.0f}"
            print(
                f"| {seq} | {variant} | {n} | {e.mean():.1f} | {e[-1].mean():.1f} | {e.max():.0f} | "
                f"{100 * r.overlap_error.max():.1f} | {real} |",
                flush=True,
            )
            print(
                json.dumps({"sequence": seq, "variant": variant, "seconds": round(time.perf_counter() - t0, 1)}),
                file=sys.stderr,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
