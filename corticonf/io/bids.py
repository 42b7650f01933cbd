"""BIDS-derivative file names and dataset description."""

from __future__ import annotations

import os
import re

from corticonf import __version__
from corticonf.errors import InputError
from corticonf.io.atomic import write_json

_LABEL = re.compile(r"^[A-Za-z0-9]+$")


def bids_label(text: str) -> str:
    """A BIDS label from any subject folder name (non-alphanumerics removed, ``sub-`` dropped)."""
    text = text[4:] if text.startswith("sub-") else text
    label = re.sub(r"[^A-Za-z0-9]", "", text)
    if not label:
        # a subject folder or --subject value: the user's input
        raise InputError(f"cannot make a BIDS label from {text!r} (no letter or digit)")
    return label


def bids_name(
    subject: str,
    hemi: str,
    suffix: str,
    extension: str,
    desc: str | None = None,
    session: str | None = None,
    space: str | None = None,
) -> str:
    """``sub-<l>[_ses-<l>]_hemi-<L|R>[_space-<s>][_desc-<d>]_<suffix><extension>``."""
    if hemi not in ("L", "R"):
        raise ValueError(f"hemi must be 'L' or 'R', got {hemi!r}")
    parts = [f"sub-{bids_label(subject)}"]
    if session:
        parts.append(f"ses-{bids_label(session)}")
    parts.append(f"hemi-{hemi}")
    if space:
        parts.append(f"space-{space}")
    if desc:
        if not _LABEL.match(desc):
            raise ValueError(f"desc must be alphanumeric, got {desc!r}")
        parts.append(f"desc-{desc}")
    return "_".join(parts) + f"_{suffix}{extension}"


def write_dataset_description(root: str | os.PathLike, sources: list[str] | None = None) -> None:
    payload = {
        "Name": "corticonf derivatives",
        "BIDSVersion": "1.9.0",
        "DatasetType": "derivative",
        "GeneratedBy": [{"Name": "corticonf", "Version": __version__}],
    }
    if sources:
        payload["SourceDatasets"] = [{"URL": s} for s in sources]
    write_json(os.path.join(os.fspath(root), "dataset_description.json"), payload)
