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
        subjects_dir=lambda wc, output: os.path.dirname(os.path.dirname(os.path.dirname(output[0]))),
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
        "{params.cli} sample -o {params.subjects_dir} > {log} 2>&1"


checkpoint validate:
    input:
        rules.sample.output if SAMPLE_MODE else [],
    output:
        table=f"{OUT}/inputs.json",
    params:
        cli=CORTICONF,
        source=validate_source,
        filters=validate_filters,
        failures=FAILURES,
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
        "-o {output.table} --failures {params.failures} > {log} 2>&1"


rule dataset_description:
    output:
        f"{OUT}/dataset_description.json",
    params:
        cli=CORTICONF,
        root=lambda wc, output: os.path.dirname(output[0]),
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
        "{params.cli} describe -o {params.root} > {log} 2>&1"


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
        f"{OUT}/logs/reference_map/sub-{{subject}}_hemi-{{hemi}}_{{kind}}.log",
    benchmark:
        f"{OUT}/benchmarks/reference_map/sub-{{subject}}_hemi-{{hemi}}_{{kind}}.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=500,
        runtime=2,
    shell:
        "{params.cli} convert {input} -o {output} --kind map --hemi {wildcards.hemi} > {log} 2>&1"
