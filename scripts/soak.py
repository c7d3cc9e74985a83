"""Long-run figures: memory over a one-hour simulated run, and instantiate/free leaks.

Two measurements, both printed (nothing is asserted; this is not a test):

``run``
    The reference scenario (``sim_configs/reference_xyz.toml``: trajectory, plant with
    friction mismatch and seeded sensor noise, controller) with its waypoint cycle
    A -> B -> C repeated back to A over and over until ``--hours`` of simulated time, run
    through the master ``--repeats`` times in one process. The resident set size (VmRSS of
    ``/proc/self/status``) is sampled by a thread every ``--sample`` s of wall time; per
    repeat the script prints RSS at start, end and peak and the growth rate, plus the
    process's peak RSS (``ru_maxrss``) at start and end. Recording is decimated to one row
    per simulated second so the result buffer itself stays small (3600 rows x 3 columns).

``leak``
    Every FMU instantiated, set up, initialised, stepped ``--leak-steps`` times, terminated
    and freed ``--cycles`` times in one process (fmpy ``FMU2Slave``; with ``--fmi 3`` the
    FMI 3.0 FMUs of ``<fmu-dir>/fmi3`` through ``FMU3Slave``), after ``--warmup`` cycles
    that pay one-time costs (module import, numpy caches). Prints RSS before and after and
    the growth per cycle.

``runs``
    ``--runs`` short co-simulations (``--run-stop`` s of the reference scenario each, 1 ms
    step) through the master in one process: every run extracts, instantiates, frees and
    deletes its FMUs. Prints RSS after every tenth run and the growth per run.

With ``--tracemalloc`` the leak mode also prints the growth of Python-level allocations
per cycle (all FMU code runs in this interpreter) and where it was allocated.

A one-hour run at the reference step of 1 ms is 3.6 M master steps; measure its rate with
``--measure-only`` (a short run at the chosen step) before committing to it; the default
here is a 10 ms step (controller sample time 10 ms, plant RK4 substeps stay 1 ms).

Usage::

    python scripts/soak.py [--mode run|leak|runs|all] [--hours 1] [--step 0.01]
                           [--repeats 2] [--cycles 200] [--runs 50] [--tracemalloc]
                           [--fmi 2|3] [--fmu-dir fmus] [--measure-only 60]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REFERENCE = REPO / "sim_configs" / "reference_xyz.toml"
#: The reference waypoints (load position, m) and a cycle A -> B -> C -> A with the
#: reference's timing: depart A at 1 s, B at 13 s (hold 4 s), C at 27 s, back at A at 37 s.
CYCLE = ((0.0, 4.0, -2.0, -3.5), (1.0, 4.0, -2.0, -3.5), (13.0, 9.0, 2.0, -1.5),
         (17.0, 9.0, 2.0, -1.5), (27.0, 6.0, 0.0, -2.5))
CYCLE_BACK = 37.0  # s: arrival back at A, which starts the next cycle


def rss_mib() -> float:
    """Current resident set size of this process in MiB (VmRSS)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far in MiB (ru_maxrss is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def repeated_path(duration: float) -> str:
    """JSON waypoint path: the reference cycle repeated to cover ``duration`` s."""
    wps: list[dict[str, float]] = []
    offset = 0.0
    while True:
        for k, (t, x, y, z) in enumerate(CYCLE):
            if offset > 0.0 and k == 0:
                continue  # A at the cycle start is the previous cycle's arrival
            wps.append({"t": offset + t, "x": x, "y": y, "z": z})
        offset += CYCLE_BACK
        t0, x, y, z = CYCLE[0]
        wps.append({"t": offset, "x": x, "y": y, "z": z})
        if offset >= duration:
            return json.dumps(wps)


class RssSampler:
    """Samples VmRSS every ``period`` s of wall time in a daemon thread."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.samples: list[tuple[float, float]] = []
        self._stop = threading.Event()
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append((time.perf_counter() - self._t0, rss_mib()))
            self._stop.wait(self.period)

    def __enter__(self) -> RssSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self.samples.append((time.perf_counter() - self._t0, rss_mib()))


def soak_run(args: argparse.Namespace) -> None:
    from cranefmu.cosim.config import load_config
    from cranefmu.cosim.master import simulate_system

    duration = args.measure_only if args.measure_only else args.hours * 3600.0
    overrides = {
        "stop": duration,
        "simulation.step": args.step,
        "simulation.decimation": max(1, round(1.0 / args.step)),
        "simulation.record": ["plant.x_load", "plant.y_load", "plant.z_load",
                              "trajectory.x_ref", "trajectory.y_ref", "trajectory.z_ref"],
        "controller.Ts": args.step,
        "trajectory.path": repeated_path(duration),
    }
    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else None
    scenario = load_config(REFERENCE, overrides, fmu_dir=fmu_dir)
    n_steps = round(duration / args.step)
    print(f"run: reference cycle repeated for {duration:g} s simulated, step {args.step:g} s "
          f"({n_steps} master steps), {args.repeats} repeat(s)")
    print(f"  peak RSS at start (ru_maxrss): {peak_rss_mib():.1f} MiB, "
          f"VmRSS {rss_mib():.1f} MiB")
    for rep in range(args.repeats):
        with RssSampler(args.sample) as s:
            res = simulate_system(scenario.system)
        wall = res.meta["wall_time_s"]
        rss = [r for _, r in s.samples]
        # Growth after the first 10 % of the run (start-up allocations excluded).
        tail = [(t, r) for t, r in s.samples if t >= 0.1 * s.samples[-1][0]]
        slope = ((tail[-1][1] - tail[0][1]) / (tail[-1][0] - tail[0][0]) * 60.0
                 if len(tail) > 1 and tail[-1][0] > tail[0][0] else float("nan"))
        err = max(abs(res[f"plant.{a}_load"][-1] - res[f"trajectory.{a}_ref"][-1])
                  for a in "xyz")
        print(f"  repeat {rep + 1}: wall {wall:.1f} s ({n_steps / wall:.0f} steps/s, "
              f"real-time factor {duration / wall:.2f}); VmRSS start {rss[0]:.1f} MiB, end "
              f"{rss[-1]:.1f} MiB, peak {max(rss):.1f} MiB, growth {slope:+.3f} MiB/min "
              f"after the first 10 %; final load error {err * 1e3:.3f} mm; "
              f"{len(res)} rows")
        sys.stdout.flush()
    print(f"  peak RSS at end (ru_maxrss): {peak_rss_mib():.1f} MiB, VmRSS {rss_mib():.1f} MiB")


def _cycle(name: str, unzip: str, md: object, steps: int, i: int) -> None:
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    fmi3 = md.fmiVersion.startswith("3")  # type: ignore[attr-defined]
    fmu = (FMU3Slave if fmi3 else FMU2Slave)(
        guid=md.guid, unzipDirectory=unzip,  # type: ignore[attr-defined]
        modelIdentifier=md.coSimulation.modelIdentifier,  # type: ignore[attr-defined]
        instanceName=f"{name}_{i}")
    fmu.instantiate()
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(steps):
        fmu.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
    fmu.terminate()
    fmu.freeInstance()


def soak_leak(args: argparse.Namespace) -> None:
    import tempfile

    from fmpy import extract, read_model_description

    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else REPO / "fmus"
    if args.fmi == 3 and (fmu_dir / "fmi3").is_dir():
        fmu_dir = fmu_dir / "fmi3"  # where cranefmu build writes them
    names = ("CraneTrajectory", "CranePlant", "CraneController", "Drive")
    print(f"leak (FMI {args.fmi}.0): instantiate, initialise, {args.leak_steps} steps, "
          "terminate, free; "
          f"{args.warmup} warm-up + {args.cycles} cycles per FMU, FMUs from {fmu_dir}")
    with tempfile.TemporaryDirectory(prefix="cranefmu_soak_") as tmp:
        for name in names:
            unzip = extract(str(fmu_dir / f"{name}.fmu"), str(Path(tmp) / name))
            md = read_model_description(unzip)
            for i in range(args.warmup):
                _cycle(name, unzip, md, args.leak_steps, i)
            if args.tracemalloc:
                import gc
                import tracemalloc

                tracemalloc.start(1)
                gc.collect()
                snap = tracemalloc.take_snapshot()
            before = rss_mib()
            t = time.perf_counter()
            for i in range(args.cycles):
                _cycle(name, unzip, md, args.leak_steps, i)
            wall = time.perf_counter() - t
            after = rss_mib()
            if args.tracemalloc:
                gc.collect()
                diff = tracemalloc.take_snapshot().compare_to(snap, "lineno")
                tracemalloc.stop()
                total = sum(d.size_diff for d in diff)
                top = diff[0] if diff else None
                where = (f"; largest: {top.size_diff / 1024:+.1f} KiB in {top.count_diff:+d} "
                         f"blocks at {top.traceback[0]}" if top else "")
                print(f"  {name:<16} Python allocations {total / 1024:+.1f} KiB "
                      f"({total / args.cycles:+.0f} B/cycle){where}")
            print(f"  {name:<16} VmRSS before {before:8.1f} MiB, after {after:8.1f} MiB: "
                  f"{after - before:+.2f} MiB over {args.cycles} cycles "
                  f"({(after - before) * 1024 / args.cycles:+.1f} KiB/cycle), "
                  f"{wall / args.cycles * 1e3:.1f} ms/cycle")
            sys.stdout.flush()
    print(f"  peak RSS (ru_maxrss): {peak_rss_mib():.1f} MiB")


def soak_runs(args: argparse.Namespace) -> None:
    from cranefmu.cosim.config import load_config
    from cranefmu.cosim.master import simulate_system

    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else None
    scenario = load_config(REFERENCE, {"stop": args.run_stop, "simulation.decimation": 100},
                           fmu_dir=fmu_dir)
    print(f"runs: {args.runs} master runs of the reference scenario, {args.run_stop:g} s "
          "each, in one process")
    simulate_system(scenario.system)  # warm-up: imports, first-instance costs
    first = rss_mib()
    print(f"  after the warm-up run: VmRSS {first:.1f} MiB")
    t = time.perf_counter()
    for i in range(1, args.runs + 1):
        simulate_system(scenario.system)
        if i % 10 == 0 or i == args.runs:
            print(f"  after run {i:4d}: VmRSS {rss_mib():.1f} MiB")
            sys.stdout.flush()
    last = rss_mib()
    print(f"  growth {last - first:+.2f} MiB over {args.runs} runs "
          f"({(last - first) * 1024 / args.runs:+.1f} KiB/run), "
          f"{(time.perf_counter() - t) / args.runs:.2f} s/run")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mode", choices=("run", "leak", "runs", "both", "all"), default="all",
                   help="both = leak + run; all = leak + runs + run")
    p.add_argument("--hours", type=float, default=1.0, help="simulated hours per run")
    p.add_argument("--step", type=float, default=0.01, help="communication step, s")
    p.add_argument("--repeats", type=int, default=2, help="runs in one process")
    p.add_argument("--sample", type=float, default=2.0, help="RSS sampling period, s (wall)")
    p.add_argument("--measure-only", type=float, default=0.0, metavar="SECONDS",
                   help="one short run of this many simulated seconds instead of --hours")
    p.add_argument("--cycles", type=int, default=200, help="instantiate/free cycles per FMU")
    p.add_argument("--warmup", type=int, default=10, help="warm-up cycles per FMU")
    p.add_argument("--leak-steps", type=int, default=10, help="doStep calls per cycle")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="leak mode: the FMI 2.0 or the FMI 3.0 FMUs")
    p.add_argument("--tracemalloc", action="store_true",
                   help="leak mode: also trace Python-level allocations")
    p.add_argument("--runs", type=int, default=50, help="master runs in runs mode")
    p.add_argument("--run-stop", type=float, default=2.0, help="stop time of each run, s")
    p.add_argument("--fmu-dir", default=None, help="folder with the built FMUs (default fmus/)")
    args = p.parse_args(argv)
    if args.mode in ("leak", "both", "all"):
        soak_leak(args)
    if args.mode in ("runs", "all"):
        soak_runs(args)
    if args.mode in ("run", "both", "all"):
        soak_run(args)
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
