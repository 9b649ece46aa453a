# The paper's Table 1 and Figs. 5 and 6 for a sequence: `snakemake results/<seq>/table1.md`,
# or every sequence at once: `snakemake table1_all` (make table1).
from meshtrack.evaluation.paper_table import table_rows


def table1_methods(seq):
    """table1.methods, or brox, ba, lk and the other methods the flow section lists."""
    p = stage_params(seq, "table1")
    if p["methods"]:
        return list(p["methods"])
    listed = stage_params(seq, "flow").get("methods") or []
    listed = list(listed) if isinstance(listed, (list, tuple, dict)) else []
    return list(dict.fromkeys(["brox", "ba", "lk", *listed]))


def table1_rows(seq):
    """Table 1's rows with the paths of their evaluations (metrics.json, per_frame.csv)."""
    rows = table_rows(stage_params(seq, "table1")["reference"], table1_methods(seq))
    for r in rows:
        base = f"results/{seq}/{r['method']}/{r['variant']}"
        r["metrics"], r["per_frame"] = f"{base}/metrics.json", f"{base}/per_frame.csv"
    return rows


rule table1:
    """Table 1 (Markdown and CSV) and Figs. 5 and 6 from the evaluations of every alternative."""
    input:
        lambda w: [r[k] for r in table1_rows(w.seq) for k in ("metrics", "per_frame")],
        check=lambda w: checked(w.seq),
    output:
        table="results/{seq}/table1.md",
        csv="results/{seq}/table1.csv",
        fig5="results/{seq}/fig5.png",
        fig6="results/{seq}/fig6.png",
    params:
        rows=lambda w: table1_rows(w.seq),
        table1=lambda w: stage_params(w.seq, "table1"),
        dataset=lambda w: dataset_dir(w.seq),
    log:
        "logs/{seq}/table1.log",
    benchmark:
        "benchmarks/{seq}/table1.tsv"
    threads: res("table1", "threads", 1)
    resources:
        mem_mb=res("table1", "mem_mb", 1000),
        runtime=res("table1", "runtime", 10),
    script:
        "../workflow_scripts/table1.py"


rule table1_all:
    """Table 1 of every configured sequence."""
    localrule: True
    input:
        expand("results/{seq}/table1.md", seq=SEQS),
