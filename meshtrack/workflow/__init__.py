"""Running the stages: the workflow's configuration, what each rule runs, resources and logging.
Free of Snakemake; rules/ and workflow_scripts/ call in here.

docs/ARCHITECTURE.md has the module map.
"""
