"""Issue 15 point 4: seconds of ST-AB per frame pair over the flow floor, measured in one run.

The flow floor is what a tracker that looks at every image once must spend: one DIS flow
(the tracker's DIS settings, config flow.dis, through meshtrack.imaging.flow.compute_flow)
of every camera's full frame pair I_0 -> I_1 at full resolution, best of ``--repeat``. ST-AB
is Step A, the marker selection and Step B (the stage code, meshtrack.workflow.stages) over
a synthetic walk; its seconds per pair are those of the ``--pairs`` pairs after the first
(Step A's and Step B's pair clocks, plus the marker selection shared out over every pair).
Both are measured in this one process, so a busy machine moves them together and the
ratio holds. With ``--roi both`` (the default) ST-AB runs with track.roi off, then on, and
the floor is timed before and after; with ``--set KEY=VALUE ...`` (keys of the config's track
section, dotted: ``texture.bake_px=1``) it runs with the defaults, then with those values; the per-part clocks (Step A + Step B, per pair,
every pair) are printed for each. Last, one flow pass of the tracker (every camera's textured
rendering, masks and flow) is timed with track.roi off and on alternately, which isolates
the ROI's saving from the load of the machine.

    nice .venv/bin/python bench/bench_pair_ratio.py --workdir /tmp/paper_pair
    nice .venv/bin/python bench/bench_pair_ratio.py --size 480 --cameras 4 --faces 8000
    nice .venv/bin/python bench/bench_pair_ratio.py --workdir /tmp/paper_pair --set texture.bake_px=1
"""

from __future__ import annotations

import argparse
import copy
import json
import tempfile
import time
from pathlib import Path

import yaml
from common import REPO, merged_config, synthetic_inputs, synthetic_walk  # bench/: the script's folder


def flow_floor(ds, params: dict, repeat: int) -> tuple[float, float]:
    """(seconds of compute_flow, seconds of cv2 DIS alone) of every camera's full pair 0 -> 1, best of ``repeat``."""
    import cv2

    from meshtrack.imaging.flow import _dis, compute_flow, method_params

    pairs = [(ds.frame(c, 0), ds.frame(c, 1)) for c in ds.camera_names]
    p = method_params("dis", params)
    grey = [(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), cv2.cvtColor(b, cv2.COLOR_RGB2GRAY)) for a, b in pairs]
    full, raw = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for a, b in pairs:
            compute_flow("dis", a, b, params)
        full.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for a, b in grey:
            _dis(a, b, p)
        raw.append(time.perf_counter() - t0)
    return min(full), min(raw)


def flows_pass(root: Path, cfg: dict, repeat: int) -> dict:
    """Seconds of one flow pass of the tracker (Tracker._flows: texture, masks and DIS of every
    camera, the model at its true pose of frame 0 against frame 1), track.roi off and on
    alternately, best of ``repeat`` each (texture and flow clocks of that best); and the ROI's
    share of each camera's image."""
    import numpy as np

    from meshtrack.data.dataset import Dataset
    from meshtrack.tracking.loop import DatasetFrames, FlowProvider, IterationState, Tracker, TrackParams
    from meshtrack.tracking.projective_texture import ProjectiveTexture

    ds = Dataset(root, check_frames=False)
    cams = [ds.cameras[c] for c in ds.camera_names]
    X = np.asarray(ds.gt_vertices[0], dtype=np.float64)
    frames = DatasetFrames(ds, silhouette=ds.gt_silhouette)
    flow = FlowProvider("dis", cfg["flow"]["dis"])
    trackers = {
        roi: Tracker(cams, ds.scan[1], frames, flow, TrackParams.from_config({**cfg["track"], "roi": roi}), X)
        for roi in (False, True)
    }
    tr = trackers[True]
    images_t, images_n, sil_n, plates, _, _, _ = tr._pair_frames(0, time.perf_counter())
    renders = tr.render(X)
    tex = ProjectiveTexture(X, tr.faces, cams, images_t, renders=renders)
    state = IterationState(t=0, iteration=1, vertices=X, renders=renders)
    best: dict = {False: [], True: []}
    for _ in range(repeat):
        for roi, T in trackers.items():
            T.timing = dict.fromkeys(T.timing, 0.0)
            t0 = time.perf_counter()
            T._flows(tex, renders, images_n, sil_n, plates, 0, state)
            best[roi].append((time.perf_counter() - t0, T.timing["texture"], T.timing["flow"]))
    share = []
    for r, s, c in zip(renders, sil_n, cams):
        y0, y1, x0, x1 = tr._roi(r, s)
        share.append((y1 - y0) * (x1 - x0) / (c.width * c.height))
    return {"off": min(best[False]), "on": min(best[True]), "roi_share": share}


