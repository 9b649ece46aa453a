"""check: a dataset's summary, or a clear error (meshtrack.workflow.stages.run_check)."""

from meshtrack.data.atomic import write_json
from meshtrack.workflow.runtime import stage
from meshtrack.workflow.stages import run_check

with stage(snakemake.log[0], "check") as log:
    write_json(snakemake.output[0], run_check(snakemake.params.dataset, snakemake.params.check, log))
