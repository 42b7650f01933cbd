"""The genus-2 fluid next to a zero of the form (issue 22 point 3(c)): a steady eigenmode of the
atlas's own Laplacian at ``nu = 0`` (``corticonf.fluid.cone_diagnostics``) must stay put; its
error within a fixed 3D distance of a zero, under refinement (reports/fluid.md, "The fluid next
to a zero"; the full ladder: ``benchmarks/bench_fluid_cones.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from corticonf.conformal.genus import best_periodic_form, holomorphic_basis
from corticonf.fluid import SurfaceFluid
from corticonf.fluid.cone_diagnostics import steady_mode, zero_distance
from corticonf.grid import flat_torus_atlas
from corticonf.grid.cone_charts import add_cone_charts
from corticonf.grid.cylinders import cylinder_atlas
from corticonf.testing.meshes import double_torus

R_NEAR = 0.8  # 3D distance of "next to a zero" (the mesh is 7.4 x 3.4 x 1)
T_END = 0.05


def _face_areas(V, F):
    e1, e2 = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    return 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)


@pytest.fixture(scope="module")
def ladders():
    """The first non-constant mode at nu = 0, limiters off, run to T_END at n = 64, 128 with
    dt = 0.01 * 32 / n: the largest error within / beyond R_NEAR of a zero (over max |omega|),
    and how well the Poisson solve reproduces the mode's stream function; on the cylinder
    charts alone and with the cone charts at the zeros (``add_cone_charts``)."""
    V, F, _ = double_torus(24)
    basis = holomorphic_basis(F, V=V)
    form = best_periodic_form(basis)
    out = {"cylinders": {}, "cone charts": {}}
    for n, kind in (
        (64, "cylinders"),
        (128, "cylinders"),
        (64, "cone charts"),
        (128, "cone charts"),
    ):
        atlas = cylinder_atlas(basis, form["x"], n=n)
        if kind == "cone charts":
            atlas = add_cone_charts(atlas, V, F, _face_areas(V, F))
            assert atlas is not None
        dist = zero_distance(atlas, V, F)
        fl = SurfaceFluid(
            atlas,
            nu=0.0,
            dt=0.01 * 32 / n,
            basis=basis,
            limiter=False,
            energy_limiter=False,
            cone_charts=kind == "cone charts",
        )
        mu, x = steady_mode(fl.system, 1)
        fl.set_vorticity(fl.system.scatter(x))
        res = (fl.system.gather(fl.psi) + x / mu) * mu
        om0 = [w.copy() for w in fl.omega]
        for _ in range(int(round(T_END / fl.dt))):
            fl.step()
        err = [np.abs(w - w0) for w, w0 in zip(fl.omega, om0, strict=True)]
        near = max(
            float(e[c.owned & (d < R_NEAR)].max(initial=0.0))
            for e, d, c in zip(err, dist, atlas.charts, strict=True)
        )
        far = max(
            float(e[c.owned & (d > 2 * R_NEAR)].max(initial=0.0))
            for e, d, c in zip(err, dist, atlas.charts, strict=True)
        )
        out[kind][n] = {"near": near, "far": far, "psi": float(res.max() - res.min())}
    return out


@pytest.mark.parametrize("kind", ["cylinders", "cone charts"])
def test_the_steady_mode_is_exact_for_the_poisson_solve_and_second_order_far_from_the_zeros(
    ladders, kind
):
    """What moves the mode is the transport alone (the Poisson solve gives its stream function
    to round-off), and away from the zeros it converges at the scheme's order (2: cubic reads,
    midpoint backtrace; measured 2.0 from n = 64 to 128 on the cylinders, 2.0 with the cone
    charts)."""
    ladder = ladders[kind]
    for r in ladder.values():
        assert r["psi"] < 1e-9
    order = np.log2(ladder[64]["far"] / ladder[128]["far"])
    assert order > 1.5, ladder
    assert ladder[128]["far"] < 2e-5


def test_the_error_next_to_a_zero_converges_at_first_order(ladders):
    """With the cone charts the steady mode's largest error within R_NEAR of a zero falls at
    least at first order from n = 64 to 128 (measured 5.6e-3 -> 6.9e-4, order 3.0; 1.7e-4 at
    n = 256 in ``benchmarks/bench_fluid_cones.py``). It stalled (order -0.1) while an
    uncovered ghost cell next to a zero, which copies its neighbour's face and barycentric
    coordinates, was converted to the cone chart at that neighbour's ``w``; on the cylinders
    alone it still stalls (order 0.26 here: a field smooth on the surface is Hoelder-1/(k+1)
    in ``z`` next to a zero of order k)."""
    ladder = ladders["cone charts"]
    order = np.log2(ladder[64]["near"] / ladder[128]["near"])
    assert order > 1.0, ladder
    cyl = ladders["cylinders"]
    assert np.log2(cyl[64]["near"] / cyl[128]["near"]) < 0.8, cyl


def test_the_cone_charts_lower_the_error_next_to_a_zero(ladders):
    """With the cone charts (reads next to a zero in ``w``, ``ConeAtlasSampler``) the steady
    mode's error within R_NEAR of a zero is below the cylinders' alone at both resolutions
    (measured 5.6e-3 / 6.9e-4 against 1.07e-2 / 8.9e-3)."""
    for n in (64, 128):
        assert ladders["cone charts"][n]["near"] < 0.6 * ladders["cylinders"][n]["near"], ladders


def test_zero_distance_and_steady_mode_validate_their_inputs():
    V, F, _ = double_torus(16)
    basis = holomorphic_basis(F, V=V)
    atlas = cylinder_atlas(basis, best_periodic_form(basis)["x"], n=32)
    d = zero_distance(atlas, V, F)
    assert [x.shape for x in d] == [c.shape for c in atlas.charts]
    # the zeros are vertices: some cell lies within a cell's diagonal of one, none at 0
    assert 0 < min(float(x.min()) for x in d) < 1.0
    with pytest.raises(ValueError, match="faces"):
        zero_distance(atlas, V, F[:-1])
    with pytest.raises(ValueError, match="cylinders"):
        zero_distance(flat_torus_atlas(1j, n=8), V, F)
    fl = SurfaceFluid(atlas, nu=0.0, dt=0.01, basis=basis)
    with pytest.raises(ValueError, match="j must be"):
        steady_mode(fl.system, 0)
    mu, x = steady_mode(fl.system, 1)
    s = fl.system
    assert mu > 0 and x[np.argmax(np.abs(x))] == 1.0
    assert np.abs(-s.L @ x - mu * s.lam * x).max() < 1e-8 * np.abs(s.L @ x).max()
