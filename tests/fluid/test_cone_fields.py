"""The genus-2 fluid on an atlas with cone charts at the zeros (``SurfaceFluid(...,
cone_charts=True)``, ``corticonf.fluid.cone_fields``): the harmonic fields carried to the cone
charts as 1-forms keep their surface inner products, and the default scheme runs on the atlas
with its energy bound."""

from __future__ import annotations

import numpy as np
import pytest

from corticonf.conformal.genus import best_periodic_form, holomorphic_basis
from corticonf.fluid import SurfaceFluid
from corticonf.fluid.cone_diagnostics import steady_mode
from corticonf.fluid.cone_fields import cone_harmonic_fields
from corticonf.fluid.diagnostics import kinetic_energy
from corticonf.fluid.harmonic import harmonic_fields, harmonic_gram
from corticonf.grid.cone_charts import add_cone_charts, without_cone_charts
from corticonf.grid.cylinders import cylinder_atlas
from corticonf.testing.meshes import double_torus


@pytest.fixture(scope="module")
def setting():
    V, F, _ = double_torus(24)
    basis = holomorphic_basis(F, V=V)
    base = cylinder_atlas(basis, best_periodic_form(basis)["x"], n=64)
    e1, e2 = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    atlas = add_cone_charts(base, V, F, 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1))
    assert atlas is not None
    return basis, atlas


def test_the_harmonic_fields_keep_their_gram_matrix_on_the_cone_charts(setting):
    """``<h_k, h_l> = int (h_k1 h_l1 + h_k2 h_l2) du dv`` is conformally invariant, so the
    fields carried to the cone charts by ``h_w = h_z (k + 1) w^k`` and integrated with the
    partition of unity give the cylinders' Gram matrix (to the quadrature's difference next
    to the zeros); ``du`` and ``dv`` stay orthogonal."""
    basis, atlas = setting
    base = without_cone_charts(atlas)
    G0 = harmonic_gram(base, harmonic_fields(base, basis))
    fields = cone_harmonic_fields(atlas, basis)
    assert len(fields) == 4 and all(len(f) == len(atlas.charts) for f in fields)
    G = harmonic_gram(atlas, fields)
    # measured 1.0e-3 (the Jacobian left out of du, dv: 0.12)
    assert np.abs(G - G0).max() < 0.005 * np.abs(G0).max(), (G, G0)
    assert abs(G[0, 1]) < 1e-6 * G[0, 0]
    with pytest.raises(ValueError, match="cone charts"):
        cone_harmonic_fields(base, basis)


def test_the_default_scheme_runs_on_the_cone_charts_and_its_energy_does_not_grow(setting):
    """With its defaults (both limiters, nu > 0) the energy of every step is at most the one
    before it (the energy limiter's bound, then viscosity), the state stays finite, and an
    atlas with cone charts is refused unless asked for."""
    basis, atlas = setting
    with pytest.raises(ValueError, match="cone_charts=True"):
        SurfaceFluid(atlas, nu=0.01, dt=0.01, basis=basis)
    fl = SurfaceFluid(atlas, nu=0.01, dt=0.01, basis=basis, cone_charts=True)
    _, x = steady_mode(fl.system, 3)
    fl.set_vorticity(fl.system.scatter(x))
    e = [kinetic_energy(fl)]
    for _ in range(4):
        fl.step()
        e.append(kinetic_energy(fl))
    assert all(np.isfinite(w[c.inside]).all() for w, c in zip(fl.omega, atlas.charts, strict=True))
    assert np.all(np.diff(e) <= 1e-12 * e[0]), e
    assert e[-1] > 0.5 * e[0]
