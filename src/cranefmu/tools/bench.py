"""Benchmarks of the co-simulation (``cranefmu bench``): prints figures, asserts nothing.

This module runs the measurements and prints them; how a run is timed is
:mod:`.bench_timing`, what is run (systems, trivial stand-ins, memory) :mod:`.bench_systems`,
the sweep throughput :mod:`.bench_sweeps`.

Measured in one run, for a scenario config (default ``sim_configs/reference_xyz.toml``):

* **doStep cost per FMU**: wall time inside each instance's ``fmi2DoStep`` per
  communication step, and inside its ``fmi2Get*/fmi2Set*`` calls, through fmpy's ctypes
  bindings as the master calls them.
* **master overhead**: ``(T_wall - T_fmu) / T_wall``, where ``T_fmu`` is the time spent inside
  every FMI call (instantiate ... free) and ``T_wall`` the wall time of
  :func:`cranefmu.cosim.master.simulate_system`. The calls are timed through the master's
  slave-factory hook (:func:`~.bench_timing.timed_slave_factory`: a Slave subclass whose
  ctypes entry points are wrapped); the wrappers' own cost is measured against an empty
  callable and removed from ``T_wall``.
* **real-time factor** ``RTF = simulated time / wall time`` at each communication step asked
  for (default 1 ms and 5 ms), without timing wrappers; when the FMUs ship the compiled
  runtime, also that of an interpreted build of the same sources at the first step,
  alternating with them (best of three each).
* **libcosimpy**: the same system run by libcosim (through :mod:`cranefmu.cosim.osp` when
  present), as ``wall_libcosim / wall_ours``.
* **floor**: the same system and master loop over trivial pythonfmu FMUs with the same
  variables that do no work (built in a temporary folder), i.e. the cost of pythonfmu +
  fmpy + master alone.
* **per FMU against the floor**: each instance's cost per communication step (doStep plus
  its get/set calls) over that of its trivial stand-in with the same variables, in the
  same run (target <= 2).
* **sweep throughput**: a small sweep with 1 and with 2 local worker processes
  (variants per second and their ratio).
* **Monte Carlo throughput**: variants per minute of the whole scenario with 2 local
  workers on a 4 x 4 grid over load mass and rope length
  (:func:`~.bench_sweeps.monte_carlo_rate`).
* **memory**: resident set size per FMU instance (:func:`~.bench_systems.instance_rss`, a
  fresh process).
* optionally a cProfile listing of one run (``--profile``).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

from ..cosim.master import read_model_description
from .bench_sweeps import monte_carlo_rate, sweep_throughput
from .bench_systems import instance_rss, load_system, ships_compiled, trivial_system
from .bench_timing import profile_run, run_libcosim, run_plain, run_timed

DEFAULT_CONFIG = Path("sim_configs/reference_xyz.toml")


def bench(config: Path, steps: Sequence[float], stop: float | None, *, floor: bool = True,
          libcosim: bool = True, sweep: bool = True, monte_carlo: bool = True,
          memory: bool = True, profile: bool = False,
          fmu_dir: Path | None = None, compare_fmu_dirs: Sequence[Path] = (),
          interpreted: bool = True, sweep_variants: int = 12, sweep_stop: float = 16.0,
          out: TextIO = sys.stdout) -> dict[str, Any]:
    """Run every measurement and print the figures; return them as a dict.

    ``interpreted``: when the FMUs ship the compiled runtime, also time an interpreted
    build of the same models from this checkout (``cranefmu build --interpreted`` into a
    temporary folder), alternating with them. ``compare_fmu_dirs``: further builds to time.

    Times are CPU times unless called wall times: on a shared machine the wall time
    includes waiting for a CPU, the CPU time is what the run costs on an idle core.
    """
    fig: dict[str, Any] = {}

    def say(text: str = "") -> None:
        print(text, file=out, flush=True)

    h0 = steps[0]
    sys0 = load_system(config, step=h0, stop=stop, fmu_dir=fmu_dir)
    sim_t = sys0.stop - sys0.start
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    say(f"scenario {config}: {len(sys0.fmus)} FMUs, simulated {sim_t:g} s; load average "
        f"{load:.1f} on {os.cpu_count()} CPUs")
    run_plain(replace(sys0, stop=sys0.start + 10 * sys0.step))  # warm-up: imports, caches
    timed = run_timed(sys0)
    fig["timed"] = timed
    say(f"\nFMI call cost at h = {h0 * 1e3:g} ms (CPU per communication step, via fmpy "
        "ctypes as the master calls them):")
    say(f"  {'instance':<20}{'doStep µs':>11}{'get µs':>9}{'set µs':>9}{'setup ms':>10}")
    for inst, k in timed["per_instance"].items():
        say(f"  {inst:<20}{k.get('doStep', 0) * 1e6:>11.1f}{k.get('get', 0) * 1e6:>9.1f}"
            f"{k.get('set', 0) * 1e6:>9.1f}{k.get('setup', 0) * 1e3:>10.1f}")
    say(f"  run {timed['wall']:.3f} s CPU, inside FMI calls {timed['fmu']:.3f} s -> master "
        f"overhead {100 * timed['overhead_share']:.1f} % (target <= 15 %; timing-wrapper "
        f"cost {timed['wrapper_cost'] * 1e9:.0f} ns x {timed['calls']} calls removed)")

    compiled = fig["compiled"] = any(ships_compiled(f.path) for f in sys0.fmus)
    say("\nreal-time factor = simulated time / time (no timing wrappers), these FMUs: "
        + ("runtime compiled" if compiled else "runtime interpreted") + ":")
    fig["rtf"] = {}
    cpu: dict[float, float] = {}
    for h in steps:
        sysh = load_system(config, step=h, stop=stop, fmu_dir=fmu_dir)
        w, c = run_plain(sysh)
        cpu[h] = c
        span = sysh.stop - sysh.start
        fig["rtf"][h] = {"wall": span / w, "cpu": span / c}
        say(f"  h = {h * 1e3:g} ms: RTF {span / c:.1f} on CPU time ({c:.3f} s), "
            f"{span / w:.1f} on wall time ({w:.3f} s)"
            + ("  (target >= 20)" if math.isclose(h, 1e-3) else ""))

    others: list[tuple[str, Path]] = [(f"the FMUs of {d}", Path(d)) for d in compare_fmu_dirs]
    with tempfile.TemporaryDirectory(prefix="cranefmu_bench_interpreted_") as tmp:
        if interpreted and compiled:
            # The same sources built --interpreted: the compiled runtime's own gain.
            from ..build import build_all

            build_all(tmp, sorted({read_model_description(str(f.path)).modelName
                                   for f in sys0.fmus}), fmi_versions=(2,), compiled=False)
            others.insert(0, ("the interpreted build of these sources", Path(tmp)))
        for label, other in others:
            # Alternating with these FMUs so the machine's load hits both alike; best of 3.
            sys_o = load_system(config, step=h0, stop=stop, fmu_dir=other)
            run_plain(replace(sys_o, stop=sys_o.start + 10 * sys_o.step))
            c_this, c_other = cpu[h0], math.inf
            for _ in range(3):
                c_other = min(c_other, run_plain(sys_o)[1])
                c_this = min(c_this, run_plain(sys0)[1])
            fig.setdefault("compare", {})[label] = {"cpu": c_other, "cpu_this": c_this,
                                                    "rtf": sim_t / c_other,
                                                    "rtf_this": sim_t / c_this}
            say(f"  h = {h0 * 1e3:g} ms with {label}: RTF {sim_t / c_other:.1f} on CPU time "
                f"against {sim_t / c_this:.1f} with these (best of 3, alternating) -> these "
                f"are {c_other / c_this:.2f}x as fast")

    if libcosim:
        w_lc, c_lc = run_libcosim(sys0)
        c_jac = run_plain(replace(sys0, algorithm="jacobi"))[1]
        fig["libcosim"] = {"cpu": c_lc, "wall": w_lc, "ratio_gs": c_lc / cpu[h0],
                           "ratio_jacobi": c_lc / c_jac, "cpu_jacobi": c_jac}
        say(f"\nlibcosimpy (SSP export of the same system, h = {h0 * 1e3:g} ms, Jacobi): "
            f"{c_lc:.3f} s CPU ({w_lc:.3f} s wall); libcosim / ours = "
            f"{c_lc / cpu[h0]:.2f} against our Gauss-Seidel, {c_lc / c_jac:.2f} against our "
            f"Jacobi ({c_jac:.3f} s) (target >= 1)")

    if floor:
        with tempfile.TemporaryDirectory(prefix="cranefmu_bench_trivial_") as tmp:
            triv = trivial_system(sys0, Path(tmp))
            run_plain(replace(triv, stop=triv.start + 10 * triv.step))
            w, c = run_plain(triv)
            tt = run_timed(triv)
        fig["floor"] = {"cpu": c, "wall": w, "rtf": sim_t / c, "timed": tt}
        say(f"\nfloor (trivial pythonfmu FMUs, same variables and loop, h = {h0 * 1e3:g} ms): "
            f"{c:.3f} s CPU, RTF {sim_t / c:.1f}, {c / timed['steps'] * 1e6:.1f} µs per "
            f"communication step = {100 * c / cpu[h0]:.0f} % of the real system's CPU time")
        for inst, k in tt["per_instance"].items():
            say(f"  {inst:<20} doStep {k.get('doStep', 0) * 1e6:.1f} µs, get "
                f"{k.get('get', 0) * 1e6:.1f} µs, set {k.get('set', 0) * 1e6:.1f} µs")
        say(f"  master overhead with trivial FMUs: {100 * tt['overhead_share']:.1f} %")
        say("  each FMU against its trivial stand-in (CPU per communication step, doStep + "
            "get + set; target <= 2x):")
        fig["floor"]["ratio"] = {}
        for inst, k in timed["per_instance"].items():
            real = sum(k.get(c, 0.0) for c in ("doStep", "get", "set"))
            kt = tt["per_instance"].get(inst, {})
            triv = sum(kt.get(c, 0.0) for c in ("doStep", "get", "set"))
            ratio = real / triv if triv > 0 else math.inf
            fig["floor"]["ratio"][inst] = ratio
            say(f"    {inst:<18} {real * 1e6:7.1f} µs / {triv * 1e6:5.1f} µs = {ratio:5.2f}x "
                f"(doStep alone {k.get('doStep', 0.0) * 1e6:.1f} / "
                f"{kt.get('doStep', 0.0) * 1e6:.1f} µs)")

    if sweep:
        # Variants long enough that starting the worker processes (~1 s) is a small part.
        tp = sweep_throughput(config, sweep_stop, n_variants=sweep_variants, fmu_dir=fmu_dir)
        fig["sweep"] = tp
        say(f"\nsweep throughput ({sweep_variants} variants, stop {sweep_stop:g} s, wall time): "
            "1 worker "
            f"{tp[1]['rate']:.3f} variants/s, 2 workers {tp[2]['rate']:.3f} variants/s, "
            f"speed-up {tp[2]['rate'] / tp[1]['rate']:.2f}x (target >= 1.7x; "
            f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}); a variant got "
            f"the CPU {100 * tp[1]['cpu_share']:.0f} % of its wall time with 1 worker, "
            f"{100 * tp[2]['cpu_share']:.0f} % with 2 -> speed-up corrected for waiting "
            f"{tp[2]['rate'] / tp[2]['cpu_share'] / (tp[1]['rate'] / tp[1]['cpu_share']):.2f}x")

    if monte_carlo:
        mc = monte_carlo_rate(config, fmu_dir=fmu_dir)
        fig["monte_carlo"] = mc
        say(f"\nMonte Carlo throughput ({config.name} whole, {mc['variants']} variants: 4 x 4 "
            f"grid over load mass and rope length, 2 local workers): {mc['per_minute']:.1f} "
            f"variants per minute of wall time ({mc['wall']:.1f} s; target >= 60); a variant "
            f"got the CPU {100 * mc['cpu_share']:.0f} % of its wall time -> "
            f"{mc['per_minute'] / mc['cpu_share']:.1f} per minute with the 2 CPUs to itself")

    if memory:
        paths = list(dict.fromkeys(Path(f.path).resolve() for f in sys0.fmus))
        rss = instance_rss(paths)
        fig["rss"] = rss
        say("\nmemory (resident set size an instance adds, fresh process, FMUs loaded in "
            "this order):")
        for model, (first, again) in rss.items():
            say(f"  {model:<20} first instance {first:6.1f} MiB (library, interpreter state, "
                f"imports), another one {again:5.2f} MiB")

    if profile:
        say("\ncProfile of one run (by own time):")
        say(profile_run(sys0))
    return fig
