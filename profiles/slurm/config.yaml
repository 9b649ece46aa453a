# Running meshtrack on a SLURM cluster through snakemake-executor-plugin-slurm
# 2.8 (README: "Many sequences, locally and on a cluster"):
#   snakemake --profile profiles/slurm --configfile my_sequences.yaml
# on the login node, in a working directory on the shared file system.
# Snakemake applies profiles/default on top of this one (see there).
executor: slurm
# SLURM jobs queued or running at the same time.
jobs: 200
# Outputs written on a compute node take a while to show on the login node (NFS).
latency-wait: 60
# One broken sequence must not stop the others.
keep-going: true
max-status-checks-per-second: 1

# Job status through squeue, not sacct: without an accounting database
# (slurmdbd) the plugin's default sacct query never sees a job finish and the
# run hangs. squeue knows a job for MinJobAge seconds after it ended (slurm.conf,
# default 300); the plugin falls back to sacct when MinJobAge is below 3 x the
# initial delay below, so keep 3 x 40 s under your cluster's MinJobAge.
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 40

# No array jobs: the plugin (2.8) submits arrays only for the rules named in
# slurm-array-jobs, and arrays deadlock with group jobs. Leave it unset.

# SLURM's log of each job (the snakemake run inside it). `_` keeps it apart from
# the logs/<seq>/ of the sequences (a sequence name cannot start with `_`).
# Logs of failed jobs are kept; of successful ones only with
# --slurm-keep-successful-logs.
slurm-logdir: logs/_slurm

# Every rule declares threads, mem_mb and runtime itself (rules/*.smk through
# res(...), overridable in the config's `resources` section); these defaults
# are only for a rule that would not.
default-resources:
  mem_mb: 2000
  runtime: 30
  # The account stays unset: the plugin tries to guess it (sacct) and submits
  # without one if it cannot. Where the cluster needs one:
  # slurm_account: <account>
  # Unset: the cluster's default partition.
  # slurm_partition: <partition>

# Many small jobs in one SLURM job. A rule with many small jobs (one per camera,
# per frame chunk) is in a group named after itself (its own `group:` or the
# line under `groups`); the jobs of a group that do not depend on each other
# are bundled N to a SLURM job (group-components). A group job asks for the
# summed threads and memory of the jobs it runs side by side, the longest
# runtime. Names of rules that do not exist are ignored.
groups:
  - silhouettes=silhouettes
  - flow=flow
group-components:
  - silhouettes=8
  - flow=4
