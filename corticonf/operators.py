"""Differential operators on conformal chart grids (paper section 3.2, eq. 1-11).

On a conformal chart the metric is ``ds^2 = lam (dx^2 + dy^2)``, so every surface operator is
a Euclidean finite-difference operator reweighted by the conformal factor ``lam``:

* ``D_x f = f_x / sqrt(lam)`` (eq. 1), ``grad_M f = (1/lam)(f_x d_x + f_y d_y)`` (eq. 2),
  ``|grad_M f|_M = |grad f| / sqrt(lam)``;
* ``div_M(X^1 d_x + X^2 d_y) = (1/lam) sum_i d_i(lam X^i)`` (eq. 7);
* ``Delta_M f = (1/lam)(f_xx + f_yy)`` (eq. 8);
* geodesic curvature of ``{psi = 0}``: ``div_M(grad_M psi / |grad_M psi|_M)
  = (1/lam) div(sqrt(lam) grad psi / |grad psi|)`` (eq. 11);
* length of a level set by the co-area formula (eq. 3) and ``dS = lam dx dy``;
* Christoffel symbols of ``g = lam I`` (eq. 5) and the covariant derivative ``nabla_X Y``.

Every operator acts on ONE :class:`~corticonf.grid.ChartGrid`. Boundary handling lives in one
place, :func:`neighbours` (built on :func:`pad`): a periodic chart wraps; otherwise a
neighbour outside ``chart.inside`` or past the array edge is a ghost cell holding the centre
cell's value for scalars (homogeneous Neumann) and minus it for the normal component of a flux
(zero flux; used by :func:`divergence`). On a two-chart sphere the caller makes the overlap
ring consistent before applying an operator. :meth:`~corticonf.grid.ChartAtlas.exchange` refreshes
only ``|z| > 1 + 2h`` (bilinear) and leaves the band next to the seam to each chart's own time
update, which suits PDE solvers. :func:`exchange` here refreshes the whole ring with cubic
splines, which suits one-shot evaluation of a field that is valid only on owned cells: a
bilinear refresh of the cells next to the seam would leave an ``O(1)`` error in second-order
operators there (ghost error ``O(h^2)`` divided by ``h^2``). :func:`on_atlas` uses
:func:`exchange`, then applies an operator per chart. Outputs are zero at cells outside
``chart.inside``.

Arrays are indexed ``[iy, ix]``: axis 1 is ``x`` (``u``, spacing ``hx``), axis 0 is ``y``
(``v``, spacing ``hy``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy import ndimage

from corticonf.grid import ChartAtlas, ChartGrid

__all__ = [
    "pad",
    "neighbours",
    "gradient",
    "manifold_gradient",
    "D_x",
    "D_y",
    "gradient_norm",
    "inner_product",
    "divergence",
    "laplace_beltrami",
    "laplace_beltrami_matrix",
    "tv_flux_divergence",
    "geodesic_curvature",
    "heaviside",
    "dirac",
    "level_set_length",
    "surface_integral",
    "partition_of_unity",
    "integrate",
    "christoffel",
    "covariant_derivative",
    "exchange",
    "on_atlas",
]


# --------------------------------------------------------------------------- validation


def _check_field(f: np.ndarray, chart: ChartGrid, name: str = "f") -> np.ndarray:
    if not isinstance(chart, ChartGrid):
        raise ValueError(f"chart must be a corticonf.grid.ChartGrid, got {type(chart).__name__}")
    f = np.asarray(f)
    if f.ndim != 2:
        raise ValueError(f"{name} must be a 2D (ny, nx) grid field, got shape {f.shape}")
    if f.shape != chart.shape:
        raise ValueError(
            f"{name} has shape {f.shape} but chart {chart.name!r} has shape {chart.shape}"
        )
    if not np.issubdtype(f.dtype, np.number) or np.iscomplexobj(f):
        raise ValueError(f"{name} must be a real numeric array, got dtype {f.dtype}")
    return f.astype(np.float64, copy=False)


def _mask_outside(out: np.ndarray, chart: ChartGrid) -> np.ndarray:
    if not chart.inside.all():
        out[~chart.inside] = 0.0
    return out


# ------------------------------------------------------------------- boundary handling


def pad(f: np.ndarray, chart: ChartGrid, width: int = 1) -> np.ndarray:
    """Pad a grid field with ``width`` ghost cells on every side.

    Periodic charts (torus) wrap; otherwise ghost cells copy the edge cell (zero flux across the
    array edge). The Neumann condition at the edge of ``chart.inside`` is applied on top of this
    by :func:`neighbours`.

    Parameters
    ----------
    f : (ny, nx) ndarray
        Field on ``chart`` (any dtype; bool masks are padded the same way).
    chart : ChartGrid
        The chart (only ``shape`` and ``periodic`` are used).
    width : int, optional
        Number of ghost cells per side.

    Returns
    -------
    (ny + 2 width, nx + 2 width) ndarray
    """
    f = np.asarray(f)
    if f.shape != chart.shape:
        raise ValueError(f"field has shape {f.shape} but chart {chart.name!r} has {chart.shape}")
    if width < 1:
        raise ValueError(f"width must be >= 1, got {width}")
    return np.pad(f, width, mode="wrap" if chart.periodic else "edge")


def neighbours(
    f: np.ndarray, chart: ChartGrid, odd: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The four neighbour values of every cell, with the chart's boundary condition applied.

    This is the single place where the operators of this module handle boundaries. A periodic
    chart wraps. Otherwise a neighbour outside ``chart.inside`` or past the array edge is a
    ghost cell: for a scalar (``odd=False``) it takes the centre cell's value, i.e. zero normal
    derivative (homogeneous Neumann); for the normal component of a flux (``odd=True``) it takes
    minus the centre value, i.e. zero flux through the face. The pair makes central differences
    sum by parts exactly (discrete eq. 9 with ``<X, N> = 0`` on the boundary).

    Parameters
    ----------
    f : (ny, nx) ndarray
        Field on ``chart``.
    chart : ChartGrid
    odd : bool, optional
        Odd (flux) rather than even (scalar) ghost cells.

    Returns
    -------
    east, west, north, south : (ny, nx) ndarray
        Values at ``[iy, ix + 1]``, ``[iy, ix - 1]``, ``[iy + 1, ix]``, ``[iy - 1, ix]``.
    """
    f = _check_field(f, chart)
    p = pad(f, chart)
    east, west = p[1:-1, 2:], p[1:-1, :-2]
    north, south = p[2:, 1:-1], p[:-2, 1:-1]
    all_inside = chart.inside.all()
    if all_inside and (chart.periodic or not odd):
        return east, west, north, south
    if chart.periodic:
        q = pad(chart.inside, chart)
    else:
        q = np.pad(chart.inside, 1, mode="constant", constant_values=False)
    ghost = -f if odd else f
    return (
        np.where(q[1:-1, 2:], east, ghost),
        np.where(q[1:-1, :-2], west, ghost),
        np.where(q[2:, 1:-1], north, ghost),
        np.where(q[:-2, 1:-1], south, ghost),
    )


