"""A verdict per subject: pass / review / fail, calibrated on the study, with its reasons.

The one place where verdicts are computed. The study summary (:mod:`corticonf.pipeline.qc.summary`)
calls :func:`compute_verdicts` on its rows and failure records and writes the result beside its
page (:func:`write_verdicts`: ``verdicts.json`` for programs, ``verdicts.js`` for the subject
pages, which show their subject's verdict at the top from it).

Study-calibrated flags
    For each metric of :data:`METRICS` a robust z-score against the batch,
    ``z = (x - median) / max(1.4826 MAD, min_spread)`` (:func:`corticonf.mesh.stats.robust_z`,
    Iglewicz & Hoaglin 1993) over every row with a value; one-sided where only one direction is
    bad (more angle distortion, more flipped faces, more repairs, a lower Dice), two-sided for
    the sulcal fraction. ``|z| > review_z``: review; ``> fail_z``: fail. ``min_spread`` is a
    floor on the scale in the metric's units: when the batch hardly varies (all 0 repairs:
    MAD 0) a difference smaller than the spread between ordinary subjects is not an outlier.
    A metric with fewer than ``min_subjects`` values is not scored: the median and MAD of a
    handful of values say nothing about a study, and the hard limits alone decide.
Hard limits (any batch size)
    A failed stage (a failure record for the hemisphere) and more than ``max_flipped_faces``
    flipped faces in the conformal map: fail. A flip repair of the sphere map that moved more
    than ``max_sphere_repair_percent`` of the vertices, left flipped or collapsed faces it
    could not repair, or left the faces it touched further from conformal than it found them
    (parametrize ``metrics.sphere_repair``): review (the map is then not
    conformal there; calibrated in ``reports/conformal_native.md`` "Flip repair").
Not flags
    Run time is shown on the summary but measures the machine (load, cores, other jobs), not
    the subject. Mission targets (the 1.5 deg angle, Dice 0.85 of the issues) are goals for
    the method, not thresholds for a subject.

The defaults are calibrated on perturbed copies of the sample (``benchmarks/bench_study.py``,
``reports/batch.md`` "Verdicts").
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from corticonf.mesh.stats import robust_z

#: verdicts, best first (the rank is the sort key on the summary)
LEVELS = ("pass", "review", "fail")

#: row key -> (label, unit, side): 'high' = only large values are bad, 'low' = only small,
#: 'both' = either way
METRICS: dict[str, tuple[str, str, str]] = {
    "angle_distortion_deg_mean": ("angle distortion", "deg", "high"),
    "n_flipped_faces": ("flipped faces", "", "high"),
    "repairs": ("repairs", "", "high"),
    "sulcal_fraction_vertices": ("sulcal fraction", "", "both"),
    "dice_vs_reference_sulc": ("Dice vs sulc", "", "low"),
}

#: floors on the robust scale (metric units): the SD of each metric across 13 perturbed
#: copies of the sample (benchmarks/bench_study.py --calibrate, reports/batch.md "Verdicts");
#: counts: 1 (none of the copies had a repair or a flipped face)
DEFAULT_MIN_SPREAD: dict[str, float] = {
    "angle_distortion_deg_mean": 0.05,
    "n_flipped_faces": 1.0,
    "repairs": 1.0,
    "sulcal_fraction_vertices": 0.03,
    "dice_vs_reference_sulc": 0.025,
}


#: hard limit on the share of the vertices (%) that the sphere map's flip repair may move
#: before the row is reviewed: between the clean meshes (at most 0.012 %: tvb-data's cortex)
#: and a 0.1 mm tangent jitter of it (2.6 %); reports/conformal_native.md "Flip repair"
MAX_SPHERE_REPAIR_PERCENT = 0.5


@dataclass(frozen=True)
class VerdictConfig:
    """Thresholds of the verdict (the workflow's ``qc: verdict:`` config)."""

    review_z: float = 3.5
    fail_z: float = 7.0
    min_subjects: int = 5
    max_flipped_faces: int = 10
    max_sphere_repair_percent: float = MAX_SPHERE_REPAIR_PERCENT
    min_spread: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_MIN_SPREAD))

    def __post_init__(self) -> None:
        if not (np.isfinite(self.review_z) and self.review_z > 0):
            raise ValueError(f"review_z must be > 0, got {self.review_z}")
        if not (np.isfinite(self.fail_z) and self.fail_z >= self.review_z):
            raise ValueError(f"fail_z must be >= review_z ({self.review_z}), got {self.fail_z}")
        if isinstance(self.min_subjects, bool) or int(self.min_subjects) != self.min_subjects:
            raise ValueError(f"min_subjects must be an integer, got {self.min_subjects!r}")
        if self.min_subjects < 3:
            raise ValueError(f"min_subjects must be >= 3, got {self.min_subjects}")
        if self.max_flipped_faces < 0:
            raise ValueError(f"max_flipped_faces must be >= 0, got {self.max_flipped_faces}")
        cap = self.max_sphere_repair_percent
        if not (np.isfinite(cap) and cap >= 0):
            raise ValueError(
                f"max_sphere_repair_percent must be >= 0, got {self.max_sphere_repair_percent}"
            )
        for k, v in self.min_spread.items():
            if k not in METRICS:
                raise ValueError(f"min_spread: unknown metric {k!r}; known: {', '.join(METRICS)}")
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"min_spread[{k!r}] must be >= 0, got {v}")


