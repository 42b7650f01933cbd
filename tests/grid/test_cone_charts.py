"""Cone charts at the zeros of a genus-2 atlas (issue 22 point 3, ``corticonf.grid.cone_charts``):
the chart in ``w = (z - z0)^(1/(k+1))`` round each zero, overlapping the cylinders and tied to
them through the atlas's exchange. Checked against references nobody here wrote: the mesh's P1
values at each cell's own triangle, the mesh area, P1 FEM eigenvalues on the same mesh."""

from __future__ import annotations

import numpy as np
import pytest

from corticonf.conformal import parametrize
from corticonf.grid.cone_charts import add_cone_charts, without_cone_charts
from corticonf.grid.cone_development import develop_star
from corticonf.grid.cylinders import sample_vertices
from corticonf.operators import laplace_beltrami_eigenvalues
from corticonf.testing.meshes import double_torus
from corticonf.testing.references import fem_eigenvalues
from corticonf.transfer import build_atlas


@pytest.fixture(scope="module")
def built():
    V, F, _ = double_torus(24)
    p = parametrize((V, F))
    atlas, tr = build_atlas(V, F, p)
    return V, F, p, atlas, tr


def _p1(atlas, V, F, f):
    """A per-vertex field at every cell centre of every chart through the cell's own triangle
    (cylinders: ``cell_face`` / ``cell_bary``; cone charts: their ``w`` triangles)."""
    g = atlas.gluing
    out = sample_vertices(without_cone_charts(atlas), f, F)
    for cc in g.cones:
        out.append(np.einsum("yxk,yxk->yx", f[F[cc.cell_face]], cc.cell_bary))
    return out


def test_build_atlas_gives_each_zero_a_cone_chart(built):
    V, F, p, atlas, tr = built
    g = atlas.gluing
    base = without_cone_charts(atlas)
    assert atlas.kind == "cylinders" and len(g.cones) == 2
    assert len(atlas.charts) == 4 and len(without_cone_charts(atlas).charts) == 2
    for cc in g.cones:
        c = atlas.charts[cc.chart]
        assert cc.order == 1 and not c.periodic
        # lam finite and positive in w, where the cylinders' lam blows up next to the zero
        lam = c.lam[c.inside]
        assert np.all(np.isfinite(lam)) and lam.min() > 0
        # the cylinder cells the cone chart takes over: lam up to ~1000 there (~1/|z|), below
        # 100 in w (measured 1,119 and 51)
        near = np.concatenate(
            [b.lam[b.owned & ~c2.owned] for b, c2 in zip(base.charts, atlas.charts, strict=False)]
        )
        assert near.max() > 10 * lam.max()
        # the cone chart's owned disk holds the cells the cylinders gave up
        assert 0 < cc.r_convert < cc.r_own
    # the cylinder cells within r_convert are no longer owned: ghosts tied to the cone chart
    for i in range(2):
        b = without_cone_charts(atlas).charts[i]
        conv = b.owned & ~atlas.charts[i].owned
        assert conv.sum() > 0
        assert np.isin(np.flatnonzero(conv), g.ghost[i]).all()


def test_the_development_is_single_valued_round_the_zero(built):
    """``zeta`` from the faces' developed edge vectors and ``w`` continued round the zero:
    ``w^2 = zeta`` at every developed vertex, the angles at the zero sum to ``2 pi`` in ``w``
    (``4 pi`` in ``zeta``), no ``w`` triangle flipped."""
    from corticonf.grid.cone_development import cone_orders

    V, F, p, atlas, _ = built
    Z = p.face_uv[..., 0] + 1j * p.face_uv[..., 1]
    cones, orders = cone_orders(F, Z, len(V))
    assert orders.tolist() == [1, 1]
    import scipy.sparse as sp

    vf = sp.csr_matrix(
        (np.ones(F.size), (F.ravel(), np.repeat(np.arange(len(F)), 3))), shape=(len(V), len(F))
    )
    star = develop_star(F, Z, vf, int(cones[0]), 1, 0.05)
    assert star is not None
    np.testing.assert_allclose(star["w"] ** 2, star["zeta"], atol=1e-12)
    fw = star["face_w"]
    assert np.all(np.imag(np.conj(fw[:, 1] - fw[:, 0]) * (fw[:, 2] - fw[:, 0])) > 0)
    at0 = np.any(F[star["faces"]] == cones[0], axis=1)
    k = np.argmax(F[star["faces"][at0]] == cones[0], axis=1)
    r = np.arange(k.size)
    a, b, c = fw[at0][r, k], fw[at0][r, (k + 1) % 3], fw[at0][r, (k + 2) % 3]
    assert abs(a).max() < 1e-12
    assert abs(np.sum(np.angle(c / b)) - 2 * np.pi) < 1e-9
    # a disk too large to be one (it would reach the zero again) is refused
    assert develop_star(F, Z, vf, int(cones[0]), 1, 0.2) is None


