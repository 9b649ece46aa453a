# silhouettes: one job per camera of a sequence, writing every frame's mask.
# A rule per sequence (named silhouettes_<suffix>, SUFFIX of rules/common.smk), because
# the frames a job writes depend on the sequence (its outputs are enumerated with
# WF.frames at DAG time). Their paths: silhouette_paths(seq[, cams, frames]).


for _seq in SEQS:

    rule:
        """Background subtraction against the clean plates (or the dataset's own masks)."""
        name:
            f"silhouettes_{SUFFIX[_seq]}"
        input:
            marker=lambda w: dataset_marker(w.seq),
            # the check stage validates the dataset first: a broken one stops there, clearly
            check=lambda w: checked(w.seq),
        output:
            masks=expand("results/{{seq}}/silhouettes/{{cam}}/{frame}.png", frame=WF.frames(_seq)),
            stats="results/{seq}/silhouettes/{cam}.json",
        wildcard_constraints:
            seq=WF.sequence_pattern([_seq]),
        params:
            dataset=lambda w, input: dataset_of(input.marker),
            silhouettes=lambda w: stage_params(w.seq, "silhouettes"),
        log:
            "logs/{seq}/silhouettes/{cam}.log",
        benchmark:
            "benchmarks/{seq}/silhouettes/{cam}.tsv"
        group:
            "silhouettes"
        threads: res("silhouettes", "threads", 1)
        resources:
            mem_mb=res("silhouettes", "mem_mb", 1500),
            runtime=res("silhouettes", "runtime", 30),
        script:
            "../workflow_scripts/silhouettes.py"
