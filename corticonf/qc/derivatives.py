"""Find and load one subject/hemisphere's derivatives for QC, tolerating whatever is missing.

File names are those of ``docs/CONTRACTS.md`` under ``<derivatives>/sub-<S>/anat/``. Each file
that is absent is recorded as ``missing: <file>`` (a warning on the page); nothing is invented.

Sidecar keys read (the first that exists wins; nested dicts such as ``metrics`` are searched):

* cleaning ``..._desc-clean_white.json``: ``changes`` (or ``repairs``: ``{repair: count}``),
  ``topology_before``, ``topology_after`` (:func:`corticonf.surface.topology` dicts), ``steps``.
* mean curvature ``..._desc-mean_curv.json``: ``metrics.pearson_r`` (vs FreeSurfer ``curv``).
* parametrization ``..._desc-conformal_param.json``: ``metrics`` with
  ``angle_distortion_deg_mean``, ``angle_distortion_deg_sd``, ``n_flipped_faces`` (these win
  over the recomputed values), ``lambda_min``, ``lambda_max``.
  The ``.npz`` (:class:`corticonf.conformal.param.Parametrization`) holds per cleaned vertex
  ``uv`` (n, 2), ``chart`` (n,; -1 outside a mask), optionally ``sphere`` (n, 3),
  ``vertex_lambda`` (n,), the parametrized faces ``F`` and per-corner ``face_uv``.
* models (``..._desc-sulci_mask.json``, ``..._desc-rof_curv.json``,
  ``..._desc-inpainted_curv.json``): ``energy`` (a list, or ``{name: list}``), ``metrics.dice``
  / ``dice_vs_sulc``.
* every sidecar: ``Sources``, ``parameters``, ``GeneratedBy``, ``command`` / ``CommandLine``.

Derived numbers are recomputed from the data files where that is cheap and exact (vertex count,
genus, sulcal fraction, Dice of the mask against FreeSurfer ``sulc > 0``, λ range, angle
distortion and flips of the map), so the page does not depend on a stage's choice of keys.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: QC targets (issues 2, 3 and 5): below/above them the page warns
DICE_TARGET = 0.85
CURV_R_TARGET = 0.9
ANGLE_TARGET_DEG = 1.5

#: key -> (desc, suffix, extension, optional)
FILES: dict[str, tuple[str, str, str, bool]] = {
    "surface": ("clean", "white", ".surf.gii", False),
    "clean_json": ("clean", "white", ".json", False),
    "vertexmap": ("clean", "vertexmap", ".npz", False),
    "curv": ("mean", "curv", ".shape.gii", False),
    "curv_json": ("mean", "curv", ".json", False),
    "fs_sulc": ("freesurfer", "sulc", ".shape.gii", True),
    "fs_curv": ("freesurfer", "curv", ".shape.gii", True),
    "param": ("conformal", "param", ".npz", False),
    "param_json": ("conformal", "param", ".json", False),
    "inpainted": ("inpainted", "curv", ".shape.gii", False),
    "inpainted_json": ("inpainted", "curv", ".json", False),
    "rof": ("rof", "curv", ".shape.gii", False),
    "rof_json": ("rof", "curv", ".json", False),
    "mask": ("sulci", "mask", ".label.gii", False),
    "mask_json": ("sulci", "mask", ".json", False),
    "levelset": ("sulci", "levelset", ".shape.gii", False),
}


def subject_label(subject: str) -> str:
    """``'sub-01'`` or ``'01'`` -> ``'01'`` (validated: BIDS labels are alphanumeric)."""
    label = subject[4:] if subject.startswith("sub-") else subject
    if not re.fullmatch(r"[A-Za-z0-9]+", label):
        raise ValueError(f"subject must be a BIDS label like 'sub-01', got {subject!r}")
    return label


def file_name(subject: str, hemi: str, key: str) -> str:
    desc, suffix, ext, _ = FILES[key]
    return f"sub-{subject_label(subject)}_hemi-{hemi}_desc-{desc}_{suffix}{ext}"


def anat_dir(derivatives: str | os.PathLike, subject: str) -> Path:
    return Path(derivatives) / f"sub-{subject_label(subject)}" / "anat"


def find_subjects(derivatives: str | os.PathLike) -> list[str]:
    """Subject labels with an ``anat`` folder under ``derivatives``, sorted."""
    root = Path(derivatives)
    return sorted(p.parent.name[4:] for p in root.glob("sub-*/anat") if p.is_dir())


def find_hemis(derivatives: str | os.PathLike, subject: str) -> list[str]:
    """Hemispheres with at least one derivative file for ``subject``."""
    anat = anat_dir(derivatives, subject)
    label = subject_label(subject)
    return [h for h in ("L", "R") if any(anat.glob(f"sub-{label}_hemi-{h}_*"))]


def lookup(d, *names, default=None):
    """First value among ``names`` in dict ``d`` or any dict nested in it (depth first)."""
    if not isinstance(d, dict):
        return default
    for n in names:
        if n in d:
            return d[n]
    for v in d.values():
        if isinstance(v, dict):
            found = lookup(v, *names, default=None)
            if found is not None:
                return found
    return default


def energy_curves(sidecar: dict | None, model: str) -> dict[str, np.ndarray]:
    """``{name: energy history}`` from a model sidecar's ``energy`` entry (list or dict)."""
    if not sidecar:
        return {}
    e = sidecar.get("energy", lookup(sidecar, "energy", "energy_history"))
    out: dict[str, np.ndarray] = {}
    if isinstance(e, list) and e and all(isinstance(x, int | float) for x in e):
        out[model] = np.asarray(e, float)
    elif isinstance(e, dict):
        for k, v in e.items():
            if isinstance(v, list) and v and all(isinstance(x, int | float) for x in v):
                out[f"{model}: {k}"] = np.asarray(v, float)
    return out


