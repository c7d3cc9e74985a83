"""The thin FMI 2.0 binding (pythonfmu 0.7.0) of the cranefmu model bindings.

:class:`CraneSlave` puts :class:`~.common.CraneFmu` (tables, checks, life cycle, FMU state;
see :mod:`.common` for the behaviour and the FMI status a user sees) over pythonfmu's
``Fmi2Slave``; :func:`fmi2_class` gives the FMU class of a model binding. Only what is
FMI 2.0 or pythonfmu specific lives here: ``Real``/``String`` registration with pythonfmu's
enumerations, pythonfmu's own getters and setters as slow paths, the methods its C layer
calls (wrapped for the reference compensation of :func:`.common.c_entry`), and the
pythonfmu version check.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import pythonfmu
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from ..errors import CraneError
from ..params import ParamSpec, VarSpec
from .common import CraneFmu, StringParam, fmi_class, install_c_entries

#: pythonfmu release the FMUs are built for (cranefmu.build checks the installed one).
PYTHONFMU_VERSION = "0.7.0"

#: Methods pythonfmu's C layer calls on an instance (PySlaveInstance.cpp).
C_ENTRY_POINTS = (
    "setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step",
    "terminate", "get_real", "get_integer", "get_boolean", "get_string", "set_real",
    "set_integer", "set_boolean", "set_string", "_get_fmu_state", "_set_fmu_state",
)

#: Key of the state _fmu_state_from_bytes returns for bytes that are not a state.
_INVALID = "invalid"

_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}


class CraneSlave(CraneFmu, Fmi2Slave):
    """FMI 2.0 slave base of the cranefmu FMUs (not an FMU itself)."""

    C_ENTRY_POINTS = C_ENTRY_POINTS
    REAL_TYPE = Real
    WARNING = Fmi2Status.warning
    ERROR = Fmi2Status.error
    FMI_PREFIX = "fmi2"

    def __init__(self, **kwargs: Any) -> None:
        Fmi2Slave.__init__(self, **kwargs)
        self._setup()
        if pythonfmu.__version__ != PYTHONFMU_VERSION:
            # Every pythonfmu FMU in a process shares one pythonfmu package; whichever was
            # imported first serves all of them.
            self.log(f"fmi2Instantiate: running with pythonfmu {pythonfmu.__version__} "
                     f"(another FMU's copy?); built for {PYTHONFMU_VERSION}",
                     Fmi2Status.warning)

    def _declare_real(self, spec: ParamSpec | VarSpec, role: str,
                      setter: Callable[[Any], None] | None,
                      getter: Callable[[], float] | None) -> None:
        if role == "output":
            var = Real(spec.name, causality=Fmi2Causality.output,
                       variability=Fmi2Variability.continuous, initial=Fmi2Initial.calculated,
                       description=spec.description, getter=getter)
        else:
            variability = (Fmi2Variability.continuous if role == "input" else
                           Fmi2Variability.tunable if spec.tunable else Fmi2Variability.fixed)
            start = getattr(self, spec.name)
            var = Real(spec.name, start=start, causality=_CAUSALITY[role],
                       variability=variability, description=spec.description, setter=setter)
        self.register_variable(var, nested=False)

    def _declare_string(self, param: StringParam, setter: Callable[[Any], None]) -> None:
        self.register_variable(
            String(param.name, causality=Fmi2Causality.parameter,
                   variability=Fmi2Variability.fixed, description=param.description,
                   setter=setter),
            nested=False,
        )

    def _slow_get_reals(self, vrs: list[int]) -> list[float]:
        return Fmi2Slave.get_real(self, vrs)

    def _slow_set_real(self, vr: int, value: float) -> None:
        Fmi2Slave.set_real(self, [vr], [value])

    get_real = CraneFmu._fast_get_reals
    set_real = CraneFmu._fast_set_reals

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(state, allow_nan=True).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        # pythonfmu calls this on the class: an exception here reaches its C layer with no
        # instance to give the released references back to (the crash after the second
        # bad state). A bad payload becomes a state that _set_fmu_state refuses instead.
        try:
            state = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            return {_INVALID: f"the payload is not a cranefmu FMU state ({exc})"}
        if not (isinstance(state, dict) and {"vars", "hidden", "meta"} <= state.keys()):
            return {_INVALID: "the payload is not a cranefmu FMU state (keys missing)"}
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        if _INVALID in state or set(state.get("vars", ())) != {
                v.name for v in self.vars.values()}:
            msg = (f"fmi2SetFMUstate: {state.get(_INVALID, 'the state has other variables')}"
                   f"; the state of {type(self).__name__} is unchanged")
            self.log(msg, Fmi2Status.error)
            raise CraneError(msg)
        CraneFmu._set_fmu_state(self, state)


install_c_entries(CraneSlave)


def fmi2_class(binding: type[CraneFmu]) -> type:
    """The FMI 2.0 FMU class of a model binding (e.g. ``plant_fmu.CranePlant``)."""
    return fmi_class(binding, CraneSlave)
