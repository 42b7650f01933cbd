import dataclasses

import numpy as np
import pytest

from corticonf.grid import (
    analytic_sphere_atlas,
    analytic_torus_atlas,
    flat_atlas,
)
from corticonf.models import cdd, harmonic_fill
from corticonf.testing.atlases import disk_atlas, sphere_xyz


def _edge(n=64):
    Y, X = np.mgrid[:n, :n] + 0.5
    truth = np.tanh((X - 0.7 * Y - 15) / 1.5)
    hole = (np.abs(X - 32) < 9) & (np.abs(Y - 32) < 9)
    return truth, hole


def test_outside_untouched_exactly_on_every_atlas():
    rng = np.random.default_rng(0)
    sph = analytic_sphere_atlas(32)
    tor = analytic_torus_atlas(nu=48)
    dsk = disk_atlas(48)
    for atlas in (flat_atlas(40, 40), dsk, sph, tor):
        f = [rng.standard_normal(c.shape) for c in atlas.charts]
        region = []
        for c in atlas.charts:
            U, V = c.centres()
            u0 = 0.5 * (U.min() + U.max())
            region.append((np.abs(U - u0) < 4 * c.hx) & (np.abs(V - 0.3 * V.max()) < 4 * c.hy))
        cell = min(float(np.sqrt(c.lam[c.inside]).min()) * c.hx for c in atlas.charts)
        for kappa_scale in (0.0, 2 * cell):
            r = cdd(atlas, f, region, max_num_iter=20, kappa_scale=kappa_scale)
            for c, z, g, reg in zip(atlas.charts, r.fields, f, region, strict=True):
                keep = ~(reg & c.inside)
                assert np.array_equal(z[keep], g[keep])
                assert np.isfinite(z).all()


def test_straight_edge_beats_harmonic_fill():
    truth, hole = _edge()
    a = flat_atlas(*truth.shape)
    h = harmonic_fill(a, [truth], [hole])[0]
    r = cdd(a, [truth], [hole], dt=5.0, max_num_iter=400)
    err_h = np.abs(h - truth)[hole].mean()
    err_c = np.abs(r.fields[0] - truth)[hole].mean()
    assert err_c < 0.8 * err_h
    # maximum principle: the fill stays within the boundary data's range
    assert r.fields[0].max() <= truth.max() + 1e-12
    assert r.fields[0].min() >= truth.min() - 1e-12


def test_ridge_across_the_hole_is_reconnected():
    # a smooth ridge crossing a round hole: the harmonic fill sags in the middle (maximum
    # principle, mean-value property); CDD with a regularised isophote curvature joins the
    # ridge's isophotes across the hole and recovers it far better. Unregularised, the
    # curvature of the eps-regularised gradient is dominated by the flat flanks and it does not.
    n = 64
    Y, X = np.mgrid[:n, :n] + 0.5
    truth = np.exp(-(((X - 0.5 * Y - 16) / 6.0) ** 2))
    hole = (X - 32) ** 2 + (Y - 32) ** 2 < 10**2
    a = flat_atlas(n, n)
    h = harmonic_fill(a, [truth], [hole])[0]
    r = cdd(a, [truth], [hole], dt=5.0, max_num_iter=300, kappa_scale=2.0)

    def rmse(z):
        return float(np.sqrt(np.mean((z - truth)[hole] ** 2)))

    assert rmse(r.fields[0]) < 0.6 * rmse(h)
    # ... and it is a steady state, not an early stop: measured 155 iterations, rmse 0.026
    # against the harmonic fill's 0.315
    assert r.converged and r.info["residual"][-1] <= 1e-4
    raw = cdd(a, [truth], [hole], dt=5.0, max_num_iter=150)
    # measured 0.301 (the unregularised iteration before issue 22: 0.33 at 150 iterations)
    assert rmse(raw.fields[0]) > 0.8 * rmse(h)
    assert r.fields[0][hole].max() <= truth[~hole].max() + 1e-12
    assert r.fields[0][hole].min() >= truth[~hole].min() - 1e-12


def test_linear_map_is_kept():
    # a linear ramp is harmonic and has straight isophotes (kappa = 0): both fills are exact
    Y, X = np.mgrid[:40, :40].astype(float)
    f = 0.3 * X - 0.2 * Y
    hole = (np.abs(X - 20) < 6) & (np.abs(Y - 18) < 5)
    a = flat_atlas(40, 40)
    r = cdd(a, [np.where(hole, 0.0, f)], [hole], max_num_iter=50)
    np.testing.assert_allclose(r.fields[0], f, atol=1e-8)


