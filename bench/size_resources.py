"""Size every rule's threads, mem_mb and runtime from a measured run.

    snakemake --cores 8 --configfile config/paper.yaml --benchmark-extended   # the paper's scale
    .venv/bin/python bench/size_resources.py benchmarks/ [--mem-headroom 1.5] [--time-headroom 2]

Reads the benchmark files of every job (Snakemake's ``benchmark:``, extended
format: rule, threads, requested resources), prints per rule the number of jobs,
the peak memory and longest run time measured against what the jobs asked for,
flags rules that used more than they asked for, and prints a ``resources:``
section to paste into a config (or to take as the new defaults of the rules'
``res(...)`` calls).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from meshtrack.errors import MeshtrackError
from meshtrack.workflow.resources import read_benchmarks, resources_yaml, suggest_resources, under_provisioned


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", type=Path, help="benchmark files or directories of them")
    ap.add_argument("--mem-headroom", type=float, default=1.5)
    ap.add_argument("--time-headroom", type=float, default=2.0)
    args = ap.parse_args(argv)
    files = [f for p in args.paths for f in (sorted(p.rglob("*.tsv")) if p.is_dir() else [p])]
    if not files:
        print("no benchmark files found", file=sys.stderr)
        return 1
    try:
        records = read_benchmarks(files)
    except MeshtrackError as exc:
        print(f"size_resources: {exc}", file=sys.stderr)
        return 1
    sugg = suggest_resources(records, args.mem_headroom, args.time_headroom)
    print(
        f"{'rule':<16} {'jobs':>5} {'peak MB':>9} {'asked MB':>9} {'longest s':>10} {'asked min':>9}"
        f"  -> threads mem_mb runtime"
    )
    for rule, s in sugg.items():
        m = s["measured"]
        print(
            f"{rule:<16} {m['jobs']:>5} {m['peak_rss_mb']:>9.0f} {m['requested_mem_mb'] or '-':>9} "
            f"{m['longest_s']:>10.1f} {m['requested_runtime'] or '-':>9}  -> "
            f"{s['threads']:>7} {s['mem_mb']:>6} {s['runtime']:>7}"
        )
    for line in under_provisioned(sugg):
        print("UNDER-PROVISIONED", line)
    print()
    print(resources_yaml(sugg), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
