import json

from meshtrack.data.atomic import atomic_path
from meshtrack.data.dataset import Dataset
from meshtrack.evaluation.evaluate import read_per_frame_csv
from meshtrack.evaluation.paper_table import plot_fig5, plot_fig6, render_markdown, table_csv
from meshtrack.workflow.runtime import stage

w, p = snakemake.wildcards, snakemake.params
with stage(snakemake.log[0], "table1") as log:
    rows = p.rows
    metrics = {(r["method"], r["variant"]): json.loads(open(r["metrics"]).read()) for r in rows}
    ds = Dataset(p.dataset, check_frames=False)
    first = metrics[(rows[0]["method"], rows[0]["variant"])]
    sizes = sorted({f"{c.width}x{c.height}" for c in ds.cameras.values()})
    info = {
        "frames": first["frames"],
        "cameras": len(first["cameras"]),
        "image_size": ", ".join(sizes),
        "vertices": first["vertices"],
        "faces": first["faces"],
        "has_ground_truth": first["has_ground_truth"],
    }
    md = render_markdown(w.seq, rows, metrics, info)
    with atomic_path(snakemake.output.table) as tmp:
        tmp.write_text(md)
    with atomic_path(snakemake.output.csv) as tmp:
        tmp.write_text(table_csv(rows, metrics))
    reference = p.table1["reference"]
    fig5 = {r["method"]: read_per_frame_csv(r["per_frame"]) for r in rows if r["variant"] == "step_b"}
    fig6 = {r["variant"]: read_per_frame_csv(r["per_frame"]) for r in rows if r["method"] == reference}
    plot_fig5(fig5, snakemake.output.fig5, w.seq, reference)
    plot_fig6(fig6, snakemake.output.fig6, w.seq, reference)
    log.info("Table 1 of %s (%d rows):\n%s", w.seq, len(rows), md)
