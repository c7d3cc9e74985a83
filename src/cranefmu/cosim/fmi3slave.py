"""FMI 3.0 co-simulation FMUs in the master: the same slave interface as the FMI 2.0 one.

:class:`Slave3` is the FMI 3.0 counterpart of :class:`cranefmu.cosim.slave.Slave`: the same
attributes and methods, the FMI 3.0 calls behind them (types in the master's names, see
:mod:`cranefmu.cosim.fmi3types`). Its batch getters and setters and its doStep have the
FMI 2.0 call shapes ``fn(instance, vr, n, ptr)`` and ``do_step(instance, t, h,
no_set_prior)`` (a thin Python adapter around the raw FMI 3.0 call), so the stepping loop
is the same for both. The start and stop time go to fmi3EnterInitializationMode (FMI 3.0
has no setupExperiment). A doStep that asks to terminate the simulation
(``terminateSimulation``) counts as failed, with that reason in the instance's log.

:func:`make_slave` is the master's default slave factory: FMI 3.0 or FMI 2.0 by the model
description.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

from .fmi3types import FMI3_SUFFIX, is_fmi3
from .slave import FMI_STATUS, CallFailed, Slave, SlaveBase
from .system import FmuSpec


def make_slave(spec: FmuSpec, md: Any, unzipdir: str) -> Slave | Slave3:
    """The slave of one instance: :class:`Slave3` for FMI 3.0, else :class:`Slave`."""
    return Slave3(spec, md, unzipdir) if is_fmi3(md) else Slave(spec, md, unzipdir)


class Slave3(SlaveBase):
    """An instantiated FMI 3.0 co-simulation FMU with raw ctypes access for the stepping loop.

    Args:
        spec: The instance (name, path, parameters).
        md: Its model description (types normalised,
            :func:`cranefmu.cosim.fmi3types.normalise_types`).
        unzipdir: The FMU extracted.
    """

    DO_STEP = "fmi3DoStep"
    TERMINATE = "fmi3Terminate"
    FREE = "fmi3FreeInstance"
    INSTANTIATE = "fmi3InstantiateCoSimulation"

    def __init__(self, spec: FmuSpec, md: Any, unzipdir: str) -> None:
        from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

        super().__init__(spec, md)
        self._start, self._stop = 0.0, None
        self.fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=spec.name)
        dll = self.fmu.dll
        self._dll = dll
        flags = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean()]
        last = fmi3Float64()
        refs = [ctypes.byref(f) for f in flags] + [ctypes.byref(last)]
        raw_step = dll.fmi3DoStep
        terminate = flags[1]

        def do_step(comp: Any, t: float, h: float, no_set_prior: int) -> int:
            st = raw_step(comp, t, h, no_set_prior, refs[0], refs[1], refs[2], refs[3])
            if terminate.value and st <= 1:
                self.log.append(f"[error] {self.name} asked to terminate the simulation "
                                f"(fmi3DoStep terminateSimulation) at t = {t + h:.6g} s")
                return 3
            return st

        self.do_step_call = do_step
        types = ("Real", "Integer", "Boolean")
        self.get_calls = {t: self._adapter(f"fmi3Get{FMI3_SUFFIX[t]}", t == "Boolean", False)
                          for t in types}
        self.set_calls = {t: self._adapter(f"fmi3Set{FMI3_SUFFIX[t]}", t == "Boolean", True)
                          for t in types}

    def _adapter(self, fname: str, boolean: bool, setter: bool
                 ) -> Callable[[Any, Any, int, Any], int]:
        """``fn(instance, vr, n, ptr)`` over the FMI 3.0 call, which also takes the number of
        values; Booleans (1-byte C bool in FMI 3.0) go through a bool buffer."""
        raw = getattr(self._dll, fname)
        if not boolean:
            return lambda comp, vr, n, ptr: raw(comp, vr, n, ptr, n)
        from fmpy.fmi3 import fmi3Boolean

        def boolean_call(comp: Any, vr: Any, n: int, ptr: Any) -> int:
            buf = (fmi3Boolean * n)()
            if setter:
                for i in range(n):
                    buf[i] = bool(ptr[i])
            st = raw(comp, vr, n, buf, n)
            if not setter:
                for i in range(n):
                    ptr[i] = int(buf[i])
            return st
        return boolean_call

    # Each FMI call below raises CallFailed on a status above warning.

    def _log_message(self, env: Any, status: int, category: bytes | None,
                     message: bytes | None) -> None:
        label = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else str(status)
        self.log.append(f"[{label}] {message.decode('utf-8', 'replace') if message else ''}")

    def instantiate(self, start: float, stop: float) -> None:
        try:
            self.fmu.instantiate(loggingOn=True, logMessage=self._log_message)
        except Exception as exc:
            self.state = "error"
            raise CallFailed(self, self.INSTANTIATE, None, str(exc)) from None
        self.instantiated = True
        self.state = "ok"
        self._start, self._stop = float(start), float(stop)

    def set_parameters(self) -> None:
        from fmpy.fmi3 import fmi3Boolean

        c = self.fmu.component
        for name, value in self.spec.parameters.items():
            v = self.vars[name]
            vr = (ctypes.c_uint32 * 1)(v.valueReference)
            suffix = FMI3_SUFFIX.get(v.type, v.type)
            fn = getattr(self._dll, f"fmi3Set{suffix}")
            if v.type == "Real":
                buf: Any = (ctypes.c_double * 1)(float(value))
            elif v.type == "Integer":
                buf = (ctypes.c_int32 * 1)(int(value))
            elif v.type == "Enumeration":
                buf = (ctypes.c_int64 * 1)(int(value))
            elif v.type == "Boolean":
                buf = (fmi3Boolean * 1)(bool(value))
            else:
                buf = (ctypes.c_char_p * 1)(str(value).encode())
            st = fn(c, vr, 1, buf, 1)
            if st > 1:
                self.check(f"fmi3Set{suffix}", st, f"setting {name} = {value!r}")

    def enter_init(self) -> None:
        self.check("fmi3EnterInitializationMode", self._dll.fmi3EnterInitializationMode(
            self.fmu.component, False, 0.0, self._start, self._stop is not None,
            self._stop if self._stop is not None else 0.0))

    def exit_init(self) -> None:
        self.check("fmi3ExitInitializationMode",
                   self._dll.fmi3ExitInitializationMode(self.fmu.component))
