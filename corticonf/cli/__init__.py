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
    except SurfaceInputError as exc:
        print(f"corticonf {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as exc:
        print(f"corticonf {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
