"""Co-simulation master for FMI 2.0 co-simulation FMUs, built on fmpy.

A :class:`System` lists FMU instances (:class:`FmuSpec`), connections and the master
settings; :func:`simulate_system` runs it and returns :class:`~cranefmu.results.Results`.

Connections
    Automatic: an output feeds every input of the same name in *other* instances (an input
    fed by two outputs of that name is an error naming both). Explicit ``"a.x" -> "b.y"``
    entries override the automatic ones for the same input. Every connection is checked for
    existence, causality (output -> input) and type. Unconnected inputs keep their start
    values; they are listed in ``meta["unconnected_inputs"]``.

Stepping (communication step ``h``, points ``t_k = start + k h``)
    *Gauss-Seidel*: FMUs step one after another; each sets its inputs from the latest
    outputs, i.e. those of FMUs already stepped to ``t_k + h`` in this step and those of the
    others at ``t_k``. The default order is derived from the connection graph: strongly
    connected components (loops) in topological order, sources first; inside a loop the FMU
    with the fewest inputs fed from inside that loop goes first (ties by instance name), it
    is removed and the rest of the loop is ordered the same way. For trajectory -> plant ->
    controller this steps trajectory, plant, controller: the controller reads the
    measurement and reference of ``t_k + h`` and its command acts in the next step without
    an extra delay (docs/ARCHITECTURE.md, "Timing in a loop").
    *Jacobi*: every FMU sets its inputs from the outputs at ``t_k``, then all step; a
    signal passing through ``n`` FMUs arrives ``n`` steps later instead of up to ``n - 1``.

Initialisation
    instantiate, setupExperiment, parameters and start values, enterInitializationMode,
    outputs of every FMU, then ``init_passes`` passes in stepping order of (inputs <- the
    outputs they are connected to, read outputs), exitInitializationMode, read outputs.

Failures
    Any FMI status other than OK/warning, an exception, a ``doStep`` call exceeding
    ``step_timeout`` of wall time or Ctrl-C stops the run. Everything recorded so far is
    written to ``out_dir`` (results.csv, results.npz, error.json) when given, every instance
    is terminated (when FMI allows it) and freed, and :class:`CoSimulationError` is raised.
    The timeout is checked after ``doStep`` returns (no thread is killed); an FMU that never
    returns is not caught by it.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import time as _time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..runtime.errors import CraneError
from .fmi3slave import Slave3, call_name, is_fmi3, normalise_types
from .results import Results

FMI_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_EXCHANGE_TYPES = ("Real", "Integer", "Boolean")
#: Rows added to the record buffer at a time.
_CHUNK = 4096
#: Log messages kept per instance (the most recent ones).
_LOG_LIMIT = 1000


@dataclass
class FmuSpec:
    """One FMU instance.

    Attributes:
        name: Instance name (unique in the system; used in ``"inst.var"`` names).
        path: The ``.fmu`` file (any FMI 2.0 co-simulation FMU).
        parameters: Values set before initialisation (parameters and start values), by
            variable name; Real takes int/float, Integer int, Boolean bool, String str.
    """

    name: str
    path: Path
    parameters: dict[str, float | int | bool | str] = field(default_factory=dict)


@dataclass
class System:
    """FMU instances, their connections and the master settings.

    Attributes:
        fmus: The instances.
        connections: Explicit ``("inst.var", "inst.var")`` output -> input pairs; they
            override automatic connections of the same input.
        auto_connect: Connect outputs to inputs of equal name across instances.
        step: Communication step in s (> 0).
        start: Start time in s.
        stop: Stop time in s (> start).
        algorithm: ``"gauss-seidel"`` or ``"jacobi"``.
        order: Explicit Gauss-Seidel order (every instance name exactly once).
        record: ``"inst.var"`` names to record; None = every output of every FMU.
        decimation: Record every ``decimation``-th communication point (the first is
            always recorded, the last whenever the run completes).
        step_timeout: Wall-time limit in s of one ``doStep`` call; None = no limit.
        init_passes: Passes of the initial output exchange (>= 1; loops need several).
    """

    fmus: list[FmuSpec]
    connections: list[tuple[str, str]] = field(default_factory=list)
    auto_connect: bool = True
    step: float = 1e-3
    start: float = 0.0
    stop: float = 10.0
    algorithm: str = "gauss-seidel"
    order: list[str] | None = None
    record: list[str] | None = None
    decimation: int = 1
    step_timeout: float | None = None
    init_passes: int = 3


class SystemDefinitionError(CraneError, ValueError):
    """The system is inconsistent: unknown instance or variable, wrong causality/type, ..."""


class CoSimulationError(CraneError):
    """A co-simulation stopped before its stop time.

    Attributes:
        instance: Instance whose call failed ("" for a master-side failure).
        call: The FMI call (``"fmi2DoStep"``, ...), ``"timeout"`` or ``"interrupted"``.
        time: Simulation time in s at which it happened.
        log: The failing FMU's log messages.
        partial: Results recorded up to the failure.
        interrupted: True when stopped by Ctrl-C.
    """

    def __init__(self, message: str, *, instance: str, call: str, time: float,
                 log: list[str], partial: Results | None, interrupted: bool = False) -> None:
        super().__init__(message)
        self.message = message
        self.instance = instance
        self.call = call
        self.time = time
        self.log = log
        self.partial = partial
        self.interrupted = interrupted

    def report(self) -> dict[str, Any]:
        """JSON-able description (what ``error.json`` holds)."""
        return {"message": self.message, "instance": self.instance, "call": self.call,
                "time": self.time, "log": self.log, "interrupted": self.interrupted}


class _CallFailed(Exception):
    """Internal: an FMI call returned a failing status (or the master stopped a run)."""

    def __init__(self, inst: _Slave | None, call: str, status: int | None, detail: str = ""):
        super().__init__(call)
        self.inst = inst
        self.call = call
        self.status = status
        self.detail = detail


# -- model descriptions and connections -----------------------------------------------------


@dataclass(frozen=True)
class Connection:
    """A resolved connection ``src_inst.src_var -> dst_inst.dst_var`` (``explicit`` if given)."""

    src_inst: str
    src_var: str
    dst_inst: str
    dst_var: str
    explicit: bool

    def __str__(self) -> str:
        return f"{self.src_inst}.{self.src_var} -> {self.dst_inst}.{self.dst_var}"


_MD_CACHE: dict[tuple[str, float, int], Any] = {}
#: FMU file (path, mtime, size) -> its extraction, shared by all runs of the process.
_EXTRACTED: dict[tuple[str, float, int], str] = {}
_EXTRACT_ROOT: list[str] = []


def _extracted(path: str) -> str:
    """Folder holding the FMU ``path`` extracted, the same one for every run of this process.

    An FMU's shared library is in practice never unloaded (pythonfmu's binary keeps a
    thread and interpreter state alive), so extracting afresh for every run mapped another
    copy of the binaries each time: 3 libraries and ~1 MiB of RSS per run of the reference
    scenario (``scripts/soak.py --mode runs``), unbounded in a sweep worker. With one
    extraction per file version, loading it again finds the library already loaded. The
    folder is removed when the process exits.
    """
    from fmpy import extract

    st = os.stat(path)
    key = (path, st.st_mtime, st.st_size)
    folder = _EXTRACTED.get(key)
    if folder is None or not os.path.isdir(folder):
        if not _EXTRACT_ROOT:
            root = tempfile.mkdtemp(prefix="cranefmu_master_")
            atexit.register(shutil.rmtree, root, ignore_errors=True)
            _EXTRACT_ROOT.append(root)
        folder = str(extract(path, os.path.join(_EXTRACT_ROOT[0], str(len(_EXTRACTED)))))
        _EXTRACTED[key] = folder
    return folder


def read_model_description(path: Path | str) -> Any:
    """fmpy's model description of ``path`` (cached by path, mtime and size).

    Raises:
        SystemDefinitionError: Missing file, not an FMU, or not FMI 2.0/3.0 co-simulation.
    """
    from fmpy import read_model_description as _read

    p = Path(path).resolve()
    if not p.is_file():
        raise SystemDefinitionError(f"FMU file {str(p)!r} does not exist")
    st = p.stat()
    key = (str(p), st.st_mtime, st.st_size)
    if key not in _MD_CACHE:
        try:
            md = _read(str(p), validate=False)
        except Exception as exc:  # fmpy raises plain exceptions for broken archives
            raise SystemDefinitionError(f"{str(p)!r} is not a readable FMU: {exc}") from None
        if not (md.fmiVersion == "2.0" or is_fmi3(md)) or md.coSimulation is None:
            raise SystemDefinitionError(
                f"{str(p)!r} is FMI {md.fmiVersion} "
                f"{'with' if md.coSimulation else 'without'} co-simulation; "
                "the master needs FMI 2.0 or 3.0 co-simulation")
        _MD_CACHE[key] = normalise_types(md) if is_fmi3(md) else md
    return _MD_CACHE[key]


def _variables(md: Any) -> dict[str, Any]:
    return {v.name: v for v in md.modelVariables}


def _split(ref: str, what: str) -> tuple[str, str]:
    if not isinstance(ref, str) or "." not in ref:
        raise SystemDefinitionError(f"{what} {ref!r} must be 'instance.variable'")
    inst, var = ref.split(".", 1)
    return inst, var


def check_parameters(spec: FmuSpec, md: Any) -> None:
    """Check that every entry of ``spec.parameters`` may be set before initialisation.

    A settable variable has causality parameter or input, or initial exact/approx, is not
    constant, and the value's Python type fits the variable's FMI type.

    Raises:
        SystemDefinitionError: naming the instance, the variable and what was expected.
    """
    variables = _variables(md)
    for name, value in spec.parameters.items():
        v = variables.get(name)
        if v is None:
            settable = sorted(n for n, x in variables.items()
                              if x.causality in ("parameter", "input"))
            raise SystemDefinitionError(
                f"{spec.name}: {md.modelName} has no variable {name!r}; settable: "
                f"{', '.join(settable)}")
        if v.variability == "constant" or not (
                v.causality in ("parameter", "input") or v.initial in ("exact", "approx")):
            raise SystemDefinitionError(
                f"{spec.name}.{name} (causality {v.causality}, variability {v.variability}) "
                "cannot be set before initialisation")
        ok = {
            "Real": isinstance(value, int | float) and not isinstance(value, bool),
            "Integer": isinstance(value, int) and not isinstance(value, bool),
            "Enumeration": isinstance(value, int) and not isinstance(value, bool),
            "Boolean": isinstance(value, bool),
            "String": isinstance(value, str),
        }.get(v.type, False)
        if not ok:
            raise SystemDefinitionError(
                f"{spec.name}.{name} is {v.type}; got {type(value).__name__} {value!r}")
        if v.type == "Real" and not math.isfinite(float(value)):
            raise SystemDefinitionError(f"{spec.name}.{name} = {value!r} is not finite")


def resolve_connections(system: System, mds: dict[str, Any]) -> tuple[list[Connection],
                                                                       list[str]]:
    """Resolve automatic and explicit connections and check them.

    Args:
        system: The system.
        mds: Instance name -> model description.

    Returns:
        The connections (sorted by destination) and the unconnected inputs ``"inst.var"``.

    Raises:
        SystemDefinitionError: Unknown instance/variable, wrong causality or type, or an
            input fed by two automatic sources.
    """
    vars_of = {n: _variables(md) for n, md in mds.items()}

    def lookup(ref: str, causality: str, what: str) -> tuple[str, str, Any]:
        inst, var = _split(ref, what)
        if inst not in vars_of:
            raise SystemDefinitionError(
                f"{what} {ref!r}: no instance {inst!r}; instances: {', '.join(vars_of)}")
        v = vars_of[inst].get(var)
        if v is None:
            names = sorted(n for n, x in vars_of[inst].items() if x.causality == causality)
            raise SystemDefinitionError(
                f"{what} {ref!r}: {inst} has no variable {var!r}; its {causality}s: "
                f"{', '.join(names)}")
        if v.causality != causality:
            raise SystemDefinitionError(
                f"{what} {ref!r} has causality {v.causality}; a connection needs "
                f"{'an output' if causality == 'output' else 'an input'} here")
        if v.type not in _EXCHANGE_TYPES:
            raise SystemDefinitionError(f"{what} {ref!r} is {v.type}; the master exchanges "
                                        f"{', '.join(_EXCHANGE_TYPES)} only")
        return inst, var, v

    explicit: dict[tuple[str, str], Connection] = {}
    for pair in system.connections:
        if not (isinstance(pair, tuple | list) and len(pair) == 2):
            raise SystemDefinitionError(f"connection {pair!r} must be a (from, to) pair")
        si, sv, svar = lookup(pair[0], "output", "connection source")
        di, dv, dvar = lookup(pair[1], "input", "connection target")
        if si == di:
            raise SystemDefinitionError(f"connection {pair[0]} -> {pair[1]} loops back "
                                        "into the same instance")
        if svar.type != dvar.type:
            raise SystemDefinitionError(
                f"connection {pair[0]} ({svar.type}) -> {pair[1]} ({dvar.type}): types differ")
        if (di, dv) in explicit:
            raise SystemDefinitionError(
                f"input {pair[1]} is the target of two connections: from "
                f"{explicit[(di, dv)].src_inst}.{explicit[(di, dv)].src_var} and {pair[0]}")
        explicit[(di, dv)] = Connection(si, sv, di, dv, True)

    conns = dict(explicit)
    unconnected: list[str] = []
    outputs_by_name: dict[str, list[tuple[str, Any]]] = {}
    for inst, vs in vars_of.items():
        for v in vs.values():
            if v.causality == "output" and v.type in _EXCHANGE_TYPES:
                outputs_by_name.setdefault(v.name, []).append((inst, v))
    for inst, vs in vars_of.items():
        for v in vs.values():
            if v.causality != "input" or (inst, v.name) in explicit:
                continue
            srcs = [(si, sv) for si, sv in outputs_by_name.get(v.name, []) if si != inst]
            if system.auto_connect and len(srcs) > 1:
                raise SystemDefinitionError(
                    f"input {inst}.{v.name} would be fed by "
                    f"{' and '.join(f'{si}.{v.name}' for si, _ in srcs)}; "
                    "give an explicit connection for it")
            if system.auto_connect and srcs:
                si, sv = srcs[0]
                if sv.type != v.type:
                    raise SystemDefinitionError(
                        f"automatic connection {si}.{v.name} ({sv.type}) -> {inst}.{v.name} "
                        f"({v.type}): types differ")
                conns[(inst, v.name)] = Connection(si, v.name, inst, v.name, False)
            else:
                unconnected.append(f"{inst}.{v.name}")
    return sorted(conns.values(), key=lambda c: (c.dst_inst, c.dst_var)), unconnected


def _sccs(nodes: list[str], edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components (Tarjan), each sorted by name."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    for n in sorted(nodes):
        if n not in index:
            visit(n)
    return out


def stepping_order(instances: Iterable[str], connections: Iterable[Connection]) -> list[str]:
    """Default Gauss-Seidel order (see the module docstring).

    Args:
        instances: Instance names.
        connections: Resolved connections.

    Returns:
        Every instance once: components in topological order (sources first, ties by
        name); inside a loop the instance with the fewest inputs fed from inside the loop
        first (ties by name), then the rest of the loop ordered recursively.
    """
    conns = list(connections)
    nodes = sorted(set(instances))

    def order(sub: list[str]) -> list[str]:
        subset = set(sub)
        edges: dict[str, set[str]] = {n: set() for n in sub}
        n_in: dict[str, int] = dict.fromkeys(sub, 0)
        for c in conns:
            if c.src_inst in subset and c.dst_inst in subset:
                edges[c.src_inst].add(c.dst_inst)
                n_in[c.dst_inst] += 1
        comps = _sccs(sub, edges)
        comp_of = {n: i for i, comp in enumerate(comps) for n in comp}
        deps: dict[int, set[int]] = {i: set() for i in range(len(comps))}
        for a, bs in edges.items():
            for b in bs:
                if comp_of[a] != comp_of[b]:
                    deps[comp_of[b]].add(comp_of[a])
        done: list[int] = []
        remaining = set(range(len(comps)))
        result: list[str] = []
        while remaining:
            # Kahn's algorithm, ties broken by the component's first name.
            ready = sorted((i for i in remaining if deps[i] <= set(done)),
                           key=lambda i: comps[i][0])
            i = ready[0]
            remaining.discard(i)
            done.append(i)
            comp = comps[i]
            if len(comp) == 1:
                result.extend(comp)
            else:
                first = min(comp, key=lambda n: (n_in[n], n))
                result.append(first)
                result.extend(order([n for n in comp if n != first]))
        return result

    return order(nodes)


# -- one FMU instance -------------------------------------------------------------------------


#: Instance name -> its log. fmpy's logger proxy (which formats the variadic message) keeps
#: one Python logger per process, so one logger serves every instance and dispatches on the
#: instance name (names are unique within a run; runs in parallel threads are not supported).
_LOG_SINKS: dict[str, deque[str]] = {}
_CALLBACKS: list[Any] = []


def _log_message(env: Any, instance: bytes | None, status: int, category: bytes | None,
                 message: bytes | None) -> None:
    label = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else str(status)
    text = message.decode("utf-8", "replace") if message else ""
    name = instance.decode("utf-8", "replace") if instance else ""
    sink = _LOG_SINKS.get(name)
    if sink is not None:
        sink.append(f"[{label}] {text}")


def _callbacks() -> Any:
    """The process-wide FMI callback struct (created once, kept alive for the process)."""
    if not _CALLBACKS:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_log_message)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(cb))
        except Exception:  # without the proxy messages still arrive, unformatted
            pass
        _CALLBACKS.append(cb)
    return _CALLBACKS[0]


class _Slave:
    """An instantiated FMI 2.0 FMU with raw ctypes access for the stepping loop (FMI 3.0:
    :class:`cranefmu.cosim.fmi3slave.Slave3`)."""

    DO_STEP = "fmi2DoStep"

    def __init__(self, spec: FmuSpec, md: Any, unzipdir: str) -> None:
        from fmpy.fmi2 import (
            FMU2Slave,
        )

        self.name = spec.name
        self.spec = spec
        self.md = md
        self.vars = _variables(md)
        # Bounded: a chatty FMU must not fill the memory during a long run.
        self.log: deque[str] = deque(maxlen=_LOG_LIMIT)
        self.instantiated = False
        self.state = "created"  # created / ok / error / fatal / terminated
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=spec.name)
        _LOG_SINKS[spec.name] = self.log
        self._callbacks = _callbacks()
        dll = self.fmu.dll
        self._do_step = dll.fmi2DoStep
        self._get = {"Real": dll.fmi2GetReal, "Integer": dll.fmi2GetInteger,
                     "Boolean": dll.fmi2GetBoolean}
        self._set = {"Real": dll.fmi2SetReal, "Integer": dll.fmi2SetInteger,
                     "Boolean": dll.fmi2SetBoolean}

    # Each FMI call below raises _CallFailed on a status above warning.

    def check(self, call: str, status: int) -> None:
        if status > 1:
            self.state = "fatal" if status == 4 else "error"
            raise _CallFailed(self, call, status)

    def instantiate(self, start: float, stop: float) -> None:
        try:
            # pythonfmu forwards even error messages only with logging on.
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            self.state = "error"
            raise _CallFailed(self, "fmi2Instantiate", None, str(exc)) from None
        self.instantiated = True
        self.state = "ok"
        c = self.fmu.component
        self.check("fmi2SetupExperiment",
                   self.fmu.dll.fmi2SetupExperiment(c, 0, 0.0, start, 1, stop))

    def set_parameters(self) -> None:
        c = self.fmu.component
        dll = self.fmu.dll
        for name, value in self.spec.parameters.items():
            v = self.vars[name]
            vr = (ctypes.c_uint * 1)(v.valueReference)
            if v.type == "Real":
                st = dll.fmi2SetReal(c, vr, 1, (ctypes.c_double * 1)(float(value)))
                call = "fmi2SetReal"
            elif v.type in ("Integer", "Enumeration"):
                st = dll.fmi2SetInteger(c, vr, 1, (ctypes.c_int * 1)(int(value)))
                call = "fmi2SetInteger"
            elif v.type == "Boolean":
                st = dll.fmi2SetBoolean(c, vr, 1, (ctypes.c_int * 1)(1 if value else 0))
                call = "fmi2SetBoolean"
            else:
                st = dll.fmi2SetString(c, vr, 1, (ctypes.c_char_p * 1)(str(value).encode()))
                call = "fmi2SetString"
            if st > 1:
                self.state = "fatal" if st == 4 else "error"
                raise _CallFailed(self, call, st, f"setting {name} = {value!r}")

    def enter_init(self) -> None:
        self.check("fmi2EnterInitializationMode",
                   self.fmu.dll.fmi2EnterInitializationMode(self.fmu.component))

    def exit_init(self) -> None:
        self.check("fmi2ExitInitializationMode",
                   self.fmu.dll.fmi2ExitInitializationMode(self.fmu.component))

    def close(self) -> None:
        """Terminate (when FMI allows it) and free the instance; never raises."""
        if self.instantiated and self.state in ("ok",):
            try:
                self.fmu.dll.fmi2Terminate(self.fmu.component)
            except Exception:
                pass
        if self.instantiated and self.state != "fatal":
            try:
                self.fmu.dll.fmi2FreeInstance(self.fmu.component)
            except Exception:
                pass
        self.instantiated = False
        if _LOG_SINKS.get(self.name) is self.log:
            del _LOG_SINKS[self.name]
        try:
            self.fmu.freeLibrary()
        except Exception:
            pass


class _Port:
    """Pre-computed batch get/set of one FMI type of one instance into the value vector."""

    def __init__(self, slave: _Slave, typ: str, vrs: list[int], gidx: list[int],
                 values: np.ndarray, setter: bool) -> None:
        self.slave = slave
        self.typ = typ
        self.n = len(vrs)
        self.vr = (ctypes.c_uint * self.n)(*vrs)
        self.gidx = np.asarray(gidx, dtype=np.intp)
        self.call = call_name(slave.md, setter, typ)
        self.fn = (slave._set if setter else slave._get)[typ]
        self.comp = slave.fmu.component
        # Outputs of contiguous Real slots are read straight into the value vector.
        self.direct = (typ == "Real" and not setter and self.n > 0
                       and np.all(np.diff(self.gidx) == 1))
        if self.direct:
            base = values.ctypes.data + int(self.gidx[0]) * 8
            self.ptr = ctypes.cast(base, ctypes.POINTER(ctypes.c_double))
        else:
            ct = ctypes.c_double if typ == "Real" else ctypes.c_int
            self.buf = np.zeros(self.n, dtype=np.float64 if typ == "Real" else np.int32)
            self.ptr = self.buf.ctypes.data_as(ctypes.POINTER(ct))
        self.values = values


def _make_getter(p: _Port) -> Callable[[], None]:
    fn, comp, vr, n, ptr, call = p.fn, p.comp, p.vr, p.n, p.ptr, p.call
    slave = p.slave
    if p.direct:
        def get() -> None:
            st = fn(comp, vr, n, ptr)
            if st > 1:
                slave.check(call, st)
    else:
        values, gidx, buf = p.values, p.gidx, p.buf

        def get() -> None:
            st = fn(comp, vr, n, ptr)
            if st > 1:
                slave.check(call, st)
            values[gidx] = buf
    return get


def _make_setter(p: _Port, src: np.ndarray) -> Callable[[], None]:
    fn, comp, vr, n, ptr, call, buf = p.fn, p.comp, p.vr, p.n, p.ptr, p.call, p.buf
    values, slave = p.values, p.slave
    if p.typ == "Boolean":
        def put() -> None:
            buf[:] = values[src] != 0.0
            st = fn(comp, vr, n, ptr)
            if st > 1:
                slave.check(call, st)
    elif p.typ == "Integer":
        def put() -> None:
            buf[:] = np.rint(values[src])
            st = fn(comp, vr, n, ptr)
            if st > 1:
                slave.check(call, st)
    else:
        def put() -> None:
            buf[:] = values[src]  # 3x faster than np.take(..., out=) for short vectors
            st = fn(comp, vr, n, ptr)
            if st > 1:
                slave.check(call, st)
    return put


# -- the run ----------------------------------------------------------------------------------


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_system(system: System) -> dict[str, Any]:
    """Check a system without instantiating anything.

    Returns:
        ``{"mds", "connections", "unconnected", "order", "record"}``.

    Raises:
        SystemDefinitionError: Anything inconsistent (names the field and the value).
    """
    if not system.fmus:
        raise SystemDefinitionError("the system has no FMUs")
    names = [f.name for f in system.fmus]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SystemDefinitionError(f"instance names must be unique; repeated: {', '.join(dup)}")
    for n in names:
        if not n or "." in n:
            raise SystemDefinitionError(f"instance name {n!r} must be non-empty without '.'")
    if not (isinstance(system.step, int | float) and math.isfinite(system.step)
            and system.step > 0):
        raise SystemDefinitionError(f"step = {system.step!r} s must be finite and > 0")
    if not (math.isfinite(system.start) and math.isfinite(system.stop)
            and system.stop > system.start):
        raise SystemDefinitionError(
            f"stop = {system.stop!r} s must be finite and > start = {system.start!r} s")
    if system.algorithm not in ("gauss-seidel", "jacobi"):
        raise SystemDefinitionError(
            f"algorithm = {system.algorithm!r}; allowed: 'gauss-seidel', 'jacobi'")
    if not (isinstance(system.decimation, int) and system.decimation >= 1):
        raise SystemDefinitionError(f"decimation = {system.decimation!r} must be an int >= 1")
    if system.step_timeout is not None and not (system.step_timeout > 0):
        raise SystemDefinitionError(f"step_timeout = {system.step_timeout!r} s must be > 0")
    if not (isinstance(system.init_passes, int) and system.init_passes >= 1):
        raise SystemDefinitionError(f"init_passes = {system.init_passes!r} must be an int >= 1")
    mds: dict[str, Any] = {}
    for spec in system.fmus:
        try:
            mds[spec.name] = read_model_description(spec.path)
        except SystemDefinitionError as exc:
            raise SystemDefinitionError(f"{spec.name}: {exc}") from None
        check_parameters(spec, mds[spec.name])
    conns, unconnected = resolve_connections(system, mds)
    if system.order is not None:
        if sorted(system.order) != sorted(names):
            raise SystemDefinitionError(
                f"order = {system.order!r} must name every instance exactly once: "
                f"{', '.join(sorted(names))}")
        order = list(system.order)
    else:
        order = stepping_order(names, conns)
    if system.record is None:
        record = [f"{f.name}.{v.name}" for f in system.fmus
                  for v in mds[f.name].modelVariables
                  if v.causality == "output" and v.type in _EXCHANGE_TYPES]
    else:
        record = list(system.record)
        for ref in record:
            inst, var = _split(ref, "record entry")
            if inst not in mds:
                raise SystemDefinitionError(
                    f"record entry {ref!r}: no instance {inst!r}; instances: {', '.join(names)}")
            v = _variables(mds[inst]).get(var)
            if v is None or v.type not in _EXCHANGE_TYPES:
                raise SystemDefinitionError(
                    f"record entry {ref!r}: {inst} has no Real/Integer/Boolean variable {var!r}")
        dup = sorted({r for r in record if record.count(r) > 1})
        if dup:
            raise SystemDefinitionError(f"record lists {', '.join(dup)} more than once")
    return {"mds": mds, "connections": conns, "unconnected": unconnected, "order": order,
            "record": record}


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


def _progress(enabled: bool, total: int) -> Any:
    if not enabled or not sys.stderr.isatty() or os.environ.get("CI"):
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", unit_scale=True, file=sys.stderr, leave=False)


def write_outputs(results: Results, out_dir: Path, error: CoSimulationError | None = None
                  ) -> None:
    """Write results.csv, results.npz and (on failure) error.json into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    results.to_csv(out_dir / "results.csv")
    results.save(out_dir / "results.npz")
    err = out_dir / "error.json"
    if error is not None:
        err.write_text(json.dumps(error.report(), indent=2) + "\n")
    elif err.exists():
        err.unlink()