def test_harmonic_fill_on_the_sphere_across_the_equator():
    # Re(z) = X / (1 + Z) is harmonic on the sphere away from the south pole (Delta_M is
    # conformally invariant): the fill of a cap centred on the equator, split between the two
    # charts, must reproduce it up to discretisation error
    atlas = analytic_sphere_atlas(48)
    P = sphere_xyz(atlas)
    f = [X / (1 + Z) for X, _, Z in P]
    hole = [(X > 0.85) for X, _, _ in P]
    f_holed = [np.where(h, 0.0, g) for h, g in zip(hole, f, strict=True)]
    z = harmonic_fill(atlas, f_holed, hole)
    err = max(
        float(np.abs(a - b)[h & c.owned].max())
        for a, b, h, c in zip(z, f, hole, atlas.charts, strict=True)
    )
    assert err < 0.01
    # CDD moves away from the harmonic fill (these isophotes are not geodesics) but stays
    # within the boundary data (maximum principle) and seamless between the charts
    r = cdd(atlas, f_holed, hole, max_num_iter=100)
    ring_vals = np.concatenate(
        [g[c.inside & ~h] for g, h, c in zip(f, hole, atlas.charts, strict=True)]
    )
    for zc, h, c in zip(r.fields, hole, atlas.charts, strict=True):
        vals = zc[h & c.inside]
        assert vals.size == 0 or (vals.min() >= -1e-12 and vals.max() <= ring_vals.max() + 1e-12)
    ex = atlas.exchange(r.fields)
    for c, a, b, h in zip(atlas.charts, ex, r.fields, hole, strict=True):
        ring = c.inside & ~c.owned & h
        np.testing.assert_allclose(a[ring], b[ring], atol=1e-12)


def test_cdd_converges_across_the_sphere_overlap():
    """On the two-chart sphere (a cap split between the charts, the overlap exchanged after
    every step) the smoothed-curvature CDD reaches its steady state (measured 16 iterations),
    stays within the boundary data and is seamless."""
    atlas = analytic_sphere_atlas(48)
    P = sphere_xyz(atlas)
    f = [X / (1 + Z) for X, _, Z in P]
    hole = [(X > 0.85) for X, _, _ in P]
    cell = min(float(np.sqrt(c.lam[c.inside]).min()) * c.hx for c in atlas.charts)
    r = cdd(atlas, f, hole, dt=5.0, max_num_iter=100, kappa_scale=2 * cell)
    assert r.converged and r.n_iter < 100 and r.info["residual"][-1] <= 1e-4
    ring = np.concatenate([g[c.inside & ~h] for g, h, c in zip(f, hole, atlas.charts, strict=True)])
    for zc, h, c in zip(r.fields, hole, atlas.charts, strict=True):
        vals = zc[h & c.inside]
        assert vals.size == 0 or (
            vals.min() >= ring.min() - 1e-12 and vals.max() <= ring.max() + 1e-12
        )
    for c, a, b, h in zip(atlas.charts, atlas.exchange(r.fields), r.fields, hole, strict=True):
        overlap = c.inside & ~c.owned & h
        np.testing.assert_allclose(a[overlap], b[overlap], atol=1e-12)


def test_validation():
    a = flat_atlas(10, 10)
    f = np.zeros((10, 10))
    with pytest.raises(ValueError, match="empty"):
        cdd(a, [f], [np.zeros((10, 10), bool)])
    with pytest.raises(ValueError, match="covers all"):
        cdd(a, [f], [np.ones((10, 10), bool)])
    with pytest.raises(ValueError, match="init"):
        cdd(a, [f], [np.eye(10, dtype=bool)], init="zero")
    with pytest.raises(ValueError, match="dt"):
        cdd(a, [f], [np.eye(10, dtype=bool)], dt=0)
    with pytest.raises(ValueError, match="kappa_scale"):
        cdd(a, [f], [np.eye(10, dtype=bool)], kappa_scale=-1.0)
    with pytest.raises(ValueError, match="kappa_reg"):
        cdd(a, [f], [np.eye(10, dtype=bool)], kappa_reg=-1.0)


