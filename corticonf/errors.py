"""The one error type for bad user input."""

from __future__ import annotations

import os


class SurfaceInputError(ValueError):
    """Unreadable or inconsistent input: names the file and the problem.

    The CLI turns this into a one-line message on stderr and exit status 2.
    """

    def __init__(self, path: str | os.PathLike | None, problem: str) -> None:
        self.path = None if path is None else os.fspath(path)
        self.problem = problem
        where = self.path if self.path is not None else "<in-memory input>"
        super().__init__(f"{where}: {problem}")
