"""The ``cranefmu`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _cmd_build(args: argparse.Namespace) -> int:
    from .build import build_all

    for path in build_all(Path(args.out), args.only or None):
        print(f"built {path}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(prog="cranefmu", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("build", help="build the FMUs into fmus/")
    p.add_argument("--out", default="fmus", help="output folder (default: fmus)")
    p.add_argument("--only", nargs="*", help="build only these models (e.g. CranePlant)")
    p.set_defaults(func=_cmd_build)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cranefmu`` console script; returns the exit code."""
    args = make_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
