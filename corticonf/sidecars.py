"""The JSON sidecar of every stage: one declaration of each field (name, type, unit, meaning).

Stages write their sidecar through :func:`write`, which refuses a field this module does not
declare and a declared, required field that is missing, and writes atomically. QC and the study
summary read through :func:`read`, which checks the file against the same declaration and
returns a :class:`Record` holding the declared fields only: reading an undeclared name raises,
so no reader guesses a key. The reference table of every field is ``docs/SIDECARS.md``,
generated from :data:`STAGES` (``python -m corticonf.sidecars > docs/SIDECARS.md``; a test
checks that it is current).

Types: ``str``, ``int``, ``float`` (an int is accepted), ``bool``, ``list[T]``, ``dict``
(free-form, described by its owner, e.g. :func:`corticonf.surface.topology`), ``dict[str, int]``
and ``record`` / ``list[record]`` (nested declared fields). ``| null``: the value may be
``null``. Optional fields may be absent; reading one that is absent gives ``None``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from corticonf.errors import SurfaceInputError


class SidecarSchemaError(TypeError):
    """A stage tried to write a sidecar that does not match its declaration (a bug)."""


class SidecarReadError(SurfaceInputError):
    """A sidecar file that is unreadable or does not match its stage's declaration."""


@dataclass(frozen=True)
class Field:
    """One sidecar field.

    ``type``: see the module docstring; ``fields``: the nested declaration of a ``record`` or
    ``list[record]``; ``required``: must be present; ``null``: may be ``null``.
    """

    name: str
    type: str
    unit: str
    meaning: str
    required: bool = True
    null: bool = False
    fields: tuple[Field, ...] = ()


def _f(name, type, unit, meaning, *, optional=False, null=False, fields=()):
    return Field(name, type, unit, meaning, not optional, null, tuple(fields))


# --- the fields shared by several stages ----------------------------------------------------

_GENERATED_BY = _f(
    "GeneratedBy",
    "record",
    "",
    "the program that wrote the file (BIDS derivatives)",
    fields=(
        _f("Name", "str", "", "'corticonf <stage>'"),
        _f("Version", "str", "", "corticonf version"),
    ),
)
_SOURCES = _f("Sources", "list[str]", "", "the input files, as given on the command line")
_SECONDS = _f("seconds", "float", "s", "wall time of the stage's computation (no file I/O)")
_ENERGY = _f(
    "energy",
    "list[float]",
    "model energy",
    "the discrete energy after each iteration (empty when the model did not run)",
)


def _grid_fields(optional: bool) -> tuple[Field, ...]:
    """The grid a model stage ran on (``corticonf.cli._models.grid_summary``)."""
    return (
        _f("atlas_kind", "str", "", "chart atlas: 'sphere', 'disk' or 'torus'", optional=optional),
        _f(
            "grid_shapes",
            "list[list[int]]",
            "cells",
            "[rows, columns] of each chart grid",
            optional=optional,
        ),
        _f(
            "grid_cells_inside",
            "int",
            "cells",
            "grid cells inside the charts' owned regions, all charts",
            optional=optional,
        ),
        _f(
            "grid_spec",
            "dict",
            "",
            "the grid specification the atlas was built from (corticonf.transfer)",
            optional=True,
        ),
    )


def _curv_stats(prefix: str = "") -> tuple[Field, ...]:
    return (
        _f("min", "float", "1/mm", f"smallest {prefix}value"),
        _f("max", "float", "1/mm", f"largest {prefix}value"),
        _f("mean", "float", "1/mm", f"mean {prefix}value (over vertices)"),
        _f("std", "float", "1/mm", f"standard deviation of the {prefix}values"),
        _f("fraction_positive", "float", "1", f"fraction of vertices with a {prefix}value > 0"),
    )


# --- one declaration per stage --------------------------------------------------------------

