"""Study summary page: one row per subject and hemisphere, sortable, with a verdict per row.

Columns: verdict (see below), vertices, repairs, genus, mean angle distortion, flipped faces,
share of the vertices the sphere map's flip repair moved,
λ range (per vertex), sulcal fraction (of vertices), Dice vs FreeSurfer ``sulc > 0``,
curvature correlation with FreeSurfer ``curv``, run time. Each number is a key metric of
:func:`corticonf.pipeline.qc.derivatives.load_hemi`, which reads it from the stage's sidecar (the
derivatives module docstring says which field); the summary computes none itself.
Clicking a column header sorts by it (a few lines of inline JavaScript, no CDN). Each row
links to the subject page ``sub-<S>.html#hemi-<H>``.

Verdict
    Each row says pass / review / fail with the reasons (:mod:`corticonf.pipeline.qc.verdict`,
    the one place verdicts are computed): a robust z-score against the batch for angle distortion,
    flipped faces, repairs, sulcal fraction and Dice (when a reference exists), plus hard
    limits (a failed stage, too many flipped faces). The cells that raised a flag are red.
    Buttons above the table show only the rows of one verdict; the verdict column sorts by
    severity. The verdicts are also written beside the page (``verdicts.json``, and
    ``verdicts.js`` which the subject pages read to show theirs at the top). Run time is shown
    but is no flag: it measures the machine, not the subject.

Run time
    The sum over the Snakemake ``benchmark:`` TSV files under ``<derivatives>/benchmarks/``
    (any depth) whose relative path contains both ``sub-<S>`` and ``hemi-<H>`` of the mean of
    their ``s`` column (wall seconds, one line per repeat).

Failures (``--failures DIR``)
    One file per failed subject/hemisphere and stage, written by the workflow
    (``corticonf --record-failure``): ``sub-<S>_hemi-<H>[.<stage>].error.txt`` whose whole text
    is the error message (first line shown, the rest folded), or ``....error.json`` holding
    ``{"stage": ..., "error": ..., "log": <path, optional>}``. Without ``_hemi-<H>`` the record
    marks a whole subject (e.g. its QC page).
"""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

import numpy as np

from corticonf.io.bids import STEM_PATTERN
from corticonf.pipeline.qc import markup
from corticonf.pipeline.qc.derivatives import find_hemis, find_subjects, load_hemi
from corticonf.pipeline.qc.verdict import (
    LEVELS,
    VerdictConfig,
    compute_verdicts,
    explain,
    write_verdicts,
)

#: (key, header, digits); the verdict flags are corticonf.pipeline.qc.verdict.METRICS
COLUMNS = [
    ("vertices", "vertices", 6),
    ("repairs", "repairs", 4),
    ("genus", "genus", 3),
    ("angle_distortion_deg_mean", "angle distortion (deg, mean)", 3),
    ("n_flipped_faces", "flipped faces", 4),
    ("sphere_repair_moved_percent", "flip repair: moved (% of vertices)", 2),
    ("lambda_range", "λ range (min – max)", 3),
    ("sulcal_fraction_vertices", "sulcal fraction", 3),
    ("dice_vs_reference_sulc", "Dice vs sulc", 3),
    ("curv_pearson_r", "r(curv, FS curv)", 3),
    ("run_time_s", "run time (s)", 4),
]


_BENCH_KEY = re.compile(rf"({STEM_PATTERN})_hemi-(L|R)")


def _bench_seconds(derivatives: Path) -> dict[tuple[str, str], float]:
    out: dict[tuple[str, str], float] = {}
    root = derivatives / "benchmarks"
    if not root.is_dir():
        return out
    for p in sorted(root.rglob("*")):
        if not p.is_file() or p.suffix not in (".tsv", ".txt"):
            continue
        m = _BENCH_KEY.search(str(p.relative_to(root)))
        if not m:
            continue
        try:
            with open(p, newline="") as fh:
                secs = [float(r["s"]) for r in csv.DictReader(fh, delimiter="\t") if r.get("s")]
        except (OSError, ValueError, KeyError):
            continue
        if secs:
            key = (m.group(1)[4:], m.group(2))
            out[key] = out.get(key, 0.0) + float(np.mean(secs))
    return out


