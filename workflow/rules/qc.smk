# QC: one self-contained HTML page per subject (per session when there are sessions), one
# study summary with a verdict per subject (its verdicts.js is read by the subject pages).


# the summary's verdict options from config qc: verdict: (the onerror summary uses them too)
_VERDICT = config["qc"]["verdict"]
VERDICT_OPTIONS = " ".join(
    [
        f"--review-z {_VERDICT['review_z']} --fail-z {_VERDICT['fail_z']}",
        f"--min-subjects {_VERDICT['min_subjects']}",
        f"--max-flipped-faces {_VERDICT['max_flipped_faces']}",
        *[f"--min-spread {q(f'{k}={x}')}" for k, x in sorted(_VERDICT["min_spread"].items())],
    ]
)


rule qc:
    input:
        subject_inputs,
    output:
        page=report(
            f"{REPORTS}/{{stem}}.html",
            caption="../report/subject.rst",
            category="Subjects",
            labels={"subject": "{stem}", "page": "QC page"},
        ),
        figures=report(
            directory(f"{REPORTS}/{{stem}}/figures"),
            patterns=["{name}.png"],
            caption="../report/figures.rst",
            category="Figures",
            subcategory="{stem}",
        ),
    params:
        cli=stage_cli,
        # <OUT>/sub-01[/ses-2]/anat/<file> -> <OUT>
        derivatives=lambda wc, input: q(
            os.path.normpath(
                os.path.join(
                    os.path.dirname(input[0]), *[".."] * (stem_folder(wc.stem).count("/") + 2)
                )
            )
        ),
        failures=q(FAILURES),
        summary=q(f"{REPORTS}/summary.html"),
        size=config["qc"]["size"],
    log:
        f"{OUT}/logs/qc/{{stem}}.log",
    benchmark:
        f"{OUT}/benchmarks/qc/{{stem}}.tsv"
    conda:
        ENV
    # with both hemisphere chains: one group (one cluster job) per subject / session
    group:
        "subject"
    priority: 1
    threads: 2
    resources:
        mem_mb=scaled_mem("qc", subject_vertices),
        runtime=scaled_runtime("qc", subject_vertices),
    shell:
        "{params.cli} qc --derivatives {params.derivatives} --subject {wildcards.stem} "
        "-o {output.page:q} --figures-dir {output.figures:q} --jobs {threads} "
        "--size {params.size} --failures {params.failures} --summary {params.summary} "
        "> {log:q} 2>&1"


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
        verdicts=f"{REPORTS}/verdicts.json",
        verdicts_js=f"{REPORTS}/verdicts.js",
    params:
        cli=CORTICONF,
        derivatives=lambda wc, input: q(os.path.dirname(input.table)),
        failures=q(FAILURES),
        verdict=VERDICT_OPTIONS,
    log:
        f"{OUT}/logs/summary.log",
    benchmark:
        f"{OUT}/benchmarks/summary.tsv"
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=scaled_mem("summary", largest_hemi_vertices),
        runtime=scaled_runtime("summary", study_vertices),
    shell:
        "{params.cli} summary --derivatives {params.derivatives} --failures {params.failures} "
        "{params.verdict} -o {output.page:q} > {log:q} 2>&1"
