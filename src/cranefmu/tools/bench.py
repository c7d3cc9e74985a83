"""Benchmarks of the co-simulation (``cranefmu bench``): prints figures, asserts nothing.

Measured in one run, for a scenario config (default ``sim_configs/reference_xyz.toml``):

* **doStep cost per FMU**: wall time inside each instance's ``fmi2DoStep`` per
  communication step, and inside its ``fmi2Get*/fmi2Set*`` calls, through fmpy's ctypes
  bindings as the master calls them.
* **master overhead**: ``(T_wall - T_fmu) / T_wall``, where ``T_fmu`` is the time spent inside
  every FMI call (instantiate ... free) and ``T_wall`` the wall time of
  :func:`cranefmu.cosim.master.simulate_system`. The calls are timed through the master's
  slave-factory hook (:func:`timed_slave_factory`: a Slave subclass whose ctypes entry points
  are wrapped); the wrappers' own cost is measured against an empty callable and removed
  from ``T_wall``.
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
  workers on a 4 x 4 grid over load mass and rope length (:func:`monte_carlo_rate`).
* **memory**: resident set size per FMU instance (:func:`instance_rss`, a fresh process).
* optionally a cProfile listing of one run (``--profile``).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

from ..build.bundle import ENTRY_PRELUDE
from ..cosim.master import FmuSpec, Slave, System, read_model_description, simulate_system
from ..runtime.errors import CraneError

DEFAULT_CONFIG = Path("sim_configs/reference_xyz.toml")


def ships_compiled(fmu: Path | str) -> bool:
    """Whether the FMU file ships the compiled runtime (extension modules of the bundle)."""
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        return any(n.startswith("resources/cranefmu_") and n.endswith((".so", ".pyd"))
                   for n in z.namelist())


# -- timing of FMI calls ---------------------------------------------------------------------


class CallTimes:
    """Accumulated wall time (s) and call count per instance and call kind."""

    def __init__(self) -> None:
        self.acc: dict[tuple[str, str], list[float]] = {}

    def slot(self, inst: str, kind: str) -> list[float]:
        """The ``[seconds, calls]`` accumulator of one instance and kind."""
        return self.acc.setdefault((inst, kind), [0.0, 0])

    def total(self, kind: str | None = None) -> float:
        """Seconds inside FMI calls (of one kind, or all)."""
        return sum(v[0] for (_, k), v in self.acc.items() if kind is None or k == kind)

    def calls(self) -> int:
        """Number of timed calls."""
        return int(sum(v[1] for v in self.acc.values()))


#: Clock of the call timing: CPU time of the calling thread, which runs the master and (in
#: process, through pythonfmu) the FMUs' code, so other load on the machine does not count.
CLOCK = time.thread_time


def _timed(fn: Callable[..., Any], acc: list[float]) -> Callable[..., Any]:
    pc = CLOCK

    def call(*args: Any) -> Any:
        t0 = pc()
        r = fn(*args)
        acc[0] += pc() - t0
        acc[1] += 1
        return r
    return call


def wrapper_cost(n: int = 200_000) -> tuple[float, float]:
    """What one timing wrapper adds to a call, in s: ``(to the wall time, to the timed
    interval)``, measured around an empty callable (best of three)."""
    acc = [0.0, 0]

    def nop(*a: Any) -> int:
        return 0
    w = _timed(nop, acc)
    pc = CLOCK
    best = (math.inf, math.inf)
    for _ in range(3):
        t0 = pc()
        for _ in range(n):
            nop(1, 2, 3, 4)
        t_plain = pc() - t0
        acc[0] = 0.0
        t0 = pc()
        for _ in range(n):
            w(1, 2, 3, 4)
        t_wrapped = pc() - t0
        best = min(best, ((t_wrapped - t_plain) / n, max(0.0, (acc[0] - t_plain) / n)))
    return max(0.0, best[0]), best[1]


def timed_slave_factory(times: CallTimes) -> type[Slave]:
    """A slave factory for :func:`~cranefmu.cosim.master.simulate_system` that times every
    FMI call of the run into ``times``: doStep, get and set per step, and the set-up calls
    (instantiate, parameters, initialisation, terminate/free) as ``"setup"``."""

    class TimedSlave(Slave):
        def __init__(self, spec: FmuSpec, md: Any, unzipdir: str) -> None:
            super().__init__(spec, md, unzipdir)
            n = spec.name
            self.do_step_call = _timed(self.do_step_call, times.slot(n, "doStep"))
            self.get_calls = {k: _timed(f, times.slot(n, "get"))
                              for k, f in self.get_calls.items()}
            self.set_calls = {k: _timed(f, times.slot(n, "set"))
                              for k, f in self.set_calls.items()}

        def _setup(self, fn: Callable[..., Any], *args: Any) -> Any:
            acc = times.slot(self.name, "setup")
            t0 = CLOCK()
            try:
                return fn(*args)
            finally:
                acc[0] += CLOCK() - t0
                acc[1] += 1

        def instantiate(self, start: float, stop: float) -> None:
            self._setup(super().instantiate, start, stop)

        def set_parameters(self) -> None:
            self._setup(super().set_parameters)

        def enter_init(self) -> None:
            self._setup(super().enter_init)

        def exit_init(self) -> None:
            self._setup(super().exit_init)

        def close(self) -> None:
            self._setup(super().close)

    return TimedSlave


# -- systems ---------------------------------------------------------------------------------


#: Signals recorded in the benchmark runs (all tools record the same, few columns).
BENCH_RECORD = ("x_load", "y_load", "z_load", "x_ref", "y_ref", "z_ref")


def load_system(config: Path, step: float | None = None, stop: float | None = None,
                fmu_dir: Path | None = None) -> System:
    """The master :class:`~cranefmu.cosim.master.System` of a scenario config, with optional step
    (s), stop time (s) and FMU folder (``fmu_dir`` of :func:`cranefmu.cosim.config.load_config`),
    recording only :data:`BENCH_RECORD` (where present)."""
    from ..cosim.config import load_config

    system = load_config(config, fmu_dir=fmu_dir).system
    changes: dict[str, Any] = {}
    if step is not None:
        changes["step"] = step
    if stop is not None:
        h = step or system.step
        changes["stop"] = system.start + round((stop - system.start) / h) * h
    record = [f"{f.name}.{v.name}" for f in system.fmus
              for v in read_model_description(f.path).modelVariables
              if v.causality == "output" and v.name in BENCH_RECORD]
    if record:
        changes["record"] = record
    return replace(system, **changes)


_TRIVIAL_TEMPLATE = '''"""Trivial stand-in for {model}: same variables, no work (bench floor)."""
''' + ENTRY_PRELUDE + '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String  # noqa: E402
from pythonfmu.enums import Fmi2Initial  # noqa: E402

PARAMS = {params!r}
STRINGS = {strings!r}
INPUTS = {inputs!r}
OUTPUTS = {outputs!r}


class {cls}(Fmi2Slave):
    """Declares {model}'s variables; do_step does nothing."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for n, v in PARAMS.items():
            setattr(self, n, v)
            self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable), nested=False)
        for n, v in STRINGS.items():
            setattr(self, n, v)
            self.register_variable(String(n, causality=Fmi2Causality.parameter,
                                          variability=Fmi2Variability.fixed), nested=False)
        for n in INPUTS:
            setattr(self, n, 0.0)
            self.register_variable(Real(n, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous), nested=False)
        for n in OUTPUTS:
            setattr(self, n, 0.0)
            self.register_variable(Real(n, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact), nested=False)

    def do_step(self, current_time, step_size):
        return True