def collect_rows(derivatives: str | os.PathLike) -> list[dict]:
    """One dict per subject and hemisphere found under ``derivatives`` (see module docstring)."""
    derivatives = Path(derivatives)
    bench = _bench_seconds(derivatives)
    rows = []
    for s in find_subjects(derivatives):
        for h in find_hemis(derivatives, s):
            data = load_hemi(derivatives, s, h)
            row = {"subject": s, "session": _session(s), "hemi": h, **data.metrics}
            row["n_warnings"] = len(data.warnings) + len(data.missing)
            row.update(_sphere_repair(data))
            if (s, h) in bench:
                row["run_time_s"] = bench[(s, h)]
            rows.append(row)
    return rows


def _sphere_repair(data) -> dict:
    """The row's flip-repair keys from the parametrize sidecar's ``metrics.sphere_repair``
    (a sphere map): the share of the vertices it moved (%), the bad faces it left and the
    corner-angle distortion of the faces it touched before and after it (deg)."""
    sc = data.sidecars.get("param_json")
    rep = sc.metrics.sphere_repair if sc is not None else None
    if rep is None:
        return {}
    row = {
        "sphere_repair_moved_percent": 100.0 * float(rep.fraction_moved),
        "sphere_repair_unrepaired": int(rep.n_bad_after),
    }
    given = getattr(rep, "patch_angle_deg_given", None)
    after = getattr(rep, "patch_angle_deg_after", None)
    if given is not None and after is not None and rep.n_vertices_moved:
        # the faces the repair touched, before and after it (older sidecars: not recorded)
        row["sphere_repair_angle_given_deg"] = float(given)
        row["sphere_repair_angle_after_deg"] = float(after)
    return row


def _session(label: str) -> str:
    """The session label of a subject label / stem body (``'01_ses-2'`` -> ``'2'``)."""
    m = re.search(r"_ses-([A-Za-z0-9]+)", label)
    return m.group(1) if m else ""


def read_failures(failures: str | os.PathLike | None) -> list[dict]:
    """Failure records ``{subject, session, hemi, stage, error, log, source}`` from a failures
    directory. ``subject`` is the label with its entities (``'01_ses-2'``); a record of a
    folder or file without a BIDS name (``source-*.error.json``) has ``subject`` empty and its
    path in ``source``."""
    if failures is None:
        return []
    root = Path(failures)
    if not root.is_dir():
        from corticonf.errors import SurfaceInputError

        raise SurfaceInputError(root, "failures directory not found")
    out = []
    pat = re.compile(
        rf"^(?:({STEM_PATTERN})|source-[A-Za-z0-9]+)(?:_hemi-(L|R))?(?:\.([a-z_]+))?"
        r"\.error\.(txt|json)$"
    )
    for p in sorted(root.iterdir()):
        m = pat.match(p.name)
        if not m:
            continue
        subject = m.group(1)[4:] if m.group(1) else ""
        rec = {
            "subject": subject,
            "session": _session(subject),
            "hemi": m.group(2) or "",
            "stage": m.group(3) or "",
            "error": "",
            "log": "",
            "source": "",
        }
        try:
            text = p.read_text(errors="replace")
        except OSError as exc:
            text = f"unreadable failure record: {exc}"
        if m.group(4) == "json":
            try:
                payload = json.loads(text)
                if not isinstance(payload, dict):
                    raise ValueError("not a JSON object")
                rec.update(
                    {k: str(payload.get(k, "")) for k in ("stage", "error", "log", "source")}
                )
            except ValueError as exc:
                rec["error"] = f"unreadable failure record {p.name}: {exc}"
        else:
            rec["error"] = text.strip()
        out.append(rec)
    return out


def read_inputs(derivatives: str | os.PathLike) -> list:
    """The validation table ``<derivatives>/inputs.json`` (:mod:`corticonf.pipeline.sidecars`
    ``validate`` records), or ``[]`` when there is none or it is unreadable."""
    from corticonf.pipeline import sidecars

    path = Path(derivatives) / "inputs.json"
    if not path.is_file():
        return []
    try:
        return list(sidecars.read(path, "validate").inputs or [])
    except sidecars.SidecarReadError:
        return []


