"""Genus 2 as chart grids (issue 13 item 3, "operators on every topology"): the cylinders of
the periodic holomorphic form on ``meshgen.double_torus`` become periodic chart grids whose
ghost rows are tied across the cuts (``corticonf.grid.cylinders``); the grid Laplace-Beltrami
spectrum on that atlas agrees with a cotangent FEM eigen-solve on the same mesh, and the
models run on it."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from corticonf.conformal.genus import best_periodic_form, holomorphic_basis
from corticonf.grid import ChartAtlas
from corticonf.grid.cylinders import cylinder_atlas, sample_vertices, vertical_steps
from corticonf.operators import laplace_beltrami_eigenvalues
from corticonf.testing.cdd_cases import cdd_patch, genus2_inpaint_setup
from corticonf.testing.meshes import double_torus
from corticonf.testing.references import fem_eigenvalues, flat_fem_eigenpairs

K = 10


@pytest.fixture(scope="module")
def torus2():
    V, F, _ = double_torus(24)
    basis = holomorphic_basis(F, V=V)
    form = best_periodic_form(basis)
    return V, F, basis, form


@pytest.fixture(scope="module")
def atlases(torus2):
    _, _, basis, form = torus2
    return {n: cylinder_atlas(basis, form["x"], n=n) for n in (32, 64, 128)}


def test_two_cylinder_charts_cover_the_surface(torus2, atlases):
    V, F, basis, _ = torus2
    at = atlases[64]
    assert isinstance(at, ChartAtlas) and at.kind == "cylinders" and len(at.charts) == 2
    g = at.gluing
    # every face in exactly one cylinder; both cylinders alike (the mesh's mirror symmetry)
    assert sorted(np.concatenate(g.faces).tolist()) == list(range(len(F)))
    assert np.allclose(g.circumference[0], g.circumference[1], rtol=1e-6)
    assert g.uncovered == 0
    for c in at.charts:
        assert c.periodic and c.owned[1:-1].all() and not c.owned[[0, -1]].any()
        assert np.all(np.isfinite(c.lam)) and np.all(c.lam > 0)
    # the quadrature of lam is the mesh area (the cut tiles the surface, nothing twice)
    area = at.integrate([np.ones(c.shape) for c in at.charts])
    assert abs(area / basis.area.sum() - 1) < 0.01


def _developed_windings(F, fz):
    """Angle sum of the developed triangles at every vertex, in turns (1 at a regular point,
    k + 1 at a zero of order k)."""
    n = int(F.max()) + 1
    s = np.zeros(n)
    for k in range(3):
        a, b = fz[:, (k + 1) % 3] - fz[:, k], fz[:, (k + 2) % 3] - fz[:, k]
        s += np.bincount(F[:, k], np.angle(b / a), n)
    return s / (2 * np.pi)


@pytest.mark.parametrize("mesh", ["double_torus", "octagon"])
def test_no_flipped_triangles_after_the_repair(mesh, torus2, atlases):
    """Both genus-2 meshes, jittered: the P1 development flips triangles at the zeros (2 on the
    double torus, 3 on the octagon, all touching a zero); the repair (one translation per
    vertex, exact periods) leaves none, and the developed cone angles are those of a branched
    cover: ``2 pi`` everywhere but ``2g - 2 = 2`` turns in excess, next to the form's zeros."""
    from corticonf.conformal.genus import integrate_form, zeros_of_form
    from corticonf.testing.meshes import octagon_translation_surface

    if mesh == "double_torus":
        _, F, basis, form = torus2
    else:
        o = octagon_translation_surface(24, jitter=0.25)
        F = o["F"]
        basis = holomorphic_basis(F, ell=o["ell"])
        form = best_periodic_form(basis)
    raw = integrate_form(basis, form["x"], repair=False)
    fixed = integrate_form(basis, form["x"])
    zeros = zeros_of_form(basis, form["x"])["vertices"]
    a = np.imag(
        np.conj(raw["face_z"][:, 1] - raw["face_z"][:, 0])
        * (raw["face_z"][:, 2] - raw["face_z"][:, 0])
    )
    flipped = np.flatnonzero(a <= 0)
    assert raw["flipped"] == flipped.size >= 2  # measured 2 (double torus), 3 (octagon)
    assert all(np.isin(F[f], zeros).any() for f in flipped)
    assert fixed["flipped"] == 0 and fixed["flipped_raw"] == raw["flipped"]
    # exact periods: the repair adds an exact form (vertex translations)
    assert np.allclose(fixed["periods"], raw["periods"], atol=1e-12)
    fz = fixed["face_z"]
    assert np.all(np.imag(np.conj(fz[:, 1] - fz[:, 0]) * (fz[:, 2] - fz[:, 0])) > 0)
    w = _developed_windings(F, fz)
    assert np.allclose(w, np.rint(w), atol=1e-9) and np.all(np.rint(w) >= 1)
    cones = np.flatnonzero(np.rint(w) > 1)
    assert int(np.sum(np.rint(w) - 1)) == 2
    # each developed cone is a zero of the form or shares a face with one
    near = np.isin(F, zeros).any(axis=1)
    assert all(np.isin(c, F[near]) for c in cones)
    # moved vertices only (the rest of the development is untouched)
    still = ~np.isin(F, fixed["moved"])
    assert np.array_equal(fz[still], raw["face_z"][still])
    if mesh == "double_torus":
        assert atlases[64].gluing.flipped == 0


