"""table1: Table 1 and Figs. 5 and 6 of a sequence (meshtrack.workflow.stages.run_table1)."""

from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_table1

with stage(snakemake.log[0], "table1") as log:
    p, out = snakemake.params, snakemake.output
    paths = {"table": out.table, "csv": out.csv, "fig5": out.fig5, "fig6": out.fig6}
    run_table1(snakemake.wildcards.seq, p.rows, p.dataset, p.table1["reference"], paths, log)
