"""``cranefmu export-ssp``: a scenario as an SSP 1.0 archive."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..cosim.ssp import SspError, export_ssp
from ..exitcodes import EXIT_CONFIG, EXIT_OK
from .options import add_fmu_dir, add_set, add_stop, load_scenario_args


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    scenario = load_scenario_args(args)  # the same config and options as `cranefmu run`
    try:
        out = export_ssp(scenario.system, Path(args.out),
                         name=args.name or Path(args.config).stem, metrics=scenario.metrics)
    except SspError as exc:
        print(f"cranefmu export-ssp: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    print(f"wrote {out}")
    return EXIT_OK


def add_ssp_commands(sub: Any) -> None:
    """Add ``export-ssp CONFIG OUT.ssp`` to the sub-command parsers ``sub``."""
    p = sub.add_parser(
        "export-ssp", help="write a scenario as an SSP 1.0 archive (FMUs, connections, "
        "parameter sets, default experiment) for other co-simulation tools")
    p.add_argument("config", help="scenario config (.toml)")
    p.add_argument("out", help="archive to write (.ssp)")
    p.add_argument("--name", help="system name in the SSD (default: the config's file name)")
    add_fmu_dir(p)
    add_set(p)
    add_stop(p)
    p.set_defaults(func=_cmd_export_ssp)
