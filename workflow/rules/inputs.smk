# Inputs: the bundled sample, discovery + validation of a study, FreeSurfer reference maps.


localrules:
    sample,
    validate,
    dataset_description,


rule sample:
    output:
        white=expand(
            SAMPLE_DIR + "/sub-" + SAMPLE_SUBJECT + "/surf/{h}.{f}",
            h=["lh", "rh"],
            f=["white", "curv", "sulc"],
        ),
    log:
        OUT + "/logs/sample.log",
    benchmark:
        OUT + "/benchmarks/sample.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{CORTICONF} sample -o {SAMPLE_DIR} > {log} 2>&1"


def validate_source(wildcards):
    if SAMPLE_MODE:
        return f"--freesurfer-dir '{SAMPLE_DIR}'"
    if config["freesurfer_dir"]:
        return f"--freesurfer-dir '{config['freesurfer_dir']}'"
    return f"--bids-dir '{config['bids_dir']}'"


def validate_filters(wildcards):
    parts = []
    if config["subjects"]:
        parts.append("--subjects " + " ".join(config["subjects"]))
    parts.append("--hemispheres " + " ".join(config["hemispheres"]))
    return " ".join(parts)


checkpoint validate:
    input:
        rules.sample.output if SAMPLE_MODE else [],
    output:
        table=OUT + "/inputs.json",
    params:
        source=validate_source,
        filters=validate_filters,
        failures=OUT + "/failures",
    log:
        OUT + "/logs/validate.log",
    benchmark:
        OUT + "/benchmarks/validate.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "{CORTICONF} validate {params.source} {params.filters} "
        "-o {output.table} --failures {params.failures} > {log} 2>&1"


rule dataset_description:
    output:
        OUT + "/dataset_description.json",
    log:
        OUT + "/logs/dataset_description.log",
    benchmark:
        OUT + "/benchmarks/dataset_description.tsv"
    threads: 1
    resources:
        mem_mb=200,
        runtime=1,
    shell:
        "{CORTICONF} describe -o {OUT} > {log} 2>&1"


rule reference_map:
    input:
        lambda wc: entry(wc)[wc.kind],
    output:
        deriv("desc-freesurfer_{kind}.shape.gii"),
    wildcard_constraints:
        kind="curv|sulc",
    log:
        OUT + "/logs/reference_map/sub-{subject}_hemi-{hemi}_{kind}.log",
    benchmark:
        OUT + "/benchmarks/reference_map/sub-{subject}_hemi-{hemi}_{kind}.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=2,
    shell:
        "{CORTICONF} convert {input} -o {output} --kind map --hemi {wildcards.hemi} > {log} 2>&1"
