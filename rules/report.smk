# A tracked sequence's report: results/<seq>/<method>/report/ (README "report"), and its
# export files alone: results/<seq>/<method>/export/. Both show report.variant.


rule report:
    """Fig.-7 panels, overlay videos, the exports (export section) and index.html of one tracked sequence."""
    input:
        unpack(lambda w: WF.report_inputs(w.seq, w.method)),
    output:
        directory("results/{seq}/{method}/report"),
    wildcard_constraints:
        method=r"[A-Za-z0-9_]+",
    params:
        dataset=lambda w, input: dataset_of(input.dataset),
        report=lambda w: WF.report_params(w.seq),
        export=lambda w: stage_params(w.seq, "export"),
        variant=lambda w: WF.report_variant(w.seq),
        silhouette_dir=lambda w, input: frames_folder(input.get("silhouettes", [])),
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
        motion=lambda w: motion_file(w.seq, w.method, WF.report_variant(w.seq)),
        dataset=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
    output:
        directory("results/{seq}/{method}/export"),
    wildcard_constraints:
        method=r"[A-Za-z0-9_]+",
    params:
        dataset=lambda w, input: dataset_of(input.dataset),
        export=lambda w: stage_params(w.seq, "export"),
        glb_normals=lambda w: WF.report_params(w.seq)["glb_normals"],
        variant=lambda w: WF.report_variant(w.seq),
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