# ------------------------------------------------------------------------ first order


def gradient(f: np.ndarray, chart: ChartGrid) -> tuple[np.ndarray, np.ndarray]:
    """Coordinate gradient ``(f_x, f_y)`` by central differences.

    This is the Euclidean gradient in the chart's parameter coordinates, the ingredient of
    eq. 1-3. With ``lam == 1`` it is the flat central-difference gradient.

    Parameters
    ----------
    f : (ny, nx) ndarray
        Field on ``chart``.
    chart : ChartGrid

    Returns
    -------
    fx, fy : (ny, nx) ndarray
        ``(f[ix+1] - f[ix-1]) / (2 hx)`` and ``(f[iy+1] - f[iy-1]) / (2 hy)``, with the
        boundary handling of :func:`neighbours`; zero outside ``chart.inside``.
    """
    e, w, n, s = neighbours(f, chart)
    fx = (e - w) / (2.0 * chart.hx)
    fy = (n - s) / (2.0 * chart.hy)
    return _mask_outside(fx, chart), _mask_outside(fy, chart)


def manifold_gradient(f: np.ndarray, chart: ChartGrid) -> tuple[np.ndarray, np.ndarray]:
    """Surface gradient ``grad_M f = (1/lam)(f_x d_x + f_y d_y)`` (paper eq. 2).

    Parameters
    ----------
    f : (ny, nx) ndarray
        Field on ``chart``.
    chart : ChartGrid

    Returns
    -------
    G1, G2 : (ny, nx) ndarray
        Components of ``grad_M f`` in the coordinate basis ``(d_x, d_y)`` (not the unit basis:
        the unit-basis components are :func:`D_x`, :func:`D_y`).
    """
    fx, fy = gradient(f, chart)
    return fx / chart.lam, fy / chart.lam


def D_x(f: np.ndarray, chart: ChartGrid) -> np.ndarray:  # noqa: N802 (the paper's name)
    """Intrinsic partial derivative ``D_x f = f_x / sqrt(lam)`` (paper eq. 1).

    The derivative per unit surface length along the ``x`` coordinate line; ``(D_x f, D_y f)``
    are the components of ``grad_M f`` in the orthonormal frame ``d_x / sqrt(lam)``, ... (eq. 2).

    Parameters
    ----------
    f : (ny, nx) ndarray
    chart : ChartGrid

    Returns
    -------
    (ny, nx) ndarray
    """
    fx, _ = gradient(f, chart)
    return fx / np.sqrt(chart.lam)