'''


def trivial_system(system: System, out_dir: Path) -> System:
    """``system`` with every FMU replaced by a trivial pythonfmu FMU of the same variables.

    Args:
        system: A master System.
        out_dir: Folder for the generated sources and FMUs.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    built: dict[str, Path] = {}
    fmus = []
    for f in system.fmus:
        key = str(Path(f.path).resolve())
        if key not in built:
            md = read_model_description(key)
            model = md.coSimulation.modelIdentifier
            cls = f"Trivial{model}"
            real = [v for v in md.modelVariables if v.type == "Real"]
            src = _TRIVIAL_TEMPLATE.format(
                model=model, cls=cls,
                params={v.name: float(v.start or 0.0) for v in real
                        if v.causality == "parameter"},
                strings={v.name: str(v.start or "") for v in md.modelVariables
                         if v.type == "String" and v.causality == "parameter"},
                inputs=[v.name for v in real if v.causality == "input"],
                outputs=[v.name for v in real if v.causality == "output"])
            script = out_dir / f"{cls}.py"
            script.write_text(src)
            # A separate process: after an FMU ran here, "pythonfmu" in sys.modules may be an
            # FMU's bundled copy, which lacks the builder's binaries.
            dest = out_dir / f"{cls}.fmu"
            subprocess.run(
                [sys.executable, "-c",
                 "import sys; from pythonfmu.builder import FmuBuilder; "
                 "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])", str(script), str(dest)],
                check=True, capture_output=True, cwd=out_dir)
            built[key] = dest
        fmus.append(replace(f, path=built[key]))
    return replace(system, fmus=fmus)


# -- measurements ----------------------------------------------------------------------------


def run_plain(system: System) -> tuple[float, float]:
    """Wall time and CPU time (s) of one :func:`~cranefmu.cosim.master.simulate_system` run.

    The CPU time (this process, all threads) is what the run costs on an idle core; the
    machine's other load only inflates the wall time.
    """
    c0, t0 = time.process_time(), time.perf_counter()
    simulate_system(system)
    return time.perf_counter() - t0, time.process_time() - c0


def run_timed(system: System) -> dict[str, Any]:
    """One run with every FMI call timed (CPU time of this thread, :data:`CLOCK`).

    Returns:
        ``{"wall", "fmu", "overhead_share", "steps", "per_instance": {inst: {kind: s/step}}}``;
        ``wall`` (the run's CPU time) and ``fmu`` are corrected for the timing wrappers' own
        cost.
    """
    times = CallTimes()
    cost, bias = wrapper_cost()
    t0 = CLOCK()
    simulate_system(system, slave_factory=timed_slave_factory(times))
    wall = CLOCK() - t0
    wall_corr = wall - cost * times.calls()
    fmu = times.total() - bias * times.calls()
    steps = int(round((system.stop - system.start) / system.step))
    per: dict[str, dict[str, float]] = {}
    for (inst, kind), (sec, _n) in times.acc.items():
        sec -= bias * _n
        per.setdefault(inst, {})[kind] = sec / steps if kind != "setup" else sec
    return {"wall": wall_corr, "wall_raw": wall, "fmu": fmu,
            "overhead_share": (wall_corr - fmu) / wall_corr, "steps": steps,
            "per_instance": per, "wrapper_cost": cost, "calls": times.calls()}


def run_libcosim(system: System) -> tuple[float, float]:
    """Wall and CPU time (s) of the same system exported as SSP
    (:func:`cranefmu.cosim.ssp.export_ssp`) and run by libcosim
    (:func:`cranefmu.cosim.osp.simulate_ssp_libcosim`, Jacobi), loading included."""
    from ..cosim.osp import simulate_ssp_libcosim
    from ..cosim.ssp import export_ssp

    with tempfile.TemporaryDirectory(prefix="cranefmu_bench_ssp_") as tmp:
        ssp = export_ssp(system, Path(tmp) / "bench.ssp")
        c0, t0 = time.process_time(), time.perf_counter()
        simulate_ssp_libcosim(ssp, record=system.record, step=system.step, stop=system.stop)
        return time.perf_counter() - t0, time.process_time() - c0


def sweep_throughput(config: Path, stop: float, n_variants: int = 6,
                     fmu_dir: Path | None = None) -> dict[int, dict[str, float]]:
    """A small sweep (load masses) with 1 and 2 local workers.

    Returns:
        workers -> ``{"rate"``: variants per second of wall time, ``"cpu_share"``: CPU time
        of the variants / their wall time (1 = never waited for a CPU)``}``.
    """
    from ..sweep import load_sweep, run_sweep

    out: dict[int, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix="cranefmu_bench_sweep_") as tmp:
        tmpd = Path(tmp)
        sweep = tmpd / "bench_sweep.toml"
        sweep.write_text(
            f'[sweep]\nbase = "{Path(config).resolve().as_posix()}"\nstop = {stop!r}\n'
            f"[grid]\n\"plant.m_load\" = {{linspace = [1000.0, 4000.0, {n_variants}]}}\n")
        spec = load_sweep(sweep)
        if fmu_dir is not None:
            spec = replace(spec, fixed={**spec.fixed, "fmu_dir": str(Path(fmu_dir).resolve())})
        for workers in (1, 2):
            t0 = time.perf_counter()
            outcome = run_sweep(spec, tmpd / f"w{workers}", workers=workers, progress=False)
            wall = time.perf_counter() - t0
            bad = [r["error"] for r in outcome.records.values() if r["status"] != "ok"]
            if bad:
                raise CraneError(f"benchmark sweep variant failed: {bad[0]}")
            recs = outcome.records.values()
            out[workers] = {"rate": len(outcome.records) / wall,
                            "cpu_share": sum(r["cpu_s"] for r in recs)
                            / sum(r["wall_s"] for r in recs)}
    return out


def monte_carlo_rate(config: Path, fmu_dir: Path | None = None, workers: int = 2,
                     grid: int = 4) -> dict[str, float]:
    """Variants per minute (wall time) of the whole scenario ``config`` (its own stop time)
    with ``workers`` local worker processes on a ``grid x grid`` grid over the load mass
    (100 ... 5100 kg) and the rope length (0.5 ... 5 m, the sweep's ``rope_length``).

    Returns:
        ``{"variants", "wall", "per_minute", "cpu_share"}`` (cpu_share as in
        :func:`sweep_throughput`).
    """
    from ..sweep import load_sweep, run_sweep

    with tempfile.TemporaryDirectory(prefix="cranefmu_bench_mc_") as tmp:
        tmpd = Path(tmp)
        sweep = tmpd / "bench_mc.toml"
        sweep.write_text(
            f'[sweep]\nbase = "{Path(config).resolve().as_posix()}"\n'
            f'[grid]\n"plant.m_load" = {{linspace = [100.0, 5100.0, {grid}]}}\n'
            f"rope_length = {{linspace = [0.5, 5.0, {grid}]}}\n")
        spec = load_sweep(sweep)
        if fmu_dir is not None:
            spec = replace(spec, fixed={**spec.fixed, "fmu_dir": str(Path(fmu_dir).resolve())})
        t0 = time.perf_counter()
        outcome = run_sweep(spec, tmpd / "out", workers=workers, progress=False)
        wall = time.perf_counter() - t0
        recs = list(outcome.records.values())
        bad = [r["error"] for r in recs if r["status"] != "ok"]
        if bad:
            raise CraneError(f"Monte Carlo benchmark variant failed: {bad[0]}")
        return {"variants": len(recs), "wall": wall, "per_minute": 60.0 * len(recs) / wall,
                "cpu_share": sum(r["cpu_s"] for r in recs) / sum(r["wall_s"] for r in recs)}


_RSS_CODE = """
import json, sys
from cranefmu.cosim.slave import extracted_folder
from cranefmu.cosim.checks import read_model_description
from cranefmu.cosim.system import FmuSpec
from cranefmu.cosim.slave import Slave

def rss():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0

out = {}
for path in sys.argv[1:]:
    md = read_model_description(path)
    folder = extracted_folder(path)
    before = rss()
    sizes = []
    for k in range(2):
        s = Slave(FmuSpec(f"{md.modelName}_{k}", path), md, folder)
        s.instantiate(0.0, 1.0)
        s.enter_init()
        s.exit_init()
        sizes.append(rss())
    out[md.modelName] = [sizes[0] - before, sizes[1] - sizes[0]]
print(json.dumps(out))
"""


def instance_rss(paths: Sequence[Path]) -> dict[str, tuple[float, float]]:
    """Resident set size [MiB] an FMU instance adds, measured in a fresh process: model
    name -> ``(first instance, incl. its library and imports; a second instance)``, each
    instantiated and initialised. The
    FMUs are loaded in the order given (a later FMU of the same build shares the bundle's
    modules already imported)."""
    import json

    res = subprocess.run([sys.executable, "-c", _RSS_CODE, *map(str, paths)], check=True,
                         capture_output=True, text=True)
    return {k: (v[0], v[1]) for k, v in json.loads(res.stdout.strip().splitlines()[-1]).items()}


def profile_run(system: System, top: int = 20) -> str:
    """cProfile listing (by own time) of one run."""
    import cProfile
    import io
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    simulate_system(system)
    prof.disable()
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(top)
    return s.getvalue()


# -- command line ----------------------------------------------------------------------------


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
