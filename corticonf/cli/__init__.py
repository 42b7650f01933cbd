"""The ``corticonf`` command line: one subcommand per pipeline stage.

Each stage lives in its own module under ``corticonf.cli`` exposing ``add_parser(subparsers)``
(which returns the parser and sets ``func``) and keeps heavy imports inside the function it runs,
so ``corticonf --help`` stays instant. User errors (:class:`SurfaceInputError`, ``ValueError``
from argument checks) become one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from corticonf import __version__
from corticonf.errors import SurfaceInputError

#: stage modules, in pipeline order; each adds one subcommand
STAGES = [
    "sample",
    "validate",
    "convert",
    "untrusted",
    "describe",
    "clean",
    "curvature",
    "parametrize",
    "inpaint",
    "denoise",
    "sulci",
    "qc",
]

EXIT_BAD_INPUT = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="corticonf",
        description="Cortical surface analysis by global conformal parametrization "
        "(Lui, Wang & Chan 2005).",
    )
    parser.add_argument("--version", action="version", version=f"corticonf {__version__}")
    parser.add_argument(
        "--record-failure",
        metavar="PREFIX",
        help="on failure, write the one-line error to PREFIX.<stage>.error.txt (how a batch "
        "lists its failed subjects, e.g. PREFIX = failures/sub-01_hemi-L); on success, remove "
        "that stage's record if an earlier run left one",
    )
    sub = parser.add_subparsers(dest="command", metavar="<stage>")
    for stage in STAGES:
        importlib.import_module(f"corticonf.cli.{stage}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        args.func(args)
    except (SurfaceInputError, ValueError) as exc:
        message = f"corticonf {args.command}: error: {exc}"
        print(message, file=sys.stderr)
        _record(args, message)
        return EXIT_BAD_INPUT
    except BaseException as exc:
        # a bug, not a user error: keep the traceback, but let the batch report it too
        _record(args, f"corticonf {args.command}: {type(exc).__name__}: {exc}")
        raise
    _record(args, None)
    return 0


def _record(args: argparse.Namespace, message: str | None) -> None:
    """Write (or, after a success, clear) this stage's failure record of a batch job."""
    if not args.record_failure:
        return
    path = f"{args.record_failure}.{args.command}.error.txt"
    import os
    from pathlib import Path

    from corticonf.io.atomic import atomic_path

    if message is None:
        if os.path.exists(path):
            os.unlink(path)
        return
    with atomic_path(path) as tmp:
        Path(tmp).write_text(" ".join(message.split()) + "\n")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
