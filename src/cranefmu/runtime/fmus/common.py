"""What every cranefmu FMU does, whichever FMI version binds it (no pythonfmu import here).

A model binding (``plant_fmu.py`` and its siblings) subclasses :class:`CraneFmu` and
declares three tables (``PARAMS``, ``INPUTS``, ``OUTPUTS``; the model modules own them;
optional ``STRING_PARAMS``) and three hooks:

* :meth:`CraneFmu._create_model` builds the plain-Python model from checked parameters,
* :meth:`CraneFmu._step` advances it over one communication step and returns outputs,
* :meth:`CraneFmu._initial_outputs` gives the outputs before the first step,

plus, if the model's state is not ``model.get_state()``/``set_state()``, the
``_hidden_state``/``_restore_hidden_state`` pair.

The FMI bindings (:mod:`.base` for FMI 2.0 over pythonfmu, :mod:`.fmi3` for FMI 3.0 over
pythonfmu3) combine a model binding with their slave class and supply only what differs
between the two libraries: the variable classes and enumerations, the library's own
getters and setters (the slow paths below), the names of the methods their C layer calls,
and the library version check. Everything else lives here: parameter checks at
initialisation, NaN/inf input checks and the inputs' plausible ranges (``VarSpec.min``/
``max``), call-sequence checks, logging errors instead of raising through the C layer, the
per-step fast paths of the Real getters and setters, and FMU state including the model's
hidden state.

FMI status a user sees (Linux FMUs built with the native wrappers, see
``cranefmu/build/native/``; the library's own status in brackets, which is what the Windows
binaries and FMUs built without a C compiler report):

===============================================  ===========================================
refused step (bad input, workspace limit, step   Error [Discard]: ``do_step`` logs the
size <= 0, doStep after an error or before       message with status error and returns
initialisation)                                  False
refused parameter (out of range at               Error [Fatal]: a Python exception in a
exitInitializationMode, fixed parameter set      callback; the log carries its message. The
after initialisation), any other Python          instance stays usable: terminate, reset,
exception in a callback                          set a saved FMU state or free it.
===============================================  ===========================================

Every message names the variable, its value and the allowed range, and at run time the
simulation time. After a refused step the instance refuses further steps until it is
reset, re-instantiated or given a saved FMU state, as FMI prescribes after an error.

FMU state (get/set/serialise): every registered variable, the life-cycle flags and the
model's hidden state, copied through JSON at the time of saving (so a saved state never
aliases the running model and serialisation is exact: floats round-trip bit for bit).
Restoring into a fresh instance rebuilds the model from the restored parameters first.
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

from ..errors import CraneError, InputError, ParameterError
from ..params import ParamSpec, VarSpec, validate
from ..variant import describe as describe_variant

_py_incref = ctypes.pythonapi.Py_IncRef
_py_incref.argtypes = [ctypes.py_object]
_py_incref.restype = None


def _restore_c_references(slave: Any) -> None:
    """Give back the references the library's C layer is about to release wrongly.

    pythonfmu 0.7.0's and pythonfmu3 0.3.4's ``handle_py_exception`` (every Python exception
    that reaches the C layer) calls ``cleanPyObject()``, which releases the instance's
    references to the FMU class, the slave object and its log queue without clearing the
    pointers; the instance lives on and freeing it releases them once more. Measured with
    ``sys.getrefcount`` from an fmpy host: each refused call drops the three counts by one.
    The log queue is then freed after the second refusal while the slave still uses it (a
    segfault on the next call), and after one refusal freeing the instance frees it twice
    (heap corruption, "corrupted double-linked list" when the process exits).
    """
    for obj in (type(slave), slave, slave._get_log_queue()):
        _py_incref(obj)


def c_entry(method: Callable[..., Any]) -> Callable[..., Any]:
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


class CraneFmu:
    """FMI-independent base of the model bindings (not an FMU by itself).

    An FMI binding subclass provides :meth:`_declare_real`, :meth:`_declare_string`,
    :meth:`_slow_get_reals`, :meth:`_slow_set_real`, ``log``, :data:`REAL_TYPE`,
    :data:`WARNING`, :data:`ERROR`, :data:`FMI_PREFIX` and :data:`C_ENTRY_POINTS`, and
    calls :meth:`_setup` from its ``__init__``.
    """

    PARAMS: ClassVar[tuple[ParamSpec, ...]] = ()
    STRING_PARAMS: ClassVar[tuple[StringParam, ...]] = ()
    INPUTS: ClassVar[tuple[VarSpec, ...]] = ()
    OUTPUTS: ClassVar[tuple[VarSpec, ...]] = ()
    #: Default experiment written into modelDescription.xml by the builder.
    DEFAULT_STEP: ClassVar[float] = 1e-3
    DEFAULT_STOP: ClassVar[float] = 10.0
    #: Methods the FMI library's C layer calls on an instance (set by the FMI binding).
    C_ENTRY_POINTS: ClassVar[tuple[str, ...]] = ()
    #: The library's Real/Float64 variable class (set by the FMI binding).
    REAL_TYPE: ClassVar[type] = object
    #: The library's status enum members for warnings and errors (set by the FMI binding).
    WARNING: ClassVar[Any] = None
    ERROR: ClassVar[Any] = None
    #: Prefix of the FMI function names in messages ("fmi2", "fmi3").
    FMI_PREFIX: ClassVar[str] = "fmi"

    # What the FMI binding supplies -----------------------------------------------------

    def _declare_real(self, spec: ParamSpec | VarSpec, role: str,
                      setter: Callable[[Any], None] | None,
                      getter: Callable[[], float] | None) -> None:
        """Register a Real variable; ``role`` is "parameter", "input" or "output"."""
        raise NotImplementedError

    def _declare_string(self, param: StringParam, setter: Callable[[Any], None]) -> None:
        raise NotImplementedError

    def _slow_get_reals(self, vrs: list[int]) -> list[float]:
        """The library's own Real getter (every variable through its getter)."""
        raise NotImplementedError

    def _slow_set_real(self, vr: int, value: float) -> None:
        """The library's own Real setter for one variable (checks its type)."""
        raise NotImplementedError

    # -- set-up -------------------------------------------------------------------------

    def _setup(self) -> None:
        """Declare every variable and the life-cycle state (called by the FMI binding)."""
        self.author = "cranefmu"
        self.license = "MIT"
        self._initialized = False
        self._dirty = True
        self._failed_at: float | None = None
        self._terminated = False
        self.model: Any = None
        self._time = 0.0
        for p in self.PARAMS:
            setattr(self, p.name, float(p.default))
            self._declare_real(p, "parameter", self._param_setter(p.name, p.tunable), None)
        for s in self.STRING_PARAMS:
            setattr(self, s.name, s.default)
            self._declare_string(s, self._param_setter(s.name, tunable=False))
        for v in self.INPUTS:
            setattr(self, v.name, float(v.start))
            self._declare_real(v, "input", None, None)
        for v in self.OUTPUTS:
            setattr(self, v.name, float(v.start))
            self._declare_real(v, "output", None, self._output_getter(v.name))
        self._input_names = tuple(v.name for v in self.INPUTS)
        self._input_ranges = tuple((v.name, v.min, v.max, v.unit) for v in self.INPUTS
                                   if math.isfinite(v.min) or math.isfinite(v.max))
        self._output_names = tuple(v.name for v in self.OUTPUTS)
        self._init_fast_paths()
        self._model_key: Any = None
        # Which runtime this instance runs (compiled modules or the sources, and why). Not
        # prefixed with instance_name: the native wrapper reuses a freed instance for the
        # next one (its pool), and the host's logger gets the instance's name anyway.
        self.log(describe_variant())

    def _init_fast_paths(self) -> None:
        """Tables for the per-step calls (the libraries call a getter/setter closure per
        variable, which costs more than the models at 33 inputs; profiled).

        Every Real variable registered here reads as the attribute of its name (outputs
        once initialised, see :meth:`_output_getter`), and every input writes as one;
        anything else (parameters with their checks, variables a subclass adds) keeps the
        library's getter/setter.
        """
        ours = {v.name for v in (*self.PARAMS, *self.INPUTS, *self.OUTPUTS)}
        real = {vr: var.name for vr, var in self.vars.items()
                if isinstance(var, self.REAL_TYPE) and var.name in ours}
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
        for name in cls.C_ENTRY_POINTS:
            if name in cls.__dict__:
                setattr(cls, name, c_entry(cls.__dict__[name]))

    @classmethod
    def variable_specs(cls) -> dict[str, ParamSpec | VarSpec]:
        """Name -> spec (unit, description, range) of every Real variable of this FMU.

        The builders write units and ranges into modelDescription.xml from this; a subclass
        that registers further Real variables extends it.
        """
        return {s.name: s for s in (*cls.PARAMS, *cls.INPUTS, *cls.OUTPUTS)}

    def _param_setter(self, name: str, tunable: bool):
        def setter(value: Any) -> None:
            if self._initialized and not tunable:
                msg = (f"parameter '{name}' may not change after initialisation "
                       f"(variability fixed); it stays {getattr(self, name)!r}")
                # Logged as plain text: the libraries log only the exception's repr.
                self.log(f"{self.FMI_PREFIX}SetReal: {msg}", self.ERROR)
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
                    # The one message of the refused get (the C layer adds none of use).
                    self.log(f"{self.FMI_PREFIX}GetReal: output '{name}' cannot be "
                             f"computed yet: {exc}", self.ERROR)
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

    # -- per-step variable access (the libraries' semantics, fewer Python calls) --------

    def _fast_get_reals(self, vrs: list[int]) -> list[float]:
        """The FMI binding's get_real/get_float64."""
        if self._initialized:
            # A master asks for the same value references every step: one attrgetter per
            # list, cached (bounded, in case a host asks for ever new lists).
            key = tuple(vrs)
            get = self._real_getters.get(key)
            if get is None:
                attr = self._real_attr
                if not all(vr in attr for vr in key):  # not ours: the library's getters
                    return self._slow_get_reals(vrs)
                names = [attr[vr] for vr in key]
                get = (operator.attrgetter(*names) if len(names) > 1 else
                       (lambda obj: (getattr(obj, names[0]),)) if names else
                       (lambda obj: ()))
                if len(self._real_getters) < 64:
                    self._real_getters[key] = get
            return list(map(float, get(self)))
        return self._slow_get_reals(vrs)

    def _fast_set_reals(self, vrs: list[int], values: list[float]) -> None:
        """The FMI binding's set_real/set_float64."""
        inputs = self._input_attr
        names = list(map(inputs.get, vrs))
        if self._publish_dict and None not in names:
            # Inputs only (every step): plain attributes, so straight into the instance dict.
            self.__dict__.update(zip(names, values, strict=False))
            return
        for vr, value in zip(vrs, values, strict=False):  # as the libraries: shortest wins
            name = inputs.get(vr)
            if name is not None:
                setattr(self, name, value)
            else:  # parameters (checked setters), outputs, wrong types: the library's way
                self._slow_set_real(vr, value)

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
            self.log(f"{self.FMI_PREFIX}ExitInitializationMode: initialisation refused: "
                     f"{exc}", self.ERROR)
            raise
        self._initialized = True

    def terminate(self) -> None:
        # FMI (state machine): after Terminate only Reset and FreeInstance; Reset re-creates
        # the Python object, clearing the flag.
        self._terminated = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self._initialized:
            self.log("doStep called before exitInitializationMode", self.ERROR)
            return False
        if self._terminated:
            self.log(f"doStep called after {self.FMI_PREFIX}Terminate; reset or free the "
                     "instance", self.ERROR)
            return False
        if self._failed_at is not None:
            self.log(f"doStep after an error at t = {self._failed_at:.6g} s; "
                     "reset or re-instantiate the FMU", self.ERROR)
            return False
        if not (step_size > 0.0) or not math.isfinite(step_size):
            self.log(f"communication step size {step_size!r} s must be finite and > 0",
                     self.ERROR)
            return False
        try:
            inputs = self._inputs()
            self._check_inputs(current_time, inputs)
            self._publish(self._step(current_time, step_size, inputs))
        except CraneError as exc:
            self._failed_at = current_time
            self.log(f"{self.FMI_PREFIX}DoStep: {exc}", self.ERROR)
            return False
        except Exception:  # a bug must not take the importing process down
            self._failed_at = current_time
            self.log(f"{self.FMI_PREFIX}DoStep: internal error at t = {current_time:.6g} s:\n"
                     f"{traceback.format_exc()}", self.ERROR)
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
            "meta": [self._initialized, self._failed_at, self._time, self._terminated],
        }
        # A deep copy now, so the saved state never aliases the running model, and a
        # non-JSON-able hidden state fails at saving rather than at serialising.
        try:
            return json.loads(json.dumps(state, allow_nan=True))
        except (TypeError, ValueError) as exc:
            raise CraneError(
                f"{self.FMI_PREFIX}GetFMUstate: the FMU state of {type(self).__name__} is not "
                f"JSON-able ({exc}); get_state() must return plain numbers, strings, lists "
                "and dicts"
            ) from None

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        for name, value in state["vars"].items():
            setattr(self, name, value)
        self._initialized, self._failed_at, self._time = state["meta"][:3]
        # A state saved before terminate may be stepped on (FMI: set state, then doStep).
        self._terminated = bool(state["meta"][3]) if len(state["meta"]) > 3 else False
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


def install_c_entries(cls: type[Any]) -> None:
    """Wrap every C entry point of ``cls`` (an FMI binding's slave class) with
    :func:`c_entry`."""
    for name in cls.C_ENTRY_POINTS:  # type: ignore[attr-defined]
        setattr(cls, name, c_entry(getattr(cls, name)))


@functools.cache
def fmi_class(binding: type[Any], slave: type[Any]) -> type:
    """The FMU class of a model binding under an FMI binding's slave class: named as the
    model (the FMUs' modelName), with the binding's tables and hooks first in the MRO."""
    cls = type(binding.__name__, (binding, slave), {
        "__module__": binding.__module__, "__qualname__": binding.__qualname__,
        "__doc__": binding.__doc__,
    })
    install_c_entries(cls)  # entry points a binding overrides
    return cls
