"""The benchmark suite: the pipeline on every sequence of a suite config, one table.

Runs snakemake (this repository's Snakefile) on every sequence of the config
(config/suite.yaml by default: varied bodies, template meshes, motions,
appearance and camera rigs) up to the evaluation of each tracking variant, with
``--keep-going`` so that one failed sequence does not stop the others, then
writes ``<workdir>/results/suite.md``, ``suite.csv`` and ``suite.png``
(meshtrack.evaluation.suite_table: one row per sequence and variant, the median and the worst
row per variant, the per-frame mean error of every sequence). A sequence that
failed is a row that says so, with the first error line of its logs.

    .venv/bin/python bench/bench_suite.py                       # config/suite.yaml, here
    .venv/bin/python bench/bench_suite.py --workdir /tmp/suite --sequences walk_fast run
    .venv/bin/python bench/bench_suite.py --no-run              # only the table, from what is there
    make suite

Every parameter of the tracker comes from the config's top-level sections, the
same for every sequence (the suite's entries vary only what is synthesized).
The machine may be shared: seconds per frame pair are indicative.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from common import REPO, cpu_name, merged_config, snakemake_cmd  # bench/ is the script's folder

sys.path.insert(0, str(REPO))

from meshtrack.evaluation.suite_table import VARIANT_LABEL, collect, summarize, write_suite


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configfile", nargs="+", default=[str(REPO / "config/suite.yaml")])
    ap.add_argument("--workdir", type=Path, default=REPO)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--method", default=None, help="flow method (default: the config's first report.methods)")
    ap.add_argument("--variants", nargs="+", default=["rawfl", "step_a", "step_b"])
    ap.add_argument("--sequences", nargs="+", default=None, help="a subset of the config's sequences")
    ap.add_argument("--no-run", action="store_true", help="only write the table from what the workdir holds")
    ap.add_argument("--out", default="results/suite", help="stem of the table files, relative to the workdir")
    args = ap.parse_args(argv)

    configs = [str(Path(c).resolve()) for c in args.configfile]
    cfg = merged_config(configs)
    seqs = list(cfg["sequences"])
    if args.sequences:
        unknown = [s for s in args.sequences if s not in seqs]
        if unknown:
            ap.error(f"not in the config: {', '.join(unknown)} (it has {', '.join(seqs)})")
        seqs = args.sequences
    method = args.method or cfg["report"]["methods"][0]
    targets = [f"results/{s}/{method}/{v}/metrics.json" for s in seqs for v in args.variants]
    W = args.workdir.resolve()
    wall = None
    if not args.no_run:
        cmd = snakemake_cmd(targets, W, args.cores, configs)
        print("running:", " ".join(cmd), flush=True)
        t0 = time.perf_counter()
        rc = subprocess.run(cmd, env={**os.environ, "PYTHONPATH": str(REPO)}).returncode
        wall = time.perf_counter() - t0
        print(f"snakemake exited {rc} after {wall / 60:.1f} min", flush=True)
    rows = collect(W / "results", W / "logs", seqs, method, args.variants)
    notes = [
        f"Config: {', '.join(Path(c).name for c in configs)}; flow method {method}; "
        f"{len(seqs)} sequences; the tracker's parameters are the config's, the same for every sequence.",
        f"Machine: {os.cpu_count()} cores, {cpu_name()}, Python {platform.python_version()}"
        + (f"; the run took {wall / 60:.1f} min" if wall is not None else "")
        + ".",
        "Errors are mean vertex errors against the ground truth (mm); slope is the least-squares slope "
        "of the per-frame mean error; max vertex is the largest single-vertex error of the sequence; "
        "MQLT tpl is the template's own (frame 0).",
    ]
    write_suite(rows, W / args.out, title="Tracking suite", notes=notes)
    print((W / args.out).with_suffix(".md").read_text())
    for v in args.variants:
        s = summarize(rows, v)
        med = s["median"]["mean_mm"]
        print(
            f"{VARIANT_LABEL.get(v, v)}: {s['ok']} ok, {s['failed']} failed, median mean error "
            f"{'-' if med is None else f'{med:.1f} mm'}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
