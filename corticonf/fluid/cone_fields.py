"""The harmonic velocity fields of a ``"cylinders"`` atlas with cone charts at the zeros.

The fields of :func:`corticonf.fluid.harmonic.harmonic_fields` are built on the cylinder
charts alone (:func:`corticonf.grid.cone_charts.without_cone_charts`); on a cone chart they are
carried as 1-forms: with ``zeta = w^(k+1)`` (eq. K1 of :mod:`corticonf.grid.cone_charts`) a
covariant field ``h = Re(h_z dz)``, ``h_z = h_1 - i h_2``, has ``h_w = h_z (k + 1) w^k``.
``du`` and ``dv`` (constant in ``z``) are exact there: ``h_w = (k + 1) w^k`` and
``-i (k + 1) w^k``. The other ``2g - 2`` are the cylinders' fields read (bilinear, across the
cuts) at each cone cell's mesh point (its face and barycentric coordinates): next to the zero
they carry the cylinders' error there (their components grow like ``|z - z0|^(-k/(k+1))``,
reports/fluid.md "The fluid next to a zero").
"""

from __future__ import annotations

import numpy as np

from corticonf.fluid.harmonic import harmonic_fields
from corticonf.grid.cone_charts import without_cone_charts
from corticonf.grid.cylinder_sampling import CylinderSampler

__all__ = ["cone_harmonic_fields"]


def cone_harmonic_fields(atlas, basis) -> list:
    """The ``2g`` harmonic fields (covariant components per chart) of an atlas with cone
    charts (module docstring).

    Parameters
    ----------
    atlas : ChartAtlas
        A ``"cylinders"`` atlas with cone charts (``gluing.cones``).
    basis : HolomorphicBasis
        The mesh's harmonic forms (:func:`~corticonf.conformal.genus.holomorphic_basis`).

    Returns
    -------
    list of fields
        As :func:`~corticonf.fluid.harmonic.harmonic_fields`, one ``(h_1, h_2)`` per chart,
        the cylinders' first and the cone charts' after them.
    """
    g = atlas.gluing
    if not atlas.topology.glued or not getattr(g, "cones", None):
        raise ValueError("cone_harmonic_fields needs a 'cylinders' atlas with cone charts")
    base = without_cone_charts(atlas)
    fields = harmonic_fields(base, basis)
    ncyl = len(base.charts)
    sampler = CylinderSampler(base, order=1)
    Z = np.asarray(g.face_z, dtype=complex)
    lab = np.asarray(g.face_chart, dtype=np.int64)
    out = [list(f) for f in fields]
    for cc in g.cones:
        c = atlas.charts[cc.chart]
        U, V = c.centres()
        wcell = (U + 1j * V).ravel()
        jac = (cc.order + 1) * wcell**cc.order
        fm = cc.cell_face.ravel()
        q = np.sum(cc.cell_bary.reshape(-1, 3) * Z[fm], axis=1)
        pts = sampler.at(lab[fm], q.real, q.imag)
        for j, f in enumerate(fields):
            if j < 2:
                hz = np.full(wcell.size, 1.0 + 0j) if j == 0 else np.full(wcell.size, -1j)
            else:
                prep = [sampler.prepare([h[i] for h in f[:ncyl]]) for i in (0, 1)]
                hz = pts.scalar(prep[0]) - 1j * pts.scalar(prep[1])
            hw = (hz * jac).reshape(c.shape)
            out[j].append((hw.real.copy(), -hw.imag.copy()))
    return out
