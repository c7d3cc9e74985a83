"""Co-simulation master for FMI 2.0 and FMI 3.0 co-simulation FMUs (mixed freely; FMI 3.0
in :mod:`cranefmu.cosim.fmi3slave`), built on fmpy: the run.

A :class:`~cranefmu.cosim.system.System` lists FMU instances, connections and the master
settings; :func:`simulate_system` checks it (:func:`~cranefmu.cosim.checks.check_system`),
runs it and returns :class:`~cranefmu.cosim.results.Results`. This module also re-exports
the master's public names, so ``from cranefmu.cosim.master import System, simulate_system``
is all a caller needs.

Stepping (communication step ``h``, points ``t_k = start + k h``)
    *Gauss-Seidel*: FMUs step one after another in the stepping order
    (:mod:`cranefmu.cosim.ordering`); each sets its inputs from the latest outputs, i.e.
    those of FMUs already stepped to ``t_k + h`` in this step and those of the others at
    ``t_k``. *Jacobi*: every FMU sets its inputs from the outputs at ``t_k``, then all
    step; a signal passing through ``n`` FMUs arrives ``n`` steps later instead of up to
    ``n - 1``.

Initialisation
    instantiate, setupExperiment (FMI 3.0: start and stop go to enterInitializationMode),
    parameters and start values, enterInitializationMode,
    outputs of every FMU, then ``init_passes`` passes in stepping order of (inputs <- the
    outputs they are connected to, read outputs), exitInitializationMode, read outputs.

Failures (:mod:`cranefmu.cosim.failure`)
    Any FMI status other than OK/warning, an exception, a ``doStep`` call exceeding
    ``step_timeout`` of wall time or Ctrl-C stops the run. Everything recorded so far is
    written to ``out_dir`` (results.csv, results.npz, error.json) when given, every instance
    is terminated (when FMI allows it) and freed, and :class:`CoSimulationError` is raised.
    The timeout is checked after ``doStep`` returns (no thread is killed); an FMU that never
    returns is not caught by it.

Hooks
    ``observers`` (:mod:`cranefmu.cosim.observers`) see the run start, progress and finish;
    ``slave_factory`` (:mod:`cranefmu.cosim.slave`) creates the instances, so a subclass of
    :class:`~cranefmu.cosim.slave.Slave` can wrap every FMI call. Neither adds work to a
    communication step.
"""

from __future__ import annotations

import hashlib
import signal
import time as _time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .checks import (
    check_parameters,
    check_system,
    model_variables,
    read_model_description,
    resolve_connections,
)
from .failure import CoSimulationError, make_failure, write_outputs
from .fmi3slave import make_slave
from .fmi3types import instantiation_token
from .observers import Observer, ProgressBar, interactive
from .ordering import stepping_order
from .results import Results
from .slave import CallFailed, Port, Slave, SlaveFactory, extracted_folder, make_getter, make_setter
from .system import (
    EXCHANGE_TYPES,
    CheckedSystem,
    Connection,
    FmuSpec,
    System,
    SystemDefinitionError,
)

__all__ = [
    "CheckedSystem", "CoSimulationError", "Connection", "FmuSpec", "Observer", "ProgressBar",
    "Slave", "System", "SystemDefinitionError", "check_parameters", "check_system",
    "read_model_description", "resolve_connections", "simulate_system", "stepping_order",
    "write_outputs",
]

#: Rows added to the record buffer at a time.
_CHUNK = 4096
#: Observers hear about progress this many times per run (at most).
_PROGRESS_TICKS = 200


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class _Interrupt:
    """SIGINT handler that sets a flag, so Ctrl-C never raises inside an FMU's own code."""

    def __init__(self) -> None:
        self.flag = False
        self._old: Any = None
        self.installed = False

    def __enter__(self) -> _Interrupt:
        import threading

        if threading.current_thread() is threading.main_thread():
            self._old = signal.getsignal(signal.SIGINT)
            signal.signal(signal.SIGINT, self._handle)
            self.installed = True
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        if self.flag:  # a second Ctrl-C while stopping: give up politely
            raise KeyboardInterrupt
        self.flag = True

    def __exit__(self, *exc: Any) -> None:
        if self.installed:
            signal.signal(signal.SIGINT, self._old)