CLEAN = (
    _SOURCES,
    _GENERATED_BY,
    _f(
        "parameters",
        "record",
        "",
        "the repair options (corticonf.clean.clean_surface)",
        fields=(
            _f("max_hole_edges", "int", "edges", "holes with at most this many edges are closed"),
            _f(
                "min_component_fraction",
                "float",
                "1",
                "pieces with fewer faces than this fraction of the largest are removed",
            ),
            _f("repair_orientation", "bool", "", "faces were oriented coherently and outward"),
        ),
    ),
    _f(
        "metrics",
        "record",
        "",
        "summary of the repair",
        fields=(
            _f("unchanged", "bool", "", "the output is the input (same vertices, same order)"),
            _f("n_vertices_input", "int", "vertices", "vertices of the input surface"),
            _f("n_vertices_clean", "int", "vertices", "vertices of the cleaned surface"),
            _f("n_faces_input", "int", "faces", "faces of the input surface"),
            _f("n_faces_clean", "int", "faces", "faces of the cleaned surface"),
            _f("genus_before", "int", "", "genus of the input surface", null=True),
            _f("genus_after", "int", "", "genus of the cleaned surface", null=True),
            _SECONDS,
        ),
    ),
    _f(
        "changes",
        "dict[str, int]",
        "count",
        "{repair: number of vertices / faces / components / holes it changed}",
    ),
    _f(
        "steps",
        "list[record]",
        "",
        "the pymeshlab filters run, in order",
        fields=(
            _f("filter", "str", "", "pymeshlab filter name"),
            _f("parameters", "dict", "", "the filter's arguments"),
            _f("vertices_before", "int", "vertices", "before the filter"),
            _f("vertices_after", "int", "vertices", "after the filter"),
            _f("faces_before", "int", "faces", "before the filter"),
            _f("faces_after", "int", "faces", "after the filter"),
        ),
    ),
    _f("topology_before", "dict", "", "corticonf.surface.topology() of the input surface"),
    _f("topology_after", "dict", "", "corticonf.surface.topology() of the cleaned surface"),
    _f("pymeshlab_version", "str", "", "pymeshlab version", null=True),
)

CURVATURE = (
    _SOURCES,
    _GENERATED_BY,
    _f(
        "parameters",
        "record",
        "",
        "how the curvature was computed",
        fields=(
            _f("method", "str", "", "the discrete mean curvature and its sign convention"),
            _f("smoothing_steps", "int", "rounds", "one-ring averaging rounds before smoothing"),
            _f(
                "sigma_mm",
                "list[float]",
                "mm",
                "heat-smoothing lengths (several: their scale-normalised blend; empty: none)",
            ),
            _f("smoothing", "str", "", "the smoothing, in words"),
            _f("units", "str", "", "unit of the map: '1/mm'"),
        ),
    ),
    _f(
        "metrics",
        "record",
        "",
        "the map and its agreement with the reference curvature",
        fields=(
            _f("n_vertices_clean", "int", "vertices", "vertices of the cleaned surface"),
            _f("n_vertices_output", "int", "vertices", "values written (input vertex order)"),
            _f(
                "n_vertices_dropped",
                "int",
                "vertices",
                "input vertices the cleaning merged or removed (carry a neighbour's value)",
            ),
            _SECONDS,
            *_curv_stats(),
            _f(
                "pearson_r",
                "float",
                "1",
                "Pearson r of the map with --reference-curv (null: a constant map)",
                optional=True,
                null=True,
            ),
            _f(
                "sign_agreement",
                "float",
                "1",
                "fraction of vertices where the map and --reference-curv have the same sign",
                optional=True,
            ),
            _f(
                "reference",
                "record",
                "",
                "the same statistics of --reference-curv",
                optional=True,
                fields=_curv_stats("reference "),
            ),
            _f(
                "pearson_r_freesurfer_scale",
                "float",
                "1",
                "Pearson r with --reference-curv of the same curvature at FreeSurfer's scale "
                "(2 one-ring rounds, no mm smoothing); written when sigma_mm is not empty: "
                "the curvature check then uses it in place of pearson_r",
                optional=True,
                null=True,
            ),
        ),
    ),
)

