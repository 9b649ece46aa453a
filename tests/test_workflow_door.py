"""The check stage is the door (issue 16): every rule that reads a dataset waits for
results/<seq>/check.json, so a dataset the check refuses stops before any flow,
silhouette or hull is computed."""

from __future__ import annotations

import re
import shutil

import pytest
from test_bad_input import digest, nan_vertex
from workflow_utils import run_snakemake, write_config

pytestmark = pytest.mark.slow  # runs snakemake

# rules that run before (or are) the check stage, and rule all's aggregates
BEFORE_THE_DOOR = {"check", "synthesize", "ingest", "all", "table1_all"}


def dag_edges(dot: str) -> tuple[dict, set]:
    """(node id -> rule name, {(from, to)}) of `snakemake --dag` output."""
    names = {m.group(1): m.group(2) for m in re.finditer(r'^\s*(\d+)\[label = "([^"\\]+)', dot, re.M)}
    edges = {(a, b) for a, b in re.findall(r"^\s*(\d+) -> (\d+)", dot, re.M)}
    return names, edges


def test_every_rule_reading_the_dataset_waits_for_the_check(ball_dataset, tmp_path):
    """The whole DAG of the default target and of table1: every job but the check is downstream
    of it (before: the flow jobs were not). A motion of evaluate.motions is checked too: its
    evaluate and export jobs need no tracking, so only their own check input orders them."""
    cfg = write_config(
        tmp_path / "cfg.yaml",
        {
            "sequences": {"ball": {"path": str(ball_dataset)}},
            "flow": {"methods": ["dis", "farneback"]},
            "report": {"methods": ["dis", "mine"]},
            "evaluate": {"motions": {"mine/step_b": str(tmp_path / "mine.npz")}},
        },
    )
    (tmp_path / "mine.npz").write_bytes(b"")
    for target in ([], ["results/ball/table1.md"], ["results/ball/mine/export"]):
        proc = run_snakemake(tmp_path, cfg, "--dag", "dot", *target)
        names, edges = dag_edges(proc.stdout)
        rules = set(names.values())
        assert "check" in rules, proc.stdout[:2000]
        check = {n for n, r in names.items() if r == "check"}
        reached, frontier = set(check), set(check)
        while frontier:
            frontier = {b for a, b in edges if a in frontier} - reached
            reached |= frontier
        stray = sorted({names[n] for n in names if n not in reached and names[n] not in BEFORE_THE_DOOR})
        assert stray == [], (target, stray)
        if not target:  # measured: check, silhouettes, hull, align, align_overlay, flow (2 methods),
            # flow_epe is absent (no GT flow), refine, track x2, markers, track_step_b, evaluate, report
            assert any(r.startswith("flow_") for r in rules) and "evaluate" in rules and "report" in rules


def test_a_nan_scan_vertex_stops_before_any_flow(ball_dataset, tmp_path):
    """--keep-going lets every job independent of the failed one run: before this change the
    flow jobs (one per camera) ran and wrote their files; now nothing but the check's log."""
    root = tmp_path / "nan"
    shutil.copytree(ball_dataset, root)
    nan_vertex(root)
    before = digest(root)
    cfg = write_config(tmp_path / "cfg.yaml", {"sequences": {"nan": {"path": str(root)}}})
    proc = run_snakemake(tmp_path, cfg, "--keep-going", check=False)
    assert proc.returncode != 0
    log = (tmp_path / "logs/nan/check.log").read_text()
    assert "scan.ply: 1 vertices hold NaN or infinite coordinates (first: 5)" in log, log
    written = (
        sorted(str(p.relative_to(tmp_path)) for p in (tmp_path / "results").rglob("*") if p.is_file())
        if (tmp_path / "results").exists()
        else []
    )
    assert written == [], written  # no flow, no silhouette, no check.json
    assert not (tmp_path / "logs/nan/flow").exists()  # no flow job even started
    assert digest(root) == before
