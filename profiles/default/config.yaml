# Settings that are right for every run of this workflow, local or on a cluster.
# Snakemake loads this profile by itself (it is the workflow's `default`
# profile) and lets it override any profile given with --profile; so nothing
# here may be specific to one way of running: no `cores` (on SLURM it would cap
# every job's threads and the whole run's concurrency), no `latency-wait`, no
# `keep-going`, no executor.
#   local:  snakemake --cores 2                      (make run passes --cores)
#   SLURM:  snakemake --profile profiles/slurm       (README: "Many sequences")
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
