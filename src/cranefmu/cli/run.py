"""``cranefmu run``, ``cranefmu check`` and ``cranefmu plot``: one scenario."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from ..analysis.metrics import check_limits, compute_metrics
from ..cosim.master import CoSimulationError, check_system, simulate_system
from ..cosim.results import Results
from ..cosim.scenario import Scenario
from ..exitcodes import EXIT_CONFIG, EXIT_INTERRUPTED, EXIT_OK, EXIT_SIM_FAILED
from .options import add_results_dir, add_scenario_options, load_scenario_args, results_file


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.6g}"
    return str(v)


_SUMMARY = (("max_error_3d", "max 3-D load error", 1e3, "mm"),
            ("rms_error_3d", "RMS 3-D load error", 1e3, "mm"),
            ("steady_state_error", "steady-state error", 1e3, "mm"),
            ("residual_sway_deg", "residual sway", 1.0, "deg"),
            ("residual_sway_rel_deg", "residual sway about the desired rope", 1.0, "deg"),
            ("max_skew", "max bridge skew", 1e3, "mm"),
            ("wall_time_s", "wall time", 1.0, "s"),
            ("real_time_factor", "real-time factor", 1.0, ""))


def summary_table(metrics: dict[str, Any], limits: dict[str, float] | None = None) -> str:
    """A short human-readable table of the main metrics (and limits when given)."""
    checks = {n: (lim, ok) for n, _v, lim, ok in check_limits(metrics, limits or {})}
    rows: list[tuple[str, float, str, str]] = []
    for key, label, scale, unit in _SUMMARY:
        if key not in metrics or metrics[key] is None:
            continue
        extra = ""
        if key in checks:
            lim, ok = checks[key]
            extra = f"{'>=' if key == 'real_time_factor' else '<='} {_fmt(lim * scale)}  " \
                    f"{'ok' if ok else 'FAILED'}"
        rows.append((label, metrics[key] * scale, unit, extra))
    for key in sorted(k for k in metrics if k.startswith("peak_force.")):
        rows.append((f"peak |{key[len('peak_force.'):]}|", metrics[key] * 1e-3, "kN", ""))
    w = max([len("metric"), *(len(r[0]) for r in rows)]) + 2
    lines = [f"{'metric':<{w}}{'value':>12}  unit  limit"]
    for label, value, unit, extra in rows:
        lines.append(f"{label:<{w}}{value:>12.4g}  {unit:<4}  {extra}".rstrip())
    return "\n".join(lines)


def _write_metrics(path: Path, metrics: dict[str, Any]) -> None:
    clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
             for k, v in metrics.items()}
    path.write_text(json.dumps(clean, indent=2) + "\n")


def _write_report(args: argparse.Namespace, scenario: Scenario, out: Path,
                  results: Results | None) -> Path:
    """``report.html`` of the run in ``out`` (after the animation, with ``--animate``)."""
    from ..analysis.report import write_run_report

    if args.animate and results is not None and len(results) > 1:
        from ..analysis.animate import AnimationError, default_output, write_animation

        try:
            print(f"animation: {write_animation(results, default_output(out))}")
        except AnimationError as exc:
            print(f"cranefmu run: no animation: {exc}", file=sys.stderr)
    return write_run_report(out, description=scenario.description,
                            limits=scenario.metrics.limits,
                            settle_time=scenario.metrics.settle_time, config=args.config)


def _cmd_run(args: argparse.Namespace) -> int:
    from ..analysis.plots import make_plots  # matplotlib: only for the commands that plot

    scenario = load_scenario_args(args)
    out = Path(args.out) if args.out else Path("results") / Path(args.config).stem
    try:
        results = simulate_system(scenario.system, out_dir=out, progress=True)
    except CoSimulationError as exc:
        partial = exc.partial
        kind = "interrupted" if exc.interrupted else "simulation failed"
        print(f"cranefmu run: {kind}: {exc.message}", file=sys.stderr)
        if exc.instance:
            print(f"  FMU: {exc.instance}   call: {exc.call}   time: {exc.time:.6g} s",
                  file=sys.stderr)
        n = len(partial) if partial is not None else 0
        last = f" up to t = {partial.time[-1]:.6g} s" if n else ""
        print(f"  partial results ({n} rows{last}) and error.json in {out}/", file=sys.stderr)
        if partial is not None and n > 1 and not args.no_plots:
            make_plots(partial, out / "plots", scenario.metrics.settle_time)
        print(f"  report: {_write_report(args, scenario, out, partial)}", file=sys.stderr)
        return EXIT_INTERRUPTED if exc.interrupted else EXIT_SIM_FAILED
    metrics = compute_metrics(results, scenario)
    _write_metrics(out / "metrics.json", metrics)
    plots = [] if args.no_plots else make_plots(results, out / "plots",
                                                scenario.metrics.settle_time)
    print(f"{args.config}: {len(results)} rows, t = {results.time[0]:g} … "
          f"{results.time[-1]:g} s, {results.meta['algorithm']} "
          f"({' -> '.join(results.meta['order'])})")
    print(summary_table(metrics, scenario.metrics.limits))
    report = _write_report(args, scenario, out, results)
    print(f"results in {out}/ (results.csv, results.npz, metrics.json"
          f"{', ' + str(len(plots)) + ' plots' if plots else ''}, {report.name})")
    failed = [n for n, _v, _l, ok in check_limits(metrics, scenario.metrics.limits) if not ok]
    if failed:
        print(f"limits not met: {', '.join(failed)}")
    return EXIT_OK


def _cmd_check(args: argparse.Namespace) -> int:
    scenario = load_scenario_args(args)
    info = check_system(scenario.system)
    s = scenario.system
    print(f"{args.config}: ok")
    for f in s.fmus:
        print(f"  {f.name:<14} {info.mds[f.name].modelName:<18} {f.path}"
              f"{'  (' + str(len(f.parameters)) + ' values set)' if f.parameters else ''}")
    print(f"  {len(info.connections)} connections "
          f"({sum(c.explicit for c in info.connections)} explicit); "
          f"{len(info.unconnected)} inputs keep their start values"
          + (f": {', '.join(info.unconnected)}" if info.unconnected else ""))
    print(f"  {s.algorithm}, order {' -> '.join(info.order)}, step {s.step:g} s, "
          f"{s.start:g} … {s.stop:g} s, recording {len(info.record)} variables")
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    from ..analysis.plots import make_plots

    d = Path(args.dir)
    npz = results_file("plot", d)
    if npz is None:
        return EXIT_CONFIG
    settle = None
    if (d / "metrics.json").is_file():
        settle = json.loads((d / "metrics.json").read_text()).get("settle_time")
    plots = make_plots(Results.load(npz), d / "plots", settle)
    for p in plots:
        print(f"wrote {p}")
    return EXIT_OK


def add_run_commands(sub: Any) -> None:
    """Add ``run``, ``check`` and ``plot`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("run", help="run a scenario: results, metrics, plots and report.html")
    add_scenario_options(p)
    p.add_argument("--out", default=None, help="output folder (default: results/<config stem>)")
    p.add_argument("--no-plots", action="store_true", help="skip the plots")
    p.add_argument("--animate", action="store_true",
                   help="also render the animation (as `cranefmu animate`, default options) "
                        "and link it from report.html")
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser("check", help="check a scenario config and its FMUs; run nothing")
    add_scenario_options(p)
    p.set_defaults(func=_cmd_check)
    p = sub.add_parser("plot", help="redraw the plots of a results folder")
    add_results_dir(p)
    p.set_defaults(func=_cmd_plot)