PARAMETRIZE = (
    _SOURCES,
    _GENERATED_BY,
    _f(
        "parameters",
        "record",
        "",
        "the map and the chart grid requested",
        fields=(
            _f("method", "str", "", "the map made: 'sphere', 'disk' or 'torus'"),
            _f("requested_method", "str", "", "--method ('auto': chosen by topology)"),
            _f("resolution", "int", "cells", "--resolution as given", null=True),
            _f("transfer", "str", "", "mesh -> grid transfer the model stages use"),
            _f("max_cells", "int", "cells", "memory budget of the chart grids", null=True),
            _f("maps", "str", "", "the algorithm, in words"),
        ),
    ),
    _f(
        "metrics",
        "record",
        "",
        "corticonf.conformal.metrics.distortion() of the map, topology, grid and timing "
        "(also stored in the .npz as Parametrization.metrics)",
        fields=(
            _f("n_vertices", "int", "vertices", "vertices of the parametrized (masked) mesh"),
            _f("n_faces", "int", "faces", "faces of the parametrized mesh"),
            _f(
                "angle_distortion_deg_mean",
                "float",
                "deg",
                "mean over all face corners of |map corner angle - mesh corner angle|",
            ),
            _f("angle_distortion_deg_sd", "float", "deg", "standard deviation of the same"),
            _f("angle_distortion_deg_p99", "float", "deg", "99th percentile of the same"),
            _f("angle_distortion_deg_max", "float", "deg", "largest corner angle error"),
            _f(
                "angle_distortion_face_deg_max",
                "float",
                "deg",
                "largest mean corner angle error of one face",
            ),
            _f("beltrami_abs_mean", "float", "1", "mean |Beltrami coefficient| over faces"),
            _f("beltrami_abs_max", "float", "1", "largest |Beltrami coefficient|"),
            _f(
                "log_area_ratio_abs_mean",
                "float",
                "1",
                "mean |log(map area / mesh area)|, both scaled to unit total",
            ),
            _f("log_area_ratio_sd", "float", "1", "standard deviation of that log ratio"),
            _f("n_flipped_faces", "int", "faces", "faces whose image has area <= 0 (reversed)"),
            _f(
                "lambda_min",
                "float",
                "mm^2 per chart unit^2",
                "smallest per-face conformal factor (ds^2 = lambda |du|^2)",
            ),
            _f("lambda_p01", "float", "mm^2 per chart unit^2", "1st percentile of the same"),
            _f("lambda_p99", "float", "mm^2 per chart unit^2", "99th percentile of the same"),
            _f("lambda_max", "float", "mm^2 per chart unit^2", "largest per-face factor"),
            _f(
                "vertex_lambda_min",
                "float",
                "mm^2 per chart unit^2",
                "smallest per-vertex conformal factor (Parametrization.vertex_lambda)",
                optional=True,
            ),
            _f(
                "vertex_lambda_max",
                "float",
                "mm^2 per chart unit^2",
                "largest per-vertex conformal factor",
                optional=True,
            ),
            _f("periods", "list[list[float]]", "chart units", "torus lattice", optional=True),
            _f("period_ratio", "float", "1", "torus: shorter / longer period", optional=True),
            _f("lattice_skew", "float", "1", "torus: skew of the lattice", optional=True),
            _f("method", "str", "", "the map made (as parameters.method)"),
            _f("seconds", "float", "s", "wall time of the map (not of the grid)"),
            _f("topology", "dict", "", "corticonf.surface.topology() of the parametrized mesh"),
            _f("n_masked_out_vertices", "int", "vertices", "vertices outside --mask"),
            _f(
                "grid",
                "dict",
                "",
                "the chart grid every later stage rebuilds: kind, spec (the grid "
                "specification), resolution, requested_resolution, build_seconds, charts "
                "[{name, shape, h, n_inside}]",
                optional=True,
            ),
        ),
    ),
)

