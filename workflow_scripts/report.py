import json

from meshtrack.data.atomic import atomic_dir
from meshtrack.data.dataset import Dataset, silhouette_reader
from meshtrack.data.motion import read_motion
from meshtrack.report.page import build_report
from meshtrack.workflow.runtime import Progress, stage

w, p = snakemake.wildcards, snakemake.params
with stage(snakemake.log[0], "report") as log:
    ds = Dataset(p.dataset, check_frames=False)
    motion = read_motion(snakemake.input.motion, n_vertices=len(ds.scan[0]))
    metrics = json.loads(open(snakemake.input.metrics).read())
    sil = silhouette_reader(p.silhouette_dir, ds.cameras) if p.report["silhouettes"] else None
    with atomic_dir(snakemake.output[0]) as tmp:
        manifest = build_report(
            tmp,
            title=f"{w.seq}: {w.method} / {p.variant}",
            vertices=motion.vertices,
            faces=motion.faces,
            cameras=ds.cameras,
            frame=ds.frame,
            fps=ds.info.fps,
            metrics=metrics,
            per_frame_csv=snakemake.input.per_frame,
            params=p.report,
            silhouette=sil,
            log=log,
            progress_cls=lambda total, what: Progress(log, total, what),
            nthreads=snakemake.threads,
            export_params=p.export,
            gt_vertices=ds.gt_vertices if ds.has_ground_truth and len(ds.gt_vertices) == len(motion.vertices) else None,
        )
    log.info(
        "report: %d files in %s; open %s/index.html", len(manifest["files"]), snakemake.output[0], snakemake.output[0]
    )