def D_y(f: np.ndarray, chart: ChartGrid) -> np.ndarray:  # noqa: N802 (the paper's name)
    """Intrinsic partial derivative ``D_y f = f_y / sqrt(lam)`` (paper eq. 1).

    Parameters
    ----------
    f : (ny, nx) ndarray
    chart : ChartGrid

    Returns
    -------
    (ny, nx) ndarray
    """
    _, fy = gradient(f, chart)
    return fy / np.sqrt(chart.lam)


def gradient_norm(f: np.ndarray, chart: ChartGrid) -> np.ndarray:
    """Metric norm of the surface gradient ``|grad_M f|_M = |grad f| / sqrt(lam)`` (eq. 2).

    Parameters
    ----------
    f : (ny, nx) ndarray
    chart : ChartGrid

    Returns
    -------
    (ny, nx) ndarray
        In units of ``f`` per surface length (per mm on a cortex).
    """
    fx, fy = gradient(f, chart)
    return np.hypot(fx, fy) / np.sqrt(chart.lam)


def inner_product(a: Sequence[np.ndarray], b: Sequence[np.ndarray], chart: ChartGrid) -> np.ndarray:
    """Metric inner product ``<a, b> = lam (a^1 b^1 + a^2 b^2)`` of coordinate-basis vectors.

    Parameters
    ----------
    a, b : pair of (ny, nx) ndarray
        Vector fields as coordinate-basis components ``(X^1, X^2)``.
    chart : ChartGrid

    Returns
    -------
    (ny, nx) ndarray
    """
    a1, a2 = _check_vector(a, chart, "a")
    b1, b2 = _check_vector(b, chart, "b")
    return chart.lam * (a1 * b1 + a2 * b2)


def _check_vector(
    X: Sequence[np.ndarray], chart: ChartGrid, name: str
) -> tuple[np.ndarray, np.ndarray]:
    if len(X) != 2:
        raise ValueError(f"{name} must be a pair (X^1, X^2) of grid fields, got {len(X)} items")
    return _check_field(X[0], chart, f"{name}[0]"), _check_field(X[1], chart, f"{name}[1]")


def divergence(X1: np.ndarray, X2: np.ndarray, chart: ChartGrid) -> np.ndarray:
    """Surface divergence ``div_M(X^1 d_x + X^2 d_y) = (1/lam) sum_i d_i(lam X^i)`` (eq. 7).

    Central differences of the densities ``lam X^i``. At a non-periodic boundary the normal
    component gets odd ghost cells (:func:`neighbours` with ``odd=True``): zero flux through
    the boundary, so that ``sum lam div_M X`` over ``inside`` vanishes and the discrete
    integration by parts against :func:`gradient` (eq. 9) is exact.

    Parameters
    ----------
    X1, X2 : (ny, nx) ndarray
        Coordinate-basis components of the vector field (e.g. :func:`manifold_gradient`).
    chart : ChartGrid

    Returns
    -------
    (ny, nx) ndarray
        Zero outside ``chart.inside``.
    """
    X1 = _check_field(X1, chart, "X1")
    X2 = _check_field(X2, chart, "X2")
    e, w, _, _ = neighbours(chart.lam * X1, chart, odd=True)
    _, _, n, s = neighbours(chart.lam * X2, chart, odd=True)
    out = ((e - w) / (2.0 * chart.hx) + (n - s) / (2.0 * chart.hy)) / chart.lam
    return _mask_outside(out, chart)


# ----------------------------------------------------------------------- second order


