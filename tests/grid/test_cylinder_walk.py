"""The straight-line walk of :mod:`corticonf.grid.cylinder_walk` against brute-force point
location on a flat torus whose faces are developed in frames that differ by lattice vectors
(the translation surface a cylinder cut develops, without zeros)."""

from __future__ import annotations

import numpy as np
import pytest

from corticonf.grid.cylinder_walk import face_steps, walk_to
from corticonf.grid.cylinders import edge_topology


def _flat_torus(n: int = 12, seed: int = 0):
    """A jittered ``n x n`` triangulated unit square, periodic: every face's corners unwrapped
    next to its first one, then the face moved by a random lattice vector (its own frame)."""
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    P = (i + 1j * j).ravel() / n + (
        rng.uniform(-0.2, 0.2, n * n) + 1j * rng.uniform(-0.2, 0.2, n * n)
    ) / n
    idx = lambda a, b: (a % n) * n + (b % n)  # noqa: E731
    F, Z = [], []
    for a in range(n):
        for b in range(n):
            for tri in (((a, b), (a + 1, b), (a + 1, b + 1)), ((a, b), (a + 1, b + 1), (a, b + 1))):
                F.append([idx(*t) for t in tri])
                # corner positions on the lift that keeps the face contiguous
                Z.append([P[idx(*t)] + (t[0] // n) + 1j * (t[1] // n) for t in tri])
    F, Z = np.array(F), np.array(Z)
    Z = Z + (rng.integers(-2, 3, len(F)) + 1j * rng.integers(-2, 3, len(F)))[:, None]
    return F, Z


def _locate(Z: np.ndarray, t: complex) -> tuple[int, complex]:
    """Brute force: the face (and lattice shift) holding ``t`` among all faces' lifts."""
    for f in range(len(Z)):
        c = Z[f].mean()
        s = np.round((t - c).real) + 1j * np.round((t - c).imag)
        for du in (-1, 0, 1):
            for dv in (-1, 0, 1):
                A = Z[f] + s + du + 1j * dv
                area = np.imag(np.conj(A[1] - A[0]) * (A[2] - A[0]))
                lam = [
                    np.imag(np.conj(A[(k + 1) % 3] - t) * (A[(k + 2) % 3] - t)) / area
                    for k in range(3)
                ]
                if min(lam) >= 0:
                    return f, s + du + 1j * dv
    raise AssertionError("no face holds the point")  # pragma: no cover


def test_walk_matches_brute_force_location_across_frames():
    F, Z = _flat_torus()
    steps = face_steps(F, edge_topology(F), Z)
    rng = np.random.default_rng(1)
    k = 60
    f0 = rng.integers(0, len(F), k)
    s0 = rng.normal(size=k) + 1j * rng.normal(size=k)  # the points' frame: any translation
    b0 = rng.dirichlet(np.ones(3), k)
    p0 = np.sum((Z[f0] + s0[:, None]) * b0, axis=1)
    # segments up to about four cells long, in every direction (crossing the frames' jumps)
    p1 = p0 + 0.35 * (rng.uniform(-1, 1, k) + 1j * rng.uniform(-1, 1, k))
    f, s, bary, found = walk_to(steps, Z, f0, s0, p0, p1)
    assert found.all()
    assert np.allclose(np.sum((Z[f] + s[:, None]) * bary, axis=1), p1, atol=1e-12)
    assert np.all(bary >= -1e-12) and np.allclose(bary.sum(axis=1), 1.0)
    for q in range(k):
        # the same face as brute force, in the one lift of it that holds the point
        want, shift = _locate(Z, p1[q] - s0[q])
        assert f[q] == want and abs(s[q] - s0[q] - shift) < 1e-9


def test_walk_reports_what_it_does_not_reach_and_validates():
    F, Z = _flat_torus(8)
    steps = face_steps(F, edge_topology(F), Z)
    p0 = Z[0].mean()
    _, _, _, found = walk_to(steps, Z, [0], [0j], [p0], [p0 + 2.0], max_steps=3)
    assert not found[0]  # 16 cells away: three steps do not get there
    with pytest.raises(ValueError, match="one entry per point"):
        walk_to(steps, Z, [0, 1], [0j], [p0], [p0])
    with pytest.raises(ValueError, match="max_steps"):
        walk_to(steps, Z, [0], [0j], [p0], [p0], max_steps=0)
    with pytest.raises(ValueError, match="like F"):
        face_steps(F, edge_topology(F), Z[:, :2])