def test_the_development_does_not_depend_on_the_face_order(built):
    """The walk takes the zero's star faces nearest first; whatever their order, the branch of
    ``w`` is continued round the cone (a star face that meets the faces done at the zero alone
    waits for a neighbour): the same ``|w|`` at every vertex, ``w`` turned by one constant.
    (On the Loop subdivision x2 of this mesh the face order of one zero's star first gave a
    branch off by ``2 pi`` and no cone chart.)"""
    from corticonf.grid.cone_development import cone_orders, vertex_faces

    V, F, p, _, _ = built
    Z = p.face_uv[..., 0] + 1j * p.face_uv[..., 1]
    cones, _ = cone_orders(F, Z, len(V))
    ref = develop_star(F, Z, vertex_faces(F, len(V)), int(cones[0]), 1, 0.05)
    rng = np.random.default_rng(0)
    for _ in range(5):
        perm = rng.permutation(len(F))
        Fp, Zp = F[perm], Z[perm]
        star = develop_star(Fp, Zp, vertex_faces(Fp, len(V)), int(cones[0]), 1, 0.05)
        assert star is not None
        np.testing.assert_array_equal(star["verts"], ref["verts"])
        np.testing.assert_allclose(np.abs(star["w"]), np.abs(ref["w"]), atol=1e-12)
        turn = star["w"][np.abs(ref["w"]) > 0] / ref["w"][np.abs(ref["w"]) > 0]
        np.testing.assert_allclose(turn, turn[0], atol=1e-9)


def _zeta_fields(atlas, F, cone):
    """``zeta`` round one zero at every owned cylinder cell its disk develops (their mesh
    point: face and barycentric coordinates, affine in ``zeta``; 0 elsewhere) and ``w^(k+1)``
    at every cell of its cone chart (0 on the other's): the same surface function in both
    charts when they are tied through (K1) itself."""
    g = atlas.gluing
    cc = g.cones[cone]
    out = []
    for i, c in enumerate(without_cone_charts(atlas).charts):
        fm, bc = g.cell_face[i].ravel(), g.cell_bary[i].reshape(-1, 3)
        z = np.sum(bc * cc.w_of(F[fm].ravel()).reshape(-1, 3) ** (cc.order + 1), axis=1)
        out.append(np.where(np.isfinite(z) & c.owned.ravel(), z, 0.0).reshape(c.shape))
    for other in g.cones:
        c = atlas.charts[other.chart]
        U, W = c.centres()
        out.append((U + 1j * W) ** (cc.order + 1) if other is cc else np.zeros(c.shape, complex))
    return out


def _read_from(atlas, chart: int, cells: np.ndarray, cone_chart: int) -> np.ndarray:
    """Which of ``cells`` (ghosts of ``chart``) the ties read from ``cone_chart`` alone."""
    g = atlas.gluing
    lo, hi = g.offsets[cone_chart], g.offsets[cone_chart + 1]
    pos = np.searchsorted(g.ghost[chart], cells)
    T = g.ties[chart].tocsr()[pos]
    return np.array(
        [np.all((T.indices[a:b] >= lo) & (T.indices[a:b] < hi)) for a, b in
         zip(T.indptr[:-1], T.indptr[1:], strict=True)], dtype=bool,
    )  # fmt: skip


