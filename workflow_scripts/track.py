"""track: one variant of the tracker on a sequence (meshtrack.workflow.stages.run_track)."""

from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_track, write_track

p, i = snakemake.params, snakemake.input
variant = p.variant  # rule track: rawfl or step_a (its wildcard); rule track_step_b: step_b
with stage(snakemake.log[0], f"track {variant}") as log:
    result = run_track(
        p.dataset,
        i.aligned,
        p.silhouettes,
        snakemake.wildcards.method,
        p.flow,
        variant,
        p.track,
        flows_dir=p.flows,
        markers_json=i.get("markers"),
        step_b=p.get("step_b"),
        frames=p.frames,
    )
    write_track(result, i.aligned, snakemake.output[0], snakemake.output.get("meshes"))