def st_ab(root: Path, work: Path, cfg: dict, label: str, track: dict) -> dict:
    """Step A, markers, Step B of the whole dataset with the track section ``track``."""
    import numpy as np

    from meshtrack.data.dataset import Dataset
    from meshtrack.data.motion import write_motion
    from meshtrack.workflow.stages import run_markers, run_track

    aligned, sil = synthetic_inputs(root, work)
    ra = run_track(root, aligned, sil, "dis", cfg["flow"]["dis"], "step_a", track)
    ds = Dataset(root, check_frames=False)
    write_motion(work / "step_a.npz", ra.motion(ds.scan[1]))
    t0 = time.perf_counter()
    mk = run_markers(root, aligned, work / "step_a.npz", sil, cfg["markers"])
    markers_s = time.perf_counter() - t0
    (work / "markers.json").write_text(json.dumps(mk["json"]))
    rb = run_track(
        root,
        aligned,
        sil,
        "dis",
        cfg["flow"]["dis"],
        "step_b",
        track,
        markers_json=work / "markers.json",
        step_b=cfg["step_b"],
    )
    n_pairs = len(ra.vertices) - 1
    gt = np.asarray(ds.gt_vertices[: len(rb.vertices)], dtype=np.float64)
    parts = {k: (ra.timing.get(k, 0.0) + rb.timing.get(k, 0.0)) / n_pairs for k in ra.timing}
    return {
        "label": label,
        "step_a_s": float(ra.seconds[2:].mean()),
        "step_b_s": float(rb.seconds[2:].mean()),
        "markers_s": markers_s / n_pairs,
        "st_ab_s": float(ra.seconds[2:].mean() + rb.seconds[2:].mean() + markers_s / n_pairs),
        "iterations_a": float(ra.iterations[2:].mean()),
        "iterations_b": float(rb.iterations[2:].mean()),
        "step_b_error_mm": float(np.linalg.norm(rb.vertices - gt, axis=2)[1:].mean() * 1000),
        "step_b_vertices": rb.vertices,
        "parts_per_pair_s": parts,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=1004)
    ap.add_argument("--cameras", type=int, default=8)
    ap.add_argument("--faces", type=int, default=26000)
    ap.add_argument("--pairs", type=int, default=3, help="timed pairs after the first")
    ap.add_argument("--repeat", type=int, default=3, help="repeats of the flow floor (the best is kept)")
    ap.add_argument("--roi", choices=("both", "on", "off"), default="both")
    ap.add_argument(
        "--set",
        nargs="+",
        metavar="KEY=VALUE",
        help="compare the defaults with these track values (dotted keys, YAML values) instead of the ROI",
    )
    ap.add_argument("--workdir", type=Path, help="keep the dataset here (default: a temp folder)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()
    import numpy as np

    from meshtrack.data.dataset import Dataset

    tmp = None
    if args.workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="pair_ratio_")
        args.workdir = Path(tmp.name)
    frames = args.pairs + 2
    root = synthetic_walk(args.workdir, frames, args.size, args.cameras, args.faces)
    cfg = merged_config([str(REPO / "config/config.yaml")])
    ds = Dataset(root, check_frames=False)
    if args.set:
        changed = copy.deepcopy(cfg["track"])
        for item in args.set:
            key, _, value = item.partition("=")
            *path, last = key.split(".")
            node = changed
            for k in path:
                node = node[k]
            if last not in node:
                raise SystemExit(f"--set {item}: track.{key} is not a key of the config")
            node[last] = yaml.safe_load(value)
        settings = [("defaults", cfg["track"]), (" ".join(args.set), changed)]
    else:
        roi = {"both": (False, True), "on": (True,), "off": (False,)}[args.roi]
        settings = [(f"roi {'on' if r else 'off'}", {**cfg["track"], "roi": r}) for r in roi]
    floors = [flow_floor(ds, cfg["flow"]["dis"], args.repeat)]
    runs = []
    for i, (label, track) in enumerate(settings):
        work = args.workdir / f"work_{i}"
        work.mkdir(parents=True, exist_ok=True)
        runs.append(st_ab(root, work, cfg, label, track))
    floors.append(flow_floor(ds, cfg["flow"]["dis"], args.repeat))
    floor = min(f[0] for f in floors)
    floor_cv = min(f[1] for f in floors)
    print(
        f"{args.cameras} cameras of {args.size}x{args.size}, {len(ds.scan[1])} triangles, {args.pairs} timed pairs; "
        f"flow floor (DIS of every camera's full pair, best of {args.repeat}, before / after): "
        + " / ".join(f"{f[0]:.3f}" for f in floors)
        + f" s (cv2 DIS alone {floor_cv:.3f} s)"
    )
    out = {"floor_s": floor, "floor_cv2_s": floor_cv, "floors_s": [f[0] for f in floors], "runs": []}
    for r in runs:
        ratio = r["st_ab_s"] / floor
        print(
            f"{r['label']}: ST-AB {r['st_ab_s']:.2f} s per pair (Step A {r['step_a_s']:.2f}, "
            f"markers {r['markers_s']:.2f}, Step B {r['step_b_s']:.2f}; {r['iterations_a']:.1f} / "
            f"{r['iterations_b']:.1f} iterations), ratio {ratio:.2f} "
            f"({(r['st_ab_s'] - r['markers_s']) / floor:.2f} without the markers); "
            f"Step B error {r['step_b_error_mm']:.2f} mm"
        )
        print("   parts per pair (s): " + ", ".join(f"{k} {v:.3f}" for k, v in r["parts_per_pair_s"].items()))
        out["runs"].append({k: v for k, v in r.items() if k != "step_b_vertices"} | {"ratio": ratio})
    if len(runs) == 2:
        d = np.linalg.norm(runs[0]["step_b_vertices"] - runs[1]["step_b_vertices"], axis=2) * 1000
        print(
            f"Step B vertices, {runs[1]['label']} vs {runs[0]['label']}: mean {d.mean():.4f} mm, max {d.max():.4f} mm"
        )
        out["second_vs_first_mm"] = {"mean": float(d.mean()), "max": float(d.max())}
    if not args.set:  # the ROI's own saving, isolated from the load
        fp = flows_pass(root, cfg, args.repeat)
        for key in ("off", "on"):
            s, tx, fl = fp[key]
            print(
                f"one flow pass of the tracker, roi {key:3s}: {s:.3f} s (texture {tx:.3f}, flow {fl:.3f}; "
                f"best of {args.repeat})"
            )
        print("ROI share of each camera's image: " + " ".join(f"{a:.2f}" for a in fp["roi_share"]))
        out["flow_pass_s"] = {"off": fp["off"][0], "on": fp["on"][0]}
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