@dataclass
class Verdict:
    """One row's (or subject's) verdict: ``level`` in :data:`LEVELS` and why (each reason
    ends with the level it raised, ``'... [review]'``)."""

    level: str = "pass"
    reasons: list[str] = field(default_factory=list)
    z: dict[str, float] = field(default_factory=dict)
    #: the row keys that raised a flag (:data:`METRICS` keys, or a hard limit's key)
    flags: set[str] = field(default_factory=set)

    def raise_to(self, level: str, reason: str) -> None:
        if LEVELS.index(level) > LEVELS.index(self.level):
            self.level = level
        self.reasons.append(f"{reason} [{level}]")

    @property
    def rank(self) -> int:
        return LEVELS.index(self.level)

    def text(self) -> str:
        """The reasons in one line ('within the study' when there are none)."""
        return "; ".join(self.reasons) if self.reasons else "within the study on every flag"


@dataclass
class StudyVerdicts:
    """What :func:`compute_verdicts` returns."""

    config: VerdictConfig
    rows: dict[tuple[str, str], Verdict]
    subjects: dict[str, Verdict]
    scored: dict[str, int]  # metric -> number of values (scored when >= min_subjects)
    n_rows: int

    @property
    def calibrated(self) -> bool:
        """Whether any metric had enough values to be scored against the batch."""
        return any(n >= self.config.min_subjects for n in self.scored.values())

    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(LEVELS, 0)
        for v in self.rows.values():
            out[v.level] += 1
        return out


def _value(row: dict, key: str) -> float:
    v = row.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        return np.nan
    return float(v)


