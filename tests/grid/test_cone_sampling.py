"""Reading the fields of a genus-2 atlas with cone charts at surface points
(``corticonf.grid.cone_sampling``): a point next to a zero is read on the zero's chart in
``w``, vectors carried by ``dzeta/dw = (k + 1) w^k``. Checked against values nobody here
chose: each cell's own value, and a field known in closed form in both coordinates."""

from __future__ import annotations

import numpy as np
import pytest

from corticonf.conformal.genus import best_periodic_form, holomorphic_basis
from corticonf.grid.cone_charts import add_cone_charts
from corticonf.grid.cone_sampling import ConeAtlasSampler
from corticonf.grid.cylinders import cylinder_atlas
from corticonf.testing.meshes import double_torus


def _cone_atlas(n):
    V, F, _ = double_torus(24)
    basis = holomorphic_basis(F, V=V)
    base = cylinder_atlas(basis, best_periodic_form(basis)["x"], n=n)
    e1, e2 = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    atlas = add_cone_charts(base, V, F, 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1))
    assert atlas is not None and len(atlas.gluing.cones) == 2
    return atlas


@pytest.fixture(scope="module")
def cone_atlas():
    return _cone_atlas(64)


def _random_field(atlas, seed=0):
    rng = np.random.default_rng(seed)
    return atlas.exchange([rng.standard_normal(c.shape) for c in atlas.charts])


@pytest.mark.parametrize("n", [64, 128])
def test_every_owned_cell_reads_its_own_value(cone_atlas, n):
    """At its own centre every owned cell, of the cylinders and of the cone charts, reads its
    own value (an interpolating read in its own chart), for both orders: no point is sent to
    another chart's representation of the same place (at n = 128 a cylinder cell just outside
    ``r_convert`` went to the cone chart when the rule was ``|w|`` rather than the atlas's
    ``|zeta|`` affine on the face)."""
    atlas = cone_atlas if n == 64 else _cone_atlas(n)
    f = _random_field(atlas)
    for order in (1, 3):
        s = ConeAtlasSampler(atlas, order=order)
        pre = s.prepare(f)
        for i, c in enumerate(atlas.charts):
            U, V = c.centres()
            o = c.owned
            k, _, _ = s.locate(np.full(int(o.sum()), i), U[o], V[o])
            assert (k == i).all()
            got = s.sample(pre, i, U[o], V[o])
            assert np.abs(got - f[i][o]).max() < 1e-12


def test_points_next_to_a_zero_are_read_on_its_cone_chart_with_the_jacobian(cone_atlas):
    """The field ``X = d/du`` of the cylinders (``X_z = 1``) is ``X_w = 1 / ((k + 1) w^k)`` on
    a cone chart (eq. K1). Read at cylinder points just inside ``r_convert`` of a zero (on the
    cone chart) it comes back as ``(1, 0)`` in the cylinder's basis, to the cubic read's error
    of the smooth ``1/w`` there; and a cone chart's point beyond its owned disk goes to a
    cylinder."""
    atlas = cone_atlas
    g = atlas.gluing
    s = ConeAtlasSampler(atlas, order=3)
    ncyl = s.ncyl
    X1, X2 = [], []
    for i, c in enumerate(atlas.charts):
        if i < ncyl:
            X1.append(np.ones(c.shape))
            X2.append(np.zeros(c.shape))
        else:
            cc = g.cones[i - ncyl]
            U, V = c.centres()
            w = U + 1j * V
            with np.errstate(divide="ignore", invalid="ignore"):
                xw = np.where(np.abs(w) > 0, 1.0 / ((cc.order + 1) * w**cc.order), 0.0)
            X1.append(xw.real)
            X2.append(xw.imag)
    X1, X2 = zip(*atlas.exchange_vectors(list(zip(X1, X2, strict=True))), strict=True)
    c1, c2 = s.prepare(list(X1)), s.prepare(list(X2))
    # cylinder cells converted to a cone chart (ghosts, |zeta| < r_convert): their centres,
    # nudged, are cylinder points read on the cone chart
    hits = 0
    for i in range(ncyl):
        c = atlas.charts[i]
        U, V = c.centres()
        conv = c.inside & ~c.owned & (c.weight == 0)
        conv[[0, -1]] = False  # the cut rows
        k, _, _ = s.locate(np.full(int(conv.sum()), i), U[conv] + 0.1 * c.hx, V[conv])
        on_cone = k >= ncyl
        hits += int(on_cone.sum())
        pts = s.at(np.full(int(conv.sum()), i), U[conv] + 0.1 * c.hx, V[conv])
        a, b = pts.vector(c1, c2)
        # not at the zero itself, where 1/w is not resolved by the cone grid
        w = np.array([abs(complex(x, y)) for x, y in zip(U[conv], V[conv], strict=True)])
        far = on_cone & (w > 0)
        assert np.abs(a[far] - 1.0).max() < 0.05, np.abs(a[far] - 1.0).max()
        assert np.abs(b[far]).max() < 0.05
    assert hits > 20
    # a point of a cone chart beyond its ghost ring is a cylinder point
    cc = g.cones[0]
    rho = cc.r_own ** (1.0 / (cc.order + 1))
    k, _, _ = s.locate(np.full(3, cc.chart), np.full(3, rho + 3.0 * atlas.charts[cc.chart].hx),
                       np.zeros(3))  # fmt: skip
    assert (k < ncyl).all()


def test_the_sampler_validates_its_inputs(cone_atlas):
    from corticonf.grid.cone_charts import without_cone_charts

    with pytest.raises(ValueError, match="cone charts"):
        ConeAtlasSampler(without_cone_charts(cone_atlas))
    with pytest.raises(ValueError, match="order"):
        ConeAtlasSampler(cone_atlas, order=2)
    s = ConeAtlasSampler(cone_atlas)
    with pytest.raises(ValueError, match="chart indices"):
        s.locate(np.array([99]), np.zeros(1), np.zeros(1))
    with pytest.raises(ValueError, match="one field per chart"):
        s.prepare([np.zeros(c.shape) for c in cone_atlas.charts[:-1]])