UNTRUSTED = (
    _SOURCES,
    _GENERATED_BY,
    _f(
        "parameters",
        "record",
        "",
        "the spike test (corticonf.trust.untrusted_vertices)",
        fields=(
            _f(
                "z_threshold",
                "float",
                "1",
                "robust z-score (corticonf.stats.robust_z) above which a value is a spike",
            ),
        ),
    ),
    _f(
        "metrics",
        "record",
        "",
        "the mask",
        fields=(
            _f("n_untrusted", "int", "vertices", "vertices marked untrusted"),
            _f("n_dropped", "int", "vertices", "of which the cleaning merged or removed"),
            _f("fraction", "float", "1", "fraction of vertices marked"),
        ),
    ),
)

INPAINT = (
    _SOURCES,
    _GENERATED_BY,
    _f(
        "parameters",
        "record",
        "",
        "the CDD model",
        fields=(
            _f("model", "str", "", "the model and scheme, in words"),
            _f("p", "float", "1", "exponent of the diffusivity g(s) = s^p"),
            _f("dt", "float", "pseudo-time", "time step"),
            _f("tol", "float", "1", "relative max change per step to stop"),
            _f("max_num_iter", "int", "iterations", "iteration limit"),
            _f("kappa_scale_mm", "float", "mm", "smoothing length of the isophote curvature"),
            _f("cell_fraction", "float", "1", "refinement of the stored grid's cell size"),
        ),
    ),
    _f(
        "metrics",
        "record",
        "",
        "the run",
        fields=(
            _f("n_region_vertices", "int", "vertices", "vertices in --region (refilled)"),
            _f("iterations", "int", "iterations", "iterations run (0: empty region)"),
            _f("converged", "bool", "", "the tolerance was reached"),
            _f(
                "n_cdd_vertices",
                "int",
                "vertices",
                "vertices whose value the grid solve set",
                optional=True,
            ),
            _f(
                "max_change_outside_region",
                "float",
                "map units",
                "largest change outside the region (should be 0)",
                optional=True,
            ),
            _f(
                "rms_change_from_harmonic_in_region",
                "float",
                "map units",
                "RMS difference in the region from the harmonic start",
                optional=True,
            ),
            *_grid_fields(optional=True),
            _SECONDS,
        ),
    ),
    _ENERGY,
)

DENOISE = (
    _SOURCES,
    _GENERATED_BY,
    _f(
        "parameters",
        "record",
        "",
        "the ROF model",
        fields=(
            _f("model", "str", "", "the model and scheme, in words"),
            _f("weight", "float", "map units x mm", "TV weight 1/(2 nu) (0: pass-through)"),
            _f("weight_units", "str", "", "unit of weight: 'map units x mm'"),
            _f("nu_eq20", "float", "1/(map units x mm)", "nu of eq. 20", null=True),
            _f("eps", "float", "1", "relative energy change to stop"),
            _f("max_num_iter", "int", "iterations", "iteration limit"),
        ),
    ),
    _f(
        "metrics",
        "record",
        "",
        "the run",
        fields=(
            _f("pass_through", "bool", "", "weight 0: the map was passed through unchanged"),
            _f("iterations", "int", "iterations", "iterations run"),
            _f("converged", "bool", "", "the tolerance was reached"),
            _f("relative_change", "float", "1", "|out - in| / |in| (2-norms over vertices)"),
            _f("std_in", "float", "map units", "standard deviation of the input map"),
            _f("std_out", "float", "map units", "standard deviation of the output map"),
            _SECONDS,
            *_grid_fields(optional=True),
        ),
    ),
    _ENERGY,
)

