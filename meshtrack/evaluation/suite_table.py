"""The benchmark suite's table: one row per sequence and tracking variant, from the
evaluate stage's files, with the suite's median and worst row and a plot.

A suite is any config with several sequences (config/suite.yaml is the project's:
varied bodies, meshes, motions, appearance and rigs). For every (sequence,
variant) the evaluate stage wrote ``results/<seq>/<method>/<variant>/metrics.json``
and ``per_frame.csv``; :func:`suite_row` turns them into the suite's figures:

- ``mean_mm``, ``peak_mm`` (largest per-frame mean), ``last_mm`` (last frame's
  mean): vertex error against the ground truth;
- ``tangential_mm``: the mean of the error's part along the true surface (the surface
  sliding along itself, which the silhouettes cannot see; the rest is along the normal);
- ``slope_mm_per_frame``: least-squares slope of the per-frame mean error over
  the frames (growing drift shows here; a tracker that holds stays near 0);
- ``max_vertex_mm``: the largest single-vertex error anywhere, and
  ``max_over_mean`` (it over ``mean_mm``: a runaway vertex shows here);
- ``eov_mean_pct``, ``eov_max_pct``: silhouette overlap error;
  ``first_eov_over_10``: the first frame whose E_ov exceeds 10 % (None if none);
  ``eov_truth_max_pct``: the largest E_ov of the true mesh against the same silhouettes
  (what the silhouettes alone account for; None without ground truth);
- ``volchg_pct``; ``mqlt`` (mean over frames) beside ``mqlt_template`` (frame 0,
  the template's own) and their difference ``mqlt_delta``;
- ``s_per_pair``: seconds per frame pair (tracking + the method's flow).

Below the table, per variant, how the rows stand against the project's aims (:func:`aims`,
SEQUENCE_AIMS and SUITE_AIMS): how many sequences keep E_ov within 5 % on every frame, the
error's slope within 0.05 mm per frame and their largest vertex error within 10 times their
mean (naming those that do not), and whether the median and the worst mean error are within
12 and 25 mm.

A (sequence, variant) whose metrics are missing is a row too, never a missing
one (one failed sequence must not hide the others): ``status`` ``failed`` with
the first error line found in the sequence's logs, or ``not run`` when its logs
hold no error (the run was stopped, or has not reached it yet).

    rows = collect(results_dir, logs_dir, sequences, "dis", ["rawfl", "step_a", "step_b"])
    write_suite(rows, "results/suite")   # suite.md, suite.csv, suite.png
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import atomic_path

VARIANT_LABEL = {"rawfl": "RAWFL", "step_a": "ST-A", "step_b": "ST-AB"}

# (key, column header, format) of the table, in order
COLUMNS = [
    ("mean_mm", "mean mm", "{:.1f}"),
    ("peak_mm", "peak mm", "{:.1f}"),
    ("last_mm", "last mm", "{:.1f}"),
    ("tangential_mm", "along surface mm", "{:.1f}"),
    ("slope_mm_per_frame", "slope mm/frame", "{:+.2f}"),
    ("max_vertex_mm", "max vertex mm", "{:.0f}"),
    ("max_over_mean", "max/mean", "{:.1f}"),
    ("eov_mean_pct", "E_ov mean %", "{:.1f}"),
    ("eov_max_pct", "E_ov max %", "{:.1f}"),
    ("first_eov_over_10", "E_ov>10% at", "{}"),
    ("eov_truth_max_pct", "E_ov truth max %", "{:.1f}"),
    ("volchg_pct", "VOLCHG %", "{:.2f}"),
    ("mqlt", "MQLT", "{:.3f}"),
    ("mqlt_template", "MQLT tpl", "{:.3f}"),
    ("s_per_pair", "s/pair", "{:.1f}"),
]
SUMMARY_KEYS = [k for k, _, _ in COLUMNS if k != "first_eov_over_10"]


def _num(v) -> float | None:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def error_slope(per_frame_mm: np.ndarray) -> float | None:
    """Least-squares slope (mm per frame) of a per-frame error curve; None with < 2 finite frames."""
    e = np.asarray(per_frame_mm, dtype=np.float64)
    t = np.arange(len(e), dtype=np.float64)
    ok = np.isfinite(e)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(t[ok], e[ok], 1)[0])


def first_frame_above(values: np.ndarray, threshold: float) -> int | None:
    """The first index whose value exceeds ``threshold``, or None."""
    v = np.asarray(values, dtype=np.float64)
    hit = np.nonzero(np.nan_to_num(v, nan=-np.inf) > threshold)[0]
    return int(hit[0]) if len(hit) else None


def suite_row(metrics: dict, columns: dict[str, np.ndarray]) -> dict:
    """The suite's figures (module docstring) of one evaluation: its metrics.json and per_frame.csv columns."""
    err, vol, mq, eov, t = (metrics.get(k) or {} for k in ("error", "volume", "mqlt", "eov", "time"))
    mean = _num(err.get("mean_mm"))
    vmax = _num(err.get("max_mm"))
    per_frame = columns.get("error_mean_mm")
    mqlt, tpl = _num(mq.get("mean")), _num(mq.get("frame0"))
    return {
        "status": "ok",
        "frames": metrics.get("frames"),
        "mean_mm": mean,
        "peak_mm": _num(err.get("peak_mean_mm")),
        "last_mm": _num(err.get("last_frame_mean_mm")),
        "tangential_mm": _num(err.get("tangential_mean_mm")),
        "slope_mm_per_frame": error_slope(per_frame) if per_frame is not None else None,
        "max_vertex_mm": vmax,
        "max_over_mean": vmax / mean if vmax is not None and mean else None,
        "eov_mean_pct": _num(eov.get("mean_pct")),
        "eov_max_pct": _num(eov.get("max_pct")),
        "first_eov_over_10": first_frame_above(columns["eov_pct"], 10.0) if "eov_pct" in columns else None,
        "eov_truth_max_pct": _num(eov.get("truth_max_pct")),
        "volchg_pct": _num(vol.get("volchg_pct")),
        "mqlt": mqlt,
        "mqlt_template": tpl,
        "mqlt_delta": mqlt - tpl if mqlt is not None and tpl is not None else None,
        "s_per_pair": _num(t.get("seconds_per_frame_pair")),
        "per_frame_mm": None if per_frame is None else [_num(x) for x in per_frame],
    }


