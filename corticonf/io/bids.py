"""BIDS-derivative file names and dataset description."""

from __future__ import annotations

import os
import re

from corticonf import __version__
from corticonf.errors import InputError
from corticonf.io.atomic import write_json

_LABEL = re.compile(r"^[A-Za-z0-9]+$")

#: entities carried from an input's name to its outputs, in BIDS order (``sub`` first)
ENTITIES = ("sub", "ses", "acq", "ce", "rec", "run")
_ENTITY = re.compile(r"^([a-z]+)-([A-Za-z0-9]+)$")
#: regex of an entity stem ``sub-<l>[_ses-<l>][_acq-<l>][_ce-<l>][_rec-<l>][_run-<index>]``
STEM_PATTERN = (
    r"sub-[A-Za-z0-9]+(?:_ses-[A-Za-z0-9]+)?(?:_acq-[A-Za-z0-9]+)?(?:_ce-[A-Za-z0-9]+)?"
    r"(?:_rec-[A-Za-z0-9]+)?(?:_run-[0-9]+)?"
)
#: regex of the folder of a stem's outputs: ``sub-<l>[/ses-<l>]``
FOLDER_PATTERN = r"sub-[A-Za-z0-9]+(?:/ses-[A-Za-z0-9]+)?"


def is_label(text: str) -> bool:
    """Whether ``text`` is a BIDS label (letters and digits only, not empty)."""
    return bool(_LABEL.match(text))


def bids_label(text: str) -> str:
    """The BIDS label of a subject given as ``'01'`` or ``'sub-01'``.

    Never rewrites a name into another one: anything but letters and digits after the optional
    ``sub-`` is refused (folders ``sub-09``, ``sub-0 9`` and ``09`` are not merged into one
    subject).
    """
    label = text[4:] if text.startswith("sub-") else text
    if not is_label(label):
        # a subject folder or --subject value: the user's input
        raise InputError(
            f"{text!r} is not a BIDS subject label (letters and digits only, optionally after "
            "'sub-')"
        )
    return label


def parse_entities(name: str) -> dict[str, str]:
    """``'sub-01_ses-1_run-2'`` -> ``{'sub': '01', 'ses': '1', 'run': '2'}``.

    The name must start with ``sub-`` and hold only the entities of :data:`ENTITIES`, each at
    most once and in BIDS order, with letter-and-digit labels (``run``: digits); anything else
    raises :class:`InputError` saying why.
    """
    parts = name.split("_")
    out: dict[str, str] = {}
    last = -1
    for part in parts:
        m = _ENTITY.match(part)
        if not m:
            raise InputError(
                f"{name!r} is not a BIDS entity list: {part!r} is not <key>-<label> with a "
                "label of letters and digits"
            )
        key, value = m.groups()
        if key not in ENTITIES:
            raise InputError(
                f"{name!r}: entity {key!r} is not one corticonf carries ({', '.join(ENTITIES)})"
            )
        i = ENTITIES.index(key)
        if i <= last:
            raise InputError(f"{name!r}: entity {key!r} repeated or out of BIDS order")
        if key == "run" and not value.isdigit():
            raise InputError(f"{name!r}: run must be an index (digits), got {value!r}")
        last = i
        out[key] = value
    if "sub" not in out or parts[0] != f"sub-{out['sub']}":
        raise InputError(f"{name!r} does not start with sub-<label>")
    return out


def entity_stem(entities: dict[str, str]) -> str:
    """``{'sub': '01', 'ses': '1'}`` -> ``'sub-01_ses-1'`` (BIDS order)."""
    return "_".join(f"{k}-{entities[k]}" for k in ENTITIES if entities.get(k))


def entity_folder(entities: dict[str, str]) -> str:
    """The BIDS folder of a stem's files: ``'sub-01'`` or ``'sub-01/ses-1'``."""
    folder = f"sub-{entities['sub']}"
    return f"{folder}/ses-{entities['ses']}" if entities.get("ses") else folder


def stem_folder(stem: str) -> str:
    """:func:`entity_folder` of a stem string."""
    return entity_folder(parse_entities(stem))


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