def compute_verdicts(
    rows: list[dict], failures: list[dict] | None = None, config: VerdictConfig | None = None
) -> StudyVerdicts:
    """Verdicts of every row (subject, hemisphere) and subject (see the module docstring).

    Parameters
    ----------
    rows : list of dict
        The summary's rows (:func:`corticonf.pipeline.qc.summary.collect_rows`): ``subject``,
        ``hemi`` and the metric keys of :data:`METRICS` where known.
    failures : list of dict, optional
        Failure records (:func:`corticonf.pipeline.qc.summary.read_failures`): a record for a row's
        hemisphere (or its whole subject) fails it; a failed hemisphere without outputs fails
        its subject.
    config : VerdictConfig, optional

    Returns
    -------
    StudyVerdicts
    """
    config = config or VerdictConfig()
    failures = failures or []
    keys = [(str(r["subject"]), str(r["hemi"])) for r in rows]
    out = {k: Verdict() for k in keys}
    scored = {}
    for key, (label, unit, side) in METRICS.items():
        vals = np.array([_value(r, key) for r in rows], dtype=np.float64)
        n = int(np.isfinite(vals).sum())
        scored[key] = n
        if n < config.min_subjects:
            continue
        z = robust_z(vals, min_scale=config.min_spread.get(key, 0.0))
        med = float(np.median(vals[np.isfinite(vals)]))
        for k, x, zi in zip(keys, vals, z, strict=True):
            if not np.isfinite(zi):
                continue
            out[k].z[key] = float(zi)
            bad = zi if side == "high" else -zi if side == "low" else abs(zi)
            if bad > config.review_z:
                level = "fail" if bad > config.fail_z else "review"
                u = f" {unit}" if unit else ""
                out[k].flags.add(key)
                out[k].raise_to(
                    level,
                    f"{label} {x:.4g}{u} (study median {med:.4g}{u}, robust z = {zi:+.1f})",
                )
    for k, r in zip(keys, rows, strict=True):
        flips = _value(r, "n_flipped_faces")
        if np.isfinite(flips) and flips > config.max_flipped_faces:
            out[k].flags.add("n_flipped_faces")
            out[k].raise_to(
                "fail", f"{int(flips)} flipped faces (hard limit {config.max_flipped_faces})"
            )
        moved = _value(r, "sphere_repair_moved_percent")
        if np.isfinite(moved) and moved > config.max_sphere_repair_percent:
            out[k].flags.add("sphere_repair_moved_percent")
            out[k].raise_to(
                "review",
                f"the flip repair of the sphere map moved {moved:.3g} % of the vertices (limit "
                f"{config.max_sphere_repair_percent:g} %): not conformal there",
            )
        left = _value(r, "sphere_repair_unrepaired")
        if np.isfinite(left) and left > 0:
            out[k].raise_to(
                "review", f"the flip repair of the sphere map left {int(left)} bad faces"
            )
        given = _value(r, "sphere_repair_angle_given_deg")
        after = _value(r, "sphere_repair_angle_after_deg")
        if np.isfinite(given) and np.isfinite(after) and after > given:
            out[k].flags.add("sphere_repair_angle_after_deg")
            out[k].raise_to(
                "review",
                f"the flip repair of the sphere map raised the angle distortion of the faces "
                f"it touched ({given:.3g} -> {after:.3g} deg): not conformal there",
            )
    by_unit: dict[tuple[str, str], list[dict]] = {}
    for f in failures:
        if f.get("subject"):
            by_unit.setdefault((f["subject"], f.get("hemi", "")), []).append(f)
    for (s, h), v in out.items():
        for f in by_unit.get((s, h), []) + by_unit.get((s, ""), []):
            first = str(f.get("error", "")).partition("\n")[0]
            stage = f.get("stage") or "a stage"
            v.raise_to("fail", f"{stage} failed: {first}")
    subjects: dict[str, Verdict] = {}
    for (s, h), v in sorted(out.items()):
        sv = subjects.setdefault(s, Verdict())
        for reason in v.reasons:
            why, _, level = reason.rpartition(" [")
            sv.raise_to(level.rstrip("]"), f"hemi-{h} {why}")
    for (s, h), fs in sorted(by_unit.items()):
        if (s, h) in out or (h == "" and any(k[0] == s for k in out)):
            continue
        sv = subjects.setdefault(s, Verdict())
        for f in fs:
            first = str(f.get("error", "")).partition("\n")[0]
            where = f"hemi-{h} " if h else ""
            sv.raise_to("fail", f"{where}{f.get('stage') or 'a stage'} failed: {first}")
    return StudyVerdicts(config, out, subjects, scored, len(rows))


def explain(study: StudyVerdicts) -> str:
    """One paragraph (plain text) saying how the verdicts were decided for this study."""
    c = study.config
    hard = (
        f"hard limits (any batch): a failed stage, more than {c.max_flipped_faces} flipped "
        "faces: fail; a sphere flip repair that moved more than "
        f"{c.max_sphere_repair_percent:g} % of the vertices, left bad faces or raised the "
        "angle distortion of the faces it touched: review."
    )
    if not study.calibrated:
        return (
            f"Small batch: {study.n_rows} rows, fewer than {c.min_subjects} with each metric, "
            "so a robust z against the batch would be meaningless; verdicts use the hard "
            f"limits only. {hard[0].upper()}{hard[1:]}"
        )
    parts = []
    for key, (label, _, side) in METRICS.items():
        n = study.scored.get(key, 0)
        how = {"high": "high", "low": "low", "both": "either way"}[side]
        parts.append(
            f"{label} ({how}, {n} values)"
            if n >= c.min_subjects
            else f"{label} (not scored: {n} values < {c.min_subjects})"
        )
    return (
        "Study-calibrated flags: robust z = (x − median) / max(1.4826 MAD, spread floor) "
        f"against this batch; |z| > {c.review_z:g}: review, > {c.fail_z:g}: fail; for "
        + ", ".join(parts)
        + f". Plus {hard} Run time is shown but is no flag (it measures the machine); "
        "mission targets are not thresholds."
    )