SULCI = (
    _SOURCES,
    _GENERATED_BY,
    _f(
        "parameters",
        "record",
        "",
        "the Chan-Vese model",
        fields=(
            _f("model", "str", "", "the model and scheme, in words"),
            _f("mu_mm", "float", "mm", "boundary-length weight (standardised intensity)"),
            _f("nu", "float", "1", "area weight of the sulci (< 0 favours sulci)"),
            _f("lambda1", "float", "1", "fit weight, sulci"),
            _f("lambda2", "float", "1", "fit weight, gyri"),
            _f("criterion", "str", "", "stopping rule: 'energy' or 'rms'"),
            _f("energy_tol", "float", "1", "relative energy change per iteration to stop"),
            _f("energy_window", "int", "iterations", "iterations averaged for energy_tol"),
            _f("tol", "float", "1", "RMS level-set change to stop (criterion 'rms')"),
            _f("max_num_iter", "int", "iterations", "iteration limit"),
            _f("dt", "float", "1", "time step"),
            _f("cell_mm", "float", "mm", "grid cell size aimed at (0: the stored grid)"),
            _f("init_level_set", "str", "", "initial level set"),
            _f("rescale", "str", "", "intensity normalisation: 'std' or 'range'"),
            _f("labels", "dict", "", "{label value: meaning} of the mask"),
        ),
    ),
    _f(
        "metrics",
        "record",
        "",
        "the segmentation",
        fields=(
            _f("sulcal_fraction_area", "float", "1", "area fraction of the cleaned surface"),
            _f("sulcal_fraction_vertices", "float", "1", "fraction of vertices (input order)"),
            _f("iterations", "int", "iterations", "iterations run"),
            _f("converged", "bool", "", "the stopping rule was met"),
            _f("stopping_criterion", "str", "", "the rule that was applied"),
            _f(
                "final_relative_energy_change_per_iteration",
                "float",
                "1",
                "the last averaged relative energy change",
                null=True,
            ),
            _f("c1_sulci", "float", "standardised intensity", "mean intensity of the sulci"),
            _f("c2_gyri", "float", "standardised intensity", "mean intensity of the gyri"),
            _SECONDS,
            _f("grid_coarsening", "float", "1", "cell-size factor applied to the stored grid"),
            *_grid_fields(optional=False),
            _f(
                "dice_vs_reference_sulc",
                "float",
                "1",
                "Dice (corticonf.stats.dice) of the mask vs --reference-sulc > 0, input vertex "
                "order (null: both empty)",
                optional=True,
                null=True,
            ),
            _f(
                "reference_sulcal_fraction_vertices",
                "float",
                "1",
                "fraction of vertices with --reference-sulc > 0",
                optional=True,
            ),
        ),
    ),
    _ENERGY,
)

VALIDATE = (
    _f(
        "inputs",
        "list[record]",
        "",
        "one entry per subject and hemisphere found (corticonf.dataset)",
        fields=(
            _f("subject", "str", "", "BIDS subject label, without 'sub-'"),
            _f("hemi", "str", "", "'L' or 'R'"),
            _f("white", "str", "", "white surface"),
            _f("curv", "str", "", "FreeSurfer curv", null=True),
            _f("sulc", "str", "", "FreeSurfer sulc", null=True),
            _f("cortex_label", "str", "", "cortex label", null=True),
            _f("key", "str", "", "'sub-S_hemi-H'"),
            _f("ok", "bool", "", "the inputs passed the checks"),
            _f("error", "str", "", "one-line error when not ok", optional=True),
            _f("topology", "dict", "", "corticonf.surface.topology() of white", optional=True),
        ),
    ),
)

#: stage -> its declared top-level fields
STAGES: dict[str, tuple[Field, ...]] = {
    "clean": CLEAN,
    "curvature": CURVATURE,
    "parametrize": PARAMETRIZE,
    "untrusted": UNTRUSTED,
    "inpaint": INPAINT,
    "denoise": DENOISE,
    "sulci": SULCI,
    "validate": VALIDATE,
}


# --- checking -------------------------------------------------------------------------------


def _fields(stage: str) -> tuple[Field, ...]:
    try:
        return STAGES[stage]
    except KeyError:
        raise SidecarSchemaError(
            f"no sidecar declared for stage {stage!r} (declared: {', '.join(STAGES)})"
        ) from None


