"""Correspondence between an input surface's vertices and its cleaned surface's vertices.

Stages run on the cleaned mesh but users load results on their original surface, so every
per-vertex output is written back in the INPUT vertex order with :meth:`VertexMap.to_input`,
and per-vertex inputs given in input order are brought to the cleaned mesh with
:meth:`VertexMap.to_clean`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from corticonf.errors import SurfaceInputError
from corticonf.io.atomic import atomic_path


@dataclass
class VertexMap:
    """Both directions of the input <-> cleaned vertex correspondence.

    Attributes
    ----------
    input_to_clean : (n_input,) int64
        For every input vertex, a cleaned vertex: itself, its merge target for duplicates, or the
        nearest kept vertex for a dropped one. Never -1, so ``to_input`` is total.
    clean_to_input : (n_clean,) int64
        For every cleaned vertex, the input vertex it came from (the nearest input vertex for a
        vertex the cleaning created).
    dropped : (n_input,) bool
        Input vertices that have no cleaned vertex of their own (merged or removed).
    """

    input_to_clean: np.ndarray
    clean_to_input: np.ndarray
    dropped: np.ndarray

    @classmethod
    def identity(cls, n: int) -> VertexMap:
        idx = np.arange(n, dtype=np.int64)
        return cls(idx, idx.copy(), np.zeros(n, dtype=bool))

    @classmethod
    def for_surface(cls, path: str | os.PathLike | None, surface) -> VertexMap:
        """The vertex map at ``path`` checked against the cleaned ``surface``; identity if None."""
        if not path:
            return cls.identity(surface.n_vertices)
        vmap = cls.load(path)
        if vmap.n_clean != surface.n_vertices:
            raise SurfaceInputError(
                path,
                f"vertex map is for a cleaned surface of {vmap.n_clean} vertices but "
                f"{surface.name} has {surface.n_vertices}",
            )
        return vmap

    @property
    def n_input(self) -> int:
        return int(self.input_to_clean.shape[0])

    @property
    def n_clean(self) -> int:
        return int(self.clean_to_input.shape[0])

    def to_input(self, values_clean: np.ndarray) -> np.ndarray:
        """Per-cleaned-vertex values -> per-input-vertex values (leading axis)."""
        values_clean = np.asarray(values_clean)
        if values_clean.shape[0] != self.n_clean:
            raise ValueError(
                f"expected {self.n_clean} cleaned-vertex values, got {values_clean.shape[0]}"
            )
        return values_clean[self.input_to_clean]

    def to_clean(self, values_input: np.ndarray) -> np.ndarray:
        """Per-input-vertex values -> per-cleaned-vertex values (leading axis)."""
        values_input = np.asarray(values_input)
        if values_input.shape[0] != self.n_input:
            raise ValueError(
                f"expected {self.n_input} input-vertex values, got {values_input.shape[0]}"
            )
        return values_input[self.clean_to_input]

    def save(self, path: str | os.PathLike) -> None:
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(
                fh,
                input_to_clean=self.input_to_clean,
                clean_to_input=self.clean_to_input,
                dropped=self.dropped,
            )

    @classmethod
    def load(cls, path: str | os.PathLike) -> VertexMap:
        try:
            with np.load(path, allow_pickle=False) as z:
                vm = cls(z["input_to_clean"], z["clean_to_input"], z["dropped"])
        except FileNotFoundError as exc:
            raise SurfaceInputError(path, "file not found") from exc
        except Exception as exc:
            raise SurfaceInputError(path, f"not a corticonf vertex map (.npz): {exc}") from exc
        return vm
