"""The thin FMI 3.0 binding (pythonfmu3 0.3.4) of the cranefmu model bindings.

:class:`CraneSlave3` puts :class:`~.common.CraneFmu` (tables, checks, life cycle, FMU state;
see :mod:`.common` for the behaviour) over pythonfmu3's ``Fmi3Slave``; :func:`fmi3_class`
gives the FMU class of a model binding. The FMUs have the FMI 2.0 FMUs' names, variables
(Real -> Float64, same units and ranges), refusals and messages.

What differs from FMI 2.0 and pythonfmu, and why:

* Start time: pythonfmu3's ``fmi3EnterInitializationMode`` drops its ``startTime``
  argument (it never calls ``setup_experiment``). The native wrapper
  (``cranefmu/build/native/fmi3_wrapper.c``) passes it on as a Float64 set of the reserved
  value reference :data:`START_TIME_VR` right before forwarding the call; no variable of
  the modelDescription has that reference.
* FMU state bytes: pythonfmu3 deserialises through a static method on the class, outside
  any instance method, so an exception there would release references the C layer does
  not own (see :func:`.common._restore_c_references`). :meth:`CraneSlave3._fmu_state_from_bytes`
  therefore never raises; bytes that are not an FMU state of this model are refused by
  ``_set_fmu_state`` (an instance method, compensated), with a message.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import pythonfmu3
from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, String
from pythonfmu3.enums import Fmi3Initial, Fmi3Status

from ..errors import CraneError
from ..params import ParamSpec, VarSpec
from .common import CraneFmu, StringParam, fmi_class, install_c_entries

#: pythonfmu3 release the FMUs are built for (cranefmu.build.fmi3 checks the installed one).
PYTHONFMU3_VERSION = "0.3.4"

#: Value reference through which the native wrapper passes fmi3EnterInitializationMode's
#: start time (see the module docstring); must match fmi3_wrapper.c.
START_TIME_VR = 0x7FFFFFFE

#: Methods pythonfmu3's C layer calls on an instance (PySlaveInstance.cpp) for the functions
#: the native wrapper forwards.
C_ENTRY_POINTS = (
    "setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step",
    "terminate", "get_float64", "get_int32", "get_int64", "get_uint64", "get_boolean",
    "get_string", "set_float64", "set_int32", "set_int64", "set_uint64", "set_boolean",
    "set_string", "_get_fmu_state", "_set_fmu_state",
)

_CAUSALITY = {"parameter": Fmi3Causality.parameter, "input": Fmi3Causality.input,
              "output": Fmi3Causality.output}
#: Key of the placeholder state for bytes that could not be read (see the module docstring).
_UNREADABLE = "cranefmu_unreadable_state"


class CraneSlave3(CraneFmu, Fmi3Slave):
    """FMI 3.0 slave base of the cranefmu FMUs (not an FMU itself)."""

    C_ENTRY_POINTS = C_ENTRY_POINTS
    REAL_TYPE = Float64
    WARNING = Fmi3Status.warning
    ERROR = Fmi3Status.error
    FMI_PREFIX = "fmi3"

    def __init__(self, **kwargs: Any) -> None:
        Fmi3Slave.__init__(self, **kwargs)
        self._setup()
        # FMI 3.0 requires exactly one independent variable; registered last, so every
        # other value reference is the FMI 2.0 FMU's.
        self.register_variable(
            Float64("time", causality=Fmi3Causality.independent,
                    variability=Fmi3Variability.continuous, unit="s",
                    description="simulation time", getter=lambda: self._time,
                    setter=self._refuse_time),
            nested=False,
        )
        if pythonfmu3.__version__ != PYTHONFMU3_VERSION:
            # Every pythonfmu3 FMU in a process shares one pythonfmu3 package; whichever was
            # imported first serves all of them.
            self.log(f"{self.instance_name}: running with pythonfmu3 "
                     f"{pythonfmu3.__version__} (another FMU's copy?); built for "
                     f"{PYTHONFMU3_VERSION}", Fmi3Status.warning)

    def _declare_real(self, spec: ParamSpec | VarSpec, role: str,
                      setter: Callable[[Any], None] | None,
                      getter: Callable[[], float] | None) -> None:
        if role == "output":
            var = Float64(spec.name, causality=Fmi3Causality.output,
                          variability=Fmi3Variability.continuous,
                          initial=Fmi3Initial.calculated, description=spec.description,
                          getter=getter, unit=spec.unit)
        else:
            variability = (Fmi3Variability.continuous if role == "input" else
                           Fmi3Variability.tunable if spec.tunable else Fmi3Variability.fixed)
            var = Float64(spec.name, start=getattr(self, spec.name),
                          causality=_CAUSALITY[role], variability=variability,
                          description=spec.description, setter=setter, unit=spec.unit)
        self.register_variable(var, nested=False)

    def _declare_string(self, param: StringParam, setter: Callable[[Any], None]) -> None:
        self.register_variable(
            String(param.name, start=param.default, causality=Fmi3Causality.parameter,
                   variability=Fmi3Variability.fixed, description=param.description,
                   setter=setter),
            nested=False,
        )

    @property
    def time(self) -> float:
        """Simulation time (s): the independent variable; restored with an FMU state."""
        return self._time

    @time.setter
    def time(self, value: float) -> None:
        self._time = float(value)

    def _refuse_time(self, value: float) -> None:
        msg = (f"{self.instance_name}: the independent variable 'time' cannot be set "
               f"(got {value!r}); the start time is fmi3EnterInitializationMode's startTime")
        self.log(msg, Fmi3Status.error)
        raise CraneError(msg)

    def _slow_get_reals(self, vrs: list[int]) -> list[float]:
        return Fmi3Slave.get_float64(self, vrs)

    def _slow_set_real(self, vr: int, value: float) -> None:
        if vr == START_TIME_VR:
            self.setup_experiment(value)
            return
        Fmi3Slave.set_float64(self, [vr], [value])

    get_float64 = CraneFmu._fast_get_reals
    set_float64 = CraneFmu._fast_set_reals

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        try:
            parsed = json.loads(bytes(state).decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            return {_UNREADABLE: f"not JSON text ({exc})"}
        if not (isinstance(parsed, dict) and {"vars", "hidden", "meta"} <= set(parsed)):
            return {_UNREADABLE: "JSON, but not a cranefmu FMU state (vars, hidden, meta)"}
        return parsed

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        if _UNREADABLE in state:
            msg = (f"{self.instance_name}: fmi3DeserializeFMUState got bytes that are not an "
                   f"FMU state of {type(self).__name__}: {state[_UNREADABLE]}; the instance "
                   "is unchanged")
            self.log(msg, Fmi3Status.error)
            raise CraneError(msg)
        unknown = sorted(set(state["vars"]) - {v.name for v in self.vars.values()})
        if unknown:
            msg = (f"{self.instance_name}: the FMU state has variables {type(self).__name__} "
                   f"does not have ({', '.join(unknown[:5])}); saved by another model? The "
                   "instance is unchanged")
            self.log(msg, Fmi3Status.error)
            raise CraneError(msg)
        CraneFmu._set_fmu_state(self, state)


install_c_entries(CraneSlave3)


def fmi3_class(binding: type[CraneFmu]) -> type:
    """The FMI 3.0 FMU class of a model binding (e.g. ``plant_fmu.CranePlant``)."""
    return fmi_class(binding, CraneSlave3)