def test_ties_read_owned_cells_and_carry_the_mesh_field(built):
    """The exchange fills every ghost (the cut rows, the converted cylinder cells, the cone
    charts' rings) from owned cells. The charts are tied through (K1) itself: ``zeta`` round a
    zero (linear in ``z``, ``w^2`` in ``w``: both inside what 4 x 4 cubic Lagrange reproduces)
    comes back to round-off at the converted cells and on the rings; tied through each face's
    affine maps instead it came back within 2e-3 of the cells' size. A field linear on the
    mesh triangles comes back as P1 at each ghost's own triangle up to the kinks along the
    triangle edges (measured median 1.4e-3 / largest 4.2e-3 on the converted cells, median
    1e-3 to 2.3e-3 on the rings)."""
    V, F, _, atlas, _ = built
    g = atlas.gluing
    owned = np.concatenate([c.owned.ravel() for c in atlas.charts])
    for i in range(len(atlas.charts)):
        assert owned[g.ties[i].indices].all()
        assert not atlas.charts[i].owned.ravel()[g.ghost[i]].any()
        # rows sum to one (a constant passes)
        np.testing.assert_allclose(np.asarray(g.ties[i].sum(axis=1)).ravel(), 1.0, atol=1e-12)
    base = without_cone_charts(atlas)
    for a, cc in enumerate(g.cones):
        exact = _zeta_fields(atlas, F, a)
        for part in (np.real, np.imag):
            ex = atlas.exchange([part(e) for e in exact])
            ring = g.ghost[cc.chart]
            ref = part(exact[cc.chart]).ravel()[ring]
            assert np.abs(ex[cc.chart].ravel()[ring] - ref).max() < 1e-9 * cc.r_own
            for i in range(2):
                conv = np.flatnonzero(base.charts[i].owned.ravel() & ~atlas.charts[i].owned.ravel())
                conv = conv[_read_from(atlas, i, conv, cc.chart)]
                assert conv.size > 0
                ref = part(exact[i]).ravel()[conv]
                assert np.abs(ex[i].ravel()[conv] - ref).max() < 1e-9 * cc.r_own
    for f in (V[:, 1], V.sum(axis=1)):
        exact = _p1(atlas, V, F, f)
        ex = atlas.exchange(exact)
        for i in range(len(atlas.charts)):
            gh = g.ghost[i]
            d = np.abs(ex[i].ravel()[gh] - exact[i].ravel()[gh])
            if i < 2:
                conv = base.charts[i].owned.ravel()[gh]
                assert np.median(d[conv]) < 3e-3 and d[conv].max() < 0.02, d[conv].max()
            else:
                assert np.median(d) < 4e-3 and d.max() < 0.04, d.max()


def test_vector_ties_use_the_chart_change(built):
    """Tangent vectors move by ``dzeta/dw = 2 w`` (a simple zero). The holomorphic field
    ``zeta d/dzeta`` next to a zero has components ``zeta`` in the cylinders' frames and
    ``w / 2`` in the cone chart, both smooth: the converted cylinder cells get
    ``2 w (w / 2) = w^2`` and the cone chart's ring ``zeta / (2 w) = w / 2``, both exactly
    (cubic Lagrange of fields of degree 2 and 1, read through (K1))."""
    V, F, _, atlas, _ = built
    g = atlas.gluing
    base = without_cone_charts(atlas)
    for a, cc in enumerate(g.cones):
        zeta = _zeta_fields(atlas, F, a)
        fields = [[z.real.copy(), z.imag.copy()] for z in zeta[:2]]
        for other in g.cones:
            c = atlas.charts[other.chart]
            U, W = c.centres()
            fields.append([U / 2, W / 2] if other is cc else [0 * U, 0 * W])
        out = atlas.exchange_vectors([tuple(f) for f in fields])
        c = atlas.charts[cc.chart]
        ring = g.ghost[cc.chart]
        iy, ix = np.divmod(ring, c.shape[1])
        w = (c.u0 + ix * c.hx) + 1j * (c.v0 + iy * c.hy)
        xi = out[cc.chart][0].ravel()[ring] + 1j * out[cc.chart][1].ravel()[ring]
        np.testing.assert_allclose(xi, w / 2, rtol=0, atol=1e-9 * cc.r_own)
        for i in range(2):
            conv = np.flatnonzero(base.charts[i].owned.ravel() & ~atlas.charts[i].owned.ravel())
            conv = conv[_read_from(atlas, i, conv, cc.chart)]
            xi = out[i][0].ravel()[conv] + 1j * out[i][1].ravel()[conv]
            np.testing.assert_allclose(xi, zeta[i].ravel()[conv], rtol=0, atol=1e-9 * cc.r_own)


def test_the_partition_of_unity_counts_the_surface_once(built):
    """Cone charts weigh their owned cells by ``s(|zeta|)``, the cylinders by ``1 - s``: the
    atlas's area is the mesh's to 0.3 % (measured 0.088 % under it; the cylinders alone
    0.13 %), every weight in [0, 1] and none off the owned cells."""
    V, F, _, atlas, _ = built
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    total = atlas.integrate([np.ones(c.shape) for c in atlas.charts])
    assert abs(total / area.sum() - 1) < 0.003
    for c in atlas.charts:
        assert np.all((c.quad_weight >= 0) & (c.quad_weight <= 1))
        assert not (c.quad_weight[~c.owned] > 0).any()