class _Run:
    """One run of a checked system: value vector, instances, ports and the record buffer.

    Every exchanged or recorded variable has a slot in ``values`` (float64). Per instance
    and FMI type there is one batch get of the connected outputs (every step), one of the
    record-only variables (recording steps only) and one batch set of the connected inputs.
    Real outputs of one instance occupy contiguous slots, so they are read straight into
    ``values`` without a copy.
    """

    def __init__(self, system: System, chk: dict[str, Any]) -> None:
        self.system = system
        self.mds: dict[str, Any] = chk["mds"]
        self.conns: list[Connection] = chk["connections"]
        self.order: list[str] = chk["order"]
        self.record: list[str] = chk["record"]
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
                      "guid": self.mds[f.name].guid or self.mds[f.name].instantiationToken,
                      "parameters": dict(f.parameters)}
                     for f in system.fmus],
            "connections": [str(c) for c in self.conns],
            "unconnected_inputs": chk["unconnected"],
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
                vs = _variables(self.mds[inst])
                for typ in _EXCHANGE_TYPES:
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
        self.slaves: dict[str, _Slave] = {}
        self.wall0 = _time.perf_counter()

    # -- set-up -------------------------------------------------------------------------

    def open(self) -> None:
        """Extract, instantiate, set parameters, build the ports."""
        specs = {f.name: f for f in self.system.fmus}
        unz: dict[str, str] = {}
        for spec in self.system.fmus:
            key = str(Path(spec.path).resolve())
            if key not in unz:
                unz[key] = _extracted(key)
        for name in self.order:
            md, unzipdir = self.mds[name], unz[str(Path(specs[name].path).resolve())]
            self.slaves[name] = (Slave3(specs[name], md, unzipdir, _CallFailed, _LOG_LIMIT)
                                 if is_fmi3(md) else _Slave(specs[name], md, unzipdir))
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
            for typ in _EXCHANGE_TYPES:
                for group, target in ((self.connected, gets), (self.rec_only, rec_gets)):
                    out = [v for v in group[name] if vs[v].type == typ]
                    if out:
                        p = _Port(s, typ, [vs[v].valueReference for v in out],
                                  [self.slot[(name, v)] for v in out], self.values, False)
                        target.append(_make_getter(p))
                ins = [c for c in self.conns if c.dst_inst == name and vs[c.dst_var].type == typ]
                if ins:
                    p = _Port(s, typ, [vs[c.dst_var].valueReference for c in ins], [],
                              self.values, True)
                    src = np.array([self.slot[(c.src_inst, c.src_var)] for c in ins],
                                   dtype=np.intp)
                    puts.append(_make_setter(p, src))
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

    def step_all(self, interrupt: _Interrupt, pbar: Any) -> None:
        """Every communication step from start to stop (raises _CallFailed on failure)."""
        h, t0, dec, n_steps = self.h, self.t0, self.system.decimation, self.n_steps
        timeout = self.system.step_timeout
        gauss_seidel = self.system.algorithm == "gauss-seidel"
        plan = [(self.slaves[n]._do_step, self.slaves[n].fmu.component, self.slaves[n],
                 self.puts[n], self.gets[n]) for n in self.order]
        all_puts = tuple(p for n in self.order for p in self.puts[n])
        all_gets = tuple(g for n in self.order for g in self.gets[n])
        tick = max(1, n_steps // 200)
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
                        raise _CallFailed(slave, "timeout", None,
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
            if pbar is not None and kk % tick == 0:
                pbar.update(tick)
            if interrupt.flag:  # after recording: the step it stopped after is kept
                self.t = t0 + kk * h
                raise _CallFailed(None, "interrupted", None, "interrupted (Ctrl-C)")

    def close(self) -> None:
        for name in reversed(self.order):
            if name in self.slaves:
                self.slaves[name].close()


def simulate_system(system: System, *, out_dir: Path | None = None,
                    progress: bool = False) -> Results:
    """Run ``system`` from ``start`` to ``stop``.

    Args:
        system: FMUs, connections and master settings.
        out_dir: When given, results.csv / results.npz (and error.json on failure) go here.
        progress: Show a tqdm bar (only on a terminal and when ``CI`` is unset).

    Returns:
        The recorded results; ``meta`` holds the settings, FMU paths and sha256, the
        connections, unconnected inputs, wall time and status.

    Raises:
        SystemDefinitionError: The system is inconsistent (nothing was run).
        CoSimulationError: The run stopped early (``partial`` holds what was recorded).
    """
    run = _Run(system, check_system(system))
    pbar = None
    failure: CoSimulationError | None = None
    try:
        with _Interrupt() as interrupt:
            try:
                run.open()
                run.initialise()
                pbar = _progress(progress, run.n_steps)
                run.step_all(interrupt, pbar)
            except _CallFailed as exc:
                failure = _failure(exc, run)
            except KeyboardInterrupt:
                failure = _failure(_CallFailed(None, "interrupted", None,
                                               "interrupted (Ctrl-C)"), run)
            except Exception as exc:  # a broken FMU binary, an fmpy or a master problem
                failure = _failure(_CallFailed(None, "master", None,
                                               f"{type(exc).__name__}: {exc}"), run)
                failure.log.append(traceback.format_exc())
    finally:
        if pbar is not None:
            pbar.close()
        run.close()
    if failure is not None:
        assert failure.partial is not None
        if out_dir is not None:
            write_outputs(failure.partial, Path(out_dir), failure)
        raise failure
    res = run.results("ok")
    if out_dir is not None:
        write_outputs(res, Path(out_dir))
    return res


def _failure(exc: _CallFailed, run: _Run) -> CoSimulationError:
    inst = exc.inst
    t = float(run.t)
    when = f"t = {t:.6g} s" + (" (initialisation)" if run.phase != "step" else "")
    interrupted = exc.call == "interrupted"
    if inst is not None:
        status = (f" with status {FMI_STATUS[exc.status]}"
                  if exc.status is not None and 0 <= exc.status < len(FMI_STATUS) else "")
        what = f"{inst.name} ({inst.md.modelName}): {exc.call}{status} at {when}"
        if exc.detail:
            what += f": {exc.detail}"
        log = list(inst.log)
        errors = [m for m in log if not m.startswith(("[ok]", "[warning]"))]
        if errors:
            what += "\n  FMU log: " + "\n  FMU log: ".join(errors[-5:])
    else:
        what = f"{exc.detail} at {when}"
        log = []
    partial = run.results("interrupted" if interrupted else "failed")
    err = CoSimulationError(what, instance=inst.name if inst else "", call=exc.call,
                            time=t, log=log, partial=partial, interrupted=interrupted)
    partial.meta["error"] = err.report()
    return err
