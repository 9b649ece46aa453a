from meshtrack.data.dataset import Dataset, silhouette_reader
from meshtrack.data.motion import read_motion
from meshtrack.errors import MeshtrackError
from meshtrack.evaluation.evaluate import (
    evaluate_motion,
    timing,
    write_metrics_json,
    write_per_frame_csv,
)
from meshtrack.workflow.runtime import Progress, stage

w, p = snakemake.wildcards, snakemake.params
with stage(snakemake.log[0], "evaluate") as log:
    ds = Dataset(p.dataset, check_frames=False)
    motion = read_motion(snakemake.input.motion, n_vertices=len(ds.scan[0]))
    n_frames = motion.n_frames
    if n_frames > ds.num_frames:
        raise MeshtrackError(f"{snakemake.input.motion}: {n_frames} frames but the dataset has {ds.num_frames}")
    cams = [ds.cameras[c] for c in ds.camera_names]
    gt = ds.gt_frames[:n_frames] if ds.has_ground_truth else None  # read frame by frame
    log.info(
        "%s/%s/%s: %d frames, %d vertices, %d cameras, ground truth: %s, silhouettes: %s",
        w.seq,
        w.method,
        w.variant,
        n_frames,
        motion.vertices.shape[1],
        len(cams),
        "yes" if gt is not None else "no",
        p.evaluate["silhouettes"],
    )
    summary, columns = evaluate_motion(
        motion,
        cams,
        silhouette_reader(p.silhouette_dir, ds.cameras),
        gt=gt,
        nthreads=snakemake.threads,
        progress=Progress(log, n_frames, "frame"),
    )
    summary = {
        "sequence": w.seq,
        "method": w.method,
        "variant": w.variant,
        "motion": str(snakemake.input.motion),
        "silhouettes": p.evaluate["silhouettes"],
        **summary,
        "time": timing(n_frames, p.track_benchmark, list(p.flow_benchmarks), motion.seconds),
    }
    write_per_frame_csv(snakemake.output.per_frame, columns)
    write_metrics_json(snakemake.output.metrics, summary)
    e, t = summary["error"], summary["time"]
    log.info(
        "error %s mm (peak %s), VOLCHG %.2f %%, MQLT %.4f (frame 0: %.4f), E_ov %.2f %%, "
        "%s s per frame pair (track %s + flow %s; %d flow benchmark files)",
        "n/a" if e["mean_mm"] is None else f"{e['mean_mm']:.2f}",
        "n/a" if e["peak_mean_mm"] is None else f"{e['peak_mean_mm']:.2f}",
        summary["volume"]["volchg_pct"],
        summary["mqlt"]["mean"],
        summary["mqlt"]["frame0"],
        summary["eov"]["mean_pct"],
        t["seconds_per_frame_pair"],
        t["track_seconds_per_frame_pair"],
        t["flow_seconds_per_frame_pair"],
        t["flow_benchmarks_found"],
    )
