"""The paper-scale benchmark end to end: `make paper`.

Runs the workflow (this repository's Snakefile) with config/paper.yaml (the paper's scale:
eight 1004x1004 cameras, a 26K-triangle template, 100 frames, walk and skirt) up to Table 1
of every sequence: synthesis, check, silhouettes, hull, alignment, refinement, the flows,
RAWFL, ST-A and ST-AB with the reference method (DIS), the markers, ST-AB with every other
method of table1.methods (brox, on the frames flow.max_frames gives it), the evaluations and
Table 1 with Figs. 5 and 6. It measures the run's wall time and peak memory and writes
``results/paper.md``: every Table 1, the job seconds per stage, the wall time, the peak memory
and the machine.

    .venv/bin/python bench/bench_paper.py                     # config/paper.yaml, here (hours)
    .venv/bin/python bench/bench_paper.py --configfile config/tiny.yaml --frames 5 --max-frames brox=3 \\
        --table1-reference dis --table1-methods dis brox --workdir /tmp/paper_tiny   # minutes
    .venv/bin/python bench/bench_paper.py --no-run            # only results/paper.md, from what is there
    make paper

Peak memory is given two ways: the peak of the summed RSS of snakemake's whole process tree
(sampled every --sample-seconds by this script: what the machine had to hold), and from the
benchmark TSVs the largest job's max_rss and the largest sum of max_rss over jobs whose run
times overlapped (the jobs alone, without snakemake's own process; their peaks need not
coincide). A row whose tracking or evaluation failed is a failed row of its Table 1 (snakemake
runs with ``--keep-going``), with the first error line of its logs; snakemake's table1 job then
does not run, so the script draws that Table 1 and its figures from the rows that stand into
``results/paper/<seq>/``.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import threading
import time
from pathlib import Path

from common import REPO, cpu_name, merged_config, snakemake_cmd  # bench/ is the script's folder

sys.path.insert(0, str(REPO))

import yaml

from meshtrack.evaluation.evaluate import read_benchmark_seconds
from meshtrack.evaluation.suite_table import first_error_line
from meshtrack.workflow.config import WorkflowConfig, deep_merge


def machine() -> dict:
    """CPU model, cores and RAM of this machine (from /proc), and its load when the run started."""
    ram_gb = float("nan")
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                ram_gb = int(line.split()[1]) / 1024**2
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "ram_gb": ram_gb,
        "load": load,
        "python": platform.python_version(),
    }


class TreeRss:
    """Peak summed RSS (MB) of a process and all its descendants, sampled by a thread."""

    def __init__(self, pid: int, interval: float):
        self.pid, self.interval = pid, interval
        self.peak_mb = 0.0
        self.samples = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        import psutil

        try:
            root = psutil.Process(self.pid)
        except psutil.NoSuchProcess:
            return
        while not self._stop.is_set():
            total = 0
            try:
                procs = [root, *root.children(recursive=True)]
            except psutil.NoSuchProcess:
                break
            for p in procs:
                try:
                    total += p.memory_info().rss
                except (psutil.NoSuchProcess, psutil.AccessDenied):
                    pass
            self.peak_mb = max(self.peak_mb, total / 2**20)
            self.samples += 1
            self._stop.wait(self.interval)

    def start(self) -> TreeRss:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def stage_of(rel: Path) -> str:
    """The stage a benchmark TSV belongs to, from its path under benchmarks/<seq>/: flow jobs by
    method, track / evaluate jobs by variant and method; per-camera jobs collapsed."""
    parts = rel.with_suffix("").parts
    if parts[0] == "flow" and len(parts) == 3:
        return f"flow_epe ({parts[1]})" if parts[2] == "epe" else f"flow ({parts[1]})"
    if parts[0] == "silhouettes":
        return "silhouettes"
    if len(parts) == 3 and parts[2] in ("track", "evaluate"):
        return f"{parts[2]} {parts[1]} ({parts[0]})"
    if len(parts) == 2 and parts[1] == "markers":
        return f"markers ({parts[0]})"
    return parts[0] if len(parts) == 1 else f"{parts[0]} ({'/'.join(parts[1:-1]) or 'per camera'})"


def read_benchmarks(bench_dir: Path, seqs: list[str], since: float | None) -> list[dict]:
    """Every benchmark TSV of the sequences (written after ``since``, a time.time(), if given):
    sequence, stage, seconds, max_rss (MB), end (the file's mtime)."""
    out = []
    for seq in seqs:
        base = bench_dir / seq
        for p in sorted(base.rglob("*.tsv")) if base.is_dir() else []:
            end = p.stat().st_mtime
            if since is not None and end < since:
                continue
            sec, rss = read_benchmark_seconds(p)
            if sec != sec and rss != rss:  # an empty or unreadable file
                continue
            out.append({"seq": seq, "stage": stage_of(p.relative_to(base)), "s": sec, "rss": rss, "end": end})
    return out


def overlapping_rss_peak(jobs: list[dict]) -> float:
    """The largest sum of max_rss over jobs whose [end - s, end] intervals overlap (MB)."""
    events = []
    for j in jobs:
        if j["rss"] == j["rss"] and j["s"] == j["s"]:
            events += [(j["end"] - j["s"], 1, j["rss"]), (j["end"], 0, -j["rss"])]  # ends sort before starts
    peak = cur = 0.0
    for _, _, d in sorted(events):
        cur += d
        peak = max(peak, cur)
    return peak


def stage_table(jobs: list[dict], seqs: list[str]) -> list[str]:
    """Markdown: job seconds and the largest max_rss per stage, per sequence and in total, the
    stages in the order their first job started."""
    first = {}
    for j in jobs:
        first[j["stage"]] = min(first.get(j["stage"], j["end"]), j["end"] - (j["s"] if j["s"] == j["s"] else 0))
    stages = sorted(first, key=first.get)
    head = "| stage | jobs | " + " | ".join(f"{s} (s)" for s in seqs) + " | total (s) | largest job RSS (MB) |"
    lines = [head, "|" + "---|" * (len(seqs) + 4)]
    for st in stages:
        mine = [j for j in jobs if j["stage"] == st]
        per = [sum(j["s"] for j in mine if j["seq"] == s) for s in seqs]
        rss = max((j["rss"] for j in mine if j["rss"] == j["rss"]), default=float("nan"))
        lines.append(
            f"| {st} | {len(mine)} | " + " | ".join(f"{x:.0f}" for x in per) + f" | {sum(per):.0f} | {rss:.0f} |"
        )
    tot = [sum(j["s"] for j in jobs if j["seq"] == s) for s in seqs]
    lines.append(f"| all | {len(jobs)} | " + " | ".join(f"{x:.0f}" for x in tot) + f" | {sum(tot):.0f} | |")
    return lines


def failed_reason(workdir: Path, seq: str, row: dict) -> str:
    """Why a Table 1 row has no evaluation: the first error line of its logs, or 'not run'."""
    for d in (workdir / "logs" / seq / row["method"] / row["variant"], workdir / "logs" / seq / row["method"]):
        line = first_error_line(d)
        if line:  # named from the workdir
            return f"{d.parent.relative_to(workdir)}/{line}".replace("|", "/")
    line = first_error_line(workdir / "logs" / seq)
    return f"not run (first error of the sequence: {line.replace('|', '/')})" if line else "not run"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configfile", nargs="+", default=[str(REPO / "config/paper.yaml")])
    ap.add_argument("--frames", type=int, default=None, help="frames of every synthetic sequence (synthetic.frames)")
    ap.add_argument(
        "--max-frames",
        nargs="+",
        default=[],
        metavar="METHOD=N",
        help="flow.max_frames entries over the config's, e.g. brox=5",
    )
    ap.add_argument("--table1-methods", nargs="+", default=None, help="table1.methods over the config's")
    ap.add_argument("--table1-reference", default=None, help="table1.reference over the config's")
    ap.add_argument("--sequences", nargs="+", default=None, help="a subset of the config's sequences")
    ap.add_argument("--workdir", type=Path, default=REPO)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--out", default="results/paper.md", help="relative to the workdir")
    ap.add_argument("--sample-seconds", type=float, default=1.0, help="RSS sampling interval")
    ap.add_argument("--no-run", action="store_true", help="only write the summary from what the workdir holds")
    args = ap.parse_args(argv)

    W = args.workdir.resolve()
    configs = [str(Path(c).resolve()) for c in args.configfile]
    over: dict = {}
    if args.frames is not None:
        over["synthetic"] = {"frames": int(args.frames)}
    if args.max_frames:
        try:
            over["flow"] = {"max_frames": {m: int(n) for m, n in (a.split("=", 1) for a in args.max_frames)}}
        except ValueError:
            ap.error(f"--max-frames takes METHOD=N, got {' '.join(args.max_frames)}")
    if args.table1_methods:
        over.setdefault("table1", {})["methods"] = list(args.table1_methods)
    if args.table1_reference:
        over.setdefault("table1", {})["reference"] = args.table1_reference
    raw: dict = {}
    for c in configs:
        raw = deep_merge(raw, yaml.safe_load(Path(c).read_text()) or {})
    raw = deep_merge(raw, over)
    if args.sequences:
        unknown = [s for s in args.sequences if s not in raw["sequences"]]
        if unknown:
            ap.error(f"not in the config: {', '.join(unknown)} (it has {', '.join(raw['sequences'])})")
        raw["sequences"] = {s: raw["sequences"][s] for s in args.sequences}
    run_cfg = W / "results" / "paper.config.yaml"  # what was run, beside its summary
    run_cfg.parent.mkdir(parents=True, exist_ok=True)
    run_cfg.write_text(yaml.safe_dump(raw, sort_keys=False))
    cfg = merged_config([str(run_cfg)])  # validated, defaults filled in
    wf = WorkflowConfig(cfg, REPO / "config/schema.yaml")
    seqs = wf.sequences
    mach = machine()

    wall, rc, tree, since = None, None, None, None
    if not args.no_run:
        cmd = snakemake_cmd([f"results/{s}/table1.md" for s in seqs], W, args.cores, [str(run_cfg)])
        print("running:", " ".join(cmd), flush=True)
        since = time.time()
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, env={**os.environ, "PYTHONPATH": str(REPO)})
        tree = TreeRss(proc.pid, args.sample_seconds).start()
        rc = proc.wait()
        tree.stop()
        wall = time.perf_counter() - t0
        print(f"snakemake exited {rc} after {wall / 60:.1f} min", flush=True)

    from meshtrack.workflow.stages import table1_markdown

    doc = [
        "# The paper-scale benchmark (`make paper`)",
        "",
        f"Config: {', '.join(Path(c).name for c in configs)}"
        + (f" with {yaml.safe_dump(over, default_flow_style=True).strip()}" if over else "")
        + f" (as run: `{run_cfg.relative_to(W)}`); sequences {', '.join(seqs)}.",
        f"Machine: {mach['cpu']}, {mach['cores']} cores, {mach['ram_gb']:.1f} GB RAM, Python {mach['python']}; "
        f"load average {mach['load'][0]:.1f} when the run started (a shared machine makes every time longer).",
    ]
    if wall is not None:
        doc.append(
            f"Wall time: {wall:.0f} s ({wall / 3600:.2f} h) with --cores {args.cores}; snakemake exited {rc}"
            + (" (some jobs failed: their rows say so)." if rc else ".")
        )
    notes: list[str] = []  # Table 1's column notes, once after the last table
    for seq in seqs:
        rows = wf.table1_rows(seq)
        for r in rows:
            r["metrics"], r["per_frame"] = str(W / r["metrics"]), str(W / r["per_frame"])
            if not Path(r["metrics"]).is_file():
                r["failed"] = failed_reason(W, seq, r)
        dataset = str(W / wf.dataset_dir(seq))  # relative paths are the workdir's
        doc.append("")
        if not (Path(dataset) / "sequence.yaml").is_file():
            doc += [f"# Table 1 — sequence `{seq}`", "", f"failed: no dataset ({failed_reason(W, seq, rows[0])})"]
            continue
        md = table1_markdown(seq, rows, dataset).splitlines()
        cut = next((i for i, ln in enumerate(md) if ln.startswith("Columns, as in the paper")), len(md))
        doc += md[:cut]
        notes = md[cut:]
        limits = {m: wf.method_frames(seq, m) for m in dict.fromkeys(r["method"] for r in rows)}
        short = {m: n for m, n in limits.items() if n < wf.num_frames(seq)}
        if short:
            doc.append(
                "Frame limits (flow.max_frames): "
                + ", ".join(f"{m} tracks frames 0-{n - 1} of {wf.num_frames(seq)}" for m, n in short.items())
                + "."
            )
        where = f"results/{seq}"
        if any("failed" in r for r in rows) and any("failed" not in r for r in rows):
            # snakemake's table1 job waits for every row: draw the rows that stand here instead
            from meshtrack.workflow.stages import run_table1

            where = f"results/paper/{seq}"
            names = {"table": "table1.md", "csv": "table1.csv", "fig5": "fig5.png", "fig6": "fig6.png"}
            (W / where).mkdir(parents=True, exist_ok=True)
            out = {k: str(W / where / v) for k, v in names.items()}
            run_table1(seq, rows, dataset, wf.stage_params(seq, "table1")["reference"], out)
        figs = [f for f in ("fig5.png", "fig6.png") if (W / where / f).is_file()]
        if figs:
            doc.append("Figures: " + ", ".join(f"`{where}/{f}`" for f in figs) + ".")
    doc += [""] + notes if notes else []

    jobs = read_benchmarks(W / "benchmarks", seqs, since)
    doc += [
        "",
        "## Time per stage",
        "",
        "Job seconds from the benchmark TSVs"
        + (" written by this run" if since is not None else "")
        + f", summed over each stage's jobs (up to --cores {args.cores} jobs ran at once, so the "
        "sum exceeds the wall time); flow, track and evaluate per flow method.",
        "",
        *stage_table(jobs, seqs),
        "",
        "## Peak memory",
        "",
    ]
    if tree is not None:
        doc.append(
            f"- whole run, sampled: {tree.peak_mb:.0f} MB, the peak of the summed RSS of snakemake and every "
            f"process under it ({tree.samples} samples, every {args.sample_seconds:g} s)"
        )
    big = max(jobs, key=lambda j: j["rss"] if j["rss"] == j["rss"] else -1, default=None)
    if big is not None:
        doc += [
            f"- largest job: {big['rss']:.0f} MB max_rss ({big['seq']}, {big['stage']})",
            f"- jobs that overlapped in time: at most {overlapping_rss_peak(jobs):.0f} MB, the sum of their max_rss "
            "(the jobs only, without snakemake's own process; their peaks need not coincide)",
        ]
    if not jobs and tree is None:
        doc.append("- no benchmark files and no run: nothing measured")
    out = W / args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(doc) + "\n")
    print(out.read_text())
    return 0 if not rc else 1


if __name__ == "__main__":
    sys.exit(main())
