# corticonf: cortical surface analysis by global conformal parametrization.
# Run the bundled sample:  snakemake --cores 2
# Your data:               snakemake --cores 2 --config freesurfer_dir=/data/subjects output_dir=/data/out
import os

from snakemake.utils import min_version, validate

min_version("9.0")


# resolved beside this Snakefile so that --directory elsewhere still finds the defaults
configfile: os.path.join(workflow.basedir, "workflow", "config", "config.yaml")


validate(config, os.path.join(workflow.basedir, "workflow", "schemas", "config.schema.yaml"))


include: "workflow/rules/common.smk"
include: "workflow/rules/inputs.smk"
include: "workflow/rules/surface.smk"
include: "workflow/rules/models.smk"
include: "workflow/rules/qc.smk"


rule all:
    input:
        all_targets,
    default_target: True


# A failed job stops only its own subject (keep-going in the default profile); the study
# summary is still written, listing every failure recorded under FAILURES.
onerror:
    shell(
        f"{CORTICONF} summary --derivatives '{OUT}' --failures '{FAILURES}' "
        f"-o '{REPORTS}/summary.html' || true"
    )
