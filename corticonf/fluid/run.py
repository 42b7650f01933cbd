"""A forced flow on a parametrized mesh, stepped: the simulation behind ``corticonf fluid``.

:class:`SurfaceFlowRun` builds a :class:`~corticonf.fluid.SurfaceFluid` on the atlas of a
parametrized mesh, drives it with the paper's S-shaped force or gravity
(:mod:`corticonf.fluid.forces`), carries a dye of height bands (with gravity it also settles
down the surface: the paper's falling snow), seeds passive particles uniformly by area on the
mesh (the paper's "snowing" particles: they move with the flow across chart seams,
:class:`~corticonf.fluid.Particles`, and with gravity settle with the dye's drift), records
per-step diagnostics (kinetic energy, enstrophy, max relative surface divergence, CFL number,
the energy limiter's blend) and yields evenly spaced frames: the dye at the mesh vertices and
the particles' mesh points (:class:`~corticonf.fluid.mesh.MeshLocator`). Drawing the frames and
writing files is the pipeline's (:func:`corticonf.pipeline.animate.animate_surface_flow`).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from corticonf.fluid.diagnostics import cfl_number, enstrophy, kinetic_energy, max_divergence
from corticonf.fluid.forces import gravity_force, s_shaped_force
from corticonf.fluid.mesh import MeshLocator
from corticonf.fluid.solver import SurfaceFluid

__all__ = ["FORCES", "FlowFrame", "StepRecord", "SurfaceFlowRun", "check_flow_options"]

#: the forces :class:`SurfaceFlowRun` offers
FORCES = ("s-shape", "gravity", "none")


@dataclass(frozen=True)
class StepRecord:
    """The diagnostics of one step (one row of ``corticonf fluid``'s TSV).

    ``energy_theta``: the energy limiter's blend factor of the step's advection (1: the
    high-order read kept; NaN where the limiter is off, e.g. the paper's scheme);
    ``energy_infeasible``: 1 where even its low-order read raised the energy;
    ``energy_fraction``: the fallback's fraction ``s`` of the low-order step taken then (1 on
    every other step; :class:`~corticonf.fluid.EnergyLimiterStats`).
    """

    step: int
    time: float
    kinetic_energy: float
    enstrophy: float
    max_divergence: float
    cfl: float
    energy_theta: float
    energy_infeasible: int
    energy_fraction: float


@dataclass(frozen=True)
class FlowFrame:
    """One frame of a run: the state after ``step`` steps, on the mesh.

    ``dye``: ``(n_vertices,)`` the dye at the mesh vertices; ``particles``: ``(points (n, 3),
    faces (n,))``, the particles on the mesh, or None for a run without particles.
    """

    step: int
    dye: np.ndarray
    particles: tuple[np.ndarray, np.ndarray] | None


def check_flow_options(
    force: str, steps: int, frames: int, particles: int, strength: float, settling: float
) -> None:
    """ValueError for options :class:`SurfaceFlowRun` cannot run (checked before anything is
    built)."""
    if force not in FORCES:
        raise ValueError(f"force must be one of {FORCES}, got {force!r}")
    if steps < 1 or frames < 1:
        raise ValueError(f"need steps >= 1 and frames >= 1, got {steps}, {frames}")
    if particles < 0:
        raise ValueError(f"particles must be >= 0, got {particles}")
    if not (np.isfinite(settling) and settling >= 0 and np.isfinite(strength)):
        raise ValueError(f"need finite strength and settling >= 0, got {strength}, {settling}")


def _cylinder_charts_only(atlas, transfer):
    """The fluid's atlas and transfer: a genus >= 2 atlas with cone charts at the zeros
    (:mod:`corticonf.grid.cone_charts`) without them (the fluid's harmonic fields and cut
    sampler are the cylinders'), read back at the cones by the cylinders' local fit."""
    from dataclasses import replace

    from corticonf.grid.cone_charts import without_cone_charts

    base = without_cone_charts(atlas)
    if base is atlas:
        return atlas, transfer
    n = len(base.charts)
    cone = getattr(transfer.cone, "base", None)
    return base, replace(
        transfer, atlas=base, _rasters=transfer._rasters[:n], _charts=transfer._charts[:n],
        cone=cone,
    )  # fmt: skip


class SurfaceFlowRun:
    """A flow on a parametrized mesh (module docstring): build, then :meth:`start` and
    :meth:`frames`.

    Parameters
    ----------
    V, F : arrays
        The mesh the atlas was built from (mm).
    atlas, transfer
        :func:`corticonf.transfer.build_atlas` of the mesh.
    force : {"s-shape", "gravity", "none"}
    strength : float
        Force magnitude, mm/s^2.
    settling : float
        Gravity only: the dye and the particles move with ``u + settling * g_tangential`` (s).
    nu, dt, scheme, energy_limiter, basis
        As :class:`~corticonf.fluid.SurfaceFluid` (``basis``: genus >= 2 only).
    steps : int
        Time steps.
    frames : int
        Frames to yield (evenly spaced: every ``max(1, steps // frames)`` steps, from the
        first).
    particles : int
        Passive particles seeded uniformly by area on the mesh (``seed`` for the generator);
        0 for none.

    Attributes
    ----------
    fluid : SurfaceFluid
    records : list of StepRecord
        The diagnostics of every step taken.
    step_seconds : float
        Time in the steps after the first (the first assembles and factorises).
    frame_seconds : float
        Time spent putting the frames on the mesh.
    """

    def __init__(
        self,
        V: np.ndarray,
        F: np.ndarray,
        atlas,
        transfer,
        *,
        force: str = "s-shape",
        strength: float = 0.5,
        settling: float = 2.0,
        nu: float = 1.0,
        dt: float = 0.5,
        steps: int = 120,
        scheme: str = "vorticity",
        frames: int = 40,
        particles: int = 300,
        seed: int = 0,
        energy_limiter: bool = True,
        basis=None,
    ) -> None:
        check_flow_options(force, steps, frames, particles, strength, settling)
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
        atlas, transfer = _cylinder_charts_only(atlas, transfer)
        self.transfer = transfer
        self.steps, self.n_frames, self.n_particles = int(steps), int(frames), int(particles)
        fl = SurfaceFluid(atlas, nu, dt, scheme=scheme, energy_limiter=energy_limiter, basis=basis)
        self.fluid = fl
        height = transfer.to_grids(V[:, 2])
        f = None
        if force == "s-shape":
            f = s_shaped_force(atlas, strength)
        elif force == "gravity":
            f = gravity_force(atlas, height, strength)
        self.force = f
        extent = max(float(np.ptp(V[:, 2])), 1e-12)
        bands = [np.sin(2 * np.pi * 6 * h / extent) for h in height]
        drift = None
        if force == "gravity" and settling > 0:
            drift = [(settling * a, settling * b) for a, b in f]
        fl.set_dye(bands, drift=drift)
        self.locator = None
        if particles:
            self.locator = MeshLocator(transfer, V, F)
            seeds = self.locator.to_chart(
                *self.locator.sample(particles, np.random.default_rng(seed))
            )
            fl.add_particles(*seeds).set_drift(fl.dye_drift)
        self.records: list[StepRecord] = []
        self.step_seconds = 0.0
        self.frame_seconds = 0.0
        self._charts: set = set()
        self._changes = 0
        self._last = None
        self._heights: list[float] = []

    def start(self) -> None:
        """The first step (it assembles and factorises the linear systems)."""
        if self.fluid.n_steps == 0:
            self.fluid.step(force=self.force)

    def frames(self) -> Iterator[FlowFrame]:
        """Take the steps (after :meth:`start`'s first one), recording each, and yield the
        frames: the first after step 1, then every ``max(1, steps // frames)`` steps, at most
        ``frames`` of them."""
        self.start()
        fl = self.fluid
        every = max(1, self.steps // self.n_frames)
        self._record()
        yield self._frame()
        shown = 1
        for _ in range(self.steps - 1):
            s0 = time.perf_counter()
            fl.step(force=self.force)
            self.step_seconds += time.perf_counter() - s0
            self._record()
            if fl.n_steps % every == 0 and shown < self.n_frames:
                yield self._frame()
                shown += 1

    def _record(self) -> None:
        fl = self.fluid
        self.records.append(
            StepRecord(
                fl.n_steps, fl.t, kinetic_energy(fl), enstrophy(fl), max_divergence(fl),
                cfl_number(fl), fl.energy_theta, int(fl.energy_infeasible), fl.energy_fraction,
            )
        )  # fmt: skip

    def _frame(self) -> FlowFrame:
        r0 = time.perf_counter()
        fl = self.fluid
        values = self.transfer.to_mesh(fl.dye)
        on_mesh = None
        if self.locator is not None:
            p = fl.particles
            face, _, points = self.locator.to_mesh(p.chart, p.u, p.v)
            self._charts.update(np.unique(p.chart).tolist())
            if self._last is not None:
                self._changes += int(np.count_nonzero(p.chart != self._last))
            self._last = p.chart.copy()
            self._heights.append(float(points[:, 2].mean()))
            on_mesh = (points, face)
        self.frame_seconds += time.perf_counter() - r0
        return FlowFrame(fl.n_steps, values, on_mesh)

    def summary(self) -> dict:
        """The run's figures: ``kinetic_energy_final``, ``kinetic_energy_max``,
        ``max_divergence_rel``, ``cfl_max``, ``energy_limiter`` (whether the limiter was on:
        requested and the default scheme), ``energy_theta_min`` (smallest blend factor of any
        step; ``nan`` without the limiter), ``energy_theta_median`` (median over the steps),
        ``energy_limited_steps`` (steps with ``theta < 1``), ``energy_infeasible_steps`` (steps
        that took the fallback), ``energy_fraction_min`` (the fallback's smallest fraction; 1
        without one), ``energy_midpoint_steps`` (steps where the Euler low-order read raised
        the energy), ``particles``, ``particle_charts_visited`` (charts any particle was in at
        a frame), ``particle_chart_changes`` (particle moves between charts seen from frame to
        frame), ``particle_height_change`` (mean change of the particles' height ``z``, mm,
        first to last frame: negative when gravity's snow settles)."""
        fl, rows = self.fluid, self.records
        energy = np.array([r.kinetic_energy for r in rows])
        thetas = np.array([r.energy_theta for r in rows], dtype=np.float64)
        fractions = np.array([r.energy_fraction for r in rows], dtype=np.float64)
        on = bool(np.isfinite(thetas).any())
        stats = fl.energy_stats
        z = self._heights
        return {
            "kinetic_energy_final": float(energy[-1]),
            "kinetic_energy_max": float(energy.max()),
            "max_divergence_rel": float(max(r.max_divergence for r in rows)),
            "cfl_max": float(max(r.cfl for r in rows)),
            "energy_limiter": bool(fl.energy_limiter),
            "energy_theta_min": float(np.nanmin(thetas)) if on else np.nan,
            "energy_theta_median": float(np.nanmedian(thetas)) if on else np.nan,
            "energy_limited_steps": int(stats.limited_steps),
            "energy_infeasible_steps": int(stats.infeasible_steps),
            "energy_fraction_min": float(np.nanmin(fractions)) if on else np.nan,
            "energy_midpoint_steps": int(stats.midpoint_steps),
            "particles": self.n_particles,
            "particle_charts_visited": len(self._charts),
            "particle_chart_changes": int(self._changes),
            "particle_height_change": float(z[-1] - z[0]) if z else 0.0,
        }
