# Inputs: the bundled sample, discovery + validation of a study, FreeSurfer reference maps.


localrules:
    sample,
    validate,
    dataset_description,
    bidsignore,


# every file `corticonf sample` writes is an output (Snakemake removes them all when the job
# fails, e.g. on a full disk): the white surface and references the pipeline reads come first
rule sample:
    output:
        expand(
            f"{SAMPLE_DIR}/sub-{SAMPLE_SUBJECT}/surf/{{h}}.{{f}}",
            h=["lh", "rh"],
            f=["white", "curv", "sulc", "pial", "inflated", "sphere", "thickness"],
        ),
    params:
        cli=CORTICONF,
        # <subjects_dir>/sub-sample/surf/lh.white -> <subjects_dir>
        subjects_dir=lambda wc, output: q(
            os.path.dirname(os.path.dirname(os.path.dirname(output[0])))
        ),
    log:
        f"{OUT}/logs/sample.log",
    benchmark:
        f"{OUT}/benchmarks/sample.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{params.cli} sample -o {params.subjects_dir} > {log:q} 2>&1"


# Discovery reruns whenever the input tree changes: its fingerprint is a params value
# (Snakemake reruns a job whose params changed), so a subject added to freesurfer_dir or
# bids_dir is picked up by the same command.
checkpoint validate:
    input:
        rules.sample.output if SAMPLE_MODE else [],
    output:
        table=f"{OUT}/inputs.json",
    params:
        cli=CORTICONF,
        source=validate_source,
        filters=validate_filters,
        failures=q(FAILURES),
        listing=input_listing,
    log:
        f"{OUT}/logs/validate.log",
    benchmark:
        f"{OUT}/benchmarks/validate.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "{params.cli} validate {params.source} {params.filters} "
        "-o {output.table:q} --failures {params.failures} > {log:q} 2>&1"


rule dataset_description:
    output:
        f"{OUT}/dataset_description.json",
    params:
        cli=CORTICONF,
        root=lambda wc, output: q(os.path.dirname(output[0])),
    log:
        f"{OUT}/logs/dataset_description.log",
    benchmark:
        f"{OUT}/benchmarks/dataset_description.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=500,
        runtime=1,
    shell:
        "{params.cli} describe -o {params.root} > {log:q} 2>&1"


rule reference_map:
    input:
        lambda wc: entry(wc)[wc.kind],
    output:
        deriv("desc-freesurfer_{kind}.shape.gii"),
    wildcard_constraints:
        kind="curv|sulc",
    params:
        cli=stage_cli,
    log:
        f"{OUT}/logs/reference_map/{{folder}}/{{stem}}_hemi-{{hemi}}_{{kind}}.log",
    benchmark:
        f"{OUT}/benchmarks/reference_map/{{folder}}/{{stem}}_hemi-{{hemi}}_{{kind}}.tsv"
    conda:
        ENV
    group:
        "subject"
    threads: 1
    resources:
        mem_mb=scaled_mem("reference_map"),
        runtime=scaled_runtime("reference_map"),
    shell:
        "{params.cli} convert {input:q} -o {output:q} --kind map --hemi {wildcards.hemi} "
        "> {log:q} 2>&1"


# The derivatives' .bidsignore: the folders and files that are the workflow's, not BIDS
# derivatives (a BIDS validator skips them; tests/pipeline/test_app.py checks the rest).
BIDSIGNORE = """\
# written by corticonf: workflow records, QC pages and non-BIDS formats
logs/
benchmarks/
failures/
reports/
freesurfer/
work/
inputs.json
*.html
*.npz
*_desc-fluid_*
"""


rule bidsignore:
    output:
        f"{OUT}/.bidsignore",
    log:
        f"{OUT}/logs/bidsignore.log",
    benchmark:
        f"{OUT}/benchmarks/bidsignore.tsv"
    params:
        text=q(BIDSIGNORE),
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=500,
        runtime=1,
    # written beside, then renamed: never half-written under its name
    shell:
        "(printf '%s' {params.text} > {output:q}.tmp && mv {output:q}.tmp {output:q}) "
        "> {log:q} 2>&1"
