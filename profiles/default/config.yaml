# Local runs: `snakemake --profile profiles/default` (what `make run` uses).
cores: 2
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
latency-wait: 5
keep-going: false
