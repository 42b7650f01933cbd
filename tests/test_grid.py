"""Chart grids: the analytic atlases and the two-chart exchange of the sphere."""

import numpy as np
import pytest

from corticonf.grid import (
    analytic_sphere_atlas,
    analytic_torus_atlas,
    flat_atlas,
    ring_torus_conformal_v,
    ring_torus_theta,
)


def _height(atlas):
    """Z coordinate of the unit sphere in each chart (north: Z > 0 near z = 0)."""
    out = []
    for chart, sign in zip(atlas.charts, (1, -1), strict=True):
        U, V = chart.centres()
        r2 = U**2 + V**2
        out.append(sign * (1 - r2) / (1 + r2))
    return out


def test_sphere_area_and_exchange():
    atlas = analytic_sphere_atlas(128)
    area = atlas.integrate([np.ones(c.shape) for c in atlas.charts])
    assert area == pytest.approx(4 * np.pi, rel=5e-3)
    exact = _height(atlas)
    rings = [atlas.refreshed_cells(i) for i in range(2)]
    spoiled = [np.where(ring, 99.0, f) for ring, f in zip(rings, exact, strict=True)]
    fixed = atlas.exchange(spoiled)
    for c, ring, f, g in zip(atlas.charts, rings, exact, fixed, strict=True):
        assert ring.any() and not (ring & c.owned).any()
        assert np.abs(g - f)[c.inside].max() < 1e-3  # bilinear error at h = 1/64
        assert np.array_equal(g[~ring], f[~ring])  # only the ring is rewritten


def test_flat_atlas_is_euclidean():
    atlas = flat_atlas(8, 5, h=0.5)
    (chart,) = atlas.charts
    assert np.all(chart.lam == 1) and chart.inside.all()
    assert atlas.integrate([np.ones((8, 5))]) == pytest.approx(40 * 0.25)
    assert atlas.exchange([np.zeros((8, 5))])[0].shape == (8, 5)


def test_ring_torus_chart():
    R, r = 3.0, 1.0
    atlas = analytic_torus_atlas(R, r, nu=96)
    (chart,) = atlas.charts
    assert chart.periodic
    period_v = chart.hy * chart.shape[0]
    assert period_v / (2 * np.pi) == pytest.approx(r / np.sqrt(R**2 - r**2), rel=1e-12)
    assert atlas.integrate([np.ones(chart.shape)]) == pytest.approx(4 * np.pi**2 * R * r, 1e-3)
    theta = np.linspace(-3, 3, 13)
    assert np.allclose(ring_torus_theta(ring_torus_conformal_v(theta, R, r), R, r), theta)
    with pytest.raises(ValueError, match="R > r"):
        analytic_torus_atlas(1.0, 2.0)
