"""``corticonf parametrize`` on a genus >= 2 surface that the cylinder route cannot map."""

from __future__ import annotations

from corticonf.io import save_surface
from corticonf.mesh.surface import Surface
from corticonf.pipeline.cli import main
from corticonf.testing.tori import battery, mesh_genus, torus_union


def test_a_union_too_coarse_for_its_cut_exits_2_naming_the_file(tmp_path, capsys):
    """Four tori in a row (the battery's ``chain4_unequal``) by marching cubes at 0.1 voxels
    instead of 0.06: 6.8k vertices, genus 4. Its periodic forms put critical levels closer
    than the faces are tall, so every candidate cut leaves face sets between two levels that
    are not annuli: no cylinder decomposition this mesh resolves (at 0.06 it maps,
    tests/grid/test_cylinders.py). The stage says so in one line naming the file and what it
    lacks, exits 2 (the input, not a bug), and writes neither the map nor its report."""
    spec = battery()["chain4_unequal"]
    V, F = torus_union(spec["tori"], 0.1)
    assert mesh_genus(V, F) == 4 and 5000 < len(V) < 9000
    surf = tmp_path / "chain4_coarse.surf.gii"
    save_surface(surf, Surface(V, F))
    out, rep = tmp_path / "P.npz", tmp_path / "P.json"
    argv = ["parametrize", str(surf), "-o", str(out), "--report", str(rep)]
    assert main(argv) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ": error: " in ln]
    assert len(lines) == 1
    (line,) = lines
    assert line.startswith(f"corticonf parametrize: error: {surf}: ")
    assert "genus-4 surface" in line and "not annuli" in line
    assert "remesh finer" in line and "Traceback" not in line
    # nothing half-written: the folder holds the input alone
    assert sorted(p.name for p in tmp_path.iterdir()) == [surf.name]
