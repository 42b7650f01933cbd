"""ROF total-variation denoising of a surface map on its conformal charts (eq. 20-24).

The paper's energy (eq. 20, 21 on a chart, ``dS = lam dx dy``,
``|grad_M u|_M dS = sqrt(lam) |grad zeta| dx dy``)::

    F(u) = int_M |grad_M u|_M + nu (f - u)^2 dS
         = int sqrt(lam) |grad zeta| + lam nu (f - zeta)^2 dx dy

Dividing by ``2 nu`` gives ``weight * TV_M(u) + 1/2 ||u - f||^2_{L^2(M)}`` with
``weight = 1 / (2 nu)``: scikit-image's :func:`~skimage.restoration.denoise_tv_chambolle` minimises
exactly this with ``lam == 1`` (its ``weight`` is ours). Its Euler-Lagrange equation is the paper's
flow eq. 22-23, ``zeta_t = 2 nu (f - zeta) + (1/lam) div(sqrt(lam) grad zeta / |grad zeta|)`` with
``d zeta / dn = 0`` on the boundary (eq. 24).

Scheme: Chambolle's (2004) dual projection, generalised to the metric. Discrete energy, per chart
(forward differences, a difference across a closed face, i.e. to a cell outside ``inside`` or past a
non-periodic edge, is zero, which is the Neumann condition eq. 24;
:func:`corticonf.operators.forward_gradient`; ``w`` the atlas quadrature weights)::

    E(zeta) = sum w hx hy [ lam (zeta - f)^2 / 2 + weight sqrt(lam) |grad zeta| ]

Its dual variable ``P`` (``|P| <= weight sqrt(lam)`` per cell) gives
``zeta = f + div(P) / lam`` (``div`` the negative adjoint of the forward gradient,
:func:`corticonf.operators.backward_divergence`) and the
semi-implicit projection::

    P <- (P + tau lam grad zeta) / (1 + tau sqrt(lam) |grad zeta| / weight)

With ``lam == 1`` and unit spacing this is scikit-image's iteration (its ``p`` is ``-P``, its
step ``tau = 1/4``); in general ``tau = min(h)^2 / (4 r)`` with ``r`` the largest ratio of
``lam`` across a face, which keeps the step inside the operator-norm bound. A sphere atlas
exchanges ``zeta`` on the overlap every iteration, so the projection on each chart sees the
other chart's solution there.
"""

from __future__ import annotations

import logging

import numpy as np

from corticonf.grid import ChartAtlas
from corticonf.models._common import (
    ModelResult,
    atlas_sum,
    check_atlas,
    check_fields,
    check_iter,
    check_nonnegative,
)
from corticonf.operators import backward_divergence, face_masks, forward_gradient, tv_density

__all__ = ["rof", "rof_energy"]

logger = logging.getLogger(__name__)


def _energy(atlas, zeta, f, weight) -> float:
    """``sum w [ (zeta - f)^2 / 2 + weight |grad_M zeta|_M ] lam hx hy`` (the atlas quadrature)."""
    dens = []
    for c, z, g in zip(atlas.charts, zeta, f, strict=True):
        d = 0.5 * (z - g) ** 2
        if weight:
            d = d + weight * tv_density(z, c) / c.lam
        dens.append(d)
    return atlas_sum(atlas, dens)


def rof_energy(
    atlas: ChartAtlas, zeta_fields: list[np.ndarray], f_fields: list[np.ndarray], weight: float
) -> float:
    """Discrete ROF energy ``weight TV_M(zeta) + ||zeta - f||^2_M / 2`` (eq. 21 over ``2 nu``).

    Parameters
    ----------
    atlas : ChartAtlas
    zeta_fields, f_fields : list of (ny, nx) ndarray
        Candidate and noisy map per chart.
    weight : float
        ``1 / (2 nu)``.

    Returns
    -------
    float
    """
    atlas = check_atlas(atlas)
    zeta = check_fields(atlas, zeta_fields, "zeta_fields")
    f = check_fields(atlas, f_fields, "f_fields")
    check_nonnegative(weight=weight)
    return _energy(atlas, zeta, f, weight)