_LEVEL_ERROR = re.compile(r"\bERROR\b")
_EXCEPTION = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Interrupt)\b")


def first_error_line(log_dir: Path) -> str | None:
    """The first error a stage logged under ``log_dir`` (oldest log first): its ERROR line
    (meshtrack.workflow.runtime's "<stage> failed: <why>"), and for an internal error the exception
    line that ends the traceback; None when no log holds one."""
    if not log_dir.is_dir():
        return None
    logs = sorted((p for p in log_dir.rglob("*.log") if p.is_file()), key=lambda p: p.stat().st_mtime)
    for p in logs:
        try:
            lines = p.read_text(errors="replace").splitlines()
        except OSError:
            continue
        for i, line in enumerate(lines):
            if _LEVEL_ERROR.search(line):
                text = line.strip()
                if "internal error" in text:
                    exc = [x.strip() for x in lines[i + 1 :] if _EXCEPTION.match(x.strip())]
                    if exc:
                        text += f" ({exc[-1]})"
                return f"{p.relative_to(log_dir.parent)}: {text[:400]}"
    return None


def collect(
    results: str | Path, logs: str | Path, sequences: list[str], method: str, variants: list[str]
) -> list[dict]:
    """Every (sequence, variant)'s row (:func:`suite_row`), or a failed row naming what is missing and why."""
    from meshtrack.errors import MeshtrackError
    from meshtrack.evaluation.evaluate import read_per_frame_csv

    results, logs = Path(results), Path(logs)
    rows = []
    for seq in sequences:
        for variant in variants:
            base = results / seq / method / variant
            row = {"sequence": seq, "method": method, "variant": variant}
            try:
                metrics = json.loads((base / "metrics.json").read_text())
                columns = read_per_frame_csv(base / "per_frame.csv")
            except (OSError, ValueError, MeshtrackError) as e:
                why = first_error_line(logs / seq)
                # an error in the sequence's logs: failed; none: the evaluation was never made
                row.update(
                    status="failed" if why else "not run", reason=why or f"no evaluation ({type(e).__name__}: {e})"
                )
                rows.append(row)
                continue
            row.update(suite_row(metrics, columns))
            rows.append(row)
    return rows


