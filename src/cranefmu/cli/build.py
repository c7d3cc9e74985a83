"""``cranefmu build``: the FMUs into a folder."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..build import build_all
from ..exitcodes import EXIT_OK


def _cmd_build(args: argparse.Namespace) -> int:
    for path in build_all(Path(args.out), args.only or None,
                          compiled=False if args.interpreted else None):
        print(f"built {path}")
    return EXIT_OK


def add_build_commands(sub: Any) -> None:
    """Add ``build`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("build", help="build the FMUs into fmus/")
    p.add_argument("--out", default="fmus", help="output folder (default: fmus)")
    p.add_argument("--only", nargs="*", help="build only these models (e.g. CranePlant)")
    p.add_argument("--interpreted", action="store_true",
                   help="ship the runtime as Python sources only (default: also compiled with "
                   "Cython when Cython and a C compiler are present)")
    p.set_defaults(func=_cmd_build)
