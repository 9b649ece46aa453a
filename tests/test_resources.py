"""Rule resources sized from measured benchmarks (meshtrack.workflow.resources, bench/size_resources.py)."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml
from workflow_utils import REPO, run_snakemake, write_config

from meshtrack.errors import MeshtrackError
from meshtrack.workflow.resources import read_benchmarks, resources_yaml, suggest_resources, under_provisioned

HEADER = (
    "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\tjobid\t"
    "rule_name\twildcards\tparams\tthreads\tcpu_usage\tresources\tinput_size_mb\n"
)


def bench_row(s, rss, rule, threads=1, mem_mb=1000, runtime=10):
    return (
        f"{s}\t0:00:00\t{rss}\t500\t80\t100\t0.1\t0.0\t0.0\t0.5\t1\t{rule}\t{{'seq': 'a'}}\t{{}}\t"
        f"{threads}\t0.5\t{{'mem_mb': {mem_mb}, 'runtime': {runtime}, '_cores': {threads}}}\t{{}}\n"
    )


def test_suggestion_takes_the_worst_job_of_each_rule_with_headroom(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a/flow.tsv").write_text(HEADER + bench_row(300.0, 1000.0, "flow", threads=4, mem_mb=800))
    (tmp_path / "a/flow2.tsv").write_text(HEADER + bench_row(1000.0, 700.0, "flow", threads=4, mem_mb=800))
    (tmp_path / "a/check.tsv").write_text(HEADER + bench_row(12.5, 150.0, "check"))
    sugg = suggest_resources(read_benchmarks(sorted(tmp_path.rglob("*.tsv"))))
    assert sugg["flow"]["measured"]["jobs"] == 2
    # 1000 MB x 1.5 = 1500 -> 1536 (256 MB steps); 1000 s x 2 = 33.3 min -> 34
    assert (sugg["flow"]["threads"], sugg["flow"]["mem_mb"], sugg["flow"]["runtime"]) == (4, 1536, 34)
    assert (sugg["check"]["mem_mb"], sugg["check"]["runtime"]) == (256, 1)
    assert under_provisioned(sugg) == [
        "flow: peak 1000 MB > requested mem_mb 800",
        "flow: ran 1000 s > requested runtime 10 min",
    ]
    section = yaml.safe_load(resources_yaml(sugg))["resources"]
    assert section == {
        "check": {"threads": 1, "mem_mb": 256, "runtime": 1},
        "flow": {"threads": 4, "mem_mb": 1536, "runtime": 34},
    }


def test_plain_benchmarks_are_refused_with_the_fix(tmp_path):
    (tmp_path / "b.tsv").write_text("s\th:m:s\tmax_rss\n1.0\t0:00:01\t100\n")
    with pytest.raises(MeshtrackError, match="--benchmark-extended"):
        read_benchmarks([tmp_path / "b.tsv"])


@pytest.mark.slow
def test_sizes_from_a_real_run(ball_dataset, tmp_path):
    cfg = write_config(
        tmp_path / "cfg.yaml",
        {
            "sequences": {"a": {"path": str(ball_dataset)}, "b": {"path": str(ball_dataset)}},
            "resources": {"check": {"mem_mb": 1200}},
        },
    )
    # only the check stage matters here: ask for its outputs, not everything rule all wants
    run_snakemake(tmp_path, cfg, "--benchmark-extended", "results/a/check.json", "results/b/check.json")
    records = [r for r in read_benchmarks((tmp_path / "benchmarks").rglob("*.tsv")) if r["rule"] == "check"]
    assert sorted(r["wildcards"]["seq"] for r in records) == ["a", "b"]
    assert all(r["resources"]["mem_mb"] == 1200 for r in records)  # the config's resources reached the jobs
    sugg = suggest_resources(records)["check"]
    assert sugg["measured"]["peak_rss_mb"] > 10 and sugg["mem_mb"] >= 1.5 * sugg["measured"]["peak_rss_mb"]
    out = subprocess.run(
        [sys.executable, str(REPO / "bench/size_resources.py"), str(tmp_path / "benchmarks")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert yaml.safe_load(out[out.index("resources:") :])["resources"]["check"]["mem_mb"] == sugg["mem_mb"]
