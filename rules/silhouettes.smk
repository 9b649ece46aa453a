# silhouettes: one job per camera of a sequence, writing every frame's mask.
# A rule per sequence, because the frames a job writes depend on the sequence
# (its outputs are enumerated with WF.frames at DAG time).
import re as _re_sil


def silhouette_paths(seq, cams=None, frames=None):
    """Silhouette PNGs of a sequence (all cameras and frames unless given)."""
    cams = WF.cameras(seq) if cams is None else cams
    frames = WF.frames(seq) if frames is None else frames
    return [f"results/{seq}/silhouettes/{c}/{f}.png" for c in cams for f in frames]


for _seq in SEQS:

    rule:
        """Background subtraction against the clean plates (or the dataset's own masks)."""
        name:
            "silhouettes_" + _re_sil.sub(r"[^A-Za-z0-9_]", "_", _seq)
        input:
            marker=dataset_marker(_seq),
            # the check stage validates the dataset first: a broken one stops there, clearly
            check=checked(_seq),
        output:
            masks=expand("results/" + _seq + "/silhouettes/{{cam}}/{frame}.png", frame=WF.frames(_seq)),
            stats="results/" + _seq + "/silhouettes/{cam}.json",
        params:
            dataset=dataset_dir(_seq),
            silhouettes=stage_params(_seq, "silhouettes"),
        log:
            "logs/" + _seq + "/silhouettes/{cam}.log",
        benchmark:
            "benchmarks/" + _seq + "/silhouettes/{cam}.tsv"
        group:
            "silhouettes"
        threads: res("silhouettes", "threads", 1)
        resources:
            mem_mb=res("silhouettes", "mem_mb", 1500),
            runtime=res("silhouettes", "runtime", 30),
        script:
            "../workflow_scripts/silhouettes.py"