def _is(value: Any, type_: str) -> bool:
    if type_ == "str":
        return isinstance(value, str)
    if type_ == "bool":
        return isinstance(value, bool)
    if type_ == "int":
        return isinstance(value, int) and not isinstance(value, bool)
    if type_ == "float":
        return isinstance(value, int | float) and not isinstance(value, bool)
    if type_ in ("dict", "record"):
        return isinstance(value, dict)
    if type_ == "dict[str, int]":
        return isinstance(value, dict) and all(_is(v, "int") for v in value.values())
    if type_.startswith("list[") and type_.endswith("]"):
        inner = type_[5:-1]
        return isinstance(value, list) and all(_is(v, inner) for v in value)
    raise SidecarSchemaError(f"unknown field type {type_!r}")


def _problems(values: Any, fields: tuple[Field, ...], where: str) -> list[str]:
    """Every mismatch of ``values`` (plain JSON) with ``fields``; ``where`` names the level."""
    if not isinstance(values, dict):
        return [f"{where}: expected an object, got {type(values).__name__}"]
    declared = {f.name: f for f in fields}
    out = [f"{where}: undeclared field {k!r}" for k in values if k not in declared]
    for f in fields:
        name = f"{where}.{f.name}" if where else f.name
        if f.name not in values:
            if f.required:
                out.append(f"missing required field {name!r}")
            continue
        v = values[f.name]
        if v is None:
            if not f.null:
                out.append(f"{name!r} is null")
            continue
        if not _is(v, f.type):
            out.append(f"{name!r} should be {f.type}, got {type(v).__name__}: {_short(v)}")
        elif f.type == "record":
            out += _problems(v, f.fields, name)
        elif f.type == "list[record]":
            for i, item in enumerate(v):
                out += _problems(item, f.fields, f"{name}[{i}]")
    return out