def summarize(rows: list[dict], variant: str) -> dict:
    """Median and worst (largest mean error; a failed or missing row is worst) of one variant's rows."""
    mine = [r for r in rows if r["variant"] == variant]
    ok = [r for r in mine if r["status"] == "ok" and r.get("mean_mm") is not None]
    failed = [r for r in mine if r not in ok]
    med = {}
    for k in SUMMARY_KEYS:
        vals = [r[k] for r in ok if r.get(k) is not None]
        med[k] = float(np.median(vals)) if vals else None
    worst = failed[0] if failed else (max(ok, key=lambda r: r["mean_mm"]) if ok else None)
    return {"variant": variant, "rows": len(mine), "ok": len(ok), "failed": len(failed), "median": med, "worst": worst}


# The project's aims for a tracker that holds (README): per sequence (key, bound, what it says), and
# for the suite the median and worst mean error.
SEQUENCE_AIMS = [
    ("eov_max_pct", 5.0, "E_ov <= 5 % on every frame"),
    ("slope_mm_per_frame", 0.05, "error slope <= 0.05 mm per frame"),
    ("max_over_mean", 10.0, "largest vertex error <= 10 x the mean"),
]
SUITE_AIMS = {"median_mm": 12.0, "worst_mm": 25.0}


def aims(rows: list[dict], variant: str) -> dict:
    """How one variant's rows stand against the aims: per SEQUENCE_AIMS entry the sequences that
    hold it and those that do not (a failed or missing row, or a missing figure, does not hold),
    and whether the median and the worst mean error are within SUITE_AIMS (a failed row is the
    worst, so the worst aim fails with it)."""
    mine = [r for r in rows if r["variant"] == variant]
    out = {"sequences": len(mine), "per_sequence": []}
    for key, bound, label in SEQUENCE_AIMS:
        held = [r["sequence"] for r in mine if r["status"] == "ok" and r.get(key) is not None and r[key] <= bound]
        missed = [r["sequence"] for r in mine if r["sequence"] not in held]
        out["per_sequence"].append({"key": key, "bound": bound, "label": label, "held": held, "missed": missed})
    s = summarize(rows, variant)
    med, w = s["median"]["mean_mm"], s["worst"]
    out["median_mm"] = med
    out["median_held"] = med is not None and med <= SUITE_AIMS["median_mm"] and s["ok"] > 0
    out["worst_held"] = w is not None and w["status"] == "ok" and w["mean_mm"] <= SUITE_AIMS["worst_mm"]
    return out


def _fmt(v, f: str) -> str:
    if v is None:
        return "-"
    try:
        return f.format(v)
    except (TypeError, ValueError):
        return str(v)


