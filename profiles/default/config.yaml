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
# as many flows): at 5 s the master took 42 % of a core of the 2-core test
# machine during `make paper`, at snakemake's default, 100/1s, more. The look is
# a timer that snakemake would wait for before it exits (every run ending up to
# one timespan after its last job); the Snakefile makes it a daemon
# (meshtrack.workflow.runtime.daemon_reevaluation), so the timespan can be long.
# A toy of a 40 s job on both cores while three jobs with 20,000 inputs each
# wait, then those three (2 cores): master CPU 21.2 s and the run's end 7.1 s
# after its last job at 1000/5s, 35.6 s and 3.2 s at 100/1s, 12.1 s and 1.8 s
# at 1000/60s with the daemon timer (13.6 s and 62.2 s without it). A
# job that ends starts the next one at once whatever the limit.
max-jobs-per-timespan: 1000/60s