class _Run:
    """One run of a checked system: value vector, instances, ports and the record buffer.

    Every exchanged or recorded variable has a slot in ``values`` (float64). Per instance
    and FMI type there is one batch get of the connected outputs (every step), one of the
    record-only variables (recording steps only) and one batch set of the connected inputs.
    Real outputs of one instance occupy contiguous slots, so they are read straight into
    ``values`` without a copy.
    """

    def __init__(self, chk: CheckedSystem, slave_factory: SlaveFactory) -> None:
        system = chk.system
        self.system = system
        self.slave_factory = slave_factory
        self.mds: dict[str, Any] = chk.mds
        self.conns: list[Connection] = chk.connections
        self.order: list[str] = chk.order
        self.record: list[str] = chk.record
        self.h = float(system.step)
        self.t0 = float(system.start)
        self.n_steps = max(1, int(round((system.stop - self.t0) / self.h)))
        if abs(self.t0 + self.n_steps * self.h - system.stop) > 1e-9 * max(1.0,
                                                                          abs(system.stop)):
            raise SystemDefinitionError(
                f"stop - start = {system.stop - self.t0!r} s is not a whole number of steps "
                f"of {self.h!r} s")
        self.t = self.t0
        self.phase = "initialisation"
        self.meta: dict[str, Any] = {
            "algorithm": system.algorithm, "order": self.order, "step": self.h,
            "start": self.t0, "stop": float(system.stop), "decimation": system.decimation,
            "step_timeout": system.step_timeout,
            "fmus": [{"name": f.name, "path": str(Path(f.path).resolve()),
                      "sha256": _sha256(Path(f.path)), "model_name": self.mds[f.name].modelName,
                      "guid": instantiation_token(self.mds[f.name]),
                      "parameters": dict(f.parameters)}
                     for f in system.fmus],
            "connections": [str(c) for c in self.conns],
            "unconnected_inputs": chk.unconnected,
            "status": "running",
        }
        connected: dict[str, list[str]] = {n: [] for n in self.order}
        for c in self.conns:
            if c.src_var not in connected[c.src_inst]:
                connected[c.src_inst].append(c.src_var)
        rec_only: dict[str, list[str]] = {n: [] for n in self.order}
        for ref in self.record:
            inst, var = ref.split(".", 1)
            if var not in connected[inst] and var not in rec_only[inst]:
                rec_only[inst].append(var)
        self.slot: dict[tuple[str, str], int] = {}
        for group in (connected, rec_only):
            for inst in self.order:
                vs = model_variables(self.mds[inst])
                for typ in EXCHANGE_TYPES:
                    for var in group[inst]:
                        if vs[var].type == typ:
                            self.slot[(inst, var)] = len(self.slot)
        self.connected, self.rec_only = connected, rec_only
        self.values = np.zeros(len(self.slot), dtype=np.float64)
        self.rec_idx = np.array([self.slot[tuple(r.split(".", 1))] for r in self.record],
                                dtype=np.intp)
        self.blocks: list[tuple[np.ndarray, np.ndarray]] = []
        self.block = np.empty((_CHUNK, len(self.record)))
        self.block_t = np.empty(_CHUNK)
        self.filled = 0
        self.slaves: dict[str, Slave] = {}
        self.wall0 = _time.perf_counter()

    # -- set-up -------------------------------------------------------------------------

    def open(self) -> None:
        """Extract, instantiate, set parameters, build the ports."""
        specs = {f.name: f for f in self.system.fmus}
        unz: dict[str, str] = {}
        for spec in self.system.fmus:
            key = str(Path(spec.path).resolve())
            if key not in unz:
                unz[key] = extracted_folder(key)
        for name in self.order:
            self.slaves[name] = self.slave_factory(specs[name], self.mds[name],
                                       unz[str(Path(specs[name].path).resolve())])
        for name in self.order:
            self.slaves[name].instantiate(self.t0, float(self.system.stop))
        for name in self.order:
            self.slaves[name].set_parameters()
        self.gets: dict[str, tuple[Callable[[], None], ...]] = {}
        self.rec_gets: dict[str, tuple[Callable[[], None], ...]] = {}
        self.puts: dict[str, tuple[Callable[[], None], ...]] = {}
        for name in self.order:
            s = self.slaves[name]
            vs = s.vars
            gets, rec_gets, puts = [], [], []
            for typ in EXCHANGE_TYPES:
                for group, target in ((self.connected, gets), (self.rec_only, rec_gets)):
                    out = [v for v in group[name] if vs[v].type == typ]
                    if out:
                        p = Port(s, typ, [vs[v].valueReference for v in out],
                                  [self.slot[(name, v)] for v in out], self.values, False)
                        target.append(make_getter(p))
                ins = [c for c in self.conns if c.dst_inst == name and vs[c.dst_var].type == typ]
                if ins:
                    p = Port(s, typ, [vs[c.dst_var].valueReference for c in ins], [],
                              self.values, True)
                    src = np.array([self.slot[(c.src_inst, c.src_var)] for c in ins],
                                   dtype=np.intp)
                    puts.append(make_setter(p, src))
            self.gets[name], self.rec_gets[name], self.puts[name] = (
                tuple(gets), tuple(rec_gets), tuple(puts))

    def initialise(self) -> None:
        """Initialisation mode with the initial output exchange (module docstring)."""
        order = self.order
        for name in order:
            self.slaves[name].enter_init()
        for name in order:
            for g in self.gets[name]:
                g()
        for _ in range(self.system.init_passes):
            for name in order:
                for put in self.puts[name]:
                    put()
                for g in self.gets[name]:
                    g()
        for name in order:
            for put in self.puts[name]:
                put()
            self.slaves[name].exit_init()
        for name in order:
            for g in self.gets[name]:
                g()
        self.phase = "step"
        self._record(self.t0)

    # -- recording ----------------------------------------------------------------------

    def _record(self, t: float) -> None:
        for name in self.order:
            for g in self.rec_gets[name]:
                g()
        if self.filled == _CHUNK:
            self.blocks.append((self.block_t.copy(), self.block.copy()))
            self.filled = 0
        self.block_t[self.filled] = t
        self.block[self.filled] = self.values[self.rec_idx]
        self.filled += 1

    def results(self, status: str) -> Results:
        """What has been recorded so far."""
        parts = [*self.blocks, (self.block_t[:self.filled], self.block[:self.filled])]
        tt = np.concatenate([p[0] for p in parts])
        data = np.concatenate([p[1] for p in parts]) if parts else np.empty((0, 0))
        meta = dict(self.meta)
        meta["status"] = status
        meta["wall_time_s"] = _time.perf_counter() - self.wall0
        meta["simulated_time_s"] = float(tt[-1] - self.t0) if len(tt) else 0.0
        return Results(tt, self.record, data.reshape(len(tt), len(self.record)), meta)

    # -- stepping -----------------------------------------------------------------------

    def step_all(self, interrupt: _Interrupt, observers: Sequence[Observer]) -> None:
        """Every communication step from start to stop (raises CallFailed on failure)."""
        h, t0, dec, n_steps = self.h, self.t0, self.system.decimation, self.n_steps
        timeout = self.system.step_timeout
        gauss_seidel = self.system.algorithm == "gauss-seidel"
        plan = [(self.slaves[n].do_step_call, self.slaves[n].fmu.component, self.slaves[n],
                 self.puts[n], self.gets[n]) for n in self.order]
        all_puts = tuple(p for n in self.order for p in self.puts[n])
        all_gets = tuple(g for n in self.order for g in self.gets[n])
        tick = max(1, n_steps // _PROGRESS_TICKS)
        notify = tuple(observers) or None
        for k in range(n_steps):
            t = t0 + k * h  # not accumulated: no drift over millions of steps
            self.t = t
            if not gauss_seidel:
                for put in all_puts:
                    put()
            for do_step, comp, slave, puts, gets in plan:
                if gauss_seidel:
                    for put in puts:
                        put()
                if timeout is None:
                    st = do_step(comp, t, h, 1)
                else:
                    # Measured after the call returns: no thread is killed mid-call.
                    w = _time.perf_counter()
                    st = do_step(comp, t, h, 1)
                    w = _time.perf_counter() - w
                    if w > timeout and st <= 1:
                        raise CallFailed(slave, "timeout", None,
                                         f"{slave.DO_STEP} took {w:.3g} s of wall time "
                                         f"(step_timeout {timeout:g} s)")
                if st > 1:
                    slave.check(slave.DO_STEP, st)
                if gauss_seidel:
                    for g in gets:
                        g()
            if not gauss_seidel:
                for g in all_gets:
                    g()
            kk = k + 1
            if kk % dec == 0 or kk == n_steps:
                self._record(t0 + kk * h)
            if notify is not None and kk % tick == 0:
                for o in notify:
                    o.steps_done(kk, t0 + kk * h)
            if interrupt.flag:  # after recording: the step it stopped after is kept
                self.t = t0 + kk * h
                raise CallFailed(None, "interrupted", None, "interrupted (Ctrl-C)")

    def close(self) -> None:
        for name in reversed(self.order):
            if name in self.slaves:
                self.slaves[name].close()


def simulate_system(system: System, *, out_dir: Path | None = None,
                    progress: bool = False, observers: Sequence[Observer] = (),
                    slave_factory: SlaveFactory = make_slave) -> Results:
    """Run ``system`` from ``start`` to ``stop``.

    Args:
        system: FMUs, connections and master settings.
        out_dir: When given, results.csv / results.npz (and error.json on failure) go here.
        progress: Show a progress bar (:class:`ProgressBar`; only when
            :func:`~cranefmu.cosim.observers.interactive`).
        observers: Further observers of the run (module docstring, "Hooks").
        slave_factory: Creates each instance: ``(spec, model description, extraction
            folder) -> Slave``; the default gives FMI 2.0 and FMI 3.0 FMUs their slave
            (:func:`cranefmu.cosim.fmi3slave.make_slave`).

    Returns:
        The recorded results; ``meta`` holds the settings, FMU paths and sha256, the
        connections, unconnected inputs, wall time and status.

    Raises:
        SystemDefinitionError: The system is inconsistent (nothing was run).
        CoSimulationError: The run stopped early (``partial`` holds what was recorded).
    """
    run = _Run(check_system(system), slave_factory)
    watchers = [*observers, *([ProgressBar()] if progress and interactive() else [])]
    failure: CoSimulationError | None = None
    try:
        with _Interrupt() as interrupt:
            try:
                run.open()
                run.initialise()
                for o in watchers:
                    o.run_started(run.n_steps, run.meta)
                run.step_all(interrupt, watchers)
            except CallFailed as exc:
                failure = _failure(exc, run)
            except KeyboardInterrupt:
                failure = _failure(CallFailed(None, "interrupted", None,
                                              "interrupted (Ctrl-C)"), run)
            except Exception as exc:  # a broken FMU binary, an fmpy or a master problem
                failure = _failure(CallFailed(None, "master", None,
                                              f"{type(exc).__name__}: {exc}"), run)
                failure.log.append(traceback.format_exc())
    finally:
        run.close()
        status = "ok" if failure is None else "interrupted" if failure.interrupted else "failed"
        for o in watchers:
            o.run_finished(status)
    if failure is not None:
        assert failure.partial is not None
        if out_dir is not None:
            write_outputs(failure.partial, Path(out_dir), failure)
        raise failure
    res = run.results("ok")
    if out_dir is not None:
        write_outputs(res, Path(out_dir))
    return res


def _failure(exc: CallFailed, run: _Run) -> CoSimulationError:
    partial = run.results("interrupted" if exc.call == "interrupted" else "failed")
    return make_failure(exc, float(run.t), run.phase != "step", partial)