def test_ghost_rows_match_the_surface_across_the_cuts(torus2, atlases):
    V, F, _, _ = torus2
    for n in (64, 128):
        at = atlases[n]
        # v = Im int phi is one smooth function (mod 1) on the whole surface: a field of v
        # alone must come through the cuts exactly (tests where the ghosts land across)
        fields = []
        for c in at.charts:
            _, Vc = c.centres()
            fields.append(np.cos(2 * np.pi * Vc) + 0.5 * np.sin(4 * np.pi * Vc))
        tied = at.exchange(
            [np.where(c.owned, f, 0.0) for c, f in zip(at.charts, fields, strict=True)]
        )
        for t, f, c in zip(tied, fields, at.charts, strict=True):
            assert np.array_equal(t[c.owned], f[c.owned])  # owned cells are never touched
            assert np.max(np.abs(t - f)) < 1e-9
        # a per-vertex field located independently (ghosts through their own triangles):
        # the same surface points, up to cubic interpolation of a piecewise-linear field
        # (large only next to the zeros, where lam ~ 1/|z| crowds the surface into a few cells)
        f = np.sin(2.0 * V[:, 0]) + V[:, 1] * V[:, 2]
        direct = sample_vertices(at, f, F)
        tied = at.exchange(
            [np.where(c.owned, d, 0.0) for c, d in zip(at.charts, direct, strict=True)]
        )
        err = np.concatenate(
            [np.abs(t - d)[~c.owned] for t, d, c in zip(tied, direct, at.charts, strict=True)]
        )
        assert np.median(err) < 1e-4
    # a wrong gluing (the values read three cells off) is caught by the same measure
    g = at.gluing
    full = np.roll(np.concatenate([d.ravel() for d in direct]), 3)
    err = np.abs(g.ties[0] @ full - direct[0].ravel()[g.ghost[0]])
    assert np.median(err) > 1e-3


def test_laplace_beltrami_spectrum_matches_fem(torus2, atlases):
    V, F, _, _ = torus2
    fem = fem_eigenvalues(V, F, K + 1)[1:]
    grid = {}
    for n, at in atlases.items():
        mu = laplace_beltrami_eigenvalues(at, K + 1)
        assert abs(mu[0]) < 1e-6 * mu[1]  # constants
        grid[n] = mu[1:]
    rel = {n: float(np.max(np.abs(g / fem - 1))) for n, g in grid.items()}
    # measured: 2.36 %, 1.76 %, 0.73 % at n = 32, 64, 128 (observed order against FEM
    # log2(e64 / e128) = 1.3, log2(e32 / e64) = 0.4: below second order, lam is piecewise
    # constant on the mesh triangles and the zeros are 4 pi cone points on the cuts)
    assert rel[128] < 0.02
    assert rel[128] < rel[64] < rel[32]
    assert np.log2(rel[64] / rel[128]) > 0.8