def unaccounted(inputs: list, rows: list[dict], failures: list[dict]) -> list[dict]:
    """A failure record for every hemisphere that validation passed but that has neither
    outputs nor a failure record (a job that never ran, or was killed): nothing goes missing
    from the summary without a word."""
    seen = {(r["subject"], r["hemi"]) for r in rows}
    seen |= {(f["subject"], f["hemi"]) for f in failures}
    seen |= {(f["subject"], "") for f in failures if not f["hemi"]}
    out = []
    for e in inputs:
        if not e.ok or not e.stem:
            continue
        label = e.stem[4:]
        if (label, e.hemi) in seen or (label, "") in seen:
            continue
        out.append(
            {
                "subject": label,
                "session": _session(label),
                "hemi": e.hemi,
                "stage": "",
                "error": "validated but no outputs and no failure record: its jobs did not "
                "run or were killed (rerun the workflow)",
                "log": "",
                "source": e.source or "",
            }
        )
    return out


_SORT_JS = """
document.querySelectorAll('th.sortable').forEach(function(th){
  th.addEventListener('click', function(){
    var table = th.closest('table'), body = table.tBodies[0];
    var idx = Array.prototype.indexOf.call(th.parentNode.children, th);
    var asc = th.dataset.order !== 'asc';
    th.parentNode.querySelectorAll('th').forEach(function(o){ delete o.dataset.order; });
    th.dataset.order = asc ? 'asc' : 'desc';
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function(a, b){
      var x = a.cells[idx].dataset.value, y = b.cells[idx].dataset.value;
      var fx = parseFloat(x), fy = parseFloat(y), r;
      if (isNaN(fx) && isNaN(fy)) { r = x.localeCompare(y); }
      else if (isNaN(fx)) { return 1; } else if (isNaN(fy)) { return -1; }
      else { r = fx - fy; }
      return asc ? r : -r;
    });
    rows.forEach(function(r){ body.appendChild(r); });
  });
});
document.querySelectorAll('#verdict-filter button').forEach(function(b){
  b.addEventListener('click', function(){
    var want = b.dataset.filter, shown = 0;
    document.querySelectorAll('#verdict-filter button').forEach(function(o){
      o.classList.toggle('active', o === b);
    });
    document.querySelectorAll('#summary tbody tr').forEach(function(r){
      var show = want === 'all' || r.dataset.verdict === want;
      r.hidden = !show; shown += show ? 1 : 0;
    });
    document.getElementById('n-shown').textContent = shown;
  });
});
"""


def _why_flagged(verdict, key: str) -> str:
    """The hover text of a flagged cell: its robust z, or the hard limit it crossed."""
    z = verdict.z.get(key)
    return f"robust z = {z:.2f}" if z is not None else "over a hard limit"