def dice(a: np.ndarray, b: np.ndarray) -> float:
    """Dice coefficient 2|A∩B| / (|A| + |B|) of two boolean masks."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    s = a.sum() + b.sum()
    return float(2 * np.logical_and(a, b).sum() / s) if s else 1.0


def angle_distortion(V: np.ndarray, F: np.ndarray, param: dict) -> tuple[np.ndarray, int]:
    """Per-corner |map angle - surface angle| in degrees, and the number of flipped faces.

    Uses the map to the sphere when the parametrization has one (the spherical conformal
    map), else the chart coordinates of faces whose corners share a chart.
    """
    from corticonf.meshops import corner_angles

    F = np.asarray(F, np.int64)
    if param.get("sphere") is not None and np.shape(param["sphere"]) == V.shape:
        S = np.asarray(param["sphere"], float)
        err = np.abs(corner_angles(S, F) - corner_angles(V, F))
        P = S[F]
        # a face is flipped on the sphere when its normal points inwards
        flips = int(
            (
                np.einsum(
                    "ij,ij->i", np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), P.mean(axis=1)
                )
                < 0
            ).sum()
        )
        return np.degrees(err).ravel(), flips
    uv, chart = param["uv"], param["chart"]
    same = (chart[F] == chart[F[:, :1]]).all(axis=1) & (chart[F[:, 0]] >= 0)
    Fs = F[same]
    err = np.abs(corner_angles(uv, Fs) - corner_angles(V, Fs))
    P = uv[Fs]
    signed = (P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1]) - (P[:, 2, 0] - P[:, 0, 0]) * (
        P[:, 1, 1] - P[:, 0, 1]
    )
    return np.degrees(err).ravel(), int((signed < 0).sum())


@dataclass
class HemiData:
    """What QC found for one subject and hemisphere (all per-vertex arrays in cleaned order)."""

    subject: str
    hemi: str
    anat: Path
    paths: dict[str, Path] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    sidecars: dict[str, dict] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    V: np.ndarray | None = None
    F: np.ndarray | None = None
    maps: dict[str, np.ndarray] = field(default_factory=dict)
    param: dict[str, np.ndarray] | None = None
    metrics: dict = field(default_factory=dict)
    angle_errors: np.ndarray | None = None


def _load_json(path: Path, data: HemiData, key: str) -> None:
    try:
        payload = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        data.warnings.append(f"unreadable JSON {path.name}: {exc}")
        return
    if not isinstance(payload, dict):
        data.warnings.append(f"{path.name}: expected a JSON object")
        return
    data.sidecars[key] = payload


def _stereo(S: np.ndarray, chart: np.ndarray) -> np.ndarray:
    # the convention of corticonf.grid / conformal.sphere: chart 0 north z = (X + iY) / (1 + Z),
    # chart 1 south w = (X - iY) / (1 - Z)
    north = S[:, :2] / np.maximum(1.0 + S[:, 2:3], 1e-300)
    south = np.column_stack([S[:, 0], -S[:, 1]]) / np.maximum(1.0 - S[:, 2:3], 1e-300)
    return np.where((chart == 0)[:, None], north, south)


def face_coordinates(F: np.ndarray, param: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per-corner chart coordinates ``(m, 3, 2)`` and chart ``(m,)`` of the surface faces ``F``.

    Sphere: each face in the chart of its mean Z (north when >= 0, as the parametrization
    assigns face charts), all three corners projected in that chart, so faces at the chart seam
    keep consistent coordinates. Otherwise the parametrization's ``face_uv`` where given (the
    torus: continuous across the seam), else the per-vertex ``uv`` of faces whose corners share
    a chart. Faces the parametrization does not cover get chart -1.
    """
    F = np.asarray(F, np.int64)
    m = len(F)
    face_uv = np.full((m, 3, 2), np.nan)
    face_chart = np.full(m, -1, np.int64)
    S = param.get("sphere")
    if S is not None:
        fc = (S[F, 2].mean(axis=1) < 0).astype(np.int64)
        face_uv[:] = _stereo(S[F.ravel()], np.repeat(fc, 3)).reshape(m, 3, 2)
        face_chart[:] = fc
    else:
        uv, chart = param["uv"], param["chart"]
        same = (chart[F] == chart[F[:, :1]]).all(axis=1) & (chart[F[:, 0]] >= 0)
        face_uv[same] = uv[F[same]]
        face_chart[same] = chart[F[same, 0]]
        Fp, fuv = param.get("F"), param.get("face_uv")
        if Fp is not None and fuv is not None and fuv.shape == (len(Fp), 3, 2):
            # match the parametrized faces to the surface's (same vertices, maybe rotated)
            n = int(max(F.max(), Fp.max())) + 1
            key = _face_key(F, n)
            pkey = _face_key(Fp, n)
            order = np.argsort(pkey)
            pos = np.clip(np.searchsorted(pkey[order], key), 0, len(order) - 1)
            hit = pkey[order][pos] == key
            j = order[pos[hit]]
            i = np.flatnonzero(hit)
            # rotation r with Fp[j, (k + r) % 3] == F[i, k]
            r = np.argmax(Fp[j] == F[i, :1], axis=1)
            idx = (np.arange(3)[None, :] + r[:, None]) % 3
            face_uv[i] = np.take_along_axis(fuv[j], idx[..., None], axis=1)
            face_chart[i] = 0
    return face_uv, face_chart