def test_chan_vese_and_rof_on_the_genus2_atlas(torus2, atlases):
    from corticonf.models import chan_vese, rof

    V, F, _, _ = torus2
    at = atlases[64]
    X = [sample_vertices(at, V[:, k], F) for k in range(2)]
    truth = [(x + 0.3 * y > 0.2) for x, y in zip(X[0], X[1], strict=True)]
    rng = np.random.default_rng(0)
    img = at.exchange([t + 0.3 * rng.standard_normal(t.shape) for t in truth])
    own = np.concatenate([c.owned.ravel() for c in at.charts])
    T = np.concatenate([t.ravel() for t in truth])[own]
    r = chan_vese(at, img, mu=0.1, tol=1e-5, max_num_iter=1000)
    S = np.concatenate([f.ravel() > 0 for f in r.fields])[own]
    S = S if r.info["c1"] > r.info["c2"] else ~S  # which side is "inside"
    dice = 2 * (S & T).sum() / (S.sum() + T.sum())
    assert dice >= 0.95  # measured 0.9988
    # no seam: the rows next to the cuts are segmented as well as the rest
    cut_rows = np.concatenate(
        [np.isin(np.arange(c.lam.size) // c.shape[1], [1, c.shape[0] - 2]) for c in at.charts]
    )[own]
    assert np.mean(S[cut_rows] != T[cut_rows]) < 0.02
    # ROF reduces the noise (area-weighted rms error against the clean two-region map)
    w = at.cell_weights()

    def rms(fields):
        num = sum((wi * (f - t) ** 2).sum() for wi, f, t in zip(w, fields, truth, strict=True))
        return float(np.sqrt(num / sum(wi.sum() for wi in w)))

    d = rof(at, img, weight=0.1)
    assert rms(d.fields) < 0.3 * rms(img)  # measured 0.056 against 0.298
    for f, c in zip(d.fields, at.charts, strict=True):
        assert np.all(np.isfinite(f[c.owned]))


def test_parametrize_and_build_atlas_pick_the_cylinders(torus2, tmp_path):
    from corticonf.conformal import parametrize
    from corticonf.conformal.parametrization import Parametrization
    from corticonf.transfer import build_atlas

    V, F, _, _ = torus2
    p = parametrize((V, F))
    assert p.method == "cylinders" and p.metrics["n_cylinders"] == 2
    assert p.face_chart.shape == (len(F),) and p.periods.shape == (2, 3)
    p.save(tmp_path / "p.npz")
    q = Parametrization.load(tmp_path / "p.npz")
    atlas, tr = build_atlas(V, F, q)
    assert atlas.kind == "cylinders" and atlas.spec["kind"] == "cylinders"
    # the stored cut rebuilds the same charts
    again, _ = build_atlas(V, F, p)
    assert all(
        np.array_equal(a.lam, b.lam) for a, b in zip(atlas.charts, again.charts, strict=True)
    )
    # a smooth per-vertex field goes onto the grids and back (worst at the cone points)
    f = np.sin(2.0 * V[:, 0])
    back = tr.to_mesh(atlas.exchange(tr.to_grids(f)))
    assert np.median(np.abs(back - f)) < 0.01
    fem = fem_eigenvalues(V, F, K + 1)[1:]
    grid = laplace_beltrami_eigenvalues(atlas, K + 1)[1:]
    # measured 0.99 % at the default resolution (53 around) with the cone charts at the zeros
    # (1.9 % on the cylinders alone; tests/grid/test_cone_charts.py): the 2 % must-show of the
    # cylinders is test_laplace_beltrami_spectrum_matches_fem
    assert np.max(np.abs(grid / fem - 1)) < 0.025


def test_the_plain_sampler_and_a_basisless_fluid_refuse_the_cylinder_atlas(atlases):
    """``AtlasSampler`` knows the sphere seam and plain wraps, not the cuts: it refuses (the
    ``CylinderSampler`` crosses them, ``tests/grid/test_cylinder_sampling.py``) rather than read
    across a cut as if it were not there; the fluid runs on the atlas with the mesh's
    harmonic basis (``tests/fluid/test_genus.py``) and refuses without it."""
    from corticonf.fluid import SurfaceFluid
    from corticonf.grid import AtlasSampler

    atlas = atlases[32]
    with pytest.raises(ValueError, match=r"genus >= 2 '?cylinder"):
        AtlasSampler(atlas)
    with pytest.raises(ValueError, match=r"genus >= 2 '?cylinder.*basis="):
        SurfaceFluid(atlas, nu=0.01, dt=0.01)


@pytest.mark.slow
def test_a_genus_2_subject_runs_through_the_workflow(tmp_path):
    """A FreeSurfer subject whose white surface has two handles: validated, parametrized into
    cylinder charts, segmented, inpainted, and given its QC page; nothing recorded as failed."""
    import json
    import os
    import subprocess

    from corticonf.io import freesurfer

    V, F, _ = double_torus(24)
    surf = tmp_path / "subjects" / "sub-g2" / "surf"
    surf.mkdir(parents=True)
    freesurfer.write_geometry(surf / "lh.white", V * 20.0, F)
    repo = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    small = tmp_path / "small.yaml"
    # a genus-2 surface kept as it is (the default for cortex removes its handles)
    small.write_text("qc:\n  size: 64\nclean:\n  topology: keep\n")
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "-s", str(repo / "Snakefile"), "--directory",
         str(tmp_path), "--cores", "2", "--configfile", str(small), "--config",
         f"freesurfer_dir={tmp_path / 'subjects'}", f"output_dir={out}", "hemispheres=[L]"],
        capture_output=True, text=True, timeout=900, env=env,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not list((out / "failures").glob("*"))
    anat = out / "sub-g2" / "anat"
    param = json.loads((anat / "sub-g2_hemi-L_desc-conformal_param.json").read_text())
    assert param["metrics"]["method"] == "cylinders"
    sulci = json.loads((anat / "sub-g2_hemi-L_desc-sulci_mask.json").read_text())["metrics"]
    # two cylinder charts and a cone chart at each of the two zeros
    assert sulci["atlas_kind"] == "cylinders" and len(sulci["grid_shapes"]) == 4
    assert 0.05 < sulci["sulcal_fraction_area"] < 0.95
    assert (anat / "sub-g2_hemi-L_desc-inpainted_curv.shape.gii").exists()
    assert (out / "reports" / "sub-g2.html").exists()


def _vertical_walk(F, Z, f0, off0, s, p):
    """Follow the straight segment ``s -> p`` (complex, a chart's frame) through the developed
    mesh from face ``f0`` (placed at ``Z[f0] + off0``, holding ``s``): the face holding ``p``
    and its barycentric coordinates. Across a side the next face is placed by the side's
    shared vertex, so the walk crosses the cuts as the surface does (an independent check of
    the ghost translations)."""
    from corticonf.grid.cylinders import edge_topology

    m = len(F)
    a, b = F[:, [1, 2, 0]].ravel(), F[:, [2, 0, 1]].ravel()
    key = np.minimum(a, b) * (int(F.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    nbr = np.empty(3 * m, dtype=np.int64)
    nbr[order[0::2]], nbr[order[1::2]] = order[1::2] // 3, order[0::2] // 3
    nbr = nbr.reshape(m, 3)  # face across the side opposite corner k
    edge_topology(F)  # closed 2-manifold guard

    def bary(T, x):
        def cr(o, q, r):
            return np.imag(np.conj(q - o) * (r - o))

        A = cr(T[:, 0], T[:, 1], T[:, 2])
        return np.column_stack(
            [cr(x, T[:, 1], T[:, 2]) / A, cr(T[:, 0], x, T[:, 2]) / A, cr(T[:, 0], T[:, 1], x) / A]
        )

    f, off = f0.copy(), off0.astype(complex).copy()
    todo = np.ones(len(f), dtype=bool)
    for _ in range(10 * m):
        idx = np.flatnonzero(todo)
        if idx.size == 0:
            break
        T = Z[f[idx]] + off[idx, None]
        lp, ls = bary(T, p[idx]), bary(T, s[idx])
        done = (lp >= -1e-12).all(axis=1)
        todo[idx[done]] = False
        idx, lp, ls = idx[~done], lp[~done], ls[~done]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(lp < ls, ls / (ls - lp), np.inf)
        k = np.argmin(t, axis=1)
        g = nbr[f[idx], k]
        v = F[f[idx], (k + 1) % 3]
        kg = np.argmax(F[g] == v[:, None], axis=1)
        off[idx] += Z[f[idx], (k + 1) % 3] - Z[g, kg]
        f[idx] = g
    assert not todo.any()
    return f, bary(Z[f] + off[:, None], p)


def test_octagon_ghosts_are_the_surface_points_across_the_cuts():
    """The octagon translation surface (the case whose spectrum does not pass yet, see
    reports/topology.md): every ghost value equals the surface's value at the point reached by
    going straight up (or down) across the cut from the chart's middle row, found by walking
    through the developed mesh, for a FEM eigenfunction of the flat metric; so the ties are
    not the cause of the spectral error there."""
    from corticonf.testing.meshes import octagon_translation_surface

    o = octagon_translation_surface(24, jitter=0.25)
    F = o["F"]
    basis = holomorphic_basis(F, ell=o["ell"])
    at = cylinder_atlas(basis, best_periodic_form(basis)["x"], n=64)
    g = at.gluing
    assert g.flipped == 0
    _, U = flat_fem_eigenpairs(F, o["face_z"], 3)
    u = U[:, 1] / np.abs(U[:, 1]).max()
    direct = sample_vertices(at, u, F)
    tied = at.exchange([np.where(c.owned, d, 0.0) for c, d in zip(at.charts, direct, strict=True)])
    errs, walked = [], {}
    for i, c in enumerate(at.charts):
        ny, nx = c.shape
        mid = ny // 2
        gx = np.arange(nx)
        for row in (0, ny - 1):
            s = c.u0 + gx * c.hx + 1j * (c.v0 + mid * c.hy)
            p = c.u0 + gx * c.hx + 1j * (c.v0 + row * c.hy)
            f0 = g.cell_face[i][mid, gx]
            assert np.all(g.face_chart[f0] == i)
            off0 = s - np.sum(g.face_z[f0] * g.cell_bary[i][mid, gx], axis=1)
            fe, lam = _vertical_walk(F, g.face_z, f0, off0, s, p)
            walked[i, row] = np.sum(u[F[fe]] * lam, axis=1)
            errs.append(np.abs(walked[i, row] - tied[i][row]))
    err = np.concatenate(errs)
    # measured: median 6.9e-6, 99 % 9.7e-4, largest 0.011 (cubic interpolation of a P1 field)
    assert np.median(err) < 1e-3 and np.quantile(err, 0.99) < 0.03
    # the same check catches a tie shifted by three cells
    full = np.roll(np.concatenate([d.ravel() for d in direct]), 3)
    wrong = g.ties[0] @ full  # chart 0's ghosts: its first row, then its last
    truth = np.r_[walked[0, 0], walked[0, at.charts[0].shape[0] - 1]]
    assert np.median(np.abs(wrong - truth)) > 1e-3


# every genus-2 mesh the tests and benchmarks cut (issue 13): (name, maker)
_GENUS2_MESHES = {
    "double_torus_16": lambda: double_torus(16),
    "double_torus_32_jitter": lambda: double_torus(32, jitter=0.25),
    "octagon_24_uniform": lambda: _octagon(24, 0.0, 1.0),
    "octagon_24_jitter": lambda: _octagon(24, 0.25, 1.0),
    "octagon_24_graded": lambda: _octagon(24, 0.25, 3.0),
    "octagon_48_graded": lambda: _octagon(48, 0.25, 3.0),
    "octagon_48_graded_symmetric": lambda: _octagon(48, 0.0, 3.0),
    # the P1 function v = Im z has its saddles a few vertices from the index zeros, at levels
    # just outside theirs: the strip must cover those too (cut failed before pl_saddles)
    "octagon_48_seed3_graded": lambda: _octagon(48, 0.3, 3.0, seed=3),
}


def _octagon(n, jitter, grading, seed=0):
    from corticonf.testing.meshes import octagon_translation_surface

    return octagon_translation_surface(n, jitter=jitter, grading=grading, seed=seed)


def _basis_of(mesh):
    if isinstance(mesh, dict):
        return holomorphic_basis(mesh["F"], ell=mesh["ell"])
    return holomorphic_basis(mesh[1], V=mesh[0])


@pytest.mark.parametrize("name", list(_GENUS2_MESHES))
def test_zeros_have_no_poles_and_the_cut_succeeds(name):
    """The chosen form's zeros: ``2g - 2 = 2`` in total, no poles, on every genus-2 mesh of the
    tests and benchmarks, and its cut gives two annuli with the exact circumferences where
    known. On the graded octagons the vertex indices alone show spurious ``+1 / -1`` pairs (a
    "pole" next to an extra zero, where the per-face direction field turns by more than a
    principal value follows); the disk index of ``zeros_of_form`` merges them (before it, the
    graded 48 octagon reported orders 1, -1, 1, 1 and its cut failed)."""
    from corticonf.conformal.genus import cylinder_cut, zeros_of_form

    basis = _basis_of(_GENUS2_MESHES[name]())
    x = best_periodic_form(basis)["x"]
    z = zeros_of_form(basis, x)
    assert z["negative"] == 0 and z["total"] == 2 and np.all(z["orders"] > 0)
    assert z["orders"].sum() == 2 and int(z["raw_order"].sum()) == 2
    if name.startswith("octagon_48_graded"):
        # the case the vertex indices alone get wrong (the old behaviour): a pole, merged
        # within one ring
        assert z["raw_order"].min() == -1 and len(z["merged"]) >= 1
        assert all(r == 1 for _, r, _ in z["merged"])
    cut = cylinder_cut(basis, x)
    c = np.sort(cut["circumference"])
    assert len(c) == 2
    if name.startswith("octagon"):
        # y = (-1, 1, 1, 1): cylinders of circumference 2 sqrt 2 and 4 sqrt 2, height 1 each
        np.testing.assert_allclose(c, [2 * np.sqrt(2), 4 * np.sqrt(2)], rtol=2e-3)
        np.testing.assert_allclose(cut["height"], 1.0, rtol=1e-6)
    else:
        assert abs(c[1] / c[0] - 1) < 1e-3  # the mirror halves


def test_no_poles_for_any_periodic_form_on_the_graded_octagon():
    """All 40 integer classes ``y`` in ``-1..1`` (up to sign) on the graded 48 octagon: 5 of
    them show a spurious pole in the vertex indices; after the disk-index merge none does, and
    the orders still total 2."""
    import itertools

    from corticonf.conformal.genus import period_matrix, periodic_form, zeros_of_form

    basis = _basis_of(_octagon(48, 0.25, 3.0))
    pm = period_matrix(basis)
    seen, raw_poles = set(), 0
    for y in itertools.product(range(-1, 2), repeat=4):
        if not any(y) or tuple(-v for v in y) in seen:
            continue
        seen.add(y)
        z = zeros_of_form(basis, periodic_form(basis, np.array(y), pm)["x"])
        raw_poles += int(z["raw_order"].min() < 0)
        assert z["negative"] == 0 and z["total"] == 2, y
    assert len(seen) == 40 and raw_poles >= 1  # measured 5


@pytest.fixture(scope="module")
def cdd_setup(torus2):
    """The double torus through ``parametrize`` and ``build_atlas`` as the workflow's
    ``inpaint`` stage builds it (``CDD_CELL_FRACTION`` x the stored grid, linear transfer)."""
    V, F, basis, _ = torus2
    return genus2_inpaint_setup(V, F, basis)


def test_cdd_across_a_cut_of_the_genus2_atlas(torus2, cdd_setup):
    """CDD (paper eq. 29-31, the workflow's ``inpaint`` settings) on the double-torus cylinder
    atlas: a patch of radius 0.4 (about 30 vertices) around the cut vertex farthest from the
    zeros, straddling the cut, for smooth fields whose isophotes cross it. Outside the patch
    nothing changes; inside, the fill is about as good as on patches away from the cuts (6
    seeded patches more than 1 from the cut, the same fields), no more than 2.5x the harmonic
    fill's error (CDD is not better than harmonic filling on smooth maps of this coarse mesh,
    away from the cuts either), and the vertices on the cut are no worse than the rest of the
    patch (no seam)."""
    V, F, _, _ = torus2
    at, tr, cut_vertices, zeros = cdd_setup
    d_zero = np.linalg.norm(V[cut_vertices][:, None] - V[zeros][None], axis=2).min(axis=1)
    centre = int(cut_vertices[np.argmax(d_zero)])
    rng = np.random.default_rng(1)
    d_cut = np.linalg.norm(V[:, None] - V[cut_vertices][None], axis=2).min(axis=1)
    away = rng.choice(np.flatnonzero(d_cut > 1.0), 6, replace=False)
    fields = {"z": V[:, 2], "y + z/2": V[:, 1] + 0.5 * V[:, 2], "x + y + z": V.sum(axis=1)}
    for name, f in fields.items():
        reg, filled, harm = cdd_patch(V, F, f, centre, at, tr)
        assert np.array_equal(filled[~reg], f[~reg]), name  # outside untouched
        rng_f = np.ptp(f[reg])
        err = np.abs(filled - f)[reg]
        rel = np.sqrt(np.mean(err**2)) / rng_f
        rel_h = np.sqrt(np.mean((harm - f)[reg] ** 2)) / rng_f
        far = []
        for v in away:
            r2, f2, _ = cdd_patch(V, F, f, int(v), at, tr)
            far.append(np.sqrt(np.mean((f2 - f)[r2] ** 2)) / np.ptp(f[r2]))
        # measured (rms / range in the patch): z 4.6 % (harmonic 4.5 %), y + z/2 13.1 %
        # (7.9 %), x + y + z 11.3 % (5.1 %); away from the cuts at most 10.8 %, 8.8 %, 12.3 %
        # (y + z/2 is 1.49x its worst patch away from the cuts: the closest margin)
        assert rel < 0.15 and rel < 2.5 * rel_h, (name, rel, rel_h)
        assert rel < 1.6 * max(far), (name, rel, far)
        on = np.isin(np.flatnonzero(reg), cut_vertices)
        assert on.sum() >= 3
        # measured rms on / off the cut: 0.033 / 0.033, 0.069 / 0.065, 0.089 / 0.138
        assert np.sqrt(np.mean(err[on] ** 2)) < 1.5 * np.sqrt(np.mean(err[~on] ** 2)), name


def test_round_trip_at_the_zeros_of_the_genus2_atlas(torus2, cdd_setup):
    """The mesh -> grid -> mesh round trip of a linear field at the zeros of the form, on the
    workflow's CDD atlas (the mesh the cone treatment was tuned on: a regression bound, the
    held-out check is
    ``tests/transfer/test_transfer.py::test_round_trip_at_the_cone_points_converges``).
    The treated vertices (two rings around the flat cone points, ``transfer._cone_fit``) hold
    the index zeros of ``zeros_of_form``. Measured for ``f = y``: 0.0002 and 0.0009 at the two
    zeros, 0.0027 at most over the 38 treated vertices (the bilinear reading alone: 0.081 and
    0.174 at the zeros, 0.116 and 0.092 at the cones); median over the mesh 0.0005."""
    V, F, _, _ = torus2
    at, tr, _, zeros = cdd_setup
    assert tr.cone is not None and np.isin(zeros, tr.cone.vertices).all()
    f = V[:, 1]
    e = np.abs(tr.to_mesh(tr.to_grids(f)) - f)
    assert e[zeros].max() < 0.01 and e[tr.cone.vertices].max() < 0.01, e[tr.cone.vertices]
    assert np.median(e) < 1e-3


def test_cdd_at_a_zero_of_the_genus2_atlas(torus2, cdd_setup):
    """A patch of radius 0.3 round a zero of the form (a 4 pi cone of the flat metric on the
    cut), ``f = y``, on the workflow's CDD atlas, which has a cone chart at each zero
    (``corticonf.grid.cone_charts``; reports/topology.md, "Cone charts at the zeros"): within
    10 % of the patch's range. Measured 7.9 % (harmonic fill 0.0 %; six patches away from the
    cuts, the same field and radius: 1.4-17.5 %). History: 25.6 % at first, 22.8 % with the
    cylinders' cone fit, 13.8 % with cone charts whose ``lam_w`` was each ``w`` triangle's own
    area ratio (the per-vertex ``lam_w`` was chosen after that figure, on this patch: a
    regression bound); the cylinders alone give 7.5 % with the current ``models/cdd.py``."""
    V, F, _, _ = torus2
    at, tr, _, zeros = cdd_setup
    f = V[:, 1]
    reg, filled, harm = cdd_patch(V, F, f, int(zeros[0]), at, tr, radius=0.3)
    assert np.array_equal(filled[~reg], f[~reg])
    rel = np.sqrt(np.mean((filled - f)[reg] ** 2)) / np.ptp(f[reg])
    assert rel < 0.1


def test_cdd_edge_along_a_cut_of_the_genus2_atlas(torus2, cdd_setup):
    """A steep edge lying along the cut (``tanh`` of the distance across it, centred on the
    cut vertex farthest from the zeros, patch radius 0.3, reports/topology.md). CDD's
    diffusivity ``g(|kappa|)`` must see across the cut: ``corticonf.models.cdd`` solves the
    curvature smoothing on the atlas (ghost rows tied) and exchanges ``kappa`` into the ghost
    rows. Measured rms 0.056 against the harmonic fill's 0.073 (TV flow, ``p = 0``: 0.030);
    computed chart by chart (one-sided ``kappa`` in the ghost row, smoothing with a Neumann
    edge there) it was 0.395: CDD moved the edge into one cylinder."""
    V, F, _, _ = torus2
    at, tr, cut_vertices, zeros = cdd_setup
    d_zero = np.linalg.norm(V[cut_vertices][:, None] - V[zeros][None], axis=2).min(axis=1)
    centre = int(cut_vertices[np.argmax(d_zero)])
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    normal = sum(fn[np.any(F == centre, axis=1)])
    normal /= np.linalg.norm(normal)
    a = np.array([1.0, 0.3, 0.2])
    t = a - (a @ normal) * normal  # tangent, across the cut (which runs around the neck)
    f = np.tanh(4.0 * (V - V[centre]) @ (t / np.linalg.norm(t)))
    reg, filled, harm = cdd_patch(V, F, f, centre, at, tr, radius=0.3)
    assert np.array_equal(filled[~reg], f[~reg])
    rms = np.sqrt(np.mean((filled - f)[reg] ** 2))
    assert rms < 1.5 * np.sqrt(np.mean((harm - f)[reg] ** 2))


def test_atlas_resolution_fits_the_stencil_rows_of_a_thin_neighbour():
    """A cylinder 0.05 tall next to one of circumference 10 and height 1: at 64 cells round
    the long one its rows (1/6 tall) reach past the thin one, 1.5 rows (the sampler's second
    rows) need ``hy <= 1/30``; ``atlas_resolution`` gives the fewest such ``n``."""
    from corticonf.grid.cylinder_sampling import GHOST_DEPTH
    from corticonf.grid.cylinders import STENCIL_DEPTH, atlas_resolution, short_rows

    assert STENCIL_DEPTH == GHOST_DEPTH
    circ, height = np.array([10.0, 1.0]), np.array([1.0, 0.05])
    pairs = np.array([[0, 1], [1, 0]])
    assert short_rows(circ, height, pairs, 64) == [(0, 1)]
    n = atlas_resolution(circ, height, pairs, 64)
    assert not short_rows(circ, height, pairs, n) and short_rows(circ, height, pairs, n - 1)
    assert 1.5 * (1.0 / round(n / 10.0)) <= 0.05 < 1.5 * (1.0 / round((n - 1) / 10.0))
    assert atlas_resolution(circ, height, pairs, 64, n_max=n - 1) is None
    assert atlas_resolution(circ, height, pairs, 64, depth=1) < n


@pytest.fixture(scope="module")
def chain4():
    """Four unequal tori in a row (``corticonf.testing.tori``): two critical levels closer than
    the faces are tall, so two cylinders meet across a band too thin to be one."""
    from corticonf.conformal import parametrize
    from corticonf.testing.tori import battery, torus_union

    spec = battery()["chain4_unequal"]
    V, F = torus_union(spec["tori"], spec["h"])
    return V, F, parametrize((V, F))


def test_cylinders_that_meet_across_a_thin_band_share_their_edge(chain4):
    """The bands of the cut leave a gap where a thin band's faces were merged into its
    neighbours; the atlas moves the chart edges onto one level (``cut_bands``), so the ghost
    rows land in owned rows (the bug guard fired here before) and the owned cells cover the
    surface once."""
    from corticonf.grid.cylinder_gluing import cut_bands
    from corticonf.grid.cylinders import cylinder_charts, edge_topology

    V, F, p = chain4
    Z = p.face_uv[..., 0] + 1j * p.face_uv[..., 1]
    per, crit = np.asarray(p.periods), np.asarray(p.metrics["critical_values"])
    lo, H = cut_bands(F, edge_topology(F), Z, p.face_chart, per[:, 1], per[:, 2], crit)
    moved = (lo != per[:, 1]) | (H != per[:, 2])
    assert moved.any() and not moved.all()
    # every moved edge lies on a critical level (mod 1)
    for v in np.r_[lo[moved], (lo + H)[moved]]:
        assert np.min(np.abs((v - crit + 0.5) % 1.0 - 0.5)) < 1e-9
    cut = dict(
        face_chart=p.face_chart, face_z=Z, circumference=per[:, 0], v_lo=per[:, 1],
        height=per[:, 2], critical_values=crit,
    )  # fmt: skip
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    at = cylinder_charts(F, area, cut, 64)
    assert np.array_equal(at.gluing.height, H) and at.gluing.uncovered == 0
    owned = sum(c.lam[c.owned].sum() * c.hx * c.hy for c in at.charts)
    assert owned == pytest.approx(area.sum(), rel=0.02)


def test_build_atlas_on_a_genus_4_union_builds_or_says_what_is_missing(chain4):
    """``build_atlas`` on the union builds (the bug guard stopped it before), at a small memory
    budget and at a coarse asked-for resolution, and the cubic sampler's second ghost rows
    land in owned rows too; where the budget cannot hold the rows a thin cylinder needs it
    raises InputError (exit 2), never another error."""
    from corticonf.errors import InputError
    from corticonf.grid.cone_charts import without_cone_charts
    from corticonf.grid.sampling import atlas_sampler
    from corticonf.transfer import build_atlas

    V, F, p = chain4
    for kw in ({"max_cells": 4000}, {"resolution": 24, "max_cells": 4000}, {"max_cells": 200}):
        try:
            atlas, _ = build_atlas(V, F, p, **kw)
        except InputError as err:
            assert "max_cells" in str(err)
            continue
        assert atlas.spec["resolution"] <= atlas.spec["cap_resolution"]
        if kw["max_cells"] >= 4000:  # the floor of 8 x 4 cells a chart exceeds 200
            # the cap sizes by flat area; rounding and the 4-row minimum add some
            assert sum(int(c.owned.sum()) for c in atlas.charts) <= 1.25 * kw["max_cells"]
        # ghost_ties(depth=2), on the cylinder charts (the sampler's; cone charts aside)
        atlas_sampler(without_cone_charts(atlas), order=3)


def _cut_of(V, F, p):
    Z = p.face_uv[..., 0] + 1j * p.face_uv[..., 1]
    per = np.asarray(p.periods)
    cut = dict(
        face_chart=p.face_chart, face_z=Z, circumference=per[:, 0], v_lo=per[:, 1],
        height=per[:, 2], critical_values=np.asarray(p.metrics["critical_values"]),
    )  # fmt: skip
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    return cut, area


def test_owned_cells_past_the_ragged_cut_sample_their_own_surface_point():
    """Two equal tori (marching cubes, 4k vertices) at 128 cells round: the mesh cut zig-zags
    about the critical level by more than one face, so some owned cells next to an edge lie
    in no triangle of the chart or of the ring across its cut sides (the rasterised atlas,
    ``walk=False``, copies the nearest covered cell there). Each is located by a vertical
    walk on the developed mesh: none is left uncovered, and no two vertically adjacent owned
    cells sample one point (the step between them is ``hy sqrt(lam)`` to the mesh's PL
    distortion; reports/topology_battery.md)."""
    from corticonf.conformal import parametrize
    from corticonf.grid.cylinders import cylinder_charts
    from corticonf.testing.tori import battery, torus_union

    V, F = torus_union(battery()["pair_equal"]["tori"], 0.1)
    p = parametrize((V, F))
    cut, area = _cut_of(V, F, p)
    assert cylinder_charts(F, area, cut, 128, walk=False).gluing.uncovered > 0
    at = cylinder_charts(F, area, cut, 128)
    assert at.gluing.uncovered == 0
    steps = vertical_steps(at, V, F)
    assert steps.min() > 0.5 and np.median(steps) == pytest.approx(1.0, abs=0.05)
    owned = sum(c.lam[c.owned].sum() * c.hx * c.hy for c in at.charts)
    assert owned == pytest.approx(area.sum(), rel=0.01)


def test_build_atlas_covers_every_owned_cell_of_a_thin_band_union(chain4):
    """At ``build_atlas``'s own resolution (raised for the thin cylinders) the four-tori union
    has owned cells in no rasterised triangle: next to the ragged cut, and across the thin
    bands whose faces went to the cylinders beyond (``cut_bands``). All are located, and the
    spec says so (reports/topology_battery.md)."""
    from corticonf.grid.cone_charts import without_cone_charts
    from corticonf.transfer import build_atlas

    V, F, p = chain4
    atlas, transfer = build_atlas(V, F, p)
    assert transfer.spec["uncovered_cells"] == 0
    base = without_cone_charts(atlas)
    assert base.gluing.uncovered == 0
    steps = vertical_steps(base, V, F)
    # copies (step 0) are gone; next to the zeros inside a merged thin band the chart holds
    # faces of both sheets round the zero (a few pairs of cells far apart: reports/)
    assert steps.min() > 0.5
