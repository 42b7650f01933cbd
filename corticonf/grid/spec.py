"""The grid specification: the JSON-able description an atlas is rebuilt from.

``corticonf parametrize`` stores one with every parametrization; every later stage rebuilds the
same atlas from it (:func:`corticonf.transfer.build_atlas` with ``spec=``). It holds the chosen
resolution (cells across the unit disk for a sphere, across the chart for a disk, along the first
period for a torus) and the options below; ``build_atlas`` adds what it measured (the rule's and
the cap's resolutions, the shapes, spacings, cell counts, a torus's lattice). A stored
specification's ``skew_tol`` (the tolerance of the old approximate shear of nearly rectangular
tori, before sheared lattices got their exact shifted wrap) is ignored. The sphere charts'
layout for a resolution is :func:`corticonf.grid.sphere_grid_layout`. The rule that picks the
resolution from a mesh lives with the mesh, in :mod:`corticonf.transfer`.
"""

from __future__ import annotations

from corticonf.errors import InputError

__all__ = [
    "DEFAULT_MAX_CELLS",
    "GRID_SPEC_VERSION",
    "SPEC_DEFAULTS",
    "SPEC_OPTIONS",
    "grid_spec",
    "spec_options",
]

#: memory budget of an automatic atlas: cells in all charts together (corticonf.transfer)
DEFAULT_MAX_CELLS = 1 << 20

#: version of the grid specification written by :func:`corticonf.transfer.build_atlas`
GRID_SPEC_VERSION = 1

#: options of :func:`corticonf.transfer.build_atlas` that a grid specification carries
SPEC_OPTIONS = (
    "overlap",
    "edge_percentile",
    "min_resolution",
    "max_cells",
    "transfer_mode",
    "smooth_edges",
    "smooth_corrections",
)

#: their defaults
SPEC_DEFAULTS = {
    "overlap": 1.25,
    "edge_percentile": 1.0,
    "min_resolution": 32,
    "max_cells": DEFAULT_MAX_CELLS,
    "transfer_mode": "smooth",
    "smooth_edges": 1.0,
    "smooth_corrections": 0,
}


def grid_spec(built) -> dict:
    """The grid specification (a JSON-able dict) of an atlas or transfer from
    :func:`corticonf.transfer.build_atlas`: ``build_atlas(V, F, param, spec=grid_spec(t))``
    rebuilds it."""
    spec = getattr(built, "spec", None)
    if not spec:
        raise ValueError("grid_spec needs an atlas or transfer returned by build_atlas")
    return dict(spec)


def spec_options(spec: dict) -> dict:
    """The :data:`SPEC_OPTIONS` a stored specification sets (its version checked)."""
    if not isinstance(spec, dict):
        raise ValueError(f"a grid spec must be a dict, got {type(spec).__name__}")
    version = spec.get("version")
    if version != GRID_SPEC_VERSION:
        # a parametrization file from another corticonf: the input, not the call, is at fault
        raise InputError(
            f"grid spec version {version!r} is not supported (this corticonf writes "
            f"{GRID_SPEC_VERSION}); run `corticonf parametrize` again"
        )
    return {k: spec[k] for k in SPEC_OPTIONS if k in spec}
