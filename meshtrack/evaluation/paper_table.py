"""The paper's Table 1 and Figs. 5 and 6 from our evaluations, the paper's figures beside ours.

Table 1 of de Aguiar et al. 2007 compares tracking alternatives on the synthetic
walk by TIME (seconds per frame pair), VOLCHG (mean volume change, %), MQLT (mean
Frobenius aspect - 1 of the triangles) and ERROR (mean vertex position error,
mm). Its rows are RAWFL, ST-A and ST-AB with Brox's flow, and ST-AB with Black &
Anandan's and with Lucas-Kanade flow. :func:`table_rows` gives those rows for a
reference method and a list of flow methods (extra methods get extra ST-AB
rows); :func:`render_markdown` writes the table with the paper's value beside
each of ours; :func:`plot_fig5` and :func:`plot_fig6` draw the error per frame.

    rows = table_rows("brox", ["brox", "ba", "lk", "dis"])
    md = render_markdown("walk", rows, {(m, v): metrics_json}, ...)
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from meshtrack.data.atomic import atomic_path

VARIANT_LABEL = {"rawfl": "RAWFL", "step_a": "ST-A", "step_b": "ST-AB"}
METHOD_LABEL = {"brox": "BR", "ba": "BA", "lk": "LK"}

# The paper's Table 1 (synthetic walk, Pentium IV 3 GHz). Keys: (method, variant).
PAPER = {
    ("brox", "rawfl"): {"label": "RAWFL", "time_s": 109.0, "volchg_pct": 17.65, "mqlt": 0.46, "error_mm": 98.66},
    ("brox", "step_a"): {"label": "ST-A", "time_s": 111.0, "volchg_pct": 4.97, "mqlt": 0.30, "error_mm": 49.39},
    ("brox", "step_b"): {"label": "BR / ST-AB", "time_s": 111.0, "volchg_pct": 2.79, "mqlt": 0.035, "error_mm": 26.45},
    ("ba", "step_b"): {"label": "BA", "time_s": 426.0, "volchg_pct": 2.77, "mqlt": 0.029, "error_mm": 35.28},
    ("lk", "step_b"): {"label": "LK", "time_s": 89.0, "volchg_pct": 10.73, "mqlt": 1.72, "error_mm": 76.24},
}


def method_label(method: str) -> str:
    return METHOD_LABEL.get(method, method.upper())


def table_rows(reference: str, methods: list[str]) -> list[dict]:
    """The rows of Table 1: RAWFL, ST-A, ST-AB with ``reference``, then ST-AB with
    every other method of ``methods`` (order kept, duplicates dropped).

    Each row: {"method", "variant", "label", "paper"} where ``paper`` holds the
    paper's figures for that alternative, or None (a method the paper did not
    test). The paper's RAWFL and ST-A rows used Brox's flow; they are shown
    beside ours whatever the reference method is, and the label says which
    flow we used.
    """
    rows = []
    ref_l = method_label(reference)
    for variant in ("rawfl", "step_a", "step_b"):
        label = f"{VARIANT_LABEL[variant]} ({ref_l})"
        paper_key = ("brox", variant) if variant != "step_b" else (reference, "step_b")
        rows.append({"method": reference, "variant": variant, "label": label, "paper": PAPER.get(paper_key)})
    seen = {reference}
    for m in methods:
        if m in seen:
            continue
        seen.add(m)
        rows.append(
            {"method": m, "variant": "step_b", "label": f"ST-AB ({method_label(m)})", "paper": PAPER.get((m, "step_b"))}
        )
    return rows


def _num(v):
    return float(v) if v is not None and isinstance(v, (int, float)) and math.isfinite(v) else None


def row_values(metrics: dict) -> dict:
    """Our figures of one evaluation (metrics.json) in Table 1's units."""
    t, err = metrics.get("time", {}), metrics.get("error", {})
    return {
        "time_s": _num(t.get("seconds_per_frame_pair")),
        "track_s": _num(t.get("track_seconds_per_frame_pair")),
        "flow_s": _num(t.get("flow_seconds_per_frame_pair")),
        "volchg_pct": _num(metrics.get("volume", {}).get("volchg_pct")),
        "mqlt": _num(metrics.get("mqlt", {}).get("mean")),
        "mqlt0": _num(metrics.get("mqlt", {}).get("frame0")),
        "error_mm": _num(err.get("mean_mm")),
        "peak_mm": _num(err.get("peak_mean_mm")),
        "eov_pct": _num(metrics.get("eov", {}).get("mean_pct")),
        "iterations": _num(metrics.get("iterations", {}).get("mean")),
    }


def _f(v, digits, unit=""):
    return "n/a" if v is None else f"{v:.{digits}f}{unit}"


def _paper(row, key, digits, unit=""):
    p = row["paper"]
    return "—" if p is None else f"{p[key]:.{digits}f}{unit}"


