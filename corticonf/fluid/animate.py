"""A flow on a meshed surface, animated: the engine of ``corticonf fluid`` (issue 12, item 4).

:func:`animate_surface_flow` builds a :class:`~corticonf.fluid.SurfaceFluid` on the atlas of a
parametrized mesh, drives it with the paper's S-shaped force or gravity
(:mod:`corticonf.fluid.forces`), carries a dye of height bands (with gravity it also settles
down the surface: the paper's falling snow), hands the dye at the mesh vertices to a
``render`` callable for every frame (the stage layer's: :func:`corticonf.cli.fluid.dye_renderer`
draws it on the shaded surface with the project's renderer; this numerical layer imports no
QC), writes the frames as a GIF (Pillow), and writes per-step diagnostics (kinetic energy,
enstrophy, max relative surface divergence, CFL number) as TSV.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from corticonf.fluid.diagnostics import cfl_number, enstrophy, kinetic_energy, max_divergence
from corticonf.fluid.forces import gravity_force, s_shaped_force
from corticonf.fluid.solver import SurfaceFluid

__all__ = ["FORCES", "animate_surface_flow"]

#: the forces :func:`animate_surface_flow` offers
FORCES = ("s-shape", "gravity", "none")

TSV_HEADER = "step\ttime_s\tkinetic_energy\tenstrophy\tmax_divergence_rel\tcfl\n"


def animate_surface_flow(
    V: np.ndarray,
    F: np.ndarray,
    atlas,
    transfer,
    output: str | Path,
    diagnostics: str | Path,
    *,
    force: str = "s-shape",
    strength: float = 0.5,
    settling: float = 2.0,
    nu: float = 1.0,
    dt: float = 0.5,
    steps: int = 120,
    scheme: str = "vorticity",
    frames: int = 40,
    fps: float = 10.0,
    render,
) -> dict:
    """Run a flow on a parametrized mesh and write its animation and diagnostics.

    Parameters
    ----------
    V, F : arrays
        The mesh the atlas was built from (mm).
    atlas, transfer
        :func:`corticonf.transfer.build_atlas` of the mesh.
    output : path
        The animation (``.gif``).
    diagnostics : path
        Per-step TSV (``step, time_s, kinetic_energy, enstrophy, max_divergence_rel, cfl``).
    force : {"s-shape", "gravity", "none"}
    strength : float
        Force magnitude, mm/s^2.
    settling : float
        Gravity only: the dye moves with ``u + settling * g_tangential`` (s).
    nu, dt, steps, scheme
        As :class:`~corticonf.fluid.SurfaceFluid`; ``steps`` time steps.
    frames, fps
        Frames in the animation (evenly spaced) and their rate.
    render : callable
        ``render(values) -> (h, w, 3) uint8 array``: one frame from the dye at the mesh
        vertices (e.g. :func:`corticonf.cli.fluid.dye_renderer`).

    Returns
    -------
    dict
        ``frames``, ``setup_seconds`` (atlas solver assembly + factorisation + first step),
        ``step_ms`` (mean per later step), ``render_seconds``, ``seconds``,
        ``kinetic_energy_final``, ``kinetic_energy_max``, ``max_divergence_rel``, ``cfl_max``.
    """
    from PIL import Image

    if force not in FORCES:
        raise ValueError(f"force must be one of {FORCES}, got {force!r}")
    if not callable(render):
        raise ValueError("render must be a callable (values at the vertices -> RGB image)")
    if not str(output).lower().endswith(".gif"):
        raise ValueError(f"the animation is written as GIF (.gif), got {output}")
    if steps < 1 or frames < 1 or not fps > 0:
        raise ValueError("need steps >= 1, frames >= 1 and fps > 0")
    if not (np.isfinite(settling) and settling >= 0 and np.isfinite(strength)):
        raise ValueError(f"need finite strength and settling >= 0, got {strength}, {settling}")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    start = time.perf_counter()
    fl = SurfaceFluid(atlas, nu, dt, scheme=scheme)
    height = transfer.to_grids(V[:, 2])
    f = None
    if force == "s-shape":
        f = s_shaped_force(atlas, strength)
    elif force == "gravity":
        f = gravity_force(atlas, height, strength)
    extent = max(float(np.ptp(V[:, 2])), 1e-12)
    bands = [np.sin(2 * np.pi * 6 * h / extent) for h in height]
    drift = None
    if force == "gravity" and settling > 0:
        drift = [(settling * a, settling * b) for a, b in f]
    fl.set_dye(bands, drift=drift)
    fl.step(force=f)  # assembles and factorises
    setup = time.perf_counter() - start
    every = max(1, steps // frames)
    images, rows = [], []
    render_seconds = 0.0

    def frame() -> None:
        nonlocal render_seconds
        r0 = time.perf_counter()
        images.append(Image.fromarray(np.asarray(render(transfer.to_mesh(fl.dye)), np.uint8)))
        render_seconds += time.perf_counter() - r0

    def record() -> None:
        rows.append(
            (fl.n_steps, fl.t, kinetic_energy(fl), enstrophy(fl), max_divergence(fl),
             cfl_number(fl))
        )  # fmt: skip

    record()
    frame()
    step_seconds = 0.0
    for _ in range(steps - 1):
        s0 = time.perf_counter()
        fl.step(force=f)
        step_seconds += time.perf_counter() - s0
        record()
        if fl.n_steps % every == 0 and len(images) < frames:
            frame()
    with open(diagnostics, "w") as fh:
        fh.write(TSV_HEADER)
        for r in rows:
            fh.write(f"{r[0]}\t{r[1]:.6g}\t{r[2]:.8g}\t{r[3]:.8g}\t{r[4]:.3g}\t{r[5]:.4g}\n")
    images[0].save(
        output, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0
    )
    energy = np.array([r[2] for r in rows])
    return {
        "frames": len(images),
        "setup_seconds": setup,
        "step_ms": 1e3 * step_seconds / max(steps - 1, 1),
        "render_seconds": render_seconds,
        "seconds": time.perf_counter() - start,
        "kinetic_energy_final": float(energy[-1]),
        "kinetic_energy_max": float(energy.max()),
        "max_divergence_rel": float(max(r[4] for r in rows)),
        "cfl_max": float(max(r[5] for r in rows)),
    }