def _face_key(F: np.ndarray, n: int) -> np.ndarray:
    s = np.sort(F, axis=1).astype(np.int64)
    return (s[:, 0] * n + s[:, 1]) * n + s[:, 2]


def _load_param(path: Path, n: int, data: HemiData) -> dict | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.asarray(z[k]) for k in z.files}
    except Exception as exc:  # any unreadable npz is a QC finding, not a crash
        data.warnings.append(f"unreadable parametrization {path.name}: {exc}")
        return None

    def pick(*names):
        for k in names:
            if k in arrays:
                return arrays[k]
        return None

    uv = pick("uv", "UV")
    chart = pick("chart", "charts", "vertex_chart")
    if uv is None or uv.shape != (n, 2):
        data.warnings.append(
            f"{path.name}: no per-vertex 'uv' of shape ({n}, 2) "
            f"(found {None if uv is None else uv.shape})"
        )
        return None
    chart = np.zeros(n, np.int64) if chart is None else chart.astype(np.int64).ravel()
    lam = pick("vertex_lambda", "lambda_vertex", "lambda")
    sphere = pick("sphere")
    Fp = pick("F")
    fuv = pick("face_uv")
    return {
        "uv": uv.astype(float),
        "chart": chart,
        "vertex_lambda": None if lam is None or lam.shape != (n,) else lam.astype(float),
        "sphere": None if sphere is None or sphere.shape != (n, 3) else sphere.astype(float),
        "F": None if Fp is None or Fp.ndim != 2 else Fp.astype(np.int64),
        "face_uv": None if fuv is None or fuv.ndim != 3 else fuv.astype(float),
    }