def row_frames(metrics: dict | None) -> int | None:
    """The frames an evaluation covers (metrics.json ``frames``), None for a failed row."""
    return None if metrics is None or metrics.get("frames") is None else int(metrics["frames"])


def render_markdown(seq: str, rows: list[dict], metrics: dict[tuple[str, str], dict], info: dict) -> str:
    """Table 1 as Markdown: our figure and the paper's side by side for every column, and the
    frames each row's figures cover (a method flow.max_frames limits covers fewer).

    metrics: (method, variant) -> metrics.json; a row without one (its tracking or evaluation
    failed) is shown as failed, with the row's ``failed`` text if it has one. info: {"frames",
    "cameras", "vertices", "faces", "image_size", "has_ground_truth"} of the sequence.
    """
    head = (
        "| alternative | frames | TIME ours (track + flow) | TIME paper | VOLCHG ours | VOLCHG paper "
        "| MQLT ours (frame 0) | MQLT paper | ERROR ours | ERROR paper | peak error | E_ov | iterations |"
    )
    sep = "|" + "---|" * 13
    lines = [
        f"# Table 1 — sequence `{seq}`",
        "",
        f"{info.get('frames', '?')} frames, {info.get('cameras', '?')} cameras"
        f"{' of ' + info['image_size'] if info.get('image_size') else ''}, scan of "
        f"{info.get('vertices', '?')} vertices / {info.get('faces', '?')} triangles"
        f"{'' if info.get('has_ground_truth') else '; no ground truth (ERROR n/a)'}.",
        "",
        head,
        sep,
    ]
    for row in rows:
        m = metrics.get((row["method"], row["variant"]))
        if m is None:
            why = row.get("failed") or "no evaluation"
            cells = [row["label"], "—", f"failed: {why}", _paper(row, "time_s", 0, " s"), "—"]
            cells += [_paper(row, "volchg_pct", 2, " %"), "—", _paper(row, "mqlt", 3), "—"]
            cells += [_paper(row, "error_mm", 2, " mm"), "—", "—", "—"]
            lines.append("| " + " | ".join(cells) + " |")
            continue
        v = row_values(m)
        time = _f(v["time_s"], 1, " s")
        if v["track_s"] is not None or v["flow_s"] is not None:
            time += f" ({_f(v['track_s'], 1)} + {_f(v['flow_s'], 1)})"
        mq = _f(v["mqlt"], 3) + (f" ({_f(v['mqlt0'], 3)})" if v["mqlt0"] is not None else "")
        lines.append(
            "| "
            + " | ".join(
                [
                    row["label"],
                    str(row_frames(m)),
                    time,
                    _paper(row, "time_s", 0, " s"),
                    _f(v["volchg_pct"], 2, " %"),
                    _paper(row, "volchg_pct", 2, " %"),
                    mq,
                    _paper(row, "mqlt", 3),
                    _f(v["error_mm"], 2, " mm"),
                    _paper(row, "error_mm", 2, " mm"),
                    _f(v["peak_mm"], 1, " mm"),
                    _f(v["eov_pct"], 2, " %"),
                    _f(v["iterations"], 1),
                ]
            )
            + " |"
        )
    counts = {row_frames(metrics.get((r["method"], r["variant"]))) for r in rows} - {None}
    if len(counts) > 1 or (counts and info.get("frames") is not None and counts != {int(info["frames"])}):
        lines += [
            "",
            "Rows cover different frames (flow.max_frames limits the expensive methods): each row's "
            "figures are over the first `frames` frames of the sequence only; compare rows of "
            "different frame counts with care (errors tend to grow over a sequence).",
        ]
    lines += [
        "",
        "Columns, as in the paper: frames = the frames the row's figures cover (from frame 0); TIME = seconds per frame pair t -> t+1 (ours: this machine, the "
        "tracking stage's benchmark plus the flow stage's over all cameras, divided by F - 1; the "
        "paper: a Pentium IV 3 GHz); VOLCHG = mean over frames of |V(t) - V(0)| / V(0) (holes capped); "
        "MQLT = Frobenius aspect ratio minus 1 (0 = equilateral) averaged over triangles and frames, in "
        "brackets the scan's own value at frame 0 (the paper's Cyberware mesh is more regular than "
        "ours may be: compare the change); ERROR = vertex position error against ground truth averaged "
        "over all vertices and frames; peak error = the largest per-frame mean; E_ov = silhouette "
        "overlap error (XOR of rendered and video silhouettes over the video silhouettes' area, all "
        "cameras), averaged over frames; iterations = tracking iterations per frame pair.",
        "",
        "The paper's RAWFL and ST-A rows used Brox's flow (BR); a row without a paper figure (—) is "
        "a flow method the paper did not test. The paper's sequence (26K triangles, 8 cameras of "
        "1004x1004) may be larger than this one, so TIME compares only in ratio.",
        "",
        "Figures: `fig5.png` (error per frame, ST-AB with each flow method), `fig6.png` (error per "
        "frame, RAWFL / ST-A / ST-AB with the reference method).",
        "",
    ]
    return "\n".join(lines)


