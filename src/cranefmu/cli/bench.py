"""``cranefmu bench``: speed figures of the co-simulation (see :mod:`cranefmu.tools.bench`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..exitcodes import EXIT_CONFIG, EXIT_OK
from ..runtime.errors import CraneError
from ..tools.bench import DEFAULT_CONFIG, bench
from .options import add_fmu_dir, add_stop


def _cmd_bench(args: argparse.Namespace) -> int:
    try:
        steps = [float(s) for s in args.steps.split(",")]
        bench(Path(args.config), steps, args.stop, floor=not args.no_floor,
              libcosim=not args.no_libcosim, sweep=not args.no_sweep,
              monte_carlo=not args.no_monte_carlo, memory=not args.no_memory,
              profile=args.profile,
              compare_fmu_dirs=[Path(d) for d in args.compare_fmu_dir],
              interpreted=not args.no_interpreted,
              fmu_dir=Path(args.fmu_dir) if args.fmu_dir else None,
              sweep_variants=args.sweep_variants, sweep_stop=args.sweep_stop)
    except (CraneError, ValueError) as exc:
        print(f"cranefmu bench: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    return EXIT_OK


def add_bench_commands(sub: Any) -> None:
    """Add ``bench`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("bench", help="print speed figures of the co-simulation",
                       description="Benchmarks of the co-simulation: prints figures, asserts "
                       "nothing (what is measured: src/cranefmu/tools/bench.py).")
    p.add_argument("--config", default=str(DEFAULT_CONFIG),
                   help=f"scenario config (default: {DEFAULT_CONFIG})")
    p.add_argument("--steps", default="0.001,0.005",
                   help="communication steps in s, comma-separated (default: 0.001,0.005)")
    add_stop(p)
    add_fmu_dir(p)
    p.add_argument("--compare-fmu-dir", action="append", default=[], metavar="DIR",
                   help="also time the real-time factor with the FMUs in DIR (e.g. a build "
                   "with --interpreted), alternating with these; repeatable")
    p.add_argument("--no-interpreted", action="store_true",
                   help="skip the interpreted build of the same sources (timed by default "
                   "when the FMUs ship the compiled runtime)")
    p.add_argument("--no-floor", action="store_true", help="skip the trivial-FMU floor")
    p.add_argument("--no-libcosim", action="store_true", help="skip libcosimpy")
    p.add_argument("--no-sweep", action="store_true", help="skip the sweep throughput")
    p.add_argument("--no-monte-carlo", action="store_true",
                   help="skip the Monte Carlo throughput (16 whole-scenario variants)")
    p.add_argument("--no-memory", action="store_true", help="skip the RSS per FMU instance")
    p.add_argument("--sweep-variants", type=int, default=12,
                   help="variants of the throughput sweep (default: 12)")
    p.add_argument("--sweep-stop", type=float, default=16.0,
                   help="simulated time of each throughput-sweep variant, s (default: 16)")
    p.add_argument("--profile", action="store_true", help="print a cProfile listing")
    p.set_defaults(func=_cmd_bench)