def test_cdd_on_surface_and_cli(tmp_path):
    import json

    import trimesh

    from corticonf.conformal import parametrize
    from corticonf.io import load_map, save_map, save_mask, save_surface
    from corticonf.mesh.surface import Surface
    from corticonf.models import cdd_on_surface, mesh_harmonic_fill
    from corticonf.pipeline.cli import main

    m = trimesh.creation.icosphere(subdivisions=3, radius=50.0)
    V, F = np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)
    values = np.tanh((V[:, 0] + 0.5 * V[:, 1]) / 10.0)
    region = np.linalg.norm(V - V[np.argmax(V[:, 0])], axis=1) < 18.0
    r = cdd_on_surface(V, F, np.where(region, 99.0, values), region, max_num_iter=200)
    # outside the region: exactly the input; inside: filled from the boundary, not from the 99s
    assert np.array_equal(r.values[~region], values[~region])
    assert np.all(np.abs(r.values[region]) <= 1.0)
    h = mesh_harmonic_fill(V, F, values, region)
    assert np.array_equal(h[~region], values[~region])
    with pytest.raises(ValueError, match="empty"):
        cdd_on_surface(V, F, values, np.zeros_like(region))
    # isolated vertices (no region neighbour) keep the harmonic fill; CDD runs on the rest
    isolated = np.zeros_like(region)
    isolated[[0, np.argmin(V[:, 0])]] = True
    ri = cdd_on_surface(V, F, values, isolated, max_num_iter=50)
    np.testing.assert_array_equal(ri.values, mesh_harmonic_fill(V, F, values, isolated))
    assert ri.grid.n_iter == 0 and ri.grid.info["n_cdd_vertices"] == 0
    both = region | isolated
    rb = cdd_on_surface(V, F, values, both, max_num_iter=50)
    hb = mesh_harmonic_fill(V, F, values, both)
    assert rb.grid.info["n_cdd_vertices"] == int(region.sum())
    np.testing.assert_array_equal(rb.values[isolated], hb[isolated])
    assert not np.allclose(rb.values[region], hb[region])

    surf = tmp_path / "s.surf.gii"
    save_surface(surf, Surface(V, F))
    save_map(tmp_path / "m.shape.gii", values)
    save_mask(tmp_path / "r.label.gii", region)
    save_mask(tmp_path / "none.label.gii", np.zeros_like(region))
    parametrize((V, F)).save(tmp_path / "p.npz")
    base = ["inpaint", str(surf), str(tmp_path / "m.shape.gii"), "--param", str(tmp_path / "p.npz")]
    out = ["-o", str(tmp_path / "o.shape.gii"), "--report", str(tmp_path / "o.json")]
    assert main(base + ["--region", str(tmp_path / "r.label.gii")] + out) == 0
    got = load_map(tmp_path / "o.shape.gii")
    # float32 GIFTI round trip of the untouched values
    assert np.array_equal(got[~region], values[~region].astype(np.float32))
    rep = json.loads((tmp_path / "o.json").read_text())
    assert rep["metrics"]["max_change_outside_region"] == 0.0
    assert rep["metrics"]["n_region_vertices"] == int(region.sum())
    # the defaults are recorded: half the median edge length, CDD's finer grid
    from corticonf.models.surface import CDD_CELL_FRACTION, median_edge_length

    assert np.isclose(rep["parameters"]["kappa_scale_mm"], 0.5 * median_edge_length(V, F))
    assert rep["parameters"]["cell_fraction"] == CDD_CELL_FRACTION
    assert (
        main(base + ["--region", str(tmp_path / "r.label.gii"), "--kappa-scale", "-1"] + out) == 2
    )
    # an empty region passes the map through
    assert main(base + ["--region", str(tmp_path / "none.label.gii")] + out) == 0
    assert np.array_equal(load_map(tmp_path / "o.shape.gii"), values.astype(np.float32))
    rep = json.loads((tmp_path / "o.json").read_text())
    assert np.isclose(rep["parameters"]["kappa_scale_mm"], 0.5 * median_edge_length(V, F))


def test_median_edge_length():
    from corticonf.models.surface import median_edge_length

    # unit square split along a diagonal: unique edges 1, 1, 1, 1 and sqrt(2)
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    assert median_edge_length(V, F) == 1.0


