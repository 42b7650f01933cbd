"""Curvature-driven diffusion (CDD) inpainting of a surface map on its charts (eq. 25-31).

Chan & Shen's CDD (2001) on a surface (paper eq. 29-31): inside the inpainting region ``D``::

    d zeta / dt = div_M( g(|kappa|) grad_M zeta / |grad_M zeta|_M )
                = (1/lam) div( sqrt(lam) g(|kappa|) grad zeta / |grad zeta| ),
    kappa = div_M( grad_M zeta / |grad_M zeta|_M )   (eq. 31: geodesic curvature of isophotes)

with ``zeta = zeta0`` outside ``D`` (eq. 30) and ``g(s) = s^p``. The diffusivity vanishes where
isophotes are straight (geodesic), so CDD connects level lines across the hole along geodesics
instead of averaging them away as harmonic (Laplace) filling does. What is solved is the steady
equation ``div_M(g grad_M zeta / |grad_M zeta|_M) = 0`` in ``D``, with the regularised
``g(kappa) = (kappa^2 + kappa_reg^2)^(p/2)`` ("Convergence" below).

Scheme
------
Lagged diffusivity, linearly implicit: with ``kappa`` from
:func:`corticonf.operators.geodesic_curvature`, the face conductances of the TV flux
(:func:`corticonf.operators.tv_conductances`, the kernel the curvature uses too) give face
weights ``W_d = sqrt(lam)_d g_d / (lam h_d^2 G_d)`` (face averages of ``sqrt(lam)`` and ``g``;
``G_d = sqrt(|grad zeta|_d^2 + lam_d grad_reg^2)`` the regularised face gradient norm,
``grad_reg`` in map units per surface length); they are frozen at the current iterate and one
sparse system::

    (1 + dt sum_d W_d) zeta_new - dt sum_d W_d zeta_new_d = zeta     in D

is solved for the region's cells (cells outside ``D`` are Dirichlet data). Its matrix is a
diagonally dominant M-matrix, so every step obeys the maximum principle for any ``dt`` (no CFL
limit), and it carries information across the whole region at once: the slow, connecting part of
CDD (isophotes joined across the hole) takes tens of steps instead of the thousands a pointwise
update needs. Neighbours outside ``inside`` carry no flux (Neumann at a chart's mask edge); a
sphere atlas treats the overlap cells the exchange overwrites as Dirichlet data and exchanges
after every step. Cells outside ``D`` keep ``zeta0`` exactly. The flow starts from the harmonic
fill of ``D`` (``init='harmonic'``: ``Delta_M zeta = 0``, which is conformally invariant, solved
per chart with a sparse LU and, on a sphere, Schwarz alternation through the overlap) so that
``kappa`` is defined everywhere from the start.

``kappa`` can be taken from ``zeta`` smoothed over a length ``kappa_scale`` (one implicit heat
step), the regularisation Catte, Lions, Morel & Coll (1992) introduced for nonlinear
diffusivities: the curvature of isophotes is a second derivative of the data and, unsmoothed,
follows grid- and mesh-scale kinks rather than the shape of the map.

Convergence
-----------
With ``g = |kappa|^p`` the steady equation is degenerate where isophotes are straight: there
``g`` and its flux vanish, every map with straight isophotes is a steady state, and the flow
about one has no diffusive part (``div_M(g n) = g kappa + g'(kappa) d kappa / dn`` with ``n`` the
isophotes' normal: the first term is of second order in ``kappa``, the second of third order in
the derivatives, a transport of curvature across the isophotes, not a diffusion), so the
iteration wanders near the steady states instead of settling, whatever ``dt``, and round-off
grows even from an exact one. ``kappa_reg`` keeps ``g >= kappa_reg^p``: isophotes
curved less than ``kappa_reg`` diffuse as in total-variation inpainting (stable), those curved
more as in CDD, so the connecting phase is CDD's and the steady state is an isolated, attracting
fixed point of the step. Its default is the larger of ``KAPPA_REG_FRACTION`` times the start's
mean isophote curvature in ``D`` (per unit length of level line,
:func:`corticonf.models.cdd_crops.mean_isophote_curvature`) and ``KAPPA_REG_WIDTHS`` over the
curvature's smoothing width (``max(kappa_scale, KAPPA_MIN_CELLS`` median cells``)``, one median
cell without smoothing): curvature at the smoothing's own scale is mostly the grid's and mesh's.

The stopping test is the steady equation itself: with the face conductances ``K_d`` of the
current iterate, its relative residual ``sum_D |sum_d K_d (zeta_d - zeta)| / sum_D sum_d K_d
|zeta_d - zeta|`` (net over gross face flux, zero exactly at a fixed point of the step for
every ``dt``) must be ``<= tol``, and the last step's largest change ``<= tol`` times the map's
range. The recorded residual is that of the returned map.

Curvature across seams and cuts
-------------------------------
``g(|kappa|)`` is a surface quantity: on an atlas whose exchange refreshes cells (a sphere
chart's overlap ring, a cylinder chart's ghost rows across a cut), those cells take the
curvature, and its smoothing, from the charts that own those points. How, and the crops CDD
works on, is :mod:`corticonf.models.cdd_crops`.

What ``energy`` records
-----------------------
CDD is not the gradient flow of an energy (Chan & Shen 2001): nothing it computes must decrease.
As its progress history :func:`cdd` returns, per iteration, the total variation
``int_D |grad_M zeta|_M dS`` of the fill over the region (forward differences,
:func:`corticonf.operators.total_variation`, with the atlas quadrature). It is a diagnostic, not a
Lyapunov function: it can rise, e.g. while the connecting phase joins isophotes across the
hole (a longer level line) or when the harmonic start is smoother than the CDD fill. Read it
for a plateau (convergence), not for a decrease.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from corticonf import operators
from corticonf.grid import ChartAtlas, ChartGrid
from corticonf.models._common import (
    ModelResult,
    check_atlas,
    check_fields,
    check_iter,
    check_nonnegative,
    check_positive,
)
from corticonf.models.cdd_crops import (
    KAPPA_MIN_CELLS,
    curvature_diffusivity,
    mean_isophote_curvature,
    prepare_smoother,
    region_pieces,
    tied_interface,
)

__all__ = ["KAPPA_REG_FRACTION", "KAPPA_REG_WIDTHS", "cdd", "harmonic_fill"]

#: default curvature regularisation of ``g``, as a fraction of the start's mean isophote
#: curvature in ``D`` (:func:`corticonf.models.cdd_crops.mean_isophote_curvature`)
KAPPA_REG_FRACTION = 0.5
#: ... and at least this many over the curvature's smoothing width
KAPPA_REG_WIDTHS = 0.15

logger = logging.getLogger(__name__)


def _check_region(atlas, region_fields):
    region = check_fields(atlas, region_fields, "region_fields")
    out = [(r > 0.5) & c.inside for r, c in zip(region, atlas.charts, strict=True)]
    if not any(r.any() for r in out):
        raise ValueError("the inpainting region is empty (no inside cell has region > 0.5)")
    for r, c in zip(out, atlas.charts, strict=True):
        if (c.inside & ~r).sum() == 0:
            raise ValueError(
                f"the inpainting region covers all of chart {c.name!r}: nothing to inpaint from"
            )
    return out


def harmonic_fill(
    atlas: ChartAtlas,
    f_fields: list[np.ndarray],
    region_fields: list[np.ndarray],
    schwarz_iter: int = 10,
) -> list[np.ndarray]:
    """Harmonic (Laplace) fill of a region: ``Delta_M zeta = 0`` in ``D``, ``zeta = f`` outside.

    ``Delta_M = (1/lam) Delta`` (eq. 8), so the fill is the Euclidean harmonic fill of each chart,
    with Neumann at the chart's mask edge. On a sphere each chart solves for the region cells it
    evolves with the refreshed overlap ring (:meth:`ChartAtlas.refreshed_cells`) as Dirichlet
    data from the other chart (alternating Schwarz, ``schwarz_iter`` sweeps).

    Parameters
    ----------
    atlas : ChartAtlas
    f_fields : list of (ny, nx) ndarray
        The map per chart (values inside the region are ignored).
    region_fields : list of (ny, nx) ndarray
        Region per chart (``> 0.5`` = to fill).
    schwarz_iter : int, optional
        Alternation sweeps on a two-chart atlas (ignored for one chart).

    Returns
    -------
    list of (ny, nx) ndarray
    """
    atlas = check_atlas(atlas)
    f = check_fields(atlas, f_fields, "f_fields")
    region = _check_region(atlas, region_fields)
    return _harmonic(atlas, f, region, schwarz_iter)


def _harmonic(atlas, f, region, schwarz_iter):
    solvers = []
    for k, (c, r) in enumerate(zip(atlas.charts, region, strict=True)):
        # every region cell this chart evolves itself; the refreshed ring is Dirichlet data
        unknown = (r & ~atlas.refreshed_cells(k)).ravel()
        if not unknown.any():
            solvers.append(None)
            continue
        A = operators.laplace_beltrami_matrix(c).multiply(c.lam.ravel()[:, None]).tocsr()
        A_uu = A[unknown][:, unknown].tocsc()
        A_uk = A[unknown][:, ~unknown]
        solvers.append((unknown, spla.splu(A_uu), A_uk))
    z = [g.copy() for g in f]
    sweeps = schwarz_iter if len(atlas.charts) > 1 else 1
    for _ in range(sweeps):
        for k, s in enumerate(solvers):
            if s is None:
                continue
            unknown, lu, A_uk = s
            flat = z[k].ravel().copy()
            flat[unknown] = lu.solve(-(A_uk @ flat[~unknown]))
            z[k] = flat.reshape(z[k].shape)
            z = [np.where(r, e, g) for r, e, g in zip(region, atlas.exchange(z), f, strict=True)]
    return z


def _stencil(c: ChartGrid, unknown: np.ndarray):
    """Neighbours (E, W, N, S) of the unknown cells of a crop, each as ``(index, weight)``
    arrays (n, K): the neighbour value is ``sum_j weight[:, j] q[index[:, j]]`` (one cell,
    ``K = 1``, except across the ``v`` seam of a sheared torus, where the chart's wrap reads a
    row at ``u -/+ shift``: :meth:`~corticonf.grid.ChartGrid.roll_matrix`); a ghost (Neumann)
    neighbour is the cell itself with weight 1. Also each cell's position among the unknowns
    (-1: known)."""
    flat_index = np.arange(unknown.size, dtype=np.float64).reshape(unknown.shape)
    cells = np.flatnonzero(unknown)
    nbs = []
    for d, nb in enumerate(operators.neighbours(flat_index, c)):
        idx = nb.ravel()[cells].astype(np.int64)[:, None]
        w = np.ones_like(idx, dtype=np.float64)
        if c.sheared and d >= 2:
            # rows read across the seam: a combination of cells (where all are inside)
            steps = -1 if d == 2 else 1
            R = c.roll_matrix(steps, 0)[cells]
            open_ = c.roll(c.inside, steps, 0).ravel()[cells]
            counts = np.diff(R.indptr)
            seam = np.flatnonzero(open_ & (counts > 1))
            if seam.size:
                K = int(counts.max())
                idx = np.repeat(idx, K, axis=1)
                w = np.concatenate([w, np.zeros((len(cells), K - 1))], axis=1)
                for i in seam:
                    a, b = R.indptr[i], R.indptr[i + 1]
                    idx[i, : b - a] = R.indices[a:b]
                    idx[i, b - a :] = cells[i]
                    w[i, : b - a] = R.data[a:b]
                    w[i, b - a :] = 0.0
        nbs.append((idx, w))
    position = np.full(unknown.size, -1, dtype=np.int64)
    position[cells] = np.arange(cells.size)
    return cells, nbs, position


def _implicit_step(q, lam, conductances, system, dt):
    """One lagged-diffusivity step ``(I - dt A(q)) q_new = q`` for the unknown cells, with the
    diffusivity frozen at ``q`` and every other cell as Dirichlet data.

    ``A = (1/lam) div(K grad)`` with face conductances ``K``
    (:func:`corticonf.operators.tv_conductances`), so multiplied by ``lam`` the step is the
    symmetric positive-definite system
    ``(lam + dt sum K) q_new_i - dt sum K q_new_j = lam q_i``. It is a diagonally dominant
    M-matrix, so every step obeys the maximum principle for any ``dt``;
    unlike a pointwise (Jacobi) update it moves information across the whole region in one
    step, which is what lets the slow connecting part of CDD converge. (Across the seam of a
    sheared torus the neighbour is a cubic interpolation along the row, whose small negative
    weights make the matrix nearly, not exactly, an M-matrix there.)
    """
    cells, nbs, position = system
    flat = q.ravel()
    out = flat.copy()
    if cells.size == 0:
        return out.reshape(q.shape)
    n = cells.size
    lam_cells = lam.ravel()[cells]
    diag = lam_cells.copy()
    rhs = lam_cells * flat[cells]
    rows, cols, vals = [], [], []
    for (nb, wt), k in zip(nbs, conductances, strict=True):
        kc = dt * k.ravel()[cells]
        real = (nb[:, 0] != cells) | (wt[:, 0] != 1.0)  # a ghost (Neumann) carries no flux
        kc = np.where(real, kc, 0.0)
        diag += kc
        for j in range(nb.shape[1]):
            nbj, kw = nb[:, j], kc * wt[:, j]
            pos = position[nbj]
            free = real & (pos >= 0) & (kw != 0.0)
            rows.append(np.flatnonzero(free))
            cols.append(pos[free])
            vals.append(-kw[free])
            fixed = real & (pos < 0)
            rhs[fixed] += kw[fixed] * flat[nbj[fixed]]
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    vals.append(diag)
    A = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), (n, n))
    # SuperLU with a minimum-degree ordering of the symmetric pattern: per step (a new matrix
    # each time) it is faster here than cholespy's analyse + factor or Jacobi-CG
    lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
    out[cells] = lu.solve(rhs)
    return out.reshape(q.shape)


def _steady_residual(q, conductances, system) -> tuple[float, float]:
    """The steady discrete equation's imbalance on the unknown cells of a crop: the net face
    flux ``sum_i |sum_d K_d (q_d - q_i)|`` and the gross flux ``sum_i sum_d K_d |q_d - q_i|``,
    with the neighbours and ghosts of the implicit step (:func:`_stencil`), so that the net
    flux is zero exactly at a fixed point of :func:`_implicit_step` for every ``dt``."""
    cells, nbs, _ = system
    if cells.size == 0:
        return 0.0, 0.0
    flat = q.ravel()
    centre = flat[cells]
    net = np.zeros(cells.size)
    gross = np.zeros(cells.size)
    for (nb, wt), k in zip(nbs, conductances, strict=True):
        kc = k.ravel()[cells]
        real = (nb[:, 0] != cells) | (wt[:, 0] != 1.0)
        diff = np.einsum("ij,ij->i", wt, flat[nb]) - centre
        flux = np.where(real, kc * diff, 0.0)
        net += flux
        gross += np.abs(flux)
    return float(np.abs(net).sum()), float(gross.sum())


def _tv(z, pieces) -> float:
    """``int_D |grad_M zeta|_M dS`` over the region (atlas quadrature), evaluated on the crops."""
    total = 0.0
    for pc in pieces:
        total += operators.total_variation(z[pc.k][pc.sl], pc.chart, cells=pc.region)
    return total


def cdd(
    atlas: ChartAtlas,
    f_fields: list[np.ndarray],
    region_fields: list[np.ndarray],
    p: float = 1.0,
    dt: float = 1.0,
    grad_reg: float | None = None,
    tol: float = 1e-4,
    max_num_iter: int = 300,
    init: str = "harmonic",
    kappa_scale: float = 0.0,
    kappa_reg: float | None = None,
) -> ModelResult:
    """CDD inpainting of a surface map inside a region (eq. 25-31), solved to its steady state.

    Parameters
    ----------
    atlas : ChartAtlas
        Charts of the surface (flat, disk, sphere or torus).
    f_fields : list of (ny, nx) ndarray
        The map ``zeta0`` per chart; values inside the region are not used (except with
        ``init='keep'``).
    region_fields : list of (ny, nx) ndarray
        Inpainting region ``D`` per chart (``> 0.5`` inside ``D``; bool accepted).
    p : float, optional
        Exponent of ``g(kappa) = (kappa^2 + kappa_reg^2)^(p/2)`` (Chan & Shen use
        ``g(s) = s^p``, ``p >= 1``).
    dt : float, optional
        Pseudo-time step (every step obeys the maximum principle for any ``dt > 0``; the
        steady state does not depend on it, the number of steps to reach it does).
    grad_reg : float, optional
        Regularisation of ``|grad_M zeta|_M`` (the TV regulariser of
        :func:`corticonf.operators.tv_conductances`), in map units per surface length; default
        1e-3 of the map's range over the median cell size.
    tol : float, optional
        Converged when the steady equation's relative residual (net over gross face flux in
        ``D``, see "Convergence" in the module notes) is ``<= tol`` and the largest change in
        ``D`` in the last iteration is ``<= tol`` times the map's range.
    max_num_iter : int, optional
        Iteration limit.
    init : {'harmonic', 'keep'}, optional
        Start from the harmonic fill of ``D`` (:func:`harmonic_fill`) or from ``f`` as given.
    kappa_scale : float, optional
        Length (surface units) over which ``zeta`` is smoothed before the isophote curvature in
        ``g`` is taken: one implicit heat step ``(I - s^2/2 Delta_M) zeta_s = zeta``
        (the Catte-Lions-Morel-Coll regularisation of a nonlinear diffusivity), with a width
        of at least ``KAPPA_MIN_CELLS`` cells. 0 (default): ``kappa`` of ``zeta`` itself.
    kappa_reg : float, optional
        Curvature (1 / surface length) below which isophotes count as straight in ``g``: it
        keeps ``g`` away from zero, which makes the steady equation well posed (module notes).
        Default: the larger of ``KAPPA_REG_FRACTION`` times the start's mean isophote curvature
        in ``D`` (:func:`corticonf.models.cdd_crops.mean_isophote_curvature`) and
        ``KAPPA_REG_WIDTHS`` over the curvature's smoothing width; 0: ``g = |kappa|^p``, whose
        iteration does not settle. With ``kappa_scale = 0`` the curvature is the grid's and the
        default does not make the iteration converge either.

    Returns
    -------
    ModelResult
        ``fields``: the inpainted map per chart (exactly ``f`` outside ``D``); ``energy``: the
        total variation of the fill over ``D`` before the first and after every iteration (a
        progress measure that can rise, not an energy CDD decreases: see "What ``energy``
        records" in the module notes); ``converged``: the steady residual met ``tol``;
        ``info``: ``grad_reg``, ``kappa_reg``, the ``residual`` (of each iterate, the last
        one that of the result) and ``max_change`` histories.
    """
    atlas = check_atlas(atlas)
    f = check_fields(atlas, f_fields, "f_fields")
    region = _check_region(atlas, region_fields)
    check_positive(dt=dt)
    check_nonnegative(p=p, tol=tol, kappa_scale=kappa_scale)
    if kappa_reg is not None:
        check_nonnegative(kappa_reg=kappa_reg)
    max_num_iter = check_iter(max_num_iter)
    if init not in ("harmonic", "keep"):
        raise ValueError(f"init must be 'harmonic' or 'keep', got {init!r}")
    charts = atlas.charts
    known = np.concatenate([g[c.inside & ~r] for g, c, r in zip(f, charts, region, strict=True)])
    span = float(known.max() - known.min()) or 1.0
    median_cell = float(
        np.median(np.concatenate([np.sqrt(c.lam[c.inside]) * c.hx for c in charts]))
    )
    if grad_reg is None:
        grad_reg = 1e-3 * span / median_cell
    check_positive(grad_reg=grad_reg)
    z = _harmonic(atlas, f, region, 10) if init == "harmonic" else [g.copy() for g in f]

    # work on crops around each separate part of the region (scattered vertices would
    # otherwise make one crop the size of the chart); charts without region cells stay fixed
    margin = 4
    if kappa_scale > 0:
        # the smoothing reaches about three scales: keep the crop edge that far from D
        cell = min(float(np.sqrt(c.lam[c.inside]).min()) * min(c.hx, c.hy) for c in charts)
        margin = max(4, int(np.ceil(3 * max(kappa_scale / cell, KAPPA_MIN_CELLS))) + 4)
    pieces = region_pieces(atlas, region, margin)
    for pc in pieces:
        prepare_smoother(pc, kappa_scale)
        pc.system = _stencil(pc.chart, pc.region & ~atlas.refreshed_cells(pc.k)[pc.sl])
    # the curvature is exchanged across seams and cuts where a crop holds tied cells
    coupled = any(pc.tied.any() for pc in pieces)
    interface = tied_interface(atlas, pieces) if coupled and kappa_scale > 0 else None
    if kappa_reg is None:
        width = max(kappa_scale, KAPPA_MIN_CELLS * median_cell) if kappa_scale > 0 else median_cell
        kappa_reg = max(
            KAPPA_REG_FRACTION
            * mean_isophote_curvature(atlas, z, pieces, grad_reg, coupled, interface),
            KAPPA_REG_WIDTHS / width,
        )
    # the overlap needs refreshing only where region cells are overwritten by the exchange
    need_exchange = any((r & atlas.refreshed_cells(k)).any() for k, r in enumerate(region))
    energy = [_tv(z, pieces)]
    changes, residuals = [], []
    converged = False
    n_iter = 0
    while True:
        weights = curvature_diffusivity(
            atlas, z, pieces, p, grad_reg, coupled, interface, kappa_reg=kappa_reg
        )
        conductances = [
            operators.tv_conductances(z[pc.k][pc.sl], pc.chart, weight=gk, grad_reg=grad_reg)
            for pc, gk in zip(pieces, weights, strict=True)
        ]
        # the residual of this iterate's steady equation (the result's, when it stops here)
        net = gross = 0.0
        for pc, K in zip(pieces, conductances, strict=True):
            a, b = _steady_residual(z[pc.k][pc.sl], K, pc.system)
            net, gross = net + a, gross + b
        residual = net / gross if gross > 0 else 0.0
        residuals.append(residual)
        if residual <= tol and (not changes or changes[-1] <= tol * span):
            converged = True
            break
        if n_iter >= max_num_iter:
            break
        new = [zk.copy() for zk in z]
        for pc, K in zip(pieces, conductances, strict=True):
            q = z[pc.k][pc.sl]
            step = _implicit_step(q, pc.chart.lam, K, pc.system, dt)
            new[pc.k][pc.sl] = np.where(pc.region, step, new[pc.k][pc.sl])
        if need_exchange:
            new = [
                np.where(r, e, g)
                for r, e, g in zip(region, atlas.exchange(new, cells=region), f, strict=True)
            ]
        change = max(
            float(np.abs(new[pc.k][pc.sl] - z[pc.k][pc.sl])[pc.region].max()) for pc in pieces
        )
        z = new
        n_iter += 1
        changes.append(change)
        energy.append(_tv(z, pieces))
        if n_iter % 50 == 0:
            logger.debug(
                "CDD iteration %d: max change %.3g, TV %.6g, steady residual before it %.3g",
                n_iter,
                change,
                energy[-1],
                residual,
            )
    return ModelResult(
        fields=z,
        energy=energy,
        n_iter=n_iter,
        converged=converged,
        info={
            "grad_reg": grad_reg,
            "p": p,
            "kappa_scale": kappa_scale,
            "kappa_reg": kappa_reg,
            "residual": residuals,
            "max_change": changes,
        },
    )
