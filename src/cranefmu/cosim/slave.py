"""The ctypes layer of the master: one instantiated FMU (:class:`Slave`), its log sink and
the pre-computed batch get/set closures the stepping loop calls.

Every FMI call raises :class:`CallFailed` on a status above warning. A slave is created by
the run through a *slave factory* (default :class:`Slave`); a subclass may wrap the ctypes
entry points in :attr:`Slave.do_step_call`, :attr:`Slave.get_calls` and
:attr:`Slave.set_calls` before the ports are built (``cranefmu bench`` times every FMI call
this way, see :mod:`cranefmu.tools.bench_timing`).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import shutil
import tempfile
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from .checks import model_variables
from .fmi3types import call_name
from .system import FmuSpec

FMI_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
#: Log messages kept per instance (the most recent ones).
_LOG_LIMIT = 1000


class CallFailed(Exception):
    """An FMI call returned a failing status (or the master stopped a run).

    Attributes:
        inst: The slave whose call failed, None for a master-side stop.
        call: The FMI call, ``"timeout"``, ``"interrupted"`` or ``"master"``.
        status: The FMI status returned, None when there is none.
        detail: What else is known (the value being set, the exception, ...).
    """

    def __init__(self, inst: Slave | None, call: str, status: int | None, detail: str = ""):
        super().__init__(call)
        self.inst = inst
        self.call = call
        self.status = status
        self.detail = detail


#: FMU file (path, mtime, size) -> its extraction, shared by all runs of the process.
_EXTRACTED: dict[tuple[str, float, int], str] = {}
_EXTRACT_ROOT: list[str] = []


def extracted_folder(path: str) -> str:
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


#: Instance name -> its log. One logger serves every instance of the process and dispatches
#: on the instance name (names are unique within a run; runs in parallel threads are not
#: supported).
_LOG_SINKS: dict[str, deque[str]] = {}
_CALLBACKS: list[Any] = []


def _log_message(env: Any, instance: bytes | None, status: int, category: bytes | None,
                 message: bytes | None) -> None:
    label = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else str(status)
    # The native wrappers pass finished text as the format argument, "%" doubled.
    text = message.decode("utf-8", "replace").replace("%%", "%") if message else ""
    name = instance.decode("utf-8", "replace") if instance else ""
    sink = _LOG_SINKS.get(name)
    if sink is not None:
        sink.append(f"[{label}] {text}")


def _callbacks() -> Any:
    """The process-wide FMI callback struct (created once, kept alive for the process).

    Its logger is :func:`_log_message` itself, not behind fmpy's logger proxy
    (``fmpy.logging.addLoggerProxy``): that proxy formats the variadic message and then
    calls one process-wide target, the logger of whichever callback struct was registered
    last. Any later ``fmpy.simulate_fmu(..., logger=f)`` in the process makes ``f`` that
    target and drops it when it returns, so the next message of any of our instances
    jumped into freed memory (a segfault in a later fmi2Instantiate of a full test run,
    ``tests/test_master_logging.py``) or reached another caller's logger. cranefmu's FMUs
    (their native wrapper) pass finished text; an FMU that passes printf-style arguments
    has its messages logged with the format unexpanded.
    """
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
        _CALLBACKS.append(cb)
    return _CALLBACKS[0]


class SlaveBase:
    """What the FMI 2.0 and the FMI 3.0 slave share: the instance's bookkeeping, the status
    check of every call and closing (:class:`Slave`, :class:`cranefmu.cosim.fmi3slave.Slave3`).

    Subclasses set ``fmu`` (fmpy's FMU object) and name their FMI version's calls in
    ``TERMINATE`` and ``FREE``.

    Attributes:
        name: Instance name.
        md: fmpy model description.
        log: The instance's most recent log messages, ``"[status] text"``.
        state: ``created``, ``ok``, ``error``, ``fatal`` or ``terminated``.
    """

    DO_STEP: str
    TERMINATE: str
    FREE: str
    fmu: Any

    def __init__(self, spec: FmuSpec, md: Any) -> None:
        self.name = spec.name
        self.spec = spec
        self.md = md
        self.vars = model_variables(md)
        # Bounded: a chatty FMU must not fill the memory during a long run.
        self.log: deque[str] = deque(maxlen=_LOG_LIMIT)
        self.instantiated = False
        self.state = "created"  # created / ok / error / fatal / terminated

    def check(self, call: str, status: int, detail: str = "") -> None:
        """Raise CallFailed (``detail`` in it) when ``status`` is above warning."""
        if status > 1:
            self.state = "fatal" if status == 4 else "error"
            raise CallFailed(self, call, status, detail)

    def close(self) -> None:
        """Terminate (when FMI allows it) and free the instance; never raises."""
        if self.instantiated and self.state in ("ok",):
            try:
                getattr(self.fmu.dll, self.TERMINATE)(self.fmu.component)
            except Exception:
                pass
        if self.instantiated and self.state != "fatal":
            try:
                getattr(self.fmu.dll, self.FREE)(self.fmu.component)
            except Exception:
                pass
        self.instantiated = False
        if _LOG_SINKS.get(self.name) is self.log:
            del _LOG_SINKS[self.name]
        try:
            self.fmu.freeLibrary()
        except Exception:
            pass


class Slave(SlaveBase):
    """An instantiated FMI 2.0 FMU with raw ctypes access for the stepping loop (FMI 3.0:
    :class:`cranefmu.cosim.fmi3slave.Slave3`).

    Attributes:
        do_step_call: ctypes ``fmi2DoStep(component, t, h, noSetFMUStatePriorToCurrentPoint)``.
        get_calls: FMI type -> ctypes ``fmi2Get<type>(component, vr, n, values)``.
        set_calls: FMI type -> ctypes ``fmi2Set<type>(component, vr, n, values)``.

    The instance's name, model description, log and state: :class:`SlaveBase`.
    """

    DO_STEP = "fmi2DoStep"
    TERMINATE = "fmi2Terminate"
    FREE = "fmi2FreeInstance"

    def __init__(self, spec: FmuSpec, md: Any, unzipdir: str) -> None:
        from fmpy.fmi2 import FMU2Slave

        super().__init__(spec, md)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=spec.name)
        _LOG_SINKS[spec.name] = self.log
        self._callbacks = _callbacks()
        dll = self.fmu.dll
        self.do_step_call = dll.fmi2DoStep
        self.get_calls: dict[str, Callable[..., int]] = {
            "Real": dll.fmi2GetReal, "Integer": dll.fmi2GetInteger,
            "Boolean": dll.fmi2GetBoolean}
        self.set_calls: dict[str, Callable[..., int]] = {
            "Real": dll.fmi2SetReal, "Integer": dll.fmi2SetInteger,
            "Boolean": dll.fmi2SetBoolean}

    # Each FMI call below raises CallFailed on a status above warning.

    def instantiate(self, start: float, stop: float) -> None:
        try:
            # pythonfmu forwards even error messages only with logging on.
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            self.state = "error"
            raise CallFailed(self, "fmi2Instantiate", None, str(exc)) from None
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
                self.check(call, st, f"setting {name} = {value!r}")

    def enter_init(self) -> None:
        self.check("fmi2EnterInitializationMode",
                   self.fmu.dll.fmi2EnterInitializationMode(self.fmu.component))

    def exit_init(self) -> None:
        self.check("fmi2ExitInitializationMode",
                   self.fmu.dll.fmi2ExitInitializationMode(self.fmu.component))


#: Factory of the run's slaves: ``(spec, model description, extraction folder) -> Slave``.
SlaveFactory = Callable[[FmuSpec, Any, str], SlaveBase]


class Port:
    """Pre-computed batch get/set of one FMI type of one instance into the value vector."""

    def __init__(self, slave: Slave, typ: str, vrs: list[int], gidx: list[int],
                 values: np.ndarray, setter: bool) -> None:
        self.slave = slave
        self.typ = typ
        self.n = len(vrs)
        self.vr = (ctypes.c_uint * self.n)(*vrs)
        self.gidx = np.asarray(gidx, dtype=np.intp)
        self.call = call_name(slave.md, setter, typ)
        self.fn = (slave.set_calls if setter else slave.get_calls)[typ]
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


def make_getter(p: Port) -> Callable[[], None]:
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


def make_setter(p: Port, src: np.ndarray) -> Callable[[], None]:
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

