# The paper's Table 1 and Figs. 5 and 6 for a sequence: `snakemake results/<seq>/table1.md`,
# or every sequence at once: `snakemake table1_all` (make table1).
# Its rows (and the evaluations they need): WF.table1_rows.


rule table1:
    """Table 1 (Markdown and CSV) and Figs. 5 and 6 from the evaluations of every alternative."""
    input:
        lambda w: [r[k] for r in WF.table1_rows(w.seq) for k in ("metrics", "per_frame")],
        check=lambda w: checked(w.seq),
    output:
        table="results/{seq}/table1.md",
        csv="results/{seq}/table1.csv",
        fig5="results/{seq}/fig5.png",
        fig6="results/{seq}/fig6.png",
    params:
        rows=lambda w: WF.table1_rows(w.seq),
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