def rof(
    atlas: ChartAtlas,
    f_fields: list[np.ndarray],
    weight: float = 0.1,
    energy_tol: float = 2e-4,
    max_num_iter: int = 200,
) -> ModelResult:
    """ROF (total-variation) denoising of a surface map on its charts (eq. 20-24).

    Parameters
    ----------
    atlas : ChartAtlas
        Charts of the surface (flat, disk, sphere or torus).
    f_fields : list of (ny, nx) ndarray
        The noisy map ``f`` per chart.
    weight : float, optional
        TV weight ``1 / (2 nu)`` of eq. 20 (scikit-image's ``weight``): larger removes more; in
        units of the map's values times surface length (mm on a cortex). Resolution
        independent: the chart metric ``lam`` carries mm^2, so ``TV_M`` is in (map units) x mm
        and ``||.||^2_M`` in (map units)^2 x mm^2 on any grid; roughly, a region of radius
        ``r`` mm whose contrast is below ``2 weight / r`` is flattened. 0: no denoising (the
        map is returned as is).
    energy_tol : float, optional
        Stopping tolerance on the relative energy change: stop when the energy changed by less
        than ``energy_tol`` times its initial value in one iteration (scikit-image's ``eps``,
        applied to the primal energy). The CLI keeps the option name ``--eps``.
    max_num_iter : int, optional
        Iteration limit.

    Returns
    -------
    ModelResult
        ``fields``: the denoised map per chart (``f`` outside ``inside``); ``energy``:
        :func:`rof_energy` of ``f`` and of every iterate; ``info``: ``tau``, ``weight``.
    """
    atlas = check_atlas(atlas)
    f = check_fields(atlas, f_fields, "f_fields")
    check_nonnegative(weight=weight, energy_tol=energy_tol)
    max_num_iter = check_iter(max_num_iter)
    charts = atlas.charts
    if weight == 0:
        # the minimiser of ||zeta - f||^2 / 2 alone is f: a pass-through, no iteration
        e0 = _energy(atlas, f, f, 0.0)
        return ModelResult(
            fields=[g.copy() for g in f],
            energy=[e0],
            n_iter=0,
            converged=True,
            info={"tau": None, "weight": 0.0},
        )
    masks = [face_masks(c) for c in charts]
    ratio = 1.0
    for c, (mx, my) in zip(charts, masks, strict=True):
        for m, ax in ((mx, 1), (my, 0)):
            if m.any():
                nb = c.roll(c.lam, -1, axis=ax)  # the chart's wrap (masked to open faces)
                r = np.maximum(c.lam / nb, nb / c.lam)[m]
                ratio = max(ratio, float(r.max()))
    tau = min(min(c.hx, c.hy) ** 2 for c in charts) / (4.0 * ratio)
    sq = [np.sqrt(c.lam) for c in charts]
    P = [(np.zeros(c.shape), np.zeros(c.shape)) for c in charts]
    zeta = [g.copy() for g in f]
    energy = [_energy(atlas, zeta, f, weight)]
    converged = False
    n_iter = 0
    while n_iter < max_num_iter:
        newP = []
        for c, z, s, (px, py) in zip(charts, zeta, sq, P, strict=True):
            gx, gy = forward_gradient(z, c)
            norm = 1.0 + tau * s * np.hypot(gx, gy) / weight
            newP.append(((px + tau * c.lam * gx) / norm, (py + tau * c.lam * gy) / norm))
        P = newP
        zeta = [
            np.where(c.inside, g + backward_divergence(px, py, c) / c.lam, g)
            for c, g, (px, py) in zip(charts, f, P, strict=True)
        ]
        zeta = atlas.exchange(zeta)
        n_iter += 1
        energy.append(_energy(atlas, zeta, f, weight))
        if n_iter % 50 == 0:
            logger.debug("ROF iteration %d: energy %.6g", n_iter, energy[-1])
        if abs(energy[-2] - energy[-1]) < energy_tol * energy[0]:
            converged = True
            break
    return ModelResult(
        fields=zeta,
        energy=energy,
        n_iter=n_iter,
        converged=converged,
        info={"tau": tau, "weight": weight},
    )
