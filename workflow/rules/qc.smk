# QC: one self-contained HTML page per subject, one study summary.


rule qc:
    input:
        subject_inputs,
    output:
        page=report(
            f"{REPORTS}/sub-{{subject}}.html",
            caption="../report/subject.rst",
            category="Subjects",
            labels={"subject": "{subject}", "page": "QC page"},
        ),
        figures=report(
            directory(f"{REPORTS}/sub-{{subject}}/figures"),
            patterns=["{name}.png"],
            caption="../report/figures.rst",
            category="Figures",
            subcategory="sub-{subject}",
        ),
    params:
        cli=stage_cli,
        derivatives=OUT,
    log:
        f"{OUT}/logs/qc/sub-{{subject}}.log",
    benchmark:
        f"{OUT}/benchmarks/qc/sub-{{subject}}.tsv"
    conda:
        ENV
    priority: 1
    threads: 2
    resources:
        mem_mb=3000,
        runtime=10,
    shell:
        "{params.cli} qc --derivatives {params.derivatives} --subject {wildcards.subject} "
        "-o {output.page} --figures-dir {output.figures} --jobs {threads} > {log} 2>&1"


rule summary:
    input:
        pages=subject_pages,
        table=rules.validate.output.table,
    output:
        page=report(
            f"{REPORTS}/summary.html",
            caption="../report/summary.rst",
            category="Study",
        ),
    params:
        cli=CORTICONF,
        derivatives=lambda wc, input: os.path.dirname(input.table),
        failures=FAILURES,
    log:
        f"{OUT}/logs/summary.log",
    benchmark:
        f"{OUT}/benchmarks/summary.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{params.cli} summary --derivatives {params.derivatives} --failures {params.failures} "
        "-o {output.page} > {log} 2>&1"