def to_json(study: StudyVerdicts) -> dict:
    """The verdicts as a JSON-able dict (what :func:`write_verdicts` writes)."""
    return {
        "config": asdict(study.config),
        "calibrated": study.calibrated,
        "explanation": explain(study),
        "scored": study.scored,
        "counts": study.counts(),
        "rows": [
            {"subject": s, "hemi": h, "verdict": v.level, "reasons": v.reasons, "z": v.z}
            for (s, h), v in sorted(study.rows.items())
        ],
        "subjects": {
            s: {"verdict": v.level, "reasons": v.reasons} for s, v in sorted(study.subjects.items())
        },
    }


#: the JavaScript global that ``verdicts.js`` sets (read by the subject pages)
JS_GLOBAL = "corticonfVerdicts"


def write_verdicts(study: StudyVerdicts, directory: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``verdicts.json`` and ``verdicts.js`` (the same data, as a script setting
    ``window.corticonfVerdicts``, which a page opened from disk can load) into ``directory``."""
    from corticonf.io import atomic_path

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    payload = json.dumps(to_json(study), indent=1, sort_keys=True)
    paths = (d / "verdicts.json", d / "verdicts.js")
    with atomic_path(paths[0]) as tmp:
        Path(tmp).write_text(payload + "\n", encoding="utf-8")
    # </script> cannot occur: json.dumps of our strings, and "<" escaped anyway
    script = payload.replace("<", "\\u003c")
    with atomic_path(paths[1]) as tmp:
        Path(tmp).write_text(f"window.{JS_GLOBAL} = {script};\n", encoding="utf-8")
    return paths


def read_verdicts(path: str | os.PathLike) -> dict:
    """``verdicts.json`` as written by :func:`write_verdicts`."""
    return json.loads(Path(path).read_text(encoding="utf-8"))


_BANNER_JS = """
(function(){
  var el = document.getElementById('verdict-banner');
  var all = window.%(glob)s, label = %(label)s;
  var v = all && all.subjects ? all.subjects[label] : null;
  if (!v) { return; }
  el.className = 'verdict-banner verdict-' + v.verdict;
  el.dataset.verdict = v.verdict;
  el.textContent = '';
  var b = document.createElement('b');
  b.textContent = v.verdict;
  el.appendChild(b);
  el.appendChild(document.createTextNode(' study verdict of sub-' + label +
    ' (from the study summary; the same as its rows there)'));
  var ul = document.createElement('ul');
  (v.reasons.length ? v.reasons : ['within the study on every flag']).forEach(function(r){
    var li = document.createElement('li'); li.textContent = r; ul.appendChild(li);
  });
  el.appendChild(ul);
  var p = document.createElement('p');
  p.className = 'caption'; p.textContent = all.explanation || '';
  el.appendChild(p);
})();
"""


def banner_html(label: str, script_href: str) -> str:
    """The verdict banner of a subject page: filled in the browser from ``verdicts.js``
    (``script_href``, relative to the page) so that it always shows the summary's verdict,
    whichever page was written first; until the summary exists it says so."""
    from corticonf.pipeline.qc import markup

    js = _BANNER_JS % {"glob": JS_GLOBAL, "label": json.dumps(label).replace("<", "\\u003c")}
    return (
        '<div id="verdict-banner" class="verdict-banner" data-verdict="">study verdict: not '
        "available yet (the study summary writes it, in verdicts.js beside summary.html)</div>"
        f'<script src="{markup.esc(script_href)}"></script><script>{js}</script>'
    )
