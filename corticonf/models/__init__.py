"""Image models on surfaces, solved on the conformal charts (paper section 5).

Atlas level (grid fields per chart of a :class:`corticonf.grid.ChartAtlas`):
:func:`chan_vese` (eq. 15-18), :func:`rof` (eq. 20-24), :func:`cdd` (eq. 25-31), each returning a
:class:`ModelResult` with per-chart fields and the energy history. Mesh level (per-vertex maps):
:func:`chan_vese_on_surface`, :func:`rof_on_surface`, :func:`cdd_on_surface`.
"""

from corticonf.models._common import ModelResult
from corticonf.models.cdd import cdd, harmonic_fill
from corticonf.models.chan_vese import chan_vese, chan_vese_energy
from corticonf.models.rof import rof, rof_energy
from corticonf.models.surface import (
    SurfaceModelResult,
    cdd_on_surface,
    chan_vese_on_surface,
    mesh_harmonic_fill,
    prepare_atlas,
    rof_on_surface,
)

__all__ = [
    "ModelResult",
    "SurfaceModelResult",
    "cdd_on_surface",
    "chan_vese_on_surface",
    "mesh_harmonic_fill",
    "prepare_atlas",
    "rof_on_surface",
    "cdd",
    "chan_vese",
    "chan_vese_energy",
    "harmonic_fill",
    "rof",
    "rof_energy",
]