def laplace_beltrami(f: np.ndarray, chart: ChartGrid) -> np.ndarray:
    """Laplace-Beltrami operator ``Delta_M f = (1/lam)(f_xx + f_yy)`` (paper eq. 8).

    Five-point stencil; at a Neumann edge the missing neighbour takes the centre value
    (the even ghosts of :func:`neighbours`: zero flux through the face). Equal to
    ``laplace_beltrami_matrix(chart) @ f.ravel()``.

    Parameters
    ----------
    f : (ny, nx) ndarray
    chart : ChartGrid

    Returns
    -------
    (ny, nx) ndarray
        Zero outside ``chart.inside``. Units of ``f`` per surface area.
    """
    f = _check_field(f, chart)
    # Flux form of the same stencil: face differences, zeroed on Neumann faces, then their
    # differences. Equivalent to neighbours()-based ghosts, with fewer temporaries.
    out = np.zeros_like(f)
    for axis, h in ((1, chart.hx), (0, chart.hy)):
        if chart.periodic:
            d = np.roll(f, -1, axis=axis) - f  # face between a cell and its + neighbour
            d *= 1.0 / h**2
            out += d
            out -= np.roll(d, 1, axis=axis)
            continue
        d = np.diff(f, axis=axis)
        if not chart.inside.all():
            lo = chart.inside[:, :-1] if axis == 1 else chart.inside[:-1, :]
            hi = chart.inside[:, 1:] if axis == 1 else chart.inside[1:, :]
            d *= lo & hi
        d *= 1.0 / h**2
        if axis == 1:
            out[:, :-1] += d
            out[:, 1:] -= d
        else:
            out[:-1, :] += d
            out[1:, :] -= d
    out /= chart.lam
    return _mask_outside(out, chart)


def laplace_beltrami_matrix(chart: ChartGrid) -> sp.csr_matrix:
    """Sparse matrix of :func:`laplace_beltrami` on the C-order flattened field (eq. 8).

    For implicit schemes, e.g. ``(I - dt * A) u_new = u_old``. Rows of cells outside
    ``chart.inside`` are zero; a neighbour outside ``inside`` (or past a non-periodic array
    edge) contributes nothing, which is the zero-flux condition of :func:`neighbours`.
    ``lam * A`` is symmetric, so ``A`` is self-adjoint in the ``dS = lam dx dy`` inner product.

    Parameters
    ----------
    chart : ChartGrid

    Returns
    -------
    (ny * nx, ny * nx) scipy.sparse.csr_matrix
    """
    if not isinstance(chart, ChartGrid):
        raise ValueError(f"chart must be a corticonf.grid.ChartGrid, got {type(chart).__name__}")
    ny, nx = chart.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    inside = chart.inside
    inv_lam = 1.0 / chart.lam
    rows, cols, vals = [], [], []
    diag = np.zeros((ny, nx))
    for axis, shift, h in (
        (1, 1, chart.hx),
        (1, -1, chart.hx),
        (0, 1, chart.hy),
        (0, -1, chart.hy),
    ):
        nb_idx = np.roll(idx, -shift, axis=axis)
        nb_inside = np.roll(inside, -shift, axis=axis)
        valid = inside & nb_inside
        if not chart.periodic:
            # np.roll wraps; on a non-periodic chart the wrapped edge row is not a neighbour
            edge = [slice(None), slice(None)]
            edge[axis] = -1 if shift == 1 else 0
            valid[tuple(edge)] = False
        w = inv_lam / h**2
        rows.append(idx[valid])
        cols.append(nb_idx[valid])
        vals.append(w[valid])
        diag[valid] -= w[valid]
    rows.append(idx[inside])
    cols.append(idx[inside])
    vals.append(diag[inside])
    A = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(ny * nx,) * 2
    )
    return A.tocsr()