def render_markdown(rows: list[dict], title: str = "Suite", notes: list[str] | None = None) -> str:
    """The suite table (one row per sequence and variant), then per variant the median and the worst row."""
    out = io.StringIO()
    out.write(f"# {title}\n\n")
    for n in notes or []:
        out.write(f"{n}\n")
    if notes:
        out.write("\n")
    head = ["sequence", "variant"] + [h for _, h, _ in COLUMNS]
    out.write("| " + " | ".join(head) + " |\n")
    out.write("|" + "---|" * len(head) + "\n")
    failures = []
    for r in rows:
        label = VARIANT_LABEL.get(r["variant"], r["variant"])
        if r["status"] != "ok":
            out.write(f"| {r['sequence']} | {label} | **{r['status']}** |" + " |" * (len(COLUMNS) - 1) + "\n")
            failures.append(r)
            continue
        cells = [_fmt(r.get(k), f) for k, _, f in COLUMNS]
        out.write(f"| {r['sequence']} | {label} | " + " | ".join(cells) + " |\n")
    out.write("\n## Median and worst per variant\n\n")
    out.write(
        "| variant | rows | "
        + " | ".join(h for k, h, _ in COLUMNS if k in SUMMARY_KEYS)
        + " | worst (by mean error) |\n"
    )
    out.write("|" + "---|" * (3 + len(SUMMARY_KEYS)) + "\n")
    for variant in dict.fromkeys(r["variant"] for r in rows):
        s = summarize(rows, variant)
        cells = [_fmt(s["median"][k], f) for k, _, f in COLUMNS if k in SUMMARY_KEYS]
        w = s["worst"]
        worst = (
            "-"
            if w is None
            else (
                f"{w['sequence']} ({w['status']})"
                if w["status"] != "ok"
                else f"{w['sequence']} ({w['mean_mm']:.1f} mm)"
            )
        )
        n = f"{s['ok']} ok" + (f", {s['failed']} failed or not run" if s["failed"] else "")
        out.write(f"| {VARIANT_LABEL.get(variant, variant)} median | {n} | " + " | ".join(cells) + f" | {worst} |\n")
    out.write("\n## Against the aims\n\n")
    for variant in dict.fromkeys(r["variant"] for r in rows):
        a = aims(rows, variant)
        label = VARIANT_LABEL.get(variant, variant)
        for e in a["per_sequence"]:
            missed = f" (not: {', '.join(e['missed'])})" if e["missed"] else ""
            out.write(f"- {label}, {e['label']}: {len(e['held'])} of {a['sequences']}{missed}\n")
        out.write(
            f"- {label}, median mean error <= {SUITE_AIMS['median_mm']:g} mm: {'yes' if a['median_held'] else 'no'}; "
            f"worst <= {SUITE_AIMS['worst_mm']:g} mm: {'yes' if a['worst_held'] else 'no'}\n"
        )
    if failures:
        out.write("\n## Failed or not run\n\n")
        for r in failures:
            out.write(
                f"- {r['sequence']} / {VARIANT_LABEL.get(r['variant'], r['variant'])} ({r['status']}): "
                f"{r.get('reason')}\n"
            )
    return out.getvalue()


CSV_FIELDS = (
    ["sequence", "method", "variant", "status", "frames"] + [k for k, _, _ in COLUMNS] + ["mqlt_delta", "reason"]
)


def write_csv(path: str | Path, rows: list[dict]) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore", lineterminator="\n")
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in CSV_FIELDS})


def plot_errors(path: str | Path, rows: list[dict], variants: list[str]) -> None:
    """Per-frame mean vertex error of every sequence, one panel per variant, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(variants), figsize=(5.5 * len(variants), 4.6), squeeze=False, sharey=True)
    seqs = list(dict.fromkeys(r["sequence"] for r in rows))
    cmap = plt.get_cmap("tab20")
    for ax, variant in zip(axes[0], variants):
        for k, seq in enumerate(seqs):
            r = next((r for r in rows if r["sequence"] == seq and r["variant"] == variant), None)
            if r is None or r["status"] != "ok" or not r.get("per_frame_mm"):
                continue
            e = np.array([np.nan if x is None else x for x in r["per_frame_mm"]])
            ax.plot(np.arange(len(e)), np.maximum(e, 0.1), color=cmap(k % 20), lw=1.4, label=seq)
        ax.set_yscale("log")
        ax.set_title(VARIANT_LABEL.get(variant, variant))
        ax.set_xlabel("frame")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("mean vertex error (mm)")
    axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def write_suite(rows: list[dict], stem: str | Path, title: str = "Suite", notes: list[str] | None = None) -> None:
    """``<stem>.md``, ``<stem>.csv`` and ``<stem>.png`` (atomic)."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    with atomic_path(stem.with_suffix(".md")) as tmp:
        Path(tmp).write_text(render_markdown(rows, title, notes))
    write_csv(stem.with_suffix(".csv"), rows)
    plot_errors(stem.with_suffix(".png"), rows, variants)
