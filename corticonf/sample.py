"""The bundled sample: nilearn's packaged fsaverage5 as a FreeSurfer-style SUBJECTS_DIR.

nilearn ships the fsaverage5 surfaces and maps inside its wheel, so this needs no download.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from corticonf.io import freesurfer

SAMPLE_SUBJECT = "sub-sample"
_SURFACES = {"white": "white_matter", "pial": "pial", "inflated": "inflated", "sphere": "sphere"}
_MAPS = {"curv": "curvature", "sulc": "sulcal", "thickness": "thickness"}
_HEMIS = {"lh": "left", "rh": "right"}


def fsaverage5() -> dict:
    """Load fsaverage5 from nilearn: ``{"lh": {"white": (V, F), "curv": ..., ...}, "rh": ...}``."""
    from nilearn import datasets

    meshes = datasets.load_fsaverage("fsaverage5")
    data = {h: {} for h in _HEMIS}
    for ours, theirs in _SURFACES.items():
        for h, part in _HEMIS.items():
            poly = meshes[theirs].parts[part]
            data[h][ours] = (np.asarray(poly.coordinates, float), np.asarray(poly.faces, np.int64))
    for ours, theirs in _MAPS.items():
        img = datasets.load_fsaverage_data(mesh="fsaverage5", data_type=theirs)
        for h, part in _HEMIS.items():
            data[h][ours] = np.asarray(img.data.parts[part], dtype=np.float64).ravel()
    return data


def write_sample(subjects_dir: str | os.PathLike, subject: str = SAMPLE_SUBJECT) -> Path:
    """Write fsaverage5 as ``<subjects_dir>/<subject>/surf/{lh,rh}.{white,pial,...,curv,sulc}``."""
    surf = Path(subjects_dir) / subject / "surf"
    surf.mkdir(parents=True, exist_ok=True)
    for h, maps in fsaverage5().items():
        for name in _SURFACES:
            V, F = maps[name]
            freesurfer.write_geometry(surf / f"{h}.{name}", V, F)
        for name in _MAPS:
            freesurfer.write_morph(surf / f"{h}.{name}", maps[name])
    return surf.parent