def tv_flux_divergence(
    f: np.ndarray,
    chart: ChartGrid,
    weight: np.ndarray | None = None,
    eps: float = 1e-8,
) -> np.ndarray:
    """Weighted total-variation flux ``div_M(w grad_M f / |grad_M f|_M)``.

    In chart coordinates this is ``(1/lam) div(sqrt(lam) w grad f / |grad f|)``: the shared
    kernel of the geodesic curvature (eq. 11), Chan-Vese (eq. 18), ROF (eq. 23) and CDD
    (eq. 29; ``w = g(|kappa|)``). Conservative discretisation: fluxes live on the cell faces
    (half points), where ``f_x`` is the one-sided difference across the face, the transverse
    derivative is the mean of the two adjacent central differences, and ``lam`` and ``w`` are
    face averages of the two cells. Fluxes through a Neumann face (a neighbour outside
    ``chart.inside`` or past a non-periodic edge) are zero.

    Parameters
    ----------
    f : (ny, nx) ndarray
        Field on ``chart``.
    chart : ChartGrid
    weight : (ny, nx) ndarray, optional
        Non-negative diffusivity ``w`` (CDD's ``g(|kappa|)``); ``None`` means 1.
    eps : float, optional
        Regularisation of the *intrinsic* norm: ``|grad_M f|_M`` is replaced by
        ``sqrt(|grad_M f|_M^2 + eps^2)``, i.e. ``|grad f|`` by ``sqrt(|grad f|^2 + lam eps^2)``,
        so ``eps`` is in units of ``f`` per surface length and does not depend on the chart.
        This is the first variation of ``int sqrt(|grad_M f|_M^2 + eps^2) dS``.

    Returns
    -------
    (ny, nx) ndarray
        Zero outside ``chart.inside``.
    """
    f = _check_field(f, chart)
    if not eps > 0:
        raise ValueError(f"eps must be > 0 (it keeps flat regions finite), got {eps}")
    if weight is not None:
        weight = _check_field(weight, chart, "weight")
        if np.any(weight < 0):
            raise ValueError("weight must be non-negative")
    hx, hy = chart.hx, chart.hy
    lam = chart.lam
    # Faces between [.., ix] and [.., ix+1] (x faces) and [iy, ..] and [iy+1, ..] (y faces),
    # computed on a one-cell padded grid so that periodic wrap and Neumann come from pad().
    P = pad(f, chart)
    L = pad(lam, chart)
    Wt = pad(weight, chart) if weight is not None else None
    q = pad(chart.inside, chart)
    # Cell-centred central differences feed the transverse derivative on each face; with a mask
    # they come from neighbours() (Neumann ghosts). Faces touching a cell outside `inside` get
    # zero normal flux below, so their (meaningless) transverse values never matter.
    cx = (P[:, 2:] - P[:, :-2]) / (2.0 * hx)  # (ny+2, nx) central x-diff at padded rows
    cy = (P[2:, :] - P[:-2, :]) / (2.0 * hy)  # (ny, nx+2)
    if not chart.inside.all():
        e, w, n, s = neighbours(f, chart)
        cx_in = (e - w) / (2.0 * hx)
        cy_in = (n - s) / (2.0 * hy)
        cx = pad(np.where(chart.inside, cx_in, 0.0), chart)[:, 1:-1]
        cy = pad(np.where(chart.inside, cy_in, 0.0), chart)[1:-1, :]
    # x faces: between padded columns j and j+1 for j = 0..nx (nx+1 faces per row)
    fx_face = (P[1:-1, 1:] - P[1:-1, :-1]) / hx
    fy_face = 0.5 * (cy[:, 1:] + cy[:, :-1])
    lam_x = 0.5 * (L[1:-1, 1:] + L[1:-1, :-1])
    flux_x = np.sqrt(lam_x) * fx_face / np.sqrt(fx_face**2 + fy_face**2 + lam_x * eps**2)
    # y faces: between padded rows i and i+1
    fy_face2 = (P[1:, 1:-1] - P[:-1, 1:-1]) / hy
    fx_face2 = 0.5 * (cx[1:, :] + cx[:-1, :])
    lam_y = 0.5 * (L[1:, 1:-1] + L[:-1, 1:-1])
    flux_y = np.sqrt(lam_y) * fy_face2 / np.sqrt(fy_face2**2 + fx_face2**2 + lam_y * eps**2)
    if Wt is not None:
        flux_x = flux_x * 0.5 * (Wt[1:-1, 1:] + Wt[1:-1, :-1])
        flux_y = flux_y * 0.5 * (Wt[1:, 1:-1] + Wt[:-1, 1:-1])
    # zero flux through faces that touch a cell outside `inside` or the (non-periodic) edge
    open_x = q[1:-1, 1:] & q[1:-1, :-1]
    open_y = q[1:, 1:-1] & q[:-1, 1:-1]
    if not chart.periodic:
        open_x[:, 0] = open_x[:, -1] = False
        open_y[0, :] = open_y[-1, :] = False
    flux_x = np.where(open_x, flux_x, 0.0)
    flux_y = np.where(open_y, flux_y, 0.0)
    out = ((flux_x[:, 1:] - flux_x[:, :-1]) / hx + (flux_y[1:, :] - flux_y[:-1, :]) / hy) / lam
    return _mask_outside(out, chart)


def geodesic_curvature(psi: np.ndarray, chart: ChartGrid, eps: float = 1e-8) -> np.ndarray:
    """Geodesic curvature of the level sets of ``psi``: ``div_M(grad_M psi / |grad_M psi|_M)``.

    Paper eq. 11; in chart coordinates ``(1/lam) div(sqrt(lam) grad psi / |grad psi|)``,
    evaluated by :func:`tv_flux_divergence` (``weight = 1``). Positive where the level set
    bends away from increasing ``psi`` (for ``psi`` = signed distance, positive outside a
    disk, ``kappa = 1/r`` in the plane).

    Parameters
    ----------
    psi : (ny, nx) ndarray
        Level-set function on ``chart``.
    chart : ChartGrid
    eps : float, optional
        Regularisation of ``|grad_M psi|_M`` (see :func:`tv_flux_divergence`).

    Returns
    -------
    (ny, nx) ndarray
        In 1 / surface length; zero outside ``chart.inside``.
    """
    return tv_flux_divergence(psi, chart, weight=None, eps=eps)


