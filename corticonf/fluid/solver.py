"""Incompressible Navier-Stokes on the conformal charts of an atlas (paper section 4, eq. 12-14):
:class:`SurfaceFluid`, the state of a flow and its public interface.

Two schemes, selected by ``scheme`` (:data:`SCHEMES`), each a class of its own that advances
the state one step:

``"vorticity"`` (default; :class:`~corticonf.fluid.vorticity.VorticityScheme`)
    The vorticity-stream function form, exact for incompressible flow on a surface in conformal
    coordinates: Hodge viscosity, the harmonic flow of a torus, and by default the energy
    limiter of its advection (:class:`~corticonf.fluid.energy_limiter.EnergyLimiter`).
``"paper"`` (:class:`~corticonf.fluid.paper.PaperScheme`)
    The paper's five stable-fluid steps as printed (covariant components).

The harmonic part of the velocity on genus ``g >= 1`` (the flow through the cycles) is
:class:`~corticonf.fluid.harmonic_flow.HarmonicFlow`; departure points and advected reads are
:class:`~corticonf.fluid.transport.Transport`; the linear systems, assembled and factorised
once, :class:`~corticonf.fluid.linear.AtlasLinearSystem`.

Boundaries: sphere (two charts, coupled), periodic chart (torus, periodic square; a sheared
torus lattice wraps with its shift, :attr:`corticonf.grid.ChartGrid.shift`, in the differences,
the Laplacian and the sampler), or a single non-periodic chart with a free-slip wall (zero
stream function and vorticity at the wall ghosts). On a torus the harmonic part ``a du + b dv``
is the same on a sheared lattice: ``du`` and ``dv`` are translation-invariant, so they span
the harmonic 1-forms for any lattice, and ``<g> = int g du dv`` runs over the chart, one
fundamental domain of area ``P1 P2``.

Genus ``g >= 2`` (``"cylinders"`` atlases, :mod:`corticonf.grid.cylinders`; default scheme only,
``basis=`` the mesh's :func:`~corticonf.conformal.genus.holomorphic_basis`): the charts
differ by translations across the cuts, so scalars and vector components carry over
unchanged. The linear systems tie the ghost rows across the cuts
(:class:`~corticonf.fluid.linear.AtlasLinearSystem`), backtraces and reads cross the cuts
(:class:`corticonf.grid.cylinder_sampling.CylinderSampler`: cubic Lagrange, two tied ghost
rows), curls exchange covariant components (:meth:`SurfaceFluid.curls`), and the harmonic
part has ``2g`` coefficients: ``du``, ``dv`` and ``2g - 2`` fields from the mesh's harmonic
forms, evolved by the same projected Lamb form with their Gram matrix
(:mod:`corticonf.fluid.harmonic`, :mod:`corticonf.fluid.harmonic_flow`). Cone points (the
zeros of the form, on the cuts): ``lam`` is the mesh triangle's area ratio, finite in every
cell; the few cells next to a zero see an ``O(1)`` local error of the ghost rows (the tie reads
the neighbour at the vertical crossing), bounded by the energy limiter like any other.
With ``cone_charts=True`` the atlas may carry a chart in ``w``, ``z - z0 = w^(k+1)``, at each
zero (:mod:`corticonf.grid.cone_charts`): the unknowns are then the owned cells of every chart,
the reads and backtraces next to a zero are taken on its chart
(:class:`corticonf.grid.cone_sampling.ConeAtlasSampler`), and the harmonic fields are carried
there as 1-forms (:mod:`corticonf.fluid.cone_fields`). It is off by default and not used by
``corticonf fluid``: next to a zero its error does not converge yet, and forces and
``set_velocity`` there are not validated (reports/fluid.md, "With the cone charts").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from corticonf.fluid.diagnostics import energy_weights
from corticonf.fluid.energy_limiter import EnergyLimiterStats, energy_blend
from corticonf.fluid.fields import central_derivatives, curl, stream_velocity
from corticonf.fluid.harmonic_flow import HarmonicFlow
from corticonf.fluid.linear import AtlasLinearSystem
from corticonf.fluid.paper import PaperScheme
from corticonf.fluid.transport import Transport
from corticonf.fluid.vorticity import VorticityScheme
from corticonf.grid import ChartAtlas, atlas_sampler
from corticonf.grid.cone_sampling import ConeAtlasSampler

__all__ = ["SCHEMES", "SurfaceFluid", "energy_blend"]

#: the selectable schemes (module docstring)
SCHEMES = ("vorticity", "paper")

Vector = tuple[np.ndarray, np.ndarray]
Force = Sequence[Vector] | Callable[[float], Sequence[Vector]] | None


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    ok = value >= 0 if allow_zero else value > 0
    if not (np.isfinite(value) and ok):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a {kind} finite number, got {value}")
    return value


def _cone_tied_cells(atlas) -> list[np.ndarray]:
    """Per chart, the cells of a cone chart and the ghost cells whose tie reads one (bool)."""
    g = atlas.gluing
    ncyl = len(atlas.charts) - len(g.cones)
    first_cone = int(g.offsets[ncyl])
    out = []
    for i, c in enumerate(atlas.charts):
        m = np.zeros(c.lam.size, dtype=bool)
        if i >= ncyl:
            m[:] = True
        else:
            T = g.ties[i].tocsr()
            reads = np.zeros(T.shape[0], dtype=bool)
            rows = np.repeat(np.arange(T.shape[0]), np.diff(T.indptr))
            reads[rows[T.indices >= first_cone]] = True
            m[np.asarray(g.ghost[i])[reads]] = True
        out.append(m.reshape(c.shape))
    return out


class SurfaceFluid:
    """Incompressible flow on a surface given by a :class:`~corticonf.grid.ChartAtlas`.

    Parameters
    ----------
    atlas : ChartAtlas
        Sphere (two charts), torus (one periodic chart, rectangular or sheared lattice) or
        periodic square, or one non-periodic chart (rectangle, disk) with a free-slip wall.
        Or a genus >= 2 ``"cylinders"`` atlas (with ``basis``; default scheme only).
    nu : float
        Kinematic viscosity (surface length^2 per time), ``>= 0``.
    dt : float
        Time step (``> 0``); stable at any CFL number (semi-Lagrangian + implicit viscosity).
    scheme : {"vorticity", "paper"}, optional
        Module docstring; default the exact vorticity-stream function form.
    dye_diffusivity : float, optional
        Diffusivity of the passive dye (default 0: advected only).
    limiter : bool, optional
        Default scheme (default True): clamp each advected vorticity value to the range of
        the vorticity at the four nodes of its departure cell
        (:meth:`corticonf.grid.SamplePoints.scalar` with ``bounds``; the bound of the
        monotone cubic of Fedkiw, Stam & Jensen 2001, "Visual simulation of smoke",
        appendix B). At ``nu = 0`` without a force no step then makes a new extremum of the
        vorticity, so ``max |omega|`` never grows and the energy of the stream-function part
        stays below ``(1/2) |M| max omega_0^2 / mu_1`` (Poincare, ``mu_1`` the first non-zero
        eigenvalue of ``-Delta_M``) at any CFL number. Alone it does not make the energy of
        an unsteady flow monotone (reports/fluid.md, "Stability"); ``energy_limiter`` does.
        False: the plain cubic B-spline read.
    energy_limiter : bool, optional
        Default scheme (default True; the paper's scheme has none): blend the high-order
        advection of every step towards a low-order one so that the step's kinetic energy is
        not above the energy before it (:mod:`corticonf.fluid.energy_limiter`; what it did:
        :attr:`energy_stats`). False: the high-order read always (its energy drifts by
        ``O(h^2)`` of either sign on unsteady flows, reports/fluid.md "Stability").
    basis : HolomorphicBasis, optional
        Genus >= 2 only (required there): the mesh's harmonic forms
        (:func:`~corticonf.conformal.genus.holomorphic_basis` of the mesh the
        ``"cylinders"`` atlas was cut from), for the ``2g`` harmonic velocity fields.
    cone_charts : bool, optional
        Genus >= 2 with cone charts at the zeros (:func:`corticonf.grid.cone_charts.
        add_cone_charts`; default False: such an atlas is refused, pass its
        ``without_cone_charts``): run on them. The linear systems tie the cone charts
        (:attr:`CylinderGluing.ties`), backtraces and reads next to a zero are taken on its
        chart in ``w`` (:class:`corticonf.grid.cone_sampling.ConeAtlasSampler`), velocities
        and curls cross through ``gluing.vector_ties``, the harmonic fields are carried to
        the cone charts as 1-forms (:mod:`corticonf.fluid.cone_fields`), energies and
        integrals use the partition of unity. What it does and does not converge to next to
        a zero: reports/fluid.md "The fluid next to a zero".

    Notes
    -----
    The linear systems are assembled and factorised on first use and reused every step
    (:class:`~corticonf.fluid.linear.AtlasLinearSystem`). Fields are lists with one (ny, nx)
    array per chart; velocities are pairs of contravariant (coordinate-basis) components.
    """

    def __init__(
        self,
        atlas: ChartAtlas,
        nu: float,
        dt: float,
        scheme: str = "vorticity",
        dye_diffusivity: float = 0.0,
        limiter: bool = True,
        energy_limiter: bool = True,
        basis=None,
        cone_charts: bool = False,
    ) -> None:
        if not isinstance(atlas, ChartAtlas):
            raise ValueError(
                f"atlas must be a corticonf.grid.ChartAtlas, got {type(atlas).__name__}"
            )
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        if atlas.topology.glued and scheme == "paper":
            raise ValueError(
                "the paper's scheme (covariant components, one coupled vector system) runs on "
                "sphere, torus and single-chart atlases; on a genus >= 2 'cylinders' atlas use "
                "scheme='vorticity'"
            )
        if atlas.topology.glued and basis is None:
            raise ValueError(
                "a genus >= 2 'cylinders' atlas needs basis= (the mesh's holomorphic_basis): "
                "the velocity's 2g harmonic fields come from its harmonic forms "
                "(corticonf.fluid.harmonic)"
            )
        self.nu = _positive("nu", nu, allow_zero=True)
        self.dt = _positive("dt", dt)
        self.dye_diffusivity = _positive("dye_diffusivity", dye_diffusivity, allow_zero=True)
        self.atlas = atlas
        self.scheme = scheme
        if not isinstance(limiter, (bool, np.bool_)):
            raise ValueError(f"limiter must be True or False, got {limiter!r}")
        self.limiter = bool(limiter)
        if not isinstance(energy_limiter, (bool, np.bool_)):
            raise ValueError(f"energy_limiter must be True or False, got {energy_limiter!r}")
        self.energy_limiter = bool(energy_limiter) and scheme == "vorticity"
        # the samplers first: they refuse the atlases whose seams the fluid cannot cross
        #: whether the atlas has cone charts at the zeros (corticonf.grid.cone_charts)
        self.has_cone_charts = bool(atlas.topology.glued and getattr(atlas.gluing, "cones", None))
        if self.has_cone_charts and not cone_charts:
            raise ValueError(
                "this atlas has cone charts at the zeros: the fluid runs on it with "
                "cone_charts=True (reads next to a zero on them; reports/fluid.md 'With the "
                "cone charts'), or on the cylinder charts alone: pass "
                "corticonf.grid.cone_charts.without_cone_charts(atlas)"
            )
        if self.has_cone_charts:
            # cone charts: reads next to a zero on its chart in w (corticonf.grid.cone_sampling)
            self.sampler = ConeAtlasSampler(atlas, order=3)
            self.linear_sampler = ConeAtlasSampler(atlas, order=1)
        else:
            self.sampler = atlas_sampler(atlas, order=3)
            self.linear_sampler = atlas_sampler(atlas, order=1)
        self.system = AtlasLinearSystem(atlas)
        #: per chart, the cells whose values come from a cone chart's tie or lie on one
        #: (:meth:`curls`); None without cone charts
        self._cone_tied = _cone_tied_cells(atlas) if self.has_cone_charts else None
        #: the weights of the energy form (diagnostics.energy_weights), kept
        self.energy_weights = energy_weights(atlas)
        #: whether the velocity has a harmonic part (torus, periodic square, genus >= 2)
        self.has_harmonic_part = (
            len(atlas.charts) == 1 and atlas.charts[0].periodic
        ) or atlas.topology.glued
        #: the harmonic part's fields and steps (None without one)
        self.harmonic_flow = None
        if self.has_cone_charts:
            self.harmonic_flow = HarmonicFlow.with_cone_charts(atlas, basis)
        elif self.has_harmonic_part:
            self.harmonic_flow = HarmonicFlow(atlas, basis)
        #: the harmonic 1-forms (corticonf.fluid.harmonic.harmonic_fields; torus: du, dv),
        #: their Gram matrix; the state's harmonic part is sum_k harmonic[k] h_k
        flow = self.harmonic_flow
        self.harmonic_fields = flow.fields if flow is not None else []
        self.harmonic_gram = flow.gram if flow is not None else np.zeros((0, 0))
        self.t = 0.0
        self.n_steps = 0
        self.harmonic = np.zeros(len(self.harmonic_fields) if self.has_harmonic_part else 2)
        zeros = [np.zeros(c.shape) for c in atlas.charts]
        self.omega = [z.copy() for z in zeros]
        self.psi = [z.copy() for z in zeros]
        self.velocity: list[Vector] = [(z.copy(), z.copy()) for z in zeros]
        #: the velocity before the last step (None after a start: no u^{n-1})
        self.previous_velocity: list[Vector] | None = None
        self.w: list[Vector] = [(z.copy(), z.copy()) for z in zeros]  # paper: covariant state
        self.dye: list[np.ndarray] | None = None
        #: optional tangent field added to the flow for the dye only (a settling velocity)
        self.dye_drift: list[Vector] | None = None
        self.particles = None
        #: departure points and advected reads on the evolved cells
        self.transport = Transport(atlas, self.sampler, self.linear_sampler, self.system)
        #: the scheme that advances the state one step
        self.stepper = VorticityScheme(self) if scheme == "vorticity" else PaperScheme(self)

    # ------------------------------------------------------------------ set-up

    def _fields(self, fields, name: str) -> list[np.ndarray]:
        if isinstance(fields, np.ndarray) and fields.ndim == 2 and len(self.atlas.charts) == 1:
            fields = [fields]
        if len(fields) != len(self.atlas.charts):
            raise ValueError(f"{name} needs one field per chart ({len(self.atlas.charts)})")
        out = []
        for f, c in zip(fields, self.atlas.charts, strict=True):
            f = np.asarray(f, dtype=np.float64)
            if f.shape != c.shape:
                raise ValueError(f"{name} for chart {c.name!r} has shape {f.shape}, not {c.shape}")
            if not np.isfinite(f[c.inside]).all():
                raise ValueError(f"{name} has NaN or infinite values inside chart {c.name!r}")
            out.append(f)
        return out

    def _vectors(self, fields, name: str) -> list[Vector]:
        if len(self.atlas.charts) == 1 and len(fields) == 2 and np.ndim(fields[0]) == 2:
            fields = [fields]
        if len(fields) != len(self.atlas.charts):
            raise ValueError(f"{name} needs one (X^1, X^2) pair per chart")
        out = []
        for k, X in enumerate(fields):
            if len(X) != 2:
                raise ValueError(f"{name}[{k}] must be a pair (X^1, X^2)")
            c = self.atlas.charts[k]
            pair = []
            for comp in X:
                a = np.asarray(comp, dtype=np.float64)
                if a.shape != c.shape:
                    raise ValueError(f"{name}[{k}] components must have shape {c.shape}")
                if not np.isfinite(a[c.inside]).all():
                    raise ValueError(f"{name}[{k}] has NaN or infinite values inside")
                pair.append(a)
            out.append((pair[0], pair[1]))
        return out

    def set_vorticity(self, omega, harmonic=None) -> None:
        """Start from a vorticity field (one per chart) and, on a torus, the harmonic part
        ``(a, b)`` of the velocity 1-form ``a du + b dv`` (chart velocity ``(a, b)/lam``); on
        genus ``g >= 2`` the ``2g`` coefficients of :attr:`harmonic_fields` (the first two
        are ``du``, ``dv``)."""
        omega = self._fields(omega, "omega")
        size = len(self.harmonic_fields) if self.has_harmonic_part else 2
        harmonic = np.zeros(size) if harmonic is None else np.asarray(harmonic, dtype=float)
        if not self.has_harmonic_part and np.any(harmonic != 0):
            raise ValueError("a harmonic velocity exists on a torus (or genus >= 2) only")
        if harmonic.shape != (size,) or not np.isfinite(harmonic).all():
            raise ValueError(f"harmonic must be {size} finite numbers, got {harmonic.tolist()}")
        self.harmonic = harmonic.copy()
        x = self.system.gather(omega)
        self.set_from_unknowns(x)
        if self.scheme == "paper":
            self.w = [
                (c.lam * u1, c.lam * u2)
                for (u1, u2), c in zip(self.velocity, self.atlas.charts, strict=True)
            ]
        self.previous_velocity = None

    def set_velocity(self, velocity) -> None:
        """Start from a tangent velocity (contravariant components per chart). The default
        scheme keeps its vorticity (and, on a torus, its harmonic part); the paper's scheme keeps
        the field as given (projected on its first step)."""
        velocity = self._vectors(velocity, "velocity")
        velocity = self.atlas.exchange_vectors(velocity)
        if self.scheme == "paper":
            self.w = [
                (c.lam * a, c.lam * b)
                for (a, b), c in zip(velocity, self.atlas.charts, strict=True)
            ]
            self.velocity = [(a.copy(), b.copy()) for a, b in velocity]
            self.omega = [
                curl(a, b, c) for (a, b), c in zip(velocity, self.atlas.charts, strict=True)
            ]
            return
        omega = self.curls(velocity)
        h = None
        if self.has_harmonic_part:
            h = self.harmonic_flow.coefficients(velocity)
        self.set_vorticity(omega, h)

    def set_dye(self, dye, drift=None) -> None:
        """Passive dye (one scalar field per chart), advected with the flow.

        ``drift`` (a tangent field, contravariant components per chart), optional: a velocity
        of the dye relative to the fluid, e.g. the settling of snow down the surface; the dye
        then moves with ``u + drift`` (not divergence-free: it gathers where the drift
        converges, as falling snow does in valleys)."""
        self.dye = self.atlas.exchange(self._fields(dye, "dye"))
        self.dye_drift = (
            None if drift is None else self.atlas.exchange_vectors(self._vectors(drift, "drift"))
        )

    def add_particles(self, chart, u, v):
        """Seed passive particles at ``(chart, u, v)`` (:class:`~corticonf.fluid.Particles`);
        they move with every :meth:`step`. Returns the particle set."""
        from corticonf.fluid.particles import Particles

        self.particles = Particles(self.linear_sampler, chart, u, v)
        return self.particles

    # ------------------------------------------------------------------ the state

    def set_from_unknowns(
        self,
        x: np.ndarray,
        harmonic_update: Callable | None = None,
        psi: np.ndarray | None = None,
    ) -> None:
        """State from the vorticity unknowns ``x``: ``omega``, ``psi`` (one Poisson solve,
        unless its solution ``psi`` (unknowns) is given), the velocity.
        ``harmonic_update(omega, psi)``, optional (a step with a harmonic part): called between
        the Poisson solve and the velocity, it returns the new harmonic part."""
        sys_ = self.system
        self.omega = sys_.scatter(x)
        if psi is None:
            psi = sys_.poisson(sys_.lam * x)
        self.psi = sys_.scatter(psi)
        if harmonic_update is not None:
            self.harmonic = harmonic_update(self.omega, self.psi)
        self.velocity = self.velocity_of(self.psi, self.harmonic)

    def velocity_of(self, psi: list[np.ndarray], harmonic) -> list[Vector]:
        """Chart velocities of a stream function (one field per chart) and a harmonic part
        (coefficients of :attr:`harmonic_fields`), exchanged through the seam: the velocity
        of :meth:`set_from_unknowns`."""
        charts = self.atlas.charts
        if len(self.harmonic_fields) == 2 and len(charts) == 1:
            # du, dv: constants (torus)
            vel = [stream_velocity(psi[0], charts[0], (harmonic[0], harmonic[1]))]
        else:
            vel = [stream_velocity(p, c) for p, c in zip(psi, charts, strict=True)]
            for k, hk in enumerate(self.harmonic_fields):
                if harmonic[k] != 0:
                    vel = [
                        (a + harmonic[k] * h1 / c.lam, b + harmonic[k] * h2 / c.lam)
                        for (a, b), (h1, h2), c in zip(vel, hk, charts, strict=True)
                    ]
        return self.atlas.exchange_vectors(vel)

    def curls(self, fields: list[Vector]) -> list[np.ndarray]:
        """Scalar curl of a tangent field per chart (:func:`~corticonf.fluid.fields.curl`).
        On a genus >= 2 atlas the covariant components ``lam X`` are what crosses a cut
        unchanged (the charts differ by translations), so they are exchanged into the ghost
        rows before the differences: a chart's ``lam`` in its ghost rows is a copy of the
        row next to it (:mod:`corticonf.grid.cylinders`), not the surface's ``lam`` there."""
        charts = self.atlas.charts
        if not self.atlas.topology.glued:
            return [curl(a, b, c) for (a, b), c in zip(fields, charts, strict=True)]
        cov = self.atlas.exchange_vectors(
            [(c.lam * a, c.lam * b) for (a, b), c in zip(fields, charts, strict=True)]
        )
        if self.has_cone_charts:
            # a tie from a cone chart carries contravariant components (dzeta/dw), so there
            # the components are exchanged first and lowered by the ghost cell's own lam (a
            # cone chart's ring and the cylinder cells it converts have the surface's lam)
            con = self.atlas.exchange_vectors(fields)
            cov = [
                (np.where(m, c.lam * x1, y1), np.where(m, c.lam * x2, y2))
                for (x1, x2), (y1, y2), c, m in zip(con, cov, charts, self._cone_tied, strict=True)
            ]
        out = []
        for (w1, w2), c in zip(cov, charts, strict=True):
            d2u, _ = central_derivatives(w2, c)
            _, d1v = central_derivatives(w1, c)
            out.append((d2u - d1v) / c.lam)
        return out

    def _force(self, force: Force, t: float) -> list[Vector] | None:
        if force is None:
            return None
        f = force(t) if callable(force) else force
        return self.atlas.exchange_vectors(self._vectors(f, "force"))

    # ------------------------------------------------------------------ stepping

    def step(self, force: Force = None) -> None:
        """Advance one time step ``dt`` (the chosen scheme's steps: :attr:`stepper`).

        Parameters
        ----------
        force : list of (f^1, f^2) per chart, or callable ``force(t)`` returning one, optional
            Body force per unit mass as a tangent field (contravariant components), held over
            the step (evaluated at the start).
        """
        f = self._force(force, self.t)
        old_velocity = self.velocity
        self.stepper.step(f)
        if self.particles is not None:
            self.particles.advance(old_velocity, self.velocity, self.dt)
        self.previous_velocity = old_velocity
        self.t += self.dt
        self.n_steps += 1

    # ------------------------------------------------------------------ energy limiter

    @property
    def energy_stats(self) -> EnergyLimiterStats:
        """What the energy limiter did (:class:`~corticonf.fluid.EnergyLimiterStats`: the last
        step's ``theta``, ``infeasible`` flag and fallback ``fraction``, the counts since the
        start); the defaults (``theta`` NaN, no steps) for the paper's scheme."""
        if isinstance(self.stepper, VorticityScheme):
            return self.stepper.limiter.stats
        return EnergyLimiterStats()

    @property
    def energy_theta(self) -> float:
        """Blend factor of the last step's advection (:attr:`energy_stats` ``.theta``)."""
        return self.energy_stats.theta

    @property
    def energy_infeasible(self) -> bool:
        """Whether the last step took the fallback (:attr:`energy_stats` ``.infeasible``)."""
        return self.energy_stats.infeasible

    @property
    def energy_fraction(self) -> float:
        """The fallback's fraction of the last step (:attr:`energy_stats` ``.fraction``)."""
        return self.energy_stats.fraction

    @property
    def energy_limited_steps(self) -> int:
        """Steps blended since the start (:attr:`energy_stats` ``.limited_steps``)."""
        return self.energy_stats.limited_steps

    @property
    def energy_infeasible_steps(self) -> int:
        """Steps that took the fallback (:attr:`energy_stats` ``.infeasible_steps``)."""
        return self.energy_stats.infeasible_steps

    @property
    def energy_low_order(self) -> str:
        """The low-order read of the last blended step (:attr:`energy_stats`
        ``.low_order``)."""
        return self.energy_stats.low_order

    @property
    def energy_midpoint_steps(self) -> int:
        """Steps whose Euler read raised the energy (:attr:`energy_stats`
        ``.midpoint_steps``)."""
        return self.energy_stats.midpoint_steps