def load_hemi(derivatives: str | os.PathLike, subject: str, hemi: str) -> HemiData:
    """Load every derivative that exists for one subject/hemisphere; record what is missing."""
    from corticonf.errors import SurfaceInputError
    from corticonf.io import load_map, load_mask, load_surface
    from corticonf.surface import topology
    from corticonf.vertexmap import VertexMap

    label = subject_label(subject)
    if hemi not in ("L", "R"):
        raise ValueError(f"hemi must be 'L' or 'R', got {hemi!r}")
    anat = anat_dir(derivatives, label)
    data = HemiData(label, hemi, anat)
    for key, (_, _, _, optional) in FILES.items():
        p = anat / file_name(label, hemi, key)
        if p.is_file():
            data.paths[key] = p
        else:
            data.missing.append(p.name + (" (optional reference)" if optional else ""))
    for key in [k for k in data.paths if k.endswith("_json")]:
        _load_json(data.paths[key], data, key)

    m = data.metrics
    clean = data.sidecars.get("clean_json", {})
    repairs = clean.get("changes", clean.get("repairs"))
    if isinstance(repairs, dict):
        m["repairs"] = int(sum(v for v in repairs.values() if isinstance(v, int | float)))

    if "surface" in data.paths:
        try:
            s = load_surface(data.paths["surface"])
            data.V, data.F = s.vertices, s.faces
            topo = topology(data.V, data.F)
            m["vertices"] = topo["n_vertices"]
            m["genus"] = topo["genus"]
            if topo["n_nonmanifold_edges"]:
                data.warnings.append(
                    f"cleaned surface has {topo['n_nonmanifold_edges']} non-manifold edges"
                )
        except SurfaceInputError as exc:
            data.warnings.append(f"unreadable surface: {exc}")
    n = None if data.V is None else len(data.V)
    vmap = None
    if "vertexmap" in data.paths:
        try:
            vmap = VertexMap.load(data.paths["vertexmap"])
            if n is not None and vmap.n_clean != n:
                data.warnings.append(
                    f"vertex map is for {vmap.n_clean} cleaned vertices, surface has {n}"
                )
                vmap = None
        except (SurfaceInputError, ValueError, OSError) as exc:
            data.warnings.append(f"unreadable vertex map: {exc}")

    def to_clean(values: np.ndarray, key: str) -> np.ndarray | None:
        if len(values) == n:
            return values
        if vmap is not None and len(values) == vmap.n_input:
            return vmap.to_clean(values)
        data.warnings.append(
            f"{data.paths[key].name}: {len(values)} values fit neither the cleaned surface "
            f"({n}) nor, through the vertex map, the input surface"
        )
        return None

    if n is not None:
        for key in ("curv", "fs_sulc", "fs_curv", "rof", "inpainted", "levelset"):
            if key in data.paths:
                try:
                    v = to_clean(load_map(data.paths[key]), key)
                except SurfaceInputError as exc:
                    data.warnings.append(str(exc))
                    continue
                if v is not None:
                    data.maps[key] = v
        if "mask" in data.paths:
            try:
                size = vmap.n_input if vmap is not None else n
                try:
                    mk = load_mask(data.paths["mask"], size)
                except SurfaceInputError:
                    mk = load_mask(data.paths["mask"], n)
                mk = to_clean(mk.astype(float), "mask")
                if mk is not None:
                    data.maps["mask"] = mk > 0.5
            except SurfaceInputError as exc:
                data.warnings.append(str(exc))
        if "param" in data.paths:
            data.param = _load_param(data.paths["param"], n, data)

    _metrics(data)
    return data


