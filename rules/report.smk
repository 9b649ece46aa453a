# A tracked sequence's report: results/<seq>/<method>/report/ (README "report").


def report_params(seq):
    """The report section for a sequence, without methods (which reports exist, not how they look)."""
    return {k: v for k, v in stage_params(seq, "report").items() if k != "methods"}


def report_variant(seq):
    return stage_params(seq, "report")["variant"]


def report_inputs(w):
    v = report_variant(w.seq)
    base = f"results/{w.seq}/{w.method}/{v}"
    inputs = {"motion": motion_file(w.seq, w.method, v), "metrics": f"{base}/metrics.json",
              "per_frame": f"{base}/per_frame.csv", "dataset": dataset_marker(w.seq),
              "check": checked(w.seq)}
    if report_params(w.seq)["silhouettes"]:
        inputs["silhouettes"] = silhouette_files(w.seq)
    return inputs


def report_targets():
    """What the default target adds: each sequence's evaluation and report of report.variant for
    every method in report.methods (only those whose motion the workflow can make: the track
    rule, or evaluate.motions)."""
    out = []
    for seq in SEQS:
        p = stage_params(seq, "report")
        for m in p["methods"]:
            if motion_available(seq, m, p["variant"]):
                out += [f"results/{seq}/{m}/{p['variant']}/metrics.json", f"results/{seq}/{m}/report"]
    return out


rule report:
    """Fig.-7 panels, overlay videos, the exports (export section) and index.html of one tracked sequence."""
    input:
        unpack(report_inputs),
    output:
        directory("results/{seq}/{method}/report"),
    wildcard_constraints:
        method=r"[A-Za-z0-9_]+",
    params:
        dataset=lambda w: dataset_dir(w.seq),
        report=lambda w: report_params(w.seq),
        export=lambda w: stage_params(w.seq, "export"),
        variant=lambda w: report_variant(w.seq),
        silhouette_dir=lambda w: silhouette_dir(w.seq),
    log:
        "logs/{seq}/{method}/report.log",
    benchmark:
        "benchmarks/{seq}/{method}/report.tsv"
    threads: res("report", "threads", 2)
    resources:
        mem_mb=res("report", "mem_mb", 4000),
        runtime=res("report", "runtime", 60),
    script:
        "../workflow_scripts/report.py"


rule export:
    """The export files alone (export section: glTF, NPZ, PLYs, PC2/MDD + OBJ, USD) of the report's
    variant: results/<seq>/<method>/export/, no evaluation or rendering needed."""
    input:
        motion=lambda w: motion_file(w.seq, w.method, report_variant(w.seq)),
        dataset=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
    output:
        directory("results/{seq}/{method}/export"),
    wildcard_constraints:
        method=r"[A-Za-z0-9_]+",
    params:
        dataset=lambda w: dataset_dir(w.seq),
        export=lambda w: stage_params(w.seq, "export"),
        glb_normals=lambda w: report_params(w.seq)["glb_normals"],
        variant=lambda w: report_variant(w.seq),
    log:
        "logs/{seq}/{method}/export.log",
    benchmark:
        "benchmarks/{seq}/{method}/export.tsv"
    threads: 1
    resources:
        mem_mb=res("export", "mem_mb", 2000),
        runtime=res("export", "runtime", 30),
    script:
        "../workflow_scripts/export.py"
