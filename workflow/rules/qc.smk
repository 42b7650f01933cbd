# QC: one self-contained HTML page per subject, one study summary.


def subject_inputs(wildcards):
    hemis = sorted(e["hemi"] for e in good_inputs() if e["subject"] == wildcards.subject)
    return [p for h in hemis for p in hemi_outputs(wildcards.subject, h)]


rule qc:
    input:
        subject_inputs,
    output:
        page=report(
            REPORTS + "/sub-{subject}.html",
            caption="../report/subject.rst",
            category="Subjects",
            labels={"subject": "{subject}"},
        ),
    log:
        OUT + "/logs/qc/sub-{subject}.log",
    benchmark:
        OUT + "/benchmarks/qc/sub-{subject}.tsv"
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    shell:
        "{CORTICONF} qc --derivatives {OUT} --subject {wildcards.subject} "
        "-o {output.page} > {log} 2>&1"


rule summary:
    input:
        pages=subject_pages,
        table=rules.validate.output.table,
    output:
        page=report(
            REPORTS + "/summary.html",
            caption="../report/summary.rst",
            category="Study",
        ),
    params:
        failures=OUT + "/failures",
    log:
        OUT + "/logs/summary.log",
    benchmark:
        OUT + "/benchmarks/summary.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{CORTICONF} summary --derivatives {OUT} --failures {params.failures} "
        "-o {output.page} > {log} 2>&1"
