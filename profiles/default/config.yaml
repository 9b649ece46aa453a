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
# While a job waits for a free core, snakemake looks at the waiting jobs again
# after each timespan of this limit, and each look stats every input file of
# every waiting job (a tracking job has one silhouette per camera and frame and
# as many flows). Snakemake's default, 100/1s, looks every second: a quarter of
# a core of the 2-core test machine went to that during `make paper`. But the
# look is a timer that snakemake waits for before it exits, so every run ends up
# to one timespan after its last job: 60 s made a 5 s run take 63 s. A toy of four
# 15 s jobs with 4,000 inputs each, 2 cores: 65.5 s and 15.8 s of master CPU with
# 100/1s, 69.9 s and 7.4 s with 1000/5s, 125.2 s and 5.3 s with 1000/60s. A job
# that ends starts the next one at once whatever the limit.
max-jobs-per-timespan: 1000/5s
