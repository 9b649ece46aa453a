# The two commands: `make run` (the embedded default, end to end) and `make test`
# (`make test-fast` and `make lint` while you work).
# Each sets up what is missing first (envs/bootstrap.sh): system libraries when
# run as root on Debian/Ubuntu, and a .venv with the pinned stack.
VENV   ?= .venv
BIN    := $(VENV)/bin
CORES  ?= 2
export PATH := $(abspath $(BIN)):$(PATH)

.PHONY: setup run test test-fast lint dry lock clean-results table1 suite paper

setup:
	@./envs/bootstrap.sh

run: setup
	$(BIN)/snakemake --profile profiles/default --cores $(CORES)

# SLURM (slurm-wlm, munge) for the cluster test and chromium for the report player test are
# installed when run as root.
test: export MESHTRACK_EXTRA_PKGS ?= slurm-wlm munge chromium
test: setup
	$(BIN)/python -m pytest -q -rs tests

# The unit tests only, while you work: every test that runs snakemake, a whole stage end to end,
# a browser or SLURM is marked slow (pyproject.toml) and left to `make test`.
test-fast: setup
	$(BIN)/python -m pytest -q -rs -m "not slow" tests

# Lint and format checks (config in pyproject.toml); every check runs, the target fails if any finds
# something. ruff and snakefmt are pinned in envs/requirements.txt (lint only).
# snakemake --lint asks every rule for a conda environment or container; meshtrack runs in the
# pinned .venv (envs/requirements.txt) that every rule imports meshtrack from, so that one item is
# accepted; any other finding, or a workflow that does not parse, fails the target.
lint: setup
	@status=0; \
	$(BIN)/ruff check . || status=1; \
	$(BIN)/ruff format --check . || status=1; \
	$(BIN)/snakefmt --check Snakefile rules || status=1; \
	out=$$($(BIN)/snakemake --lint 2>&1); rc=$$?; \
	found=$$(printf '%s\n' "$$out" | grep -E '^ +\* ' | grep -v 'Specify a conda environment or container'); \
	if [ -n "$$found" ] || { [ $$rc -ne 0 ] && ! printf '%s\n' "$$out" | grep -q '^Lints for'; }; then \
	  printf '%s\n' "$$out"; status=1; else echo "snakemake --lint: clean but for the conda item (Makefile, lint)"; fi; \
	exit $$status

# The paper's Table 1 and Figs. 5 and 6 for every configured sequence (results/<seq>/table1.md):
# tracks every flow method and variant the table needs.
table1: setup
	$(BIN)/snakemake --profile profiles/default --cores $(CORES) table1_all

# The benchmark suite (config/suite.yaml): varied bodies, meshes, motions, appearance and rigs, each
# tracked (RAWFL, ST-A, ST-AB) and evaluated; results/suite.md, suite.csv and suite.png.
suite: setup
	$(BIN)/python bench/bench_suite.py --cores $(CORES)

# The paper-scale benchmark end to end (config/paper.yaml: walk and skirt, 8 cameras of 1004x1004,
# 26K triangles, 100 frames; brox on the frames flow.max_frames gives it): synthesis, every stage,
# Table 1 of both sequences; results/paper.md with the tables, job seconds per stage, wall time,
# peak memory and the machine. Hours. PAPER_ARGS for more options, e.g. PAPER_ARGS="--frames 10".
paper: setup
	$(BIN)/python bench/bench_paper.py --cores $(CORES) $(PAPER_ARGS)

dry: setup
	$(BIN)/snakemake --profile profiles/default --cores $(CORES) -n

# Re-resolve envs/requirements.txt from envs/requirements.in (needs the registry).
lock:
	rm -rf .lockenv && python3 -m venv .lockenv && .lockenv/bin/pip install -q -r envs/requirements.in \
	  && { echo "# Full pinned environment resolved from envs/requirements.in on Python 3.11 (make lock)."; .lockenv/bin/pip freeze; } > envs/requirements.txt \
	  && rm -rf .lockenv

clean-results:
	rm -rf results logs benchmarks