def _score_value(row: dict, key: str) -> float:
    if key == "lambda_range":
        lo, hi = row.get("vertex_lambda_min"), row.get("vertex_lambda_max")
        if lo and hi and lo > 0 and hi > 0:
            return float(np.log10(hi / lo))
        return np.nan
    v = row.get(key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else np.nan


def summary_report(
    rows: list[dict],
    output: str | os.PathLike,
    failures: list[dict] | None = None,
    pages_dir: str | os.PathLike | None = None,
    derivatives: str | os.PathLike | None = None,
    input_warnings: list[tuple[str, str, str]] | None = None,
    verdict_config: VerdictConfig | None = None,
) -> Path:
    """Write the study summary page from ``rows`` (as :func:`collect_rows` returns), and the
    verdicts beside it (``verdicts.json`` and ``verdicts.js``,
    :func:`corticonf.pipeline.qc.verdict.write_verdicts`).

    Parameters
    ----------
    rows : list of dict
        Each with ``subject``, ``hemi`` and any of the :data:`COLUMNS` keys.
    output : path
        HTML file to write.
    failures : list of dict, optional
        From :func:`read_failures`.
    pages_dir : path, optional
        Where the subject pages ``sub-<S>.html`` are (default: beside ``output``); links are
        relative to ``output``.
    derivatives : path, optional
        Shown in the header.
    input_warnings : list of (subject, hemi, warning), optional
        What validation dropped (a reference map) without failing the hemisphere.
    verdict_config : VerdictConfig, optional
        Thresholds of the verdicts (default: :class:`corticonf.pipeline.qc.verdict.VerdictConfig`).
    """
    from corticonf.io import atomic_path

    output = Path(output)
    pages_dir = Path(pages_dir) if pages_dir is not None else output.parent
    failures = failures or []
    rows = sorted(rows, key=lambda r: (str(r["subject"]), str(r["hemi"])))
    study = compute_verdicts(rows, failures, verdict_config)
    sessions = any(r.get("session") for r in rows) or any(f.get("session") for f in failures)
    head = "".join(
        f'<th class="sortable">{markup.esc(h)}</th>'
        for h in [
            "subject",
            *(["session"] if sessions else []),
            "hemi",
            "verdict",
            *[c[1] for c in COLUMNS],
            "warnings",
        ]
    )
    body = []
    n_partial = 0
    failed = failed_units(failures)
    for r in rows:
        s, h = str(r["subject"]), str(r["hemi"])
        v = study.rows[(s, h)]
        href = os.path.relpath(pages_dir / f"sub-{s}.html", output.parent).replace(os.sep, "/")
        cells = [
            f'<td data-value="{markup.esc(s)}"><a href="{markup.esc(href)}#hemi-{markup.esc(h)}">'
            f"sub-{markup.esc(s)}</a></td>",
        ]
        if sessions:
            ses = str(r.get("session") or "")
            cells.append(f'<td data-value="{markup.esc(ses)}">{markup.esc(ses)}</td>')
        cells.append(f'<td data-value="{markup.esc(h)}">{markup.esc(h)}</td>')
        # (a pass says why only on hover: 400 rows of the same words slow the page down)
        why = f' <span class="why">{markup.esc(v.text())}</span>' if v.reasons else ""
        cells.append(
            f'<td class="verdict verdict-{v.level}" data-value="{v.rank}" '
            f'title="{markup.esc(v.text())}"><b>{v.level}</b>{why}</td>'
        )
        for key, _, digits in COLUMNS:
            sv = _score_value(r, key)
            if key == "lambda_range":
                lo, hi = r.get("vertex_lambda_min"), r.get("vertex_lambda_max")
                text = "" if lo is None else f"{lo:.3g} – {hi:.3g}"
            else:
                text = markup.fmt(r.get(key), digits)
            dv = "" if not np.isfinite(sv) else repr(sv)
            if key in v.flags:
                cells.append(
                    f'<td class="num outlier" title="{_why_flagged(v, key)}" '
                    f'data-value="{markup.esc(dv)}">{markup.esc(text)}</td>'
                )
            else:
                cells.append(
                    f'<td class="num" data-value="{markup.esc(dv)}">{markup.esc(text)}</td>'
                )
        nw = r.get("n_warnings", "")
        cells.append(f'<td class="num" data-value="{markup.esc(nw)}">{markup.esc(nw)}</td>')
        cls = "subject"
        if (s, h) in failed:
            cls += " failed-row"  # outputs of the stages before the one that failed
            n_partial += 1
        body.append(
            f'<tr class="{cls}" data-verdict="{v.level}" '
            f'data-subject="sub-{markup.esc(s)} hemi-{markup.esc(h)}">' + "".join(cells) + "</tr>"
        )
    counts = study.counts()
    n_subj = len({str(r["subject"]).split("_")[0] for r in rows})
    n_units = len({r["subject"] for r in rows})
    n_failed = len(failed)
    partial = f" ({n_partial} of them incomplete: failed, listed below)" if n_partial else ""
    what = f"{n_subj} subjects" + (f" ({n_units} sessions / runs)" if n_units != n_subj else "")
    buttons = [f'<button type="button" data-filter="all" class="active">all ({len(rows)})</button>']
    buttons += [
        f'<button type="button" data-filter="{lv}" class="f-{lv}">{lv} ({counts[lv]})</button>'
        for lv in LEVELS
    ]
    small = "" if study.calibrated else ' class="warn" id="small-batch"'
    parts = [
        '<section id="table"><h2>Subjects</h2>',
        f"<p>{len(rows)} hemispheres of {what}{partial}; verdicts: "
        + ", ".join(f'<span id="n-{lv}">{counts[lv]}</span> {lv}' for lv in LEVELS)
        + f'; <span id="n-failed">{n_failed}</span> failed (hemispheres, or folders and '
        "requested subjects that could not be processed, listed below). Click a column header "
        "to sort.</p>",
        f"<p{small}>{markup.esc(explain(study))}</p>",
        '<p class="caption">Red cells: the value that raised a flag (hover: its robust z). '
        "Dice: sulci mask vs FreeSurfer sulc &gt; 0. Run time: sum of the Snakemake benchmark "
        "TSVs for the subject and hemisphere (shown, not a flag). Verdicts also in "
        '<a href="verdicts.json">verdicts.json</a>.</p>',
        '<p id="verdict-filter">show: ' + " ".join(buttons) + ' · <span id="n-shown">'
        f"{len(rows)}</span> rows shown</p>",
        f'<table id="summary"><thead><tr>{head}</tr></thead><tbody>',
        "".join(body),
        "</tbody></table></section>",
        '<section id="failures"><h2>Failed subjects</h2>',
    ]
    if failures:
        frows = []
        for f in failures:
            err = f["error"]
            first, _, rest = err.partition("\n")
            detail = f"<details><pre>{markup.esc(rest)}</pre></details>" if rest.strip() else ""
            who = f"sub-{f['subject']}" if f["subject"] else f.get("source", "")
            ses = f"<td>{markup.esc(f.get('session', ''))}</td>" if sessions else ""
            frows.append(
                f'<tr class="failure"><td>{markup.esc(who)}</td>{ses}'
                f"<td>{markup.esc(f['hemi'])}</td><td>{markup.esc(f['stage'])}</td>"
                f"<td>{markup.esc(first)}{detail}</td><td>{markup.esc(f['log'])}</td></tr>"
            )
        sh = "<th>session</th>" if sessions else ""
        parts.append(
            f'<table id="failed"><tr><th>subject</th>{sh}<th>hemi</th><th>stage</th>'
            "<th>error</th><th>log</th></tr>" + "".join(frows) + "</table>"
        )
    else:
        parts.append('<p class="ok">no failures recorded</p>')
    parts.append("</section>")
    if input_warnings:
        items = "".join(
            f'<li class="warn">sub-{markup.esc(s)} hemi-{markup.esc(h)}: {markup.esc(w)}</li>'
            for s, h, w in input_warnings
        )
        parts.append(
            '<section id="input-warnings"><h2>Input warnings</h2><p>Processed, without what '
            f'is named here:</p><ul id="input-warning-list">{items}</ul></section>'
        )
    parts.append(
        '<section id="about"><h2>About</h2>'
        + markup.table(markup.versions(), ["package", "version"])
        + "</section>"
    )
    sub = "Study summary" + (f" of {os.path.abspath(derivatives)}" if derivatives else "")
    html = markup.page(
        "corticonf QC: study summary",
        sub,
        [("table", "subjects"), ("failures", "failures"), ("about", "about")],
        "".join(parts),
        script=_SORT_JS,
    )
    write_verdicts(study, output.parent)
    with atomic_path(output) as tmp:
        Path(tmp).write_text(html, encoding="utf-8")
    return output


def study_summary(
    derivatives: str | os.PathLike,
    output: str | os.PathLike,
    failures: str | os.PathLike | None = None,
    pages_dir: str | os.PathLike | None = None,
    verdict_config: VerdictConfig | None = None,
) -> Path:
    """Collect every subject/hemisphere under ``derivatives`` and write the summary page
    (and the verdicts beside it)."""
    root = Path(derivatives)
    if not root.is_dir():
        from corticonf.errors import SurfaceInputError

        raise SurfaceInputError(root, "derivatives directory not found")
    rows = collect_rows(root)
    inputs = read_inputs(root)
    recorded = read_failures(failures)
    recorded += unaccounted(inputs, rows, recorded)
    warnings = [(e.stem[4:], e.hemi, w) for e in inputs if e.stem for w in (e.warnings or [])]
    return summary_report(
        rows,
        output,
        recorded,
        pages_dir,
        derivatives=root,
        input_warnings=warnings,
        verdict_config=verdict_config,
    )


def failed_units(failures: list[dict]) -> set[tuple[str, str]]:
    """Distinct failed things: (subject label, hemi) or ('', source) for a refused folder
    (several stages' records of one hemisphere count once)."""
    return {(f["subject"], f["hemi"]) if f["subject"] else ("", f["source"]) for f in failures}