# ------------------------------------------------------------------------- integrals


def heaviside(psi: np.ndarray, eps: float) -> np.ndarray:
    """Smoothed Heaviside ``H_eps(psi)`` matching :func:`dirac` (``H_eps' = delta_eps``).

    ``0`` for ``psi <= -eps``, ``1`` for ``psi >= eps``,
    ``(1 + psi/eps + sin(pi psi / eps) / pi) / 2`` between.

    Parameters
    ----------
    psi : ndarray
    eps : float
        Half-width of the transition, in units of ``psi``.

    Returns
    -------
    ndarray
    """
    if not eps > 0:
        raise ValueError(f"eps must be > 0, got {eps}")
    x = np.clip(np.asarray(psi, dtype=np.float64) / eps, -1.0, 1.0)
    return np.clip(0.5 * (1.0 + x + np.sin(np.pi * x) / np.pi), 0.0, 1.0)


def dirac(psi: np.ndarray, eps: float) -> np.ndarray:
    """Compactly supported smoothed Dirac delta ``delta_eps(psi)``.

    ``(1 + cos(pi psi / eps)) / (2 eps)`` for ``|psi| < eps``, else 0. Its unit mass, zero first
    moment and compact support make the co-area length (eq. 3) exact to ``O(eps^2)`` without
    the long tails of the Cauchy-type delta.

    Parameters
    ----------
    psi : ndarray
    eps : float
        Half-width of the support, in units of ``psi``.

    Returns
    -------
    ndarray
    """
    if not eps > 0:
        raise ValueError(f"eps must be > 0, got {eps}")
    x = np.asarray(psi, dtype=np.float64) / eps
    return np.where(np.abs(x) < 1.0, (1.0 + np.cos(np.pi * x)) / (2.0 * eps), 0.0)


def level_set_length(
    psi: np.ndarray, chart: ChartGrid, eps: float, weight: np.ndarray | None = None
) -> float:
    """Length of ``{psi = 0}`` on this chart's owned cells by the co-area formula (eq. 3).

    ``L = int_M delta(psi) |grad_M psi|_M dS = int sqrt(lam) delta_eps(psi) |grad psi| dx dy``
    with the smoothed delta :func:`dirac` and central-difference ``grad psi``. Sum over the
    charts of an atlas for the total length.

    Parameters
    ----------
    psi : (ny, nx) ndarray
        Level-set function (need not be a distance function).
    chart : ChartGrid
    eps : float
        Half-width of the smoothed delta in units of ``psi``; choose it so that it spans
        about 2-3 cells, i.e. ``eps ~ 2.5 h |grad psi|``.
    weight : (ny, nx) ndarray, optional
        Quadrature weights (see :func:`surface_integral`); default: owned cells.

    Returns
    -------
    float
        Length in surface units (mm on a cortex).
    """
    psi = _check_field(psi, chart, "psi")
    fx, fy = gradient(psi, chart)
    # int delta |grad_M psi|_M dS with |grad_M psi|_M dS = sqrt(lam) |grad psi| dx dy
    return surface_integral(dirac(psi, eps) * np.hypot(fx, fy) / np.sqrt(chart.lam), chart, weight)


def surface_integral(f: np.ndarray, chart: ChartGrid, weight: np.ndarray | None = None) -> float:
    """Surface integral ``int f dS = sum f lam hx hy`` over this chart (``dS = lam dx dy``).

    Without ``weight`` the sum runs over the chart's owned cells, as
    :meth:`ChartAtlas.integrate` does per chart. With ``weight`` (a partition of unity from
    :func:`partition_of_unity`) it is ``sum w f lam hx hy`` over ``inside``: smooth weights
    avoid the ``O(h)`` staircase error of the sharp ``|z| <= 1`` cut.

    Parameters
    ----------
    f : (ny, nx) ndarray
    chart : ChartGrid
    weight : (ny, nx) ndarray, optional
        Quadrature weights in [0, 1].

    Returns
    -------
    float
    """
    f = _check_field(f, chart)
    if weight is None:
        sel = chart.owned
        return float(np.sum(f[sel] * chart.lam[sel]) * chart.hx * chart.hy)
    weight = _check_field(weight, chart, "weight")
    sel = chart.inside
    return float(np.sum((weight * f * chart.lam)[sel]) * chart.hx * chart.hy)


