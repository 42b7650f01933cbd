"""Find a study's input surfaces and check them before the pipeline commits to a subject.

Two layouts are understood:

FreeSurfer ``SUBJECTS_DIR``
    every folder with ``surf/?h.white`` is a subject (``fsaverage*`` templates skipped); maps
    ``surf/?h.curv``, ``surf/?h.sulc`` and ``label/?h.cortex.label`` are used when present.
fMRIPrep / BIDS derivatives
    ``sub-*/[ses-*/]anat/*_hemi-{L,R}_white.surf.gii`` (also ``_wm``); the sibling
    ``*_hemi-X_curv.shape.gii`` and ``*_hemi-X_sulc.shape.gii`` are used when present.
"""

from __future__ import annotations

import glob
import os
import re
from dataclasses import asdict, dataclass
from pathlib import Path

from corticonf.errors import InputError, SurfaceInputError
from corticonf.io.bids import bids_label

HEMIS = ("L", "R")
_FS_HEMI = {"L": "lh", "R": "rh"}


@dataclass(frozen=True)
class HemisphereInput:
    """One subject's hemisphere: where its input files are."""

    subject: str  # BIDS label, without "sub-"
    hemi: str  # "L" or "R"
    white: str
    curv: str | None = None
    sulc: str | None = None
    cortex_label: str | None = None

    @property
    def key(self) -> str:
        return f"sub-{self.subject}_hemi-{self.hemi}"

    def as_dict(self) -> dict:
        return asdict(self)


def _existing(path: Path) -> str | None:
    return str(path) if path.is_file() else None


def discover_freesurfer(
    subjects_dir: str | os.PathLike,
    subjects: list[str] | None = None,
    hemispheres: list[str] | None = None,
) -> list[HemisphereInput]:
    """Every ``<subjects_dir>/<subject>/surf/?h.white`` (``fsaverage*`` skipped)."""
    root = Path(subjects_dir)
    if not root.is_dir():
        raise SurfaceInputError(root, "freesurfer_dir is not a directory")
    wanted = {bids_label(s) for s in subjects} if subjects else None
    found = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        if folder.name.startswith("fsaverage"):
            continue
        label = bids_label(folder.name)
        if wanted is not None and label not in wanted:
            continue
        for hemi in hemispheres or HEMIS:
            fs = _FS_HEMI[hemi]
            white = folder / "surf" / f"{fs}.white"
            if not white.exists():
                continue
            found.append(
                HemisphereInput(
                    subject=label,
                    hemi=hemi,
                    white=str(white),
                    curv=_existing(folder / "surf" / f"{fs}.curv"),
                    sulc=_existing(folder / "surf" / f"{fs}.sulc"),
                    cortex_label=_existing(folder / "label" / f"{fs}.cortex.label"),
                )
            )
    return found


_BIDS_WHITE = re.compile(
    r"^(sub-[A-Za-z0-9]+)(_ses-[A-Za-z0-9]+)?_.*hemi-([LR])_.*?(white|wm)\.surf\.gii$"
)


def discover_bids(
    bids_dir: str | os.PathLike,
    subjects: list[str] | None = None,
    hemispheres: list[str] | None = None,
) -> list[HemisphereInput]:
    """Every ``sub-*/[ses-*/]anat/*_hemi-{L,R}_{white,wm}.surf.gii`` of an fMRIPrep tree."""
    root = Path(bids_dir)
    if not root.is_dir():
        raise SurfaceInputError(root, "bids_dir is not a directory")
    wanted = {bids_label(s) for s in subjects} if subjects else None
    found = []
    pattern = os.path.join(glob.escape(str(root)), "sub-*", "**", "*_hemi-*.surf.gii")
    for path in sorted(glob.glob(pattern, recursive=True)):
        name = os.path.basename(path)
        m = _BIDS_WHITE.match(name)
        if not m:
            continue
        label = bids_label(m.group(1))
        hemi = m.group(3)
        if wanted is not None and label not in wanted:
            continue
        if hemispheres and hemi not in hemispheres:
            continue
        stem = name[: name.index(f"hemi-{hemi}_") + len(f"hemi-{hemi}_")]
        folder = Path(path).parent
        found.append(
            HemisphereInput(
                subject=label,
                hemi=hemi,
                white=path,
                curv=_existing(folder / f"{stem}curv.shape.gii"),
                sulc=_existing(folder / f"{stem}sulc.shape.gii"),
                cortex_label=_existing(folder / f"{stem}desc-cortex_mask.label.gii"),
            )
        )
    return found


def validate_input(item: HemisphereInput, require_cortex_label: bool = False) -> dict:
    """Load and check one hemisphere's inputs; never raises for bad data.

    Returns ``{"key", "ok", "error", "topology"}``: ``ok`` is False with a one-line ``error``
    naming the file and the problem when a surface or map is unreadable or inconsistent, or the
    surface has a topology the pipeline cannot parametrize (genus >= 2), or when
    ``require_cortex_label`` is set and the hemisphere has no cortex label.
    """
    from corticonf.io import load_map, load_mask, load_surface
    from corticonf.surface import topology

    result = {"key": item.key, "subject": item.subject, "hemi": item.hemi, "ok": False}
    try:
        surface = load_surface(item.white)
        topo = topology(surface.vertices, surface.faces)
        result["topology"] = topo
        for path in (item.curv, item.sulc):
            if path:
                load_map(path, surface.n_vertices)
        if item.cortex_label:
            cortex = load_mask(item.cortex_label, surface.n_vertices)
            if not cortex.any():
                raise SurfaceInputError(item.cortex_label, "the cortex label selects no vertex")
        elif require_cortex_label:
            raise SurfaceInputError(
                item.white,
                "parametrize.cortex_mask is true but this hemisphere has no cortex label "
                "(FreeSurfer: label/?h.cortex.label; BIDS: *_hemi-?_desc-cortex_mask.label.gii)",
            )
        genus = topo["genus"]
        if isinstance(genus, (int, float)) and genus >= 2:
            raise SurfaceInputError(
                item.white, f"genus {genus} surface: only genus 0 and 1 are supported"
            )
    except InputError as exc:
        result["error"] = str(exc)
        return result
    except Exception as exc:  # a reader bug must not stop the batch either, but is a bug
        import sys
        import traceback

        traceback.print_exc(file=sys.stderr)  # into the validate rule's log
        result["error"] = (
            f"{item.white}: unexpected error (a bug in corticonf, please report it): "
            f"{type(exc).__name__}: {exc}"
        )
        return result
    result["ok"] = True
    return result
