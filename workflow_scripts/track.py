from pathlib import Path

from meshtrack.data.atomic import atomic_dir
from meshtrack.data.mesh import read_mesh, write_ply
from meshtrack.data.motion import write_motion
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_track

variant = snakemake.params.variant  # rule track: rawfl or step_a (its wildcard); rule track_step_b: step_b
with stage(snakemake.log[0], f"track {variant}") as log:
    p = snakemake.params
    result = run_track(
        p.dataset,
        snakemake.input.aligned,
        p.silhouettes,
        snakemake.wildcards.method,
        p.flow,
        variant,
        p.track,
        flows_dir=p.flows,
        markers_json=snakemake.input.get("markers"),
        step_b=p.get("step_b"),
    )
    faces = read_mesh(snakemake.input.aligned)[1]
    if variant == "step_b":
        with atomic_dir(snakemake.output.meshes) as tmp:
            for t, X in enumerate(result.vertices):
                write_ply(Path(tmp) / f"{t:06d}.ply", X, faces)
    write_motion(snakemake.output[0], result.motion(faces))
