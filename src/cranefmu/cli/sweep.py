"""``cranefmu sweep``: parameter grids and Monte Carlo samples of a scenario."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..exitcodes import EXIT_CONFIG, EXIT_INTERRUPTED, EXIT_OK
from ..runtime.errors import CraneError
from ..sweep import SweepFileError, load_sweep, run_sweep, summary
from .options import add_fmu_dir, add_stop


def _cmd_sweep(args: argparse.Namespace) -> int:
    out: Path | None = None
    try:
        spec = load_sweep(args.sweep)
        extra: dict[str, Any] = {}
        if args.stop is not None:
            if not args.stop > 0:
                raise SweepFileError(f"--stop {args.stop!r}: must be > 0 s")
            extra["stop"] = args.stop
        if args.fmu_dir is not None:
            extra["fmu_dir"] = str(Path(args.fmu_dir).resolve())
        if extra:
            spec = replace(spec, fixed={**spec.fixed, **extra})
        out = Path(args.out) if args.out else Path("results") / "sweeps" / spec.path.stem
        outcome = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                            resume=args.resume)
    except KeyboardInterrupt:
        print(f"cranefmu sweep: interrupted; finished variants are kept in {out}; continue "
              "with --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except CraneError as exc:
        print(f"cranefmu sweep: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    print(summary(spec, outcome))
    return EXIT_OK


def add_sweep_commands(sub: Any) -> None:
    """Add ``sweep`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("sweep", help="run a parameter sweep (grid and Monte Carlo)",
                       description="Parameter sweeps of a scenario: grids and seeded Monte "
                       "Carlo samples; the sweep file format is described in "
                       "src/cranefmu/sweep/spec.py.")
    p.add_argument("sweep", help="sweep file (TOML)")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: number of CPUs)")
    p.add_argument("--scheduler", default=None,
                   help="address of a Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--out", default=None,
                   help="output folder (default: results/sweeps/<sweep file stem>)")
    p.add_argument("--resume", action="store_true",
                   help="continue a sweep in --out, skipping finished variants")
    add_stop(p)
    add_fmu_dir(p)
    p.set_defaults(func=_cmd_sweep)
