"""The ``cranefmu`` command line: one module per command group, combined here.

Each module exposes ``add_<group>_commands(subparsers)``; shared options are defined once in
:mod:`cranefmu.cli.options`, exit codes once in :mod:`cranefmu.exitcodes`. Library modules
never import this package.

Exit codes: 0 ok, 1 simulation failure, 2 bad config or usage, 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import sys

from ..cosim.config import ConfigError
from ..cosim.system import SystemDefinitionError
from ..exitcodes import EXIT_CONFIG, EXIT_INTERRUPTED
from .animate import add_animate_commands
from .bench import add_bench_commands
from .build import add_build_commands
from .run import add_run_commands
from .ssp import add_ssp_commands
from .sweep import add_sweep_commands

#: What ``cranefmu --help`` says first.
DESCRIPTION = """The cranefmu command line: build the FMUs, run, check and plot scenarios, export
SSP archives, parameter sweeps and benchmarks.

Exit codes: 0 ok, 1 simulation failure, 2 bad config or usage, 130 interrupted (Ctrl-C)."""


def make_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(prog="cranefmu", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    add_build_commands(sub)
    add_run_commands(sub)  # run, check, plot
    add_animate_commands(sub)
    add_ssp_commands(sub)
    add_sweep_commands(sub)
    add_bench_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cranefmu`` console script; returns the exit code."""
    args = make_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (ConfigError, SystemDefinitionError) as exc:
        print(f"cranefmu {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except KeyboardInterrupt:
        print(f"cranefmu {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