def test_curvature_smoothing_and_kappa_are_tied_across_the_sphere_seam():
    """Eq. 31's ``kappa`` and its smoothing see across the seam: on a patch straddling the
    sphere's chart border, the crops' tied cells (refreshed by the exchange from the other
    chart's smoothed cells) hold exactly the exchange of the other chart's smoothed map and
    curvature, and every other band cell solves the heat step with those as data, i.e. the
    smoothing is the atlas's tied heat step, solved to round-off (not chart by chart)."""
    import scipy.sparse as sp

    from corticonf import operators
    from corticonf.models import cdd_crops as mod

    atlas = analytic_sphere_atlas(48)
    P = sphere_xyz(atlas)
    region = [
        (np.abs(Z) < 0.2) & (X > 0.6) & c.inside
        for (X, _, Z), c in zip(P, atlas.charts, strict=True)
    ]
    f = [X + 0.5 * Y * Z + Z**2 for X, Y, Z in P]
    cell = min(float(np.sqrt(c.lam[c.inside]).min()) * c.hx for c in atlas.charts)
    kappa_scale, margin = 2 * cell, 10
    pieces = mod.region_pieces(atlas, region, margin)
    for pc in pieces:
        mod.prepare_smoother(pc, kappa_scale)
    assert all(pc.tied.sum() > 20 and pc.interface.size > 5 for pc in pieces)
    interface = mod.tied_interface(atlas, pieces)
    smoothed = mod.smoothed_for_curvature(atlas, f, pieces, interface)
    ex = mod.exchange_pieces(atlas, pieces, smoothed)
    for pc, s, e in zip(pieces, smoothed, ex, strict=True):
        assert np.array_equal(s[pc.tied], e[pc.tied])
        # the heat step on the free band cells, with the tied cells as Dirichlet data
        sc = pc.chart
        A = operators.laplace_beltrami_matrix(dataclasses.replace(sc, inside=pc.band))
        h2 = (mod.KAPPA_MIN_CELLS * min(sc.hx, sc.hy)) ** 2 * sc.lam.ravel()
        H = sp.identity(A.shape[0]) - sp.diags(0.5 * np.maximum(kappa_scale**2, h2)) @ A
        free = (pc.band & ~pc.tied).ravel()
        res = (H @ s.ravel() - f[pc.k][pc.sl].ravel())[free]
        assert np.abs(res).max() < 1e-10
        # the smoothing reaches across: chart by chart the tied cells would differ
        alone = pc.smoother(np.where(pc.tied, 0.0, f[pc.k][pc.sl]).ravel())
        assert np.abs(alone.reshape(s.shape)[pc.tied] - s[pc.tied]).max() > 1e-3
    weights = mod.curvature_diffusivity(atlas, f, pieces, 1.0, 1e-3, True, interface)
    kap = [
        operators.geodesic_curvature(s, pc.chart, grad_reg=1e-3)
        for s, pc in zip(smoothed, pieces, strict=True)
    ]
    kex = mod.exchange_pieces(atlas, pieces, kap)
    for pc, w, k, e in zip(pieces, weights, kap, kex, strict=True):
        np.testing.assert_allclose(w[pc.tied], np.abs(e[pc.tied]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(w[~pc.tied], np.abs(k[~pc.tied]), rtol=1e-12, atol=1e-12)


def _thin_rim(n=48):
    # a thin ring (3 cells wide, ~75 cells round) across a smooth edge: the shape of the
    # region a topology correction leaves (a membrane's rim spanning many grid cells)
    Y, X = np.mgrid[:n, :n] + 0.5
    truth = np.tanh((X - 0.7 * Y - 8) / 4.0)
    hole = np.abs(np.hypot(X - 24, Y - 24) - 12) < 1.5
    return truth, hole


def test_thin_rim_fill_is_sensible():
    truth, hole = _thin_rim()
    a = flat_atlas(*truth.shape)
    h = harmonic_fill(a, [truth], [hole])[0]
    r = cdd(a, [truth], [hole], dt=5.0, tol=1e-4, max_num_iter=100, kappa_scale=1.0)
    # measured: mean error 0.0078, harmonic fill 0.0232
    assert np.abs(r.fields[0] - truth)[hole].mean() < 0.6 * np.abs(h - truth)[hole].mean()
    assert r.fields[0][hole].max() <= truth.max() + 1e-12
    assert r.fields[0][hole].min() >= truth.min() - 1e-12


def test_cdd_converges_on_a_thin_rim():
    """The steady equation is solved, not stopped early: ``converged``, the recorded residual
    is that of the returned map (a restart from it stops at once with the same residual), the
    map is a fixed point of the step at another ``dt`` too, and it is right (measured rmse
    0.0010 against the harmonic fill's 0.0353, in 16 iterations)."""
    truth, hole = _thin_rim()
    a = flat_atlas(*truth.shape)
    r = cdd(a, [truth], [hole], dt=5.0, tol=1e-4, max_num_iter=100, kappa_scale=1.0)
    assert r.converged and r.n_iter < 100
    assert r.info["residual"][-1] <= 1e-4
    assert r.info["max_change"][-1] <= 1e-4 * np.ptp(truth[~hole])
    h = harmonic_fill(a, [truth], [hole])[0]

    def rmse(z):
        return float(np.sqrt(np.mean((z - truth)[hole] ** 2)))

    assert rmse(r.fields[0]) < 0.1 * rmse(h)
    kw = dict(kappa_scale=1.0, kappa_reg=r.info["kappa_reg"], init="keep")
    again = cdd(a, r.fields, [hole], dt=5.0, tol=1e-4, **kw)
    assert again.converged and again.n_iter == 0
    assert np.isclose(again.info["residual"][0], r.info["residual"][-1], rtol=1e-9)
    # three steps at ten times the step (tol 0: no stop) barely move a steady state
    moved = cdd(a, r.fields, [hole], dt=50.0, tol=0.0, max_num_iter=3, **kw)
    assert np.abs(moved.fields[0] - r.fields[0])[hole].max() < 1e-3 * np.ptp(truth[~hole])


def test_unregularised_curvature_weight_does_not_settle():
    """Why ``kappa_reg``: with ``g = |kappa|`` (``kappa_reg=0``) the iteration does not reach a
    steady state on the same rim (measured residual 4-6 % for 100 iterations at dt 5), and
    round-off grows from an exact steady state (a linear map, straight isophotes)."""
    truth, hole = _thin_rim()
    a = flat_atlas(*truth.shape)
    r = cdd(a, [truth], [hole], dt=5.0, max_num_iter=100, kappa_scale=1.0, kappa_reg=0.0)
    assert not r.converged and min(r.info["residual"][50:]) > 1e-2
    Y, X = np.mgrid[:40, :40].astype(float)
    f = 0.3 * X - 0.2 * Y
    box = (np.abs(X - 20) < 6) & (np.abs(Y - 18) < 5)
    lin = cdd(flat_atlas(40, 40), [f], [box], max_num_iter=20, kappa_reg=0.0, tol=0.0)
    assert lin.info["max_change"][-1] > 100 * lin.info["max_change"][0]
    ok = cdd(flat_atlas(40, 40), [f], [box], max_num_iter=20)
    assert ok.converged and ok.n_iter == 0


def test_cdd_steady_state_does_not_depend_on_dt():
    """The steady state is a property of the equation: solved tightly at dt 1 and dt 5, the
    ridge's fills agree (measured 1e-5 of the range apart with a change tolerance of 1e-7)."""
    n = 64
    Y, X = np.mgrid[:n, :n] + 0.5
    truth = np.exp(-(((X - 0.5 * Y - 16) / 6.0) ** 2))
    hole = (X - 32) ** 2 + (Y - 32) ** 2 < 10**2
    a = flat_atlas(n, n)
    fills = []
    for dt in (1.0, 5.0):
        r = cdd(a, [truth], [hole], dt=dt, tol=1e-6, max_num_iter=3000, kappa_scale=2.0)
        assert r.converged and r.info["residual"][-1] <= 1e-6
        fills.append(r.fields[0][hole])
    assert np.abs(fills[0] - fills[1]).max() < 1e-3 * np.ptp(truth)


def test_broken_bar_is_connected():
    """Chan & Shen's connectivity principle: a bar 5 wide broken by a 16 x 16 hole. TV
    inpainting (``p = 0``) breaks it (the shorter level lines), the harmonic fill sags; CDD
    joins it, converged (measured rmse: CDD 0.115, harmonic 0.289, TV 0.439)."""
    n = 64
    Y, X = np.mgrid[:n, :n] + 0.5
    truth = np.exp(-(((X + 0.3 * Y - 42) / 2.5) ** 2))
    hole = (np.abs(X - 32) < 8) & (np.abs(Y - 32) < 8)
    a = flat_atlas(n, n)

    def rmse(z):
        return float(np.sqrt(np.mean((z - truth)[hole] ** 2)))

    h = harmonic_fill(a, [truth], [hole])[0]
    r = cdd(a, [truth], [hole], dt=5.0, max_num_iter=300, kappa_scale=2.0)
    tv = cdd(a, [truth], [hole], p=0.0, dt=5.0, max_num_iter=300, kappa_scale=2.0, kappa_reg=0.0)
    assert r.converged and r.info["residual"][-1] <= 1e-4 and tv.converged
    assert rmse(r.fields[0]) < 0.5 * rmse(h) and rmse(r.fields[0]) < 0.5 * rmse(tv.fields[0])
