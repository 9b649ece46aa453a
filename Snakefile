# meshtrack: marker-less deformable mesh tracking (de Aguiar et al., CVPR 2007).
# Stages and artifacts: README.md; every configuration key: config/schema.yaml.
from snakemake.utils import min_version, validate

min_version("8.0")

# The embedded default unless a --configfile is given (then that one alone).
if not workflow.overwrite_configfiles:

    configfile: "config/config.yaml"


# A config error is one line naming the key (and the nearest valid key), not the schema.
import sys
from meshtrack.workflow.config import config_problem

if _problem := config_problem(config, workflow.source_path("config/schema.yaml")):
    sys.exit(f"meshtrack: {_problem}")
validate(config, "config/schema.yaml")

# Snakemake waits at exit for its scheduler's re-look timer: made a daemon, runs end with their
# last job whatever the profile's max-jobs-per-timespan (meshtrack.workflow.runtime).
from meshtrack.workflow.runtime import daemon_reevaluation

try:
    from snakemake.scheduling.job_scheduler import JobScheduler as _JobScheduler
except ImportError:  # a snakemake without it: runs end up to one timespan late, nothing worse
    _JobScheduler = None
daemon_reevaluation(_JobScheduler)


include: "rules/common.smk"
include: "rules/check.smk"
include: "rules/silhouettes.smk"
include: "rules/hull.smk"
include: "rules/align.smk"
include: "rules/refine.smk"
include: "rules/synthesize.smk"
include: "rules/ingest.smk"
include: "rules/flow.smk"
include: "rules/track.smk"
include: "rules/evaluate.smk"
include: "rules/table1.smk"
include: "rules/report.smk"


rule all:
    input:
        expand("results/{seq}/check.json", seq=SEQS),
        [p for seq in SEQS for p in silhouette_paths(seq)],
        expand("results/{seq}/align/scan_aligned.ply", seq=SEQS),
        [f"results/{seq}/align/overlay/{cam}.png" for seq in SEQS for cam in WF.cameras(seq)],
        flow_targets(),
        report_targets(),


# Every rule is known now: a resources.<rule> of the config naming none is a typo.
WF.check_resource_rules(r.name for r in workflow.rules)