def partition_of_unity(atlas: ChartAtlas, blend: float = 1.15) -> list[np.ndarray]:
    """Smooth quadrature weights, one field per chart, that sum to 1 at every surface point.

    Sphere atlas: the north weight is ``cos^2(pi s / 2)`` with
    ``s = (log|z| + log b) / (2 log b)`` clipped to [0, 1] (``b = blend``), so it is 1 for
    ``|z| <= 1/b``, 0 for ``|z| >= b``, and the south weight at the same point (``|w| = 1/|z|``)
    is its complement. ``blend`` must stay below the atlas overlap so that the cells next to the
    edge of ``inside`` (where Neumann ghosts spoil derivatives) carry no weight. Other atlas
    kinds: the ``owned`` masks as floats.

    Integrals with these weights (:func:`integrate`) are spectrally accurate for smooth
    integrands; the discrete integration by parts (eq. 9) and Green formula (eq. 10) then
    converge at second order instead of being limited by the ``O(h)`` cut at ``|z| = 1``.

    Parameters
    ----------
    atlas : ChartAtlas
    blend : float, optional
        Outer radius of the blend ring, ``1 < blend < overlap``.

    Returns
    -------
    list of (ny, nx) ndarray
    """
    if atlas.kind != "sphere":
        return [c.owned.astype(np.float64) for c in atlas.charts]
    if not blend > 1.0:
        raise ValueError(f"blend must be > 1, got {blend}")
    out = []
    a = np.log(blend)
    for c in atlas.charts:
        U, V = c.centres()
        r = np.hypot(U, V)
        if np.any(r[~c.inside] < blend) or not np.all(c.inside[r <= blend]):
            raise ValueError(f"blend {blend} reaches past chart {c.name!r}'s inside region")
        t = np.log(np.maximum(r, np.finfo(float).tiny))
        s = np.clip((t + a) / (2.0 * a), 0.0, 1.0)
        out.append(np.where(c.inside, np.cos(0.5 * np.pi * s) ** 2, 0.0))
    return out


def integrate(atlas: ChartAtlas, fields: Sequence[np.ndarray], blend: float = 1.15) -> float:
    """Surface integral ``int_M f dS`` over a whole atlas with :func:`partition_of_unity`.

    Parameters
    ----------
    atlas : ChartAtlas
    fields : list of (ny, nx) ndarray
        One field per chart (values in each chart's overlap must agree, e.g. after
        :func:`exchange`).
    blend : float, optional
        See :func:`partition_of_unity`.

    Returns
    -------
    float
    """
    if len(fields) != len(atlas.charts):
        raise ValueError(f"atlas has {len(atlas.charts)} charts but got {len(fields)} fields")
    weights = partition_of_unity(atlas, blend)
    return sum(
        surface_integral(f, c, w) for f, c, w in zip(fields, atlas.charts, weights, strict=True)
    )


# ------------------------------------------------------------------- vector calculus


def christoffel(chart: ChartGrid) -> np.ndarray:
    """Christoffel symbols of the conformal metric ``g = lam I`` (paper eq. 5).

    ``Gamma^m_ij = (1/2 lam)(delta_jm d_i lam + delta_im d_j lam - delta_ij d_m lam)``, i.e.
    ``Gamma^x_xx = lam_x/2lam``, ``Gamma^y_xx = -lam_y/2lam``, ``Gamma^x_xy = lam_y/2lam``,
    ``Gamma^y_xy = lam_x/2lam``, ``Gamma^x_yy = -lam_x/2lam``, ``Gamma^y_yy = lam_y/2lam``
    (derived from eq. 5; the printed eq. 6 of the paper's text copy is garbled).
    Derivatives of ``lam`` by :func:`gradient` (``lam`` outside ``inside`` is a nearest-inside
    copy, so this stays finite).

    Parameters
    ----------
    chart : ChartGrid

    Returns
    -------
    (2, 2, 2, ny, nx) ndarray
        ``G[m, i, j]`` = ``Gamma^m_ij``, index 0 = ``x``, 1 = ``y``; symmetric in ``i, j``.
    """
    if not isinstance(chart, ChartGrid):
        raise ValueError(f"chart must be a corticonf.grid.ChartGrid, got {type(chart).__name__}")
    lx, ly = gradient(chart.lam, chart)
    a = lx / (2.0 * chart.lam)
    b = ly / (2.0 * chart.lam)
    G = np.empty((2, 2, 2) + chart.shape)
    G[0, 0, 0], G[0, 0, 1], G[0, 1, 0], G[0, 1, 1] = a, b, b, -a
    G[1, 0, 0], G[1, 0, 1], G[1, 1, 0], G[1, 1, 1] = -b, a, a, b
    return G


