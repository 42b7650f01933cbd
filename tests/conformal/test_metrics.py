"""Distortion metrics: the flip-repair record is reported for a SphereMap and nothing else."""

from __future__ import annotations

import numpy as np

from corticonf.conformal.metrics import distortion
from corticonf.conformal.sphere import SphereMap
from corticonf.conformal.sphere_repair import FlipRepair
from corticonf.testing import meshes as meshgen


class _Lookalike(np.ndarray):
    """An array that carries a ``repair`` attribute but is no SphereMap."""


def test_the_repair_record_comes_from_a_sphere_map_only():
    V, F = meshgen.jittered_icosphere(2)
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    rec = FlipRepair(n_vertices=len(V), n_vertices_moved=3)
    out = distortion(V, F, SphereMap.of(S, rec))
    assert out["sphere_repair"] == rec.to_dict()
    fake = S.view(_Lookalike)
    fake.repair = rec
    assert "sphere_repair" not in distortion(V, F, fake)
    assert "sphere_repair" not in distortion(V, F, SphereMap.of(S, None))
    # the record does not change the measures themselves
    base = distortion(V, F, S)
    assert all(out[k] == base[k] for k in base)
