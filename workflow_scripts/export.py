from meshtrack.data.atomic import atomic_dir, write_json
from meshtrack.data.dataset import Dataset
from meshtrack.data.motion import read_motion
from meshtrack.export.formats import write_exports
from meshtrack.workflow.runtime import stage

w, p = snakemake.wildcards, snakemake.params
with stage(snakemake.log[0], "export") as log:
    ds = Dataset(p.dataset, check_frames=False)
    motion = read_motion(snakemake.input.motion, n_vertices=len(ds.scan[0]))
    with atomic_dir(snakemake.output[0]) as tmp:
        summary = write_exports(
            tmp,
            motion.vertices,
            motion.faces,
            ds.info.fps,
            cameras=ds.cameras,
            params=p.export,
            glb_normals=p.glb_normals,
            name=f"{w.seq}_{w.method}_{p.variant}",
            log=log,
        )
        write_json(
            tmp / "manifest.json",
            {"sequence": w.seq, "method": w.method, "variant": p.variant, "fps": ds.info.fps, **summary},
        )
    log.info("export: %d files in %s (%s)", len(summary["files"]), snakemake.output[0], ", ".join(summary["formats"]))
