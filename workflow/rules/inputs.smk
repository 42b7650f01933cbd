# Inputs: the bundled sample, discovery + validation of a study, FreeSurfer reference maps.


localrules:
    sample,
    validate,
    dataset_description,


rule sample:
    output:
        expand(
            f"{SAMPLE_DIR}/sub-{SAMPLE_SUBJECT}/surf/{{h}}.{{f}}",
            h=["lh", "rh"],
            f=["white", "curv", "sulc"],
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
        mem_mb=200,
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
        mem_mb=500,
        runtime=2,
    shell:
        "{params.cli} convert {input:q} -o {output:q} --kind map --hemi {wildcards.hemi} "
        "> {log:q} 2>&1"
