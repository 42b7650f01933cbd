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
non-periodic edge, is zero, which is the Neumann condition eq. 24)::

    E(zeta) = sum_owned hx hy [ lam (zeta - f)^2 / 2 + weight sqrt(lam) |grad zeta| ]

Its dual variable ``P`` (``|P| <= weight sqrt(lam)`` per cell) gives
``zeta = f + div(P) / lam`` (``div`` the negative adjoint of the forward gradient) and the
semi-implicit projection::

    P <- (P + tau lam grad zeta) / (1 + tau sqrt(lam) |grad zeta| / weight)

With ``lam == 1`` and unit spacing this is scikit-image's iteration (its ``p`` is ``-P``, its
step ``tau = 1/4``); in general ``tau = min(h)^2 / (4 r)`` with ``r`` the largest ratio of
``lam`` across a face, which keeps the step inside the operator-norm bound. A sphere atlas
exchanges ``zeta`` on the overlap every iteration, so the projection on each chart sees the
other chart's solution there.
"""

from __future__ import annotations

import numpy as np

from corticonf.grid import ChartAtlas
from corticonf.models._common import (
    ModelResult,
    backward_shift,
    check_atlas,
    check_fields,
    check_iter,
    check_nonnegative,
    face_masks,
    forward,
)

__all__ = ["rof", "rof_energy"]


def _grad(z, c, mx, my):
    gx = np.where(mx, forward(z, 1, c.periodic), 0.0) / c.hx
    gy = np.where(my, forward(z, 0, c.periodic), 0.0) / c.hy
    return gx, gy


def _div(Px, Py, c, mx, my):
    # negative adjoint of _grad: (P_i - P_{i-1}) / h over open faces
    qx = np.where(mx, Px, 0.0)
    qy = np.where(my, Py, 0.0)
    return (qx - backward_shift(qx, 1, c.periodic)) / c.hx + (
        qy - backward_shift(qy, 0, c.periodic)
    ) / c.hy


def _energy(atlas, zeta, f, weight, masks) -> float:
    total = 0.0
    for c, z, g, (mx, my) in zip(atlas.charts, zeta, f, masks, strict=True):
        gx, gy = _grad(z, c, mx, my)
        dens = 0.5 * c.lam * (z - g) ** 2 + weight * np.sqrt(c.lam) * np.hypot(gx, gy)
        total += float(np.sum(dens[c.owned])) * c.hx * c.hy
    return total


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
    return _energy(atlas, zeta, f, weight, [face_masks(c) for c in atlas.charts])


def rof(
    atlas: ChartAtlas,
    f_fields: list[np.ndarray],
    weight: float = 0.1,
    eps: float = 2e-4,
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
    eps : float, optional
        Stop when the energy changed by less than ``eps`` times its initial value in one
        iteration (scikit-image's criterion, applied to the primal energy).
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
    check_nonnegative(weight=weight, eps=eps)
    max_num_iter = check_iter(max_num_iter)
    charts = atlas.charts
    if weight == 0:
        # the minimiser of ||zeta - f||^2 / 2 alone is f: a pass-through, no iteration
        masks = [face_masks(c) for c in charts]
        e0 = _energy(atlas, f, f, 0.0, masks)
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
                nb = np.roll(c.lam, -1, axis=ax)
                r = np.maximum(c.lam / nb, nb / c.lam)[m]
                ratio = max(ratio, float(r.max()))
    tau = min(min(c.hx, c.hy) ** 2 for c in charts) / (4.0 * ratio)
    sq = [np.sqrt(c.lam) for c in charts]
    P = [(np.zeros(c.shape), np.zeros(c.shape)) for c in charts]
    zeta = [g.copy() for g in f]
    energy = [_energy(atlas, zeta, f, weight, masks)]
    converged = False
    n_iter = 0
    while n_iter < max_num_iter:
        newP = []
        for c, z, s, (px, py), (mx, my) in zip(charts, zeta, sq, P, masks, strict=True):
            gx, gy = _grad(z, c, mx, my)
            norm = 1.0 + tau * s * np.hypot(gx, gy) / weight
            newP.append(((px + tau * c.lam * gx) / norm, (py + tau * c.lam * gy) / norm))
        P = newP
        zeta = [
            np.where(c.inside, g + _div(px, py, c, mx, my) / c.lam, g)
            for c, g, (px, py), (mx, my) in zip(charts, f, P, masks, strict=True)
        ]
        zeta = atlas.exchange(zeta)
        n_iter += 1
        energy.append(_energy(atlas, zeta, f, weight, masks))
        if abs(energy[-2] - energy[-1]) < eps * energy[0]:
            converged = True
            break
    return ModelResult(
        fields=zeta,
        energy=energy,
        n_iter=n_iter,
        converged=converged,
        info={"tau": tau, "weight": weight},
    )
