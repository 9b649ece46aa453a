"""cProfile of Step A or Step B (DIS) on the first frame pair(s) of a synthetic walk at the paper's scale.

Generates (or reuses, with ``--workdir``) a walk of ``--pairs`` + 1 frames (default 8
cameras of 1004x1004, 26K triangles, the paper's texture), tracks it with
meshtrack.workflow.stages.run_track under cProfile (the ground-truth silhouettes and frame-0
scan stand in for the earlier stages; no cached flows; ``--variant step_b`` tracks Step A
and selects the markers first, outside the profile) and prints the tracker's
clocks per part and per frame pair, then the functions of meshtrack's texture and
render modules (and the calls they spend their time in) by cumulative time.

    nice -n 10 .venv/bin/python bench/profile_pair.py --workdir /tmp/paper_pair
    nice -n 10 .venv/bin/python bench/profile_pair.py --size 480 --cameras 4 --faces 8000
    nice -n 10 .venv/bin/python bench/profile_pair.py --workdir /tmp/paper_pair --variant step_b
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from pathlib import Path

from common import REPO, merged_config, synthetic_inputs, synthetic_walk  # bench/: the script's folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=1004)
    ap.add_argument("--cameras", type=int, default=8)
    ap.add_argument("--faces", type=int, default=26000)
    ap.add_argument("--pairs", type=int, default=1)
    ap.add_argument("--variant", choices=("step_a", "step_b"), default="step_a")
    ap.add_argument("--workdir", type=Path, help="keep the dataset here (default: a temp folder)")
    ap.add_argument("--top", type=int, default=25, help="how many functions to list")
    ap.add_argument("--save", type=Path, help="also write the pstats file here")
    args = ap.parse_args()
    from meshtrack.workflow.stages import run_track

    tmp = None
    if args.workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="profile_pair_")
        args.workdir = Path(tmp.name)
    root = synthetic_walk(args.workdir, args.pairs + 1, args.size, args.cameras, args.faces)
    cfg = merged_config([str(REPO / "config/config.yaml")])
    aligned, sil = synthetic_inputs(root, args.workdir)
    kw = {}
    if args.variant == "step_b":
        import json

        from meshtrack.data.dataset import Dataset
        from meshtrack.data.motion import write_motion
        from meshtrack.workflow.stages import run_markers

        ra = run_track(root, aligned, sil, "dis", cfg["flow"]["dis"], "step_a", cfg["track"])
        write_motion(args.workdir / "step_a.npz", ra.motion(Dataset(root, check_frames=False).scan[1]))
        mk = run_markers(root, aligned, args.workdir / "step_a.npz", sil, cfg["markers"])
        (args.workdir / "markers.json").write_text(json.dumps(mk["json"]))
        kw = {"markers_json": args.workdir / "markers.json", "step_b": cfg["step_b"]}
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    res = run_track(root, aligned, sil, "dis", cfg["flow"]["dis"], args.variant, cfg["track"], **kw)
    prof.disable()
    wall = time.perf_counter() - t0
    pairs = len(res.vertices) - 1
    print(
        f"{args.cameras} cameras of {args.size}x{args.size}, {args.faces} triangles: {pairs} pair(s), "
        f"{wall:.2f} s wall under cProfile, {float(res.iterations[1:].mean()):.1f} iterations per pair"
    )
    print("tracker clocks per pair (s): " + ", ".join(f"{k} {v / pairs:.3f}" for k, v in res.timing.items()))
    if args.save:
        prof.dump_stats(str(args.save))
    for pattern in ("texture.py|render.py", ""):
        s = io.StringIO()
        st = pstats.Stats(prof, stream=s).sort_stats("cumulative")
        st.print_stats(pattern, args.top) if pattern else st.print_stats(args.top)
        text = s.getvalue()
        print(text[text.index("   ncalls") :] if "   ncalls" in text else text)
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