def test_spectrum_with_cone_charts_is_closer_to_fem(built):
    """The first 10 nonzero eigenvalues at the default resolution (53 cells round the
    cylinders) against P1 FEM on the same (coarse, 3,982-vertex) mesh: with the cone charts
    the largest difference falls (measured 1.96 % -> 1.47 %, the 11th eigenvalue) and the
    eigenvalues the zeros carry come close (the neck mode 1.07 % -> 0.40 %, the 8th 1.96 % ->
    0.13 %); the other nine within 0.45 %. Their convergence under refinement (order 2 against
    FEM's limit) is measured in ``benchmarks/bench_topology_cones_loop.py``."""
    V, F, _, atlas, _ = built
    fem = fem_eigenvalues(V, F, 11)[1:]
    after = np.abs(laplace_beltrami_eigenvalues(atlas, 11)[1:] / fem - 1)
    before = np.abs(laplace_beltrami_eigenvalues(without_cone_charts(atlas), 11)[1:] / fem - 1)
    assert after.max() < 0.016 and np.sort(after)[-2] < 0.0045, after
    assert before.max() > 1.2 * after.max(), (before, after)
    assert before[0] > 2 * after[0], (before, after)


def test_add_cone_charts_on_a_cylinder_atlas_and_the_fluid_refuses_it():
    from corticonf.conformal.genus import best_periodic_form, holomorphic_basis
    from corticonf.fluid import SurfaceFluid
    from corticonf.grid import atlas_sampler
    from corticonf.grid.cylinders import cylinder_atlas

    V, F, _ = double_torus(24)
    b = holomorphic_basis(F, V=V)
    base = cylinder_atlas(b, best_periodic_form(b)["x"], n=48)
    at = add_cone_charts(base, V, F, b.area)
    assert at is not None and without_cone_charts(at) is base
    with pytest.raises(ValueError, match="already has cone charts"):
        add_cone_charts(at, V, F, b.area)
    with pytest.raises(ValueError, match="without_cone_charts"):
        SurfaceFluid(at, nu=0.01, dt=0.01, basis=b)
    with pytest.raises(ValueError, match="without_cone_charts"):
        atlas_sampler(at)
    # a grid too coarse for the disk: no cone charts, the caller keeps its atlas
    coarse = cylinder_atlas(b, best_periodic_form(b)["x"], n=8)
    assert add_cone_charts(coarse, V, F, b.area) is None


def test_converted_ghost_cells_are_read_at_their_own_point():
    """A ghost cell of a cut row that no ring triangle covers copies its nearest covered
    neighbour's face, barycentric coordinates and frame shift; converted to a cone chart it
    is read at its own ``zeta`` (the copied point's plus the centres' offset), so ``zeta``
    exchanged into the converted ghost cells of a row steps by exactly ``hx`` between
    neighbours on one side of the zero. On this jittered mesh the cut's translations differ
    from edge to edge by up to 0.2 cells, so the offset must be the copy's own shift, not
    the nearest of the cut's translations: that read three cells of a row 0.21 cells off
    (the fluid's error next to a zero then stalled on this mesh, reports/fluid.md)."""
    from corticonf.conformal.genus import best_periodic_form, holomorphic_basis
    from corticonf.grid.cylinders import cylinder_atlas

    V, F, _ = double_torus(32, jitter=0.25)
    b = holomorphic_basis(F, V=V)
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    atlas = add_cone_charts(cylinder_atlas(b, best_periodic_form(b)["x"], n=128), V, F, area)
    g = atlas.gluing
    pairs = 0
    for a, cc in enumerate(g.cones):
        ex = atlas.exchange([e.real for e in _zeta_fields(atlas, F, a)])
        for i in range(2):
            c = atlas.charts[i]
            ny, nx = c.shape
            gh = g.ghost[i]
            edge = gh[(gh < nx) | (gh >= (ny - 1) * nx)]
            conv = set(edge[_read_from(atlas, i, edge, cc.chart)].tolist())
            for cell in sorted(conv):
                nxt = (cell // nx) * nx + (cell % nx + 1) % nx
                if nxt not in conv:
                    continue
                x0, x1 = ex[i].ravel()[cell], ex[i].ravel()[nxt]
                if np.sign(x0) != np.sign(x1):
                    continue  # the zero lies between them: another sheet
                pairs += 1
                assert abs(x1 - x0 - c.hx) < 1e-9, (i, divmod(cell, nx), x1 - x0, c.hx)
    assert pairs > 10
