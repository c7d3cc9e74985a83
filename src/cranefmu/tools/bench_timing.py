"""Timing a co-simulation run for ``cranefmu bench`` (:mod:`cranefmu.tools.bench`).

CPU and wall time of a plain run, of one with every FMI call timed through the master's
slave-factory hook (:func:`timed_slave_factory`, the timing wrappers' own cost measured
and removed), of libcosim's run of the same system, and a cProfile listing of one run.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..cosim.master import FmuSpec, Slave, System, simulate_system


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