def table_csv(rows: list[dict], metrics: dict[tuple[str, str], dict]) -> str:
    """Table 1 as CSV (one line per alternative, ours then the paper's figures)."""
    buf = io.StringIO()
    keys = [
        "time_s",
        "track_s",
        "flow_s",
        "volchg_pct",
        "mqlt",
        "mqlt0",
        "error_mm",
        "peak_mm",
        "eov_pct",
        "iterations",
    ]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "label",
            "method",
            "variant",
            "status",
            "frames",
            *keys,
            "paper_time_s",
            "paper_volchg_pct",
            "paper_mqlt",
            "paper_error_mm",
        ]
    )
    for row in rows:
        m = metrics.get((row["method"], row["variant"]))
        v = row_values(m) if m is not None else dict.fromkeys(keys)
        p = row["paper"] or {}
        w.writerow(
            [
                row["label"],
                row["method"],
                row["variant"],
                "ok" if m is not None else f"failed: {row.get('failed') or 'no evaluation'}",
                "" if m is None else row_frames(m),
                *["" if v[k] is None else f"{v[k]:.6g}" for k in keys],
                *[p.get(k, "") for k in ("time_s", "volchg_pct", "mqlt", "error_mm")],
            ]
        )
    return buf.getvalue()


def _error_series(columns: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, str]:
    frames = columns["frame"]
    err = columns.get("error_mean_mm")
    if err is not None and np.isfinite(err).any():
        return frames, err, "average vertex position error (mm)"
    return (
        frames,
        columns.get("eov_pct", np.full(len(frames), np.nan)),
        "silhouette overlap error E_ov (%)\n(no ground truth)",
    )


def _log_axis(curves: list[np.ndarray], span: float = 20.0) -> bool:
    """Whether the curves need a log axis: over the frames every curve has, the largest curve's
    peak over the smallest one's is above ``span``, so that on a linear axis the lower curves
    would lie flat along its bottom."""
    n = min((len(y) for y in curves), default=0)
    peaks = [np.nanmax(y[:n]) for y in curves if np.isfinite(y[:n]).any() and np.nanmax(y[:n]) > 0]
    return len(peaks) > 1 and max(peaks) > span * min(peaks)


def _plot(series: list[tuple[str, dict]], path: str | Path, title: str, highlight: str | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    others = iter(
        [
            "tab:blue",
            "tab:orange",
            "tab:green",
            "tab:purple",
            "tab:brown",
            "tab:pink",
            "tab:gray",
            "tab:olive",
            "tab:cyan",
        ]
        * 4
    )
    longest = max((len(c["frame"]) for _, c in series), default=0)
    drawn = [(label, *_error_series(columns)) for label, columns in series]
    log = _log_axis([y for _, _, y, _ in drawn])
    ylabel = drawn[-1][3] if drawn else ""
    for label, x, y, _ in drawn:
        kw = (
            {"lw": 2.4, "color": "tab:red", "zorder": 3} if label == highlight else {"lw": 1.5, "color": next(others)}
        )  # red only for the reference (as the paper's Fig. 5)
        if len(x) < longest:  # a method flow.max_frames limits: its curve ends where its tracking did
            label = f"{label} (frames 0-{len(x) - 1} only)"
            kw["marker"] = "o"
            kw["ms"] = 3
        ax.plot(x, y, label=label, **kw)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("frame")
    ax.set_title(title, fontsize=11)
    if log:  # RAWFL metres off beside ST-AB's millimetres: a linear axis flattens every other curve
        ax.set_yscale("log")
        first, *rest = ylabel.split("\n")
        ax.set_ylabel("\n".join([f"{first}, log scale", *rest]))
        ax.grid(alpha=0.3, which="both")
    else:
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def plot_fig5(per_frame: dict[str, dict], path: str | Path, seq: str, reference: str) -> None:
    """Fig. 5: error per frame of ST-AB with each flow method (the reference in red).

    per_frame: method -> columns of its step_b per_frame.csv.
    """
    _plot(
        [(method_label(m), c) for m, c in per_frame.items()],
        path,
        f"Fig. 5 — {seq}: flow methods under the full pipeline (ST-AB)",
        highlight=method_label(reference),
    )


def plot_fig6(per_frame: dict[str, dict], path: str | Path, seq: str, reference: str) -> None:
    """Fig. 6: error per frame of RAWFL, ST-A and ST-AB with the reference method.

    per_frame: variant -> columns of its per_frame.csv.
    """
    _plot(
        [(VARIANT_LABEL[v], c) for v, c in per_frame.items()],
        path,
        f"Fig. 6 — {seq}: tracking alternatives with {method_label(reference)} flow",
        highlight="ST-AB",
    )
