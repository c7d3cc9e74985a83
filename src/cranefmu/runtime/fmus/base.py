"""The thin FMI 2.0 binding shared by every cranefmu FMU.

A concrete FMU declares three tables (``PARAMS``, ``INPUTS``, ``OUTPUTS``; the model
modules own them; optional ``STRING_PARAMS``) and three hooks:

* :meth:`CraneSlave._create_model` builds the plain-Python model from checked parameters,
* :meth:`CraneSlave._step` advances it over one communication step and returns outputs,
* :meth:`CraneSlave._initial_outputs` gives the outputs before the first step,

plus, if the model's state is not ``model.get_state()``/``set_state()``, the
``_hidden_state``/``_restore_hidden_state`` pair.

Everything FMI-specific lives here: variable registration with units (the builder reads
:meth:`CraneSlave.variable_specs` for modelDescription.xml), parameter checks at
initialisation, NaN/inf input checks and the inputs' plausible ranges (``VarSpec.min``/
``max``), call-sequence checks, logging errors instead of
raising through the C layer, and FMU state including the model's hidden state.

FMI status a user sees (Linux FMUs built with the native wrapper, see
``cranefmu/build/native/fmi2_wrapper.c``; pythonfmu's own status in brackets, which is what
the win64 binary and FMUs built without a C compiler report). On Linux the wrapper's
``fmi2_guard.c`` refuses call-sequence and argument errors (state machine, unknown value
references, sets FMI forbids, bad times) before they reach this class, and a message
logged here with status error makes the call's status fmi2Error; the checks below remain
for the other binaries (docs/using-the-fmus.md lists every case):

===============================================  ===========================================
refused step (bad input, workspace limit, step   fmi2Error [fmi2Discard]: ``do_step`` logs
size <= 0, doStep after an error or before       the message with status error and returns
initialisation)                                  False
refused parameter (out of range at               fmi2Error [fmi2Fatal]: a Python exception
exitInitializationMode, fixed parameter set      in the callback; the log carries its
after initialisation), any other Python          message. The instance stays usable:
exception in a callback                          terminate, reset, set a saved FMU state or
                                                 free it.
===============================================  ===========================================

Every message names the variable, its value and the allowed range, and at run time the
simulation time. After a refused step the instance refuses further steps until it is
reset, re-instantiated or given a saved FMU state (fmi2SetFMUstate), as FMI prescribes
after fmi2Error.

FMU state (fmi2GetFMUstate/SetFMUstate/Serialize/DeSerialize): every registered variable,
the life-cycle flags and the model's hidden state, copied through JSON at the time of
saving (so a saved state never aliases the running model and serialisation is exact:
floats round-trip bit for bit). Restoring into a fresh instance rebuilds the model from
the restored parameters first.
"""

from __future__ import annotations

import ctypes
import functools
import json
import math
import operator
import traceback
from collections.abc import Callable
from typing import Any, ClassVar

import pythonfmu
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from ..errors import CraneError, InputError, ParameterError
from ..params import ParamSpec, VarSpec, validate

#: pythonfmu release the FMUs are built for (cranefmu.build checks the installed one).
PYTHONFMU_VERSION = "0.7.0"

#: Methods pythonfmu's C layer calls on an instance (PySlaveInstance.cpp).
C_ENTRY_POINTS = (
    "setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step",
    "terminate", "get_real", "get_integer", "get_boolean", "get_string", "set_real",
    "set_integer", "set_boolean", "set_string", "_get_fmu_state", "_set_fmu_state",
)

_py_incref = ctypes.pythonapi.Py_IncRef
_py_incref.argtypes = [ctypes.py_object]
_py_incref.restype = None


def _restore_c_references(slave: Fmi2Slave) -> None:
    """Give back the references pythonfmu's C layer is about to release wrongly.

    pythonfmu 0.7.0's ``handle_py_exception`` (every Python exception that reaches the C
    layer) calls ``cleanPyObject()``, which releases the instance's references to the FMU
    class, the slave object and its log queue without clearing the pointers; the instance
    lives on and ``fmi2FreeInstance`` releases them once more. Measured with
    ``sys.getrefcount`` from an fmpy host: each refused call drops the three counts by one.
    The log queue is then freed after the second refusal while the slave still uses it (a
    segfault on the next call), and after one refusal freeing the instance frees it twice
    (heap corruption, "corrupted double-linked list" when the process exits).
    """
    for obj in (type(slave), slave, slave._get_log_queue()):
        _py_incref(obj)