def _short(v: Any) -> str:
    text = json.dumps(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _plain(payload: dict) -> dict:
    """``payload`` as plain JSON values (numpy scalars and arrays, paths converted)."""
    from corticonf.io.atomic import _jsonable

    return json.loads(json.dumps(payload, default=_jsonable))


def check(stage: str, payload: dict) -> dict:
    """``payload`` as plain JSON, checked against ``stage``'s declaration.

    Raises :class:`SidecarSchemaError` listing every undeclared field, missing required field
    and wrong type.
    """
    fields = _fields(stage)
    plain = _plain(payload)
    problems = _problems(plain, fields, "")
    if problems:
        raise SidecarSchemaError(f"{stage} sidecar: " + "; ".join(problems))
    return plain


def generated_by(stage: str) -> dict:
    """The ``GeneratedBy`` entry of a sidecar written by ``corticonf <stage>``."""
    from corticonf import __version__

    return {"Name": f"corticonf {stage}", "Version": __version__}


def write(path: str | os.PathLike, stage: str, **fields: Any) -> None:
    """Check the fields against ``stage``'s declaration and write them as JSON, atomically.

    ``GeneratedBy`` is filled in when not given (see :func:`generated_by`). Fields are written
    in the order given. Raises :class:`SidecarSchemaError` (nothing is written) when a field
    is undeclared, a required one is missing or a value has the wrong type.
    """
    from corticonf.io.atomic import write_json

    if "GeneratedBy" not in fields and any(f.name == "GeneratedBy" for f in _fields(stage)):
        fields = {**fields, "GeneratedBy": generated_by(stage)}
    write_json(path, check(stage, fields))


# --- reading --------------------------------------------------------------------------------


class Record(Mapping):
    """Declared fields of one sidecar level: ``rec.name`` or ``rec["name"]``.

    A declared field absent from the file reads as ``None``; an undeclared name raises
    ``KeyError`` / ``AttributeError`` naming the level. Iteration and ``in`` see the fields
    present in the file. Nested records are :class:`Record` too (lists of records: lists of
    :class:`Record`).
    """

    __slots__ = ("_where", "_fields", "_values")

    def __init__(self, where: str, fields: tuple[Field, ...], values: dict):
        declared = {f.name: f for f in fields}
        kept = {}
        for k, v in values.items():
            f = declared.get(k)
            if f is None:
                continue  # undeclared: not part of the typed record (older files)
            if f.type == "record" and v is not None:
                v = Record(f"{where}.{k}", f.fields, v)
            elif f.type == "list[record]" and v is not None:
                v = [Record(f"{where}.{k}[{i}]", f.fields, x) for i, x in enumerate(v)]
            kept[k] = v
        object.__setattr__(self, "_where", where)
        object.__setattr__(self, "_fields", declared)
        object.__setattr__(self, "_values", kept)

    def __getitem__(self, key: str) -> Any:
        if key not in self._fields:
            raise KeyError(f"{self._where} declares no field {key!r}")
        return self._values.get(key)

    def __getattr__(self, key: str) -> Any:
        if key.startswith("__"):
            raise AttributeError(key)
        try:
            return self[key]
        except KeyError as exc:
            raise AttributeError(exc.args[0]) from None

    def __setattr__(self, key, value):
        raise AttributeError("a sidecar Record is read-only")

    def __contains__(self, key: object) -> bool:
        return key in self._values

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Record({self._where}, {self._values!r})"

    def to_dict(self) -> dict:
        """The fields present, as plain JSON values."""

        def plain(v):
            if isinstance(v, Record):
                return v.to_dict()
            if isinstance(v, list):
                return [plain(x) for x in v]
            return v

        return {k: plain(v) for k, v in self._values.items()}


def read(path: str | os.PathLike, stage: str) -> Record:
    """Read ``stage``'s sidecar at ``path``: a :class:`Record` of the declared fields.

    Raises :class:`SidecarReadError` (a :class:`~corticonf.errors.SurfaceInputError` naming
    the file) when the file is unreadable, not JSON, misses a required field or holds a value
    of the wrong type. Undeclared fields (e.g. from older versions) are left out.
    """
    fields = _fields(stage)
    path = Path(path)
    try:
        payload = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SidecarReadError(path, f"unreadable {stage} sidecar: {exc}") from exc
    problems = [p for p in _problems(payload, fields, "") if ": undeclared field " not in p]
    if problems:
        raise SidecarReadError(path, f"not a valid {stage} sidecar: " + "; ".join(problems))
    return Record(f"{stage} sidecar {path.name}", fields, payload)


# --- the reference table --------------------------------------------------------------------


def _rows(fields: tuple[Field, ...], prefix: str = "") -> Iterator[tuple[str, ...]]:
    for f in fields:
        name = prefix + f.name
        type_ = f.type + (" \\| null" if f.null else "")
        yield (
            f"`{name}`",
            type_,
            f.unit,
            "yes" if f.required else "",
            f.meaning.replace("|", "\\|"),
        )
        if f.fields:
            sep = "[]." if f.type == "list[record]" else "."
            yield from _rows(f.fields, name + sep)


def markdown() -> str:
    """``docs/SIDECARS.md``: one table per stage of every declared field."""
    out = [
        "# Sidecar fields",
        "",
        "Generated from `corticonf/sidecars.py` (`python -m corticonf.sidecars > "
        "docs/SIDECARS.md`); do not edit by hand. Every stage writes its JSON sidecar through "
        "`corticonf.sidecars.write` and QC reads it through `corticonf.sidecars.read`: a field "
        "not listed here cannot be written, and a required one cannot be missing.",
        "",
        "Nested fields are written `parent.child` (`parent[].child` for the entries of a list). "
        "required: must be present (optional ones may be absent); `| null`: may be null.",
    ]
    for stage, fields in STAGES.items():
        out += [
            "",
            f"## {stage}",
            "",
            "| field | type | unit | required | meaning |",
            "|---|---|---|---|---|",
        ]
        out += ["| " + " | ".join(r) + " |" for r in _rows(fields)]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