def covariant_derivative(
    X: Sequence[np.ndarray], Y: Sequence[np.ndarray], chart: ChartGrid
) -> tuple[np.ndarray, np.ndarray]:
    """Covariant derivative ``nabla_X Y`` of the Levi-Civita connection of ``lam I`` (eq. 4-5).

    ``(nabla_X Y)^m = X^i d_i Y^m + Gamma^m_ij X^i Y^j`` (properties P1-P3 with eq. 5), with
    central-difference ``d_i Y^m`` and :func:`christoffel`.

    Parameters
    ----------
    X, Y : pair of (ny, nx) ndarray
        Vector fields as coordinate-basis components ``(X^1, X^2)``.
    chart : ChartGrid

    Returns
    -------
    Z1, Z2 : (ny, nx) ndarray
        Coordinate-basis components of ``nabla_X Y``; zero outside ``chart.inside``.
    """
    X1, X2 = _check_vector(X, chart, "X")
    Y1, Y2 = _check_vector(Y, chart, "Y")
    G = christoffel(chart)
    Xs, Ys = (X1, X2), (Y1, Y2)
    out = []
    for m, Ym in enumerate(Ys):
        dx, dy = gradient(Ym, chart)
        Z = X1 * dx + X2 * dy
        for i in range(2):
            for j in range(2):
                Z = Z + G[m, i, j] * Xs[i] * Ys[j]
        out.append(_mask_outside(Z, chart))
    return out[0], out[1]


# ---------------------------------------------------------------------------- atlases


def exchange(atlas: ChartAtlas, fields: Sequence[np.ndarray], order: int = 3) -> list[np.ndarray]:
    """Refresh the overlap ring of a two-chart sphere atlas by spline interpolation.

    The whole north ring ``1 < |z| <= overlap`` is read from the south chart at ``w = 1/z`` and
    vice versa (unlike :meth:`ChartAtlas.exchange`, which keeps a band ``1 < |z| <= 1 + 2h``
    for each chart's own update), by cubic-spline interpolation. Why cubic: a second-order
    operator divides the ghost values next to the seam ``|z| = 1`` by ``h^2``; bilinear
    interpolation errs by ``O(h^2)`` and so leaves an ``O(1)`` error in ``Delta_M`` there
    (measured: 12-23 % for ``Y_2..Y_4`` at every resolution). Cubic splines err by ``O(h^4)``
    and keep the scheme second order. Other atlas kinds are returned unchanged (copied).

    Parameters
    ----------
    atlas : ChartAtlas
    fields : list of (ny, nx) ndarray
        One field per chart.
    order : int, optional
        Spline order for :func:`scipy.ndimage.map_coordinates` (1 reproduces
        :meth:`ChartAtlas.exchange`).

    Returns
    -------
    list of (ny, nx) ndarray
        New arrays; the inputs are not modified.
    """
    if len(fields) != len(atlas.charts):
        raise ValueError(f"atlas has {len(atlas.charts)} charts but got {len(fields)} fields")
    fields = [
        _check_field(f, c, f"fields[{k}]")
        for k, (f, c) in enumerate(zip(fields, atlas.charts, strict=True))
    ]
    out = [f.copy() for f in fields]
    if atlas.kind != "sphere":
        return out
    for me, other in ((0, 1), (1, 0)):
        c, o = atlas.charts[me], atlas.charts[other]
        ring = c.inside & ~c.owned
        U, V = c.centres()
        w = 1.0 / (U[ring] + 1j * V[ring])
        # cells of the other chart outside its `inside` hold arbitrary values; zero them so the
        # global spline prefilter is not polluted by junk (their influence decays ~0.27^k)
        src = np.where(o.inside, fields[other], 0.0)
        out[me][ring] = ndimage.map_coordinates(
            src,
            o.fractional_index(w.real, w.imag),
            order=order,
            mode="nearest",
            prefilter=order > 1,
        )
    return out


def on_atlas(
    op: Callable[..., np.ndarray],
    atlas: ChartAtlas,
    fields: Sequence[np.ndarray],
    **kwargs,
) -> list[np.ndarray]:
    """Exchange the overlap of a multi-chart atlas (:func:`exchange`), then apply ``op`` per chart.

    Parameters
    ----------
    op : callable
        ``op(f, chart, **kwargs) -> (ny, nx) ndarray``, e.g. :func:`laplace_beltrami`.
    atlas : ChartAtlas
    fields : list of (ny, nx) ndarray
        One field per chart of ``atlas``.
    **kwargs
        Passed to ``op``.

    Returns
    -------
    list of (ny, nx) ndarray
    """
    if len(fields) != len(atlas.charts):
        raise ValueError(f"atlas has {len(atlas.charts)} charts but got {len(fields)} fields")
    fields = exchange(atlas, fields)
    return [op(f, c, **kwargs) for f, c in zip(fields, atlas.charts, strict=True)]