def _c_entry(method: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a method the C layer calls so that an escaping exception is compensated for
    (:func:`_restore_c_references`) exactly once per C call, also when entry points call
    each other."""
    if getattr(method, "_cranefmu_c_entry", False):
        return method

    @functools.wraps(method)
    def entry(self: Any, *args: Any, **kwargs: Any) -> Any:
        depth = self.__dict__.get("_c_depth", 0)
        self.__dict__["_c_depth"] = depth + 1
        try:
            return method(self, *args, **kwargs)
        except BaseException:
            if depth == 0:
                _restore_c_references(self)
            raise
        finally:
            self.__dict__["_c_depth"] = depth

    entry._cranefmu_c_entry = True  # type: ignore[attr-defined]
    return entry


class StringParam:
    """A string parameter (e.g. the trajectory path).

    Args:
        name: Variable name.
        default: Default text.
        description: One-line meaning.
    """

    def __init__(self, name: str, default: str, description: str) -> None:
        self.name = name
        self.default = default
        self.description = description


class CraneSlave(Fmi2Slave):
    """Base class of the cranefmu FMUs (not an FMU itself)."""

    PARAMS: ClassVar[tuple[ParamSpec, ...]] = ()
    STRING_PARAMS: ClassVar[tuple[StringParam, ...]] = ()
    INPUTS: ClassVar[tuple[VarSpec, ...]] = ()
    OUTPUTS: ClassVar[tuple[VarSpec, ...]] = ()
    #: Default experiment written into modelDescription.xml by the builder.
    DEFAULT_STEP: ClassVar[float] = 1e-3
    DEFAULT_STOP: ClassVar[float] = 10.0

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.author = "cranefmu"
        self.license = "MIT"
        self._initialized = False
        self._dirty = True
        self._failed_at: float | None = None
        self._terminated = False
        self.model: Any = None
        self._time = 0.0
        for p in self.PARAMS:
            self._declare(p.name, float(p.default), Fmi2Causality.parameter,
                          Fmi2Variability.tunable if p.tunable else Fmi2Variability.fixed,
                          p.description, tunable=p.tunable)
        for s in self.STRING_PARAMS:
            setattr(self, s.name, s.default)
            self.register_variable(
                String(s.name, causality=Fmi2Causality.parameter,
                       variability=Fmi2Variability.fixed, description=s.description,
                       setter=self._param_setter(s.name, tunable=False)),
                nested=False,
            )
        for v in self.INPUTS:
            self._declare(v.name, float(v.start), Fmi2Causality.input,
                          Fmi2Variability.continuous, v.description)
        for v in self.OUTPUTS:
            setattr(self, v.name, float(v.start))
            self.register_variable(
                Real(v.name, causality=Fmi2Causality.output,
                     variability=Fmi2Variability.continuous, initial=Fmi2Initial.calculated,
                     description=v.description, getter=self._output_getter(v.name)),
                nested=False,
            )
        self._input_names = tuple(v.name for v in self.INPUTS)
        self._input_ranges = tuple((v.name, v.min, v.max, v.unit) for v in self.INPUTS
                                   if math.isfinite(v.min) or math.isfinite(v.max))
        self._output_names = tuple(v.name for v in self.OUTPUTS)
        self._init_fast_paths()
        self._model_key: Any = None
        if pythonfmu.__version__ != PYTHONFMU_VERSION:
            # Every pythonfmu FMU in a process shares one pythonfmu package; whichever was
            # imported first serves all of them.
            self.log(f"fmi2Instantiate: running with pythonfmu {pythonfmu.__version__} "
                     f"(another FMU's copy?); built for {PYTHONFMU_VERSION}",
                     Fmi2Status.warning)

    def _init_fast_paths(self) -> None:
        """Tables for the per-step calls (pythonfmu calls a getter/setter closure per
        variable, which costs more than the models at 33 inputs; profiled).

        Every Real variable registered here reads as the attribute of its name (outputs
        once initialised, see :meth:`_output_getter`), and every input writes as one;
        anything else (parameters with their checks, variables a subclass adds) keeps
        pythonfmu's getter/setter.
        """
        ours = {v.name for v in (*self.PARAMS, *self.INPUTS, *self.OUTPUTS)}
        real = {vr: var.name for vr, var in self.vars.items()
                if isinstance(var, Real) and var.name in ours}
        self._real_attr: dict[int, str] = real
        inputs = set(self._input_names)
        self._input_attr: dict[int, str] = {vr: n for vr, n in real.items() if n in inputs}
        self._real_getters: dict[tuple[int, ...], Callable[[Any], tuple[Any, ...]]] = {}
        names = self._input_names
        get = operator.attrgetter(*names) if names else (lambda obj: ())
        self._get_inputs: Callable[[Any], tuple[float, ...]] = (
            (lambda obj: (get(obj),)) if len(names) == 1 else get)
        ranged = tuple(r[0] for r in self._input_ranges)
        self._ranged_getter = (operator.attrgetter(*ranged) if len(ranged) > 1 else
                               (lambda obj: (getattr(obj, ranged[0]),)) if ranged else
                               (lambda obj: ()))
        self._range_lo = tuple(r[1] for r in self._input_ranges)
        self._range_hi = tuple(r[2] for r in self._input_ranges)
        # Outputs published and inputs set straight into the instance dict unless something
        # else (a class attribute such as a property) could intercept setattr.
        self._publish_dict = (type(self).__setattr__ is object.__setattr__ and not any(
            hasattr(type(self), n) for n in (*self._output_names, *self._input_names)))

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # A subclass that overrides a C entry point keeps the reference compensation.
        for name in C_ENTRY_POINTS:
            if name in cls.__dict__:
                setattr(cls, name, _c_entry(cls.__dict__[name]))

    @classmethod
    def variable_specs(cls) -> dict[str, ParamSpec | VarSpec]:
        """Name -> spec (unit, description, range) of every Real variable of this FMU.

        The builder writes units and ranges into modelDescription.xml from this; a subclass
        that registers further Real variables extends it.
        """
        return {s.name: s for s in (*cls.PARAMS, *cls.INPUTS, *cls.OUTPUTS)}

    # -- declarations -------------------------------------------------------------------

    def _declare(self, name: str, start: float, causality: Fmi2Causality,
                 variability: Fmi2Variability, description: str, tunable: bool = True) -> None:
        setattr(self, name, start)
        setter = (self._param_setter(name, tunable)
                  if causality == Fmi2Causality.parameter else None)
        self.register_variable(
            Real(name, start=start, causality=causality, variability=variability,
                 description=description, setter=setter),
            nested=False,
        )

    def _param_setter(self, name: str, tunable: bool):
        def setter(value: Any) -> None:
            if self._initialized and not tunable:
                msg = (f"parameter '{name}' may not change after initialisation "
                       f"(variability fixed); it stays {getattr(self, name)!r}")
                # Logged as plain text: pythonfmu logs only the exception's repr.
                self.log(f"fmi2SetReal: {msg}", Fmi2Status.error)
                raise ParameterError(msg)
            setattr(self, name, value)
            self._dirty = True
        return setter

    def _output_getter(self, name: str):
        def getter() -> float:
            if not self._initialized:
                # Initialisation mode: outputs follow the parameters and inputs set so far.
                try:
                    self._prepare()
                except CraneError as exc:
                    self.log(f"fmi2GetReal: output '{name}' cannot be computed yet: {exc}",
                             Fmi2Status.error)
                    raise
            return getattr(self, name)
        return getter

    # -- hooks for subclasses -----------------------------------------------------------

    def _create_model(self, params: dict[str, float], strings: dict[str, str]) -> Any:
        """Build the plain-Python model; raise :class:`CraneError` for bad parameters."""
        raise NotImplementedError

    def _initial_outputs(self, inputs: dict[str, float]) -> dict[str, float]:
        """Outputs at the start time, before any step (may use the inputs)."""
        raise NotImplementedError

    def _step(self, t: float, h: float, inputs: dict[str, float]) -> dict[str, float]:
        """Advance the model from ``t`` to ``t + h`` and return the outputs."""
        raise NotImplementedError

    def _hidden_state(self) -> Any:
        """JSON-able hidden state of the model (integrators, filters, RNG)."""
        return self.model.get_state()

    def _restore_hidden_state(self, state: Any) -> None:
        self.model.set_state(state)

    # -- FMI life cycle -----------------------------------------------------------------

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._time = float(start_time)

    def _params(self) -> dict[str, float]:
        return validate(self.PARAMS, {p.name: getattr(self, p.name) for p in self.PARAMS},
                        owner=self.modelName or type(self).__name__)

    def _inputs(self) -> dict[str, float]:
        return dict(zip(self._input_names, self._get_inputs(self), strict=True))

    def _publish(self, outputs: dict[str, float]) -> None:
        if self._publish_dict:
            self.__dict__.update(outputs)
            return
        for name, value in outputs.items():
            setattr(self, name, value)

    # -- per-step variable access (pythonfmu's semantics, fewer Python calls) -----------

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._initialized:
            # A master asks for the same value references every step: one attrgetter per
            # list, cached (bounded, in case a host asks for ever new lists).
            key = tuple(vrs)
            get = self._real_getters.get(key)
            if get is None:
                attr = self._real_attr
                if not all(vr in attr for vr in key):  # not ours: pythonfmu's getters
                    return Fmi2Slave.get_real(self, vrs)
                names = [attr[vr] for vr in key]
                get = (operator.attrgetter(*names) if len(names) > 1 else
                       (lambda obj: (getattr(obj, names[0]),)) if names else
                       (lambda obj: ()))
                if len(self._real_getters) < 64:
                    self._real_getters[key] = get
            return list(map(float, get(self)))
        return Fmi2Slave.get_real(self, vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        inputs = self._input_attr
        names = list(map(inputs.get, vrs))
        if self._publish_dict and None not in names:
            # Inputs only (every step): plain attributes, so straight into the instance dict.
            self.__dict__.update(zip(names, values, strict=False))
            return
        for vr, value in zip(vrs, values, strict=False):  # as pythonfmu: shortest wins
            name = inputs.get(vr)
            if name is not None:
                setattr(self, name, value)
            else:  # parameters (checked setters), outputs, wrong types: pythonfmu's way
                Fmi2Slave.set_real(self, [vr], [value])

    def _build_model(self) -> None:
        params = self._params()
        strings = {s.name: getattr(self, s.name) for s in self.STRING_PARAMS}
        self.model = self._create_model(params, strings)
        self._model_key = (params, strings)
        self._dirty = False

    def _prepare(self) -> None:
        """Rebuild the model if parameters changed; publish the initial outputs."""
        if self._dirty or self.model is None:
            self._build_model()
        inputs = self._inputs()
        # Initial outputs from a NaN or implausible input would be garbage (a controller
        # commanding full force): the same checks as in do_step.
        self._check_inputs(self._time, inputs)
        self._publish(self._initial_outputs(inputs))

    def exit_initialization_mode(self) -> None:
        try:
            self._prepare()
        except CraneError as exc:
            self.log(f"fmi2ExitInitializationMode: initialisation refused: {exc}",
                     Fmi2Status.error)
            raise
        self._initialized = True

    def terminate(self) -> None:
        # FMI 2.0 (state machine, 4.2.4): after fmi2Terminate only fmi2Reset and
        # fmi2FreeInstance; fmi2Reset re-creates the Python object, clearing the flag.
        self._terminated = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self._initialized:
            self.log("doStep called before exitInitializationMode", Fmi2Status.error)
            return False
        if self._terminated:
            self.log("doStep called after fmi2Terminate; reset or free the instance",
                     Fmi2Status.error)
            return False
        if self._failed_at is not None:
            self.log(f"doStep after an error at t = {self._failed_at:.6g} s; "
                     "reset or re-instantiate the FMU", Fmi2Status.error)
            return False
        if not (step_size > 0.0) or not math.isfinite(step_size):
            self.log(f"communication step size {step_size!r} s must be finite and > 0",
                     Fmi2Status.error)
            return False
        try:
            inputs = self._inputs()
            self._check_inputs(current_time, inputs)
            self._publish(self._step(current_time, step_size, inputs))
        except CraneError as exc:
            self._failed_at = current_time
            self.log(f"fmi2DoStep: {exc}", Fmi2Status.error)
            return False
        except Exception:  # a bug must not take the importing process down
            self._failed_at = current_time
            self.log(f"fmi2DoStep: internal error at t = {current_time:.6g} s:\n"
                     f"{traceback.format_exc()}", Fmi2Status.error)
            return False
        self._time = current_time + step_size
        return True

    def _check_inputs(self, current_time: float, inputs: dict[str, float]) -> None:
        """Refuse non-finite inputs and inputs outside their plausible range (InputError)."""
        # Fast accept: a finite sum means every value is finite (NaN and inf propagate),
        # and all() over C-level comparisons; the loops below only name the culprit.
        values = self._ranged_getter(self)
        if (math.isfinite(sum(inputs.values()))
                and all(map(operator.le, self._range_lo, values))
                and all(map(operator.le, values, self._range_hi))):
            return
        for name, value in inputs.items():
            if not math.isfinite(value):
                raise InputError(f"input '{name}' = {value!r} at t = {current_time:.6g} s "
                                 "is not a finite number")
        for name, lo, hi, unit in self._input_ranges:
            value = inputs[name]
            if not lo <= value <= hi:
                raise InputError(f"input '{name}' = {value!r} {unit} at t = "
                                 f"{current_time:.6g} s is outside its plausible range "
                                 f"[{lo:g}, {hi:g}] {unit} (a broken signal?)")

    # -- FMU state ----------------------------------------------------------------------

    def _get_fmu_state(self) -> dict[str, Any]:
        state = {
            # Attributes, not getters: an output getter would build the model.
            "vars": {v.name: getattr(self, v.name) for v in self.vars.values()},
            "hidden": self._hidden_state() if self.model is not None else None,
            "meta": [self._initialized, self._failed_at, self._time],
        }
        # A deep copy now, so the saved state never aliases the running model, and a
        # non-JSON-able hidden state fails at saving rather than at serialising.
        try:
            return json.loads(json.dumps(state, allow_nan=True))
        except (TypeError, ValueError) as exc:
            raise CraneError(
                f"fmi2GetFMUstate: the FMU state of {type(self).__name__} is not "
                f"JSON-able ({exc}); get_state() must return plain numbers, strings, lists "
                "and dicts"
            ) from None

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
            return {"invalid": f"the payload is not a cranefmu FMU state ({exc})"}
        if not (isinstance(state, dict) and {"vars", "hidden", "meta"} <= state.keys()):
            return {"invalid": "the payload is not a cranefmu FMU state (keys missing)"}
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        if "invalid" in state or set(state.get("vars", ())) != {
                v.name for v in self.vars.values()}:
            msg = (f"fmi2SetFMUstate: {state.get('invalid', 'the state has other variables')}"
                   f"; the state of {type(self).__name__} is unchanged")
            self.log(msg, Fmi2Status.error)
            raise CraneError(msg)
        for name, value in state["vars"].items():
            setattr(self, name, value)
        self._initialized, self._failed_at, self._time = state["meta"]
        self._dirty = True
        if state["hidden"] is not None:
            params = self._params()
            strings = {s.name: getattr(self, s.name) for s in self.STRING_PARAMS}
            # Rebuilding can be costly (the controller checks its design conditions);
            # the hidden state overwrites everything that evolves anyway.
            if self.model is None or self._model_key != (params, strings):
                self._build_model()
            self._restore_hidden_state(json.loads(json.dumps(state["hidden"])))
            self._dirty = False


for _name in C_ENTRY_POINTS:
    setattr(CraneSlave, _name, _c_entry(getattr(CraneSlave, _name)))
del _name
