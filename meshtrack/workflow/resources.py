"""Rule resources sized from measurements.

Snakemake writes one benchmark file per job (the rules' ``benchmark:``); run with
``--benchmark-extended`` it also records the rule, its wildcards, threads and
the resources the job asked for. From a run at the paper's scale these give
the ``resources:`` section of a config (config/schema.yaml): per rule the
largest peak memory and run time of its jobs, with headroom.

    records = read_benchmarks(Path("benchmarks").rglob("*.tsv"))
    print(resources_yaml(suggest_resources(records)))

(bench/size_resources.py is the command line.) Free of Snakemake.
"""

from __future__ import annotations

import ast
import csv
import math
from collections.abc import Iterable
from pathlib import Path

import yaml

from meshtrack.errors import MeshtrackError

NUMERIC = (
    "s",
    "max_rss",
    "max_vms",
    "max_uss",
    "max_pss",
    "io_in",
    "io_out",
    "mean_load",
    "cpu_time",
    "threads",
    "cpu_usage",
)


def _literal(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def read_benchmarks(paths: Iterable[str | Path]) -> list[dict]:
    """One record per benchmark row: the numeric columns as float (None for NA) and, from
    the extended format, ``rule_name``, ``wildcards`` and the requested ``resources`` (dict)."""
    records = []
    for path in sorted(Path(p) for p in paths):
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
        if not rows:
            continue
        if "rule_name" not in rows[0]:
            raise MeshtrackError(
                f"{path}: not an extended benchmark (no rule_name column); run snakemake with --benchmark-extended"
            )
        for row in rows:
            rec = {"path": str(path), "rule": row["rule_name"]}
            for key in NUMERIC:
                value = row.get(key)
                rec[key] = None if value in (None, "", "NA") else float(value)
            for key in ("wildcards", "resources", "params"):
                rec[key] = _literal(row.get(key, "") or "{}")
            records.append(rec)
    return records


def suggest_resources(
    records: list[dict],
    mem_headroom: float = 1.5,
    time_headroom: float = 2.0,
    mem_step_mb: int = 256,
    min_mem_mb: int = 256,
) -> dict[str, dict]:
    """Per rule: threads as measured, mem_mb = peak RSS x ``mem_headroom`` rounded up to
    ``mem_step_mb``, runtime (minutes) = longest run x ``time_headroom`` rounded up.

    Also returns what was measured and requested (``measured``), for a report."""
    by_rule: dict[str, list[dict]] = {}
    for rec in records:
        by_rule.setdefault(rec["rule"], []).append(rec)
    out = {}
    for rule, recs in sorted(by_rule.items()):
        rss = [r["max_rss"] for r in recs if r["max_rss"] is not None]
        secs = [r["s"] for r in recs if r["s"] is not None]
        threads = [int(r["threads"]) for r in recs if r["threads"] is not None]
        requested = [r["resources"] for r in recs if isinstance(r["resources"], dict)]
        peak_mb = max(rss, default=0.0)
        longest_s = max(secs, default=0.0)
        mem_mb = max(min_mem_mb, int(math.ceil(peak_mb * mem_headroom / mem_step_mb)) * mem_step_mb)
        runtime = max(1, int(math.ceil(longest_s * time_headroom / 60.0)))
        out[rule] = {
            "threads": max(threads, default=1),
            "mem_mb": mem_mb,
            "runtime": runtime,
            "measured": {
                "jobs": len(recs),
                "peak_rss_mb": peak_mb,
                "longest_s": longest_s,
                "requested_mem_mb": max((q.get("mem_mb", 0) for q in requested), default=None),
                "requested_runtime": max((q.get("runtime", 0) for q in requested), default=None),
            },
        }
    return out


def under_provisioned(suggested: dict[str, dict]) -> list[str]:
    """Rules whose jobs used more memory or time than they asked for."""
    bad = []
    for rule, s in suggested.items():
        m = s["measured"]
        if m["requested_mem_mb"] is not None and m["peak_rss_mb"] > m["requested_mem_mb"]:
            bad.append(f"{rule}: peak {m['peak_rss_mb']:.0f} MB > requested mem_mb {m['requested_mem_mb']}")
        if m["requested_runtime"] is not None and m["longest_s"] > 60.0 * m["requested_runtime"]:
            bad.append(f"{rule}: ran {m['longest_s']:.0f} s > requested runtime {m['requested_runtime']} min")
    return bad


def resources_yaml(suggested: dict[str, dict]) -> str:
    """The ``resources:`` section of a config (config/schema.yaml) for these rules."""
    section = {rule: {k: s[k] for k in ("threads", "mem_mb", "runtime")} for rule, s in suggested.items()}
    return yaml.safe_dump({"resources": section}, sort_keys=True, default_flow_style=None)