def _metrics(data: HemiData) -> None:
    m = data.metrics
    maps = data.maps
    if "mask" in maps:
        m["sulcal_fraction"] = float(np.mean(maps["mask"]))
        if "fs_sulc" in maps:
            m["dice_vs_sulc"] = dice(maps["mask"], maps["fs_sulc"] > 0)
    if "dice_vs_sulc" not in m:
        d = lookup(data.sidecars.get("mask_json", {}), "dice_vs_sulc", "dice")
        if isinstance(d, int | float):
            m["dice_vs_sulc"] = float(d)
    if "dice_vs_sulc" in m and m["dice_vs_sulc"] < DICE_TARGET:
        data.warnings.append(
            f"Dice of the sulci mask vs FreeSurfer sulc > 0 is {m['dice_vs_sulc']:.3f} "
            f"(target >= {DICE_TARGET})"
        )
    # the curvature check: at FreeSurfer's scale when the stage smoothed in mm
    r = lookup(data.sidecars.get("curv_json", {}), "pearson_r_freesurfer_scale", "pearson_r")
    if isinstance(r, int | float):
        m["curv_pearson_r"] = float(r)
        if r < CURV_R_TARGET:
            data.warnings.append(
                f"mean curvature vs FreeSurfer curv: Pearson r = {r:.3f} "
                f"(target >= {CURV_R_TARGET})"
            )
    pj = data.sidecars.get("param_json", {})
    p = data.param
    if p is not None and p["vertex_lambda"] is not None:
        lam = p["vertex_lambda"]
        m["lambda_min"], m["lambda_max"] = float(lam.min()), float(lam.max())
    else:
        lo = lookup(pj, "lambda_min")
        hi = lookup(pj, "lambda_max")
        rng = lookup(pj, "lambda_range")
        if isinstance(rng, list) and len(rng) == 2:
            lo, hi = rng
        if isinstance(lo, int | float) and isinstance(hi, int | float):
            m["lambda_min"], m["lambda_max"] = float(lo), float(hi)
    flips = None
    if p is not None and data.V is not None:
        Fp = p["F"] if p.get("F") is not None else data.F
        err, flips = angle_distortion(data.V, Fp, p)
        data.angle_errors = err
        if err.size:
            m["angle_distortion_mean_deg"] = float(err.mean())
            m["angle_distortion_sd_deg"] = float(err.std())
    # the stage's own numbers win over the recomputation when its sidecar has them
    a = lookup(pj, "angle_distortion_deg_mean", "angle_distortion_mean_deg")
    if isinstance(a, int | float):
        m["angle_distortion_mean_deg"] = float(a)
    a = lookup(pj, "angle_distortion_deg_sd", "angle_distortion_sd_deg")
    if isinstance(a, int | float):
        m["angle_distortion_sd_deg"] = float(a)
    f_json = lookup(pj, "n_flipped_faces", "flipped_faces", "n_flipped")
    if isinstance(f_json, int | float):
        flips = int(f_json)
    if flips is not None:
        m["flipped_faces"] = int(flips)
        if flips > 0:
            data.warnings.append(f"conformal map has {flips} flipped faces (expected 0)")
    a = m.get("angle_distortion_mean_deg")
    if a is not None and a > ANGLE_TARGET_DEG:
        data.warnings.append(
            f"mean angle distortion {a:.2f} deg exceeds the target {ANGLE_TARGET_DEG} deg"
        )
    g = m.get("genus")
    if g is not None and g != 0:
        data.warnings.append(f"genus of the cleaned surface is {g} (a cortex is genus 0)")
