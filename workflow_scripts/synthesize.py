import os

# numpy's BLAS threads only slow the many small products here down (the ray casting has its own)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from meshtrack.synthetic import synthesize
from meshtrack.workflow.runtime import stage

with stage(snakemake.log[0], "synthesize") as log:
    seq = synthesize(snakemake.params.root, snakemake.params.synthetic, threads=snakemake.threads)
    log.info(
        "wrote %s: %d cameras, %d frames, scan %d vertices / %d faces",
        snakemake.params.root,
        len(seq.studio.cameras),
        len(seq.gt),
        len(seq.template.vertices),
        len(seq.faces),
    )
