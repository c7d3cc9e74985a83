"""Property-based FMI 2.0 and FMI 3.0 conformance: random call sequences, random arguments.

A hypothesis ``RuleBasedStateMachine`` per FMU and FMI version sends raw FMI calls to a
child process (tests/fmi_driver.py, ctypes straight onto the Linux binary) and predicts
every status from its own model of the co-simulation state machine (FMI 2.0.4 section
4.2.4, FMI 3.0 section 4.2 without event mode: which function in which state, which
variable may be set in which state) and of the documented refusals (docs/using-the-fmus.md):
unknown value references, wrong types, NULL arrays, non-finite or negative times, step
sizes <= 0, a doStep that does not start where the last ended, calls on a freed instance,
calls after Terminate and after a fatal error (a reset whose model cannot be re-created:
then every call but free is refused with fmi2Fatal/fmi3Fatal), garbage / bit-flipped /
truncated serialized states and intact ones of another FMU or format version, NaN or
out-of-range parameters and inputs (refused at exitInitializationMode or doStep by the
model).

Asserted for every call: no crash (the child answers), the predicted status, exactly one
error message with an error or fatal status (none otherwise, none for a freed instance,
which has no logger) whatever loggingOn says, and no Python exception text. At the end of
every sequence the same child runs a clean simulation in a fresh instance, which must be
bit-identical to the one of a child that never saw the abuse.

The FMUs have parameters (fixed), inputs, outputs, FMI 3.0's independent variable and
String parameters; they have no locals, constants or calculated parameters, so the guards'
refusals of those (check_vrs in src/cranefmu/build/native/) are not exercised here.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
    run_state_machine_as_test,
)

DRIVER = Path(__file__).resolve().parent / "fmi_driver.py"
MODELS = ("CranePlant", "CraneController", "CraneTrajectory", "Drive")
INSTANTIATED, INIT, STEP, STEP_FAILED, TERMINATED, ERROR, FATAL = (
    "instantiated", "initializationMode", "step", "stepFailed", "terminated", "error",
    "fatal")
ANY = {INSTANTIATED, INIT, STEP, STEP_FAILED, TERMINATED, ERROR}
GET_OK = ANY - {INSTANTIATED}
CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
              "logAll")
UNKNOWN_VR = 99999
CLEAN_STEPS = 8
FORBIDDEN_TEXT = ("py exception", "PyObject", "Traceback", "KeyError", "unknown error")


@dataclass(frozen=True)
class Fmi:
    """What differs between the FMI versions in the model of the state machine."""

    version: int
    #: States in which variables may be set (FMI 3.0 also after a failed step: inputs).
    set_ok: frozenset[str]
    #: Type letters of the driver that have no variable in these FMUs.
    other_types: tuple[str, ...]
    #: Whether fmi*SetDebugLogging refuses categories the modelDescription does not list.
    checks_categories: bool

    @property
    def prefix(self) -> str:
        return f"fmi{self.version}"


FMI2 = Fmi(2, frozenset({INSTANTIATED, INIT, STEP}), ("I", "B"), True)
FMI3 = Fmi(3, frozenset({INSTANTIATED, INIT, STEP, STEP_FAILED}), ("I", "L", "U", "B", "F"),
           False)


@dataclass(frozen=True)
class Variable:
    vr: int
    name: str
    type: str
    causality: str
    variability: str
    start: Any
    lo: float
    hi: float
    unit: str


def variables(unzipped: Path) -> tuple[list[Variable], float]:
    """The variables of an FMI 2.0 or 3.0 modelDescription (Real/Float64 "R", String "S")
    and the default step size."""
    root = ET.parse(unzipped / "modelDescription.xml").getroot()
    if root.get("fmiVersion", "").startswith("3"):
        elements = [(el, el) for el in root.find("ModelVariables")]
    else:
        elements = [(sv, next(e for e in sv if e.tag in ("Real", "String")))
                    for sv in root.iter("ScalarVariable")]
    out = []
    for sv, el in elements:
        kind = "S" if el.tag == "String" else "R"
        start = el.get("start")
        if start is None and el.find("Start") is not None:  # FMI 3.0 String: <Start value=>
            start = el.find("Start").get("value")
        out.append(Variable(
            int(sv.get("valueReference")), sv.get("name"), kind,
            sv.get("causality", "local"), sv.get("variability", "continuous"),
            float(start) if kind == "R" and start is not None else start,
            float(el.get("min", "-inf")), float(el.get("max", "inf")), el.get("unit", "")))
    h = float(root.find("DefaultExperiment").get("stepSize"))
    return out, h


@dataclass
class Model:
    """What the test expects the FMU to be in (copied into saved states)."""

    state: str = INSTANTIATED
    time: float = 0.0
    t0: float = 0.0
    stop: float | None = None
    bad: frozenset[str] = frozenset()  # parameters/inputs holding a refused value
    steps: int = 0
    logging: bool = True


class Child:
    def __init__(self, unzipped: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, str(DRIVER), str(unzipped)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)

    def __call__(self, **req: Any) -> dict[str, Any]:
        assert self.proc.stdin and self.proc.stdout
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait(timeout=30)
            err = self.proc.stderr.read() if self.proc.stderr else ""
            raise AssertionError(f"the child died during {req} (exit code "
                                 f"{self.proc.returncode}): {err[-2000:]}")
        return json.loads(line)

    def close(self) -> int:
        assert self.proc.stdin
        self.proc.stdin.write(json.dumps({"op": "quit"}) + "\n")
        self.proc.stdin.close()
        rc = self.proc.wait(timeout=60)
        for f in (self.proc.stdout, self.proc.stderr):
            if f:
                f.close()
        return rc


_REFERENCE: dict[tuple[str, float], Any] = {}
#: Amplitude of the clean run's input signal by unit (as tests/test_fmu_state.py).
AMPLITUDE = {"N": 300.0, "m": 0.02, "m/s": 0.02, "rad": 0.005, "rad/s": 0.005}


def clean_inputs(unzipped: Path, h: float) -> dict[str, list[float]]:
    """Input vr -> value before each step: start plus a unit-dependent sine."""
    ins = [v for v in variables(unzipped)[0] if v.causality == "input"]
    return {str(v.vr): [v.start + AMPLITUDE.get(v.unit, 0.0) * math.sin(3.0 * k * h + 0.7 * i)
                        for k in range(CLEAN_STEPS)] for i, v in enumerate(ins)}


def clean_run(child: Child, unzipped: Path, h: float) -> Any:
    res = child(op="clean_run", steps=CLEAN_STEPS, h=h, inputs=clean_inputs(unzipped, h))
    assert res["status"] == 0, res
    return res["value"]


def reference_run(unzipped: Path, h: float) -> Any:
    """The clean run in a child that sees nothing else (once per FMU, step and session)."""
    if (str(unzipped), h) not in _REFERENCE:
        child = Child(unzipped)
        value = clean_run(child, unzipped, h)
        assert child.close() == 0
        _REFERENCE[str(unzipped), h] = value
    return _REFERENCE[str(unzipped), h]


def experiment_ok(t0: float, tol_def: bool, tol: float, stop_def: bool, stop: float) -> bool:
    """Whether fmi2SetupExperiment / fmi3EnterInitializationMode accept these arguments."""
    return (math.isfinite(t0) and t0 >= 0 and (not tol_def or (math.isfinite(tol) and tol > 0))
            and (not stop_def or (math.isfinite(stop) and stop >= t0)))


#: Arguments of fmi2SetupExperiment / fmi3EnterInitializationMode, mostly valid ones (else
#: few sequences get to stepping).
EXPERIMENT = {"t0": st.sampled_from([0.0, 0.0, 0.0, 0.5, -1.0, math.nan, math.inf]),
              "stop_def": st.booleans(),
              "stop_delta": st.sampled_from([1.0, 1.0, 1.0, -0.5, math.nan]),
              "tol_def": st.booleans(),
              "tol": st.sampled_from([1e-6, 1e-6, 1e-6, 0.0, -1.0, math.nan])}


def machine_for(fmi: Fmi, unzipped: Path) -> type[RuleBasedStateMachine]:
    all_vars, h0 = variables(unzipped)
    by_vr = {v.vr: v for v in all_vars}
    reals = [v for v in all_vars if v.type == "R"]
    strings = [v for v in all_vars if v.type == "S"]
    vr_choice = st.sampled_from([v.vr for v in all_vars] + [UNKNOWN_VR])

    def bad_value(v: Variable) -> st.SearchStrategy[float]:
        opts = [math.nan, math.inf]
        if math.isfinite(v.hi):
            opts.append(v.hi + abs(v.hi) + 1.0)
        return st.sampled_from(opts)

    class FmiMachine(RuleBasedStateMachine):
        def __init__(self) -> None:
            super().__init__()
            self.child = Child(unzipped)
            self.m = Model()
            self.alive = False
            self.slots: dict[int, Model] = {}
            self.blobs: dict[int, Model] = {}
            self.next_id = 0

        # -- helpers ----------------------------------------------------------------
        def call(self, expected: int, **req: Any) -> dict[str, Any]:
            fatal = self.alive and self.m.state == FATAL and req["op"] != "free"
            if fatal:
                expected = 4  # every call but free, whatever its arguments
            res = self.child(**req)
            assert res["status"] == expected, (req, self.m, res)
            errors = [(s, m) for s, _c, m in res["log"] if s >= 3]
            if expected >= 3 and self.alive:
                assert len(errors) == 1, (req, res["log"])
                assert errors[0][1].startswith(fmi.prefix), errors
                assert errors[0][0] == expected, errors  # fatal with fmiXFatal
            elif expected < 3:
                assert not errors, (req, res["log"])
            text = " ".join(m for _s, _c, m in res["log"])
            assert not any(f in text for f in FORBIDDEN_TEXT), res["log"]
            if not self.m.logging:
                assert all(s >= 3 for s, _c, _m in res["log"]), res["log"]
            return res

        def allowed(self, states: set[str] | frozenset[str]) -> bool:
            return self.alive and self.m.state in states

        def status_in(self, states: set[str] | frozenset[str]) -> int:
            return 0 if self.allowed(states) else 3

        def new_id(self) -> int:
            self.next_id += 1
            return self.next_id

        # -- rules ------------------------------------------------------------------
        @initialize(logging=st.booleans())
        def start(self, logging: bool) -> None:
            self.instantiate(logging)

        @precondition(lambda self: not self.alive)
        @rule(logging=st.booleans())
        def instantiate(self, logging: bool) -> None:
            self.alive, self.m = True, Model(logging=logging)
            self.call(0, op="instantiate", logging=logging)

        @precondition(lambda self: self.alive)
        @rule()
        def free(self) -> None:
            self.call(0, op="free")
            self.alive = False
            self.slots.clear()  # their pointers are not reused by this test

        @precondition(lambda self: fmi.version == 2)
        @rule(**EXPERIMENT)
        def setup(self, t0: float, stop_def: bool, stop_delta: float, tol_def: bool,
                  tol: float) -> None:
            stop = t0 + stop_delta
            ok = self.allowed({INSTANTIATED}) and experiment_ok(t0, tol_def, tol, stop_def, stop)
            self.call(0 if ok else 3, op="setup", tol_def=tol_def, tol=tol, t0=t0,
                      stop_def=stop_def, stop=stop)
            if ok:
                self.m.t0, self.m.time = t0, t0
                self.m.stop = stop if stop_def else None

        @rule(**EXPERIMENT)
        def enter(self, t0: float, stop_def: bool, stop_delta: float, tol_def: bool,
                  tol: float) -> None:
            """FMI 2.0: the arguments went to setup; FMI 3.0 checks them here."""
            stop = t0 + stop_delta
            ok = self.allowed({INSTANTIATED}) and (
                fmi.version == 2 or experiment_ok(t0, tol_def, tol, stop_def, stop))
            self.call(0 if ok else 3, op="enter", tol_def=tol_def, tol=tol, t0=t0,
                      stop_def=stop_def, stop=stop)
            if ok:
                self.m.state = INIT
                if fmi.version == 3:
                    self.m.t0, self.m.time = t0, t0
                    self.m.stop = stop if stop_def else None

        @precondition(lambda self: self.allowed({INSTANTIATED}))
        @rule(t0=st.sampled_from([0.0, 0.25]), n=st.integers(0, 3))
        def to_step_mode(self, t0: float, n: int) -> None:
            """Set-up, initialisation and n steps with valid arguments in one rule
            (otherwise few sequences get to stepping)."""
            if fmi.version == 2:
                self.setup(t0, False, 0.0, False, 0.0)
            self.enter(t0, False, 0.0, False, 0.0)
            self.exit()
            self.valid_steps(n)

        @rule()
        def exit(self) -> None:
            if not self.allowed({INIT}):
                self.call(3, op="exit")
            elif self.m.bad:
                self.call(3, op="exit")
                self.m.state = ERROR
            else:
                self.call(0, op="exit")
                self.m.state, self.m.time = STEP, self.m.t0

        @precondition(lambda self: self.m.steps < 25)
        @rule(dt=st.sampled_from([0.0, 0.0, 0.0, 0.0, 0.0, 0.5, math.nan, -1.0]),
              h=st.sampled_from([h0, h0, h0, h0, 2 * h0, 0.0, -h0, math.nan, math.inf]))
        def dostep(self, dt: float, h: float) -> None:
            t = self.m.time + dt if dt != -1.0 else -1.0
            ok_args = (math.isfinite(t) and t >= 0 and math.isfinite(h) and h > 0
                       and dt == 0.0 and (self.m.stop is None or t + h <= self.m.stop))
            if not (self.allowed({STEP}) and ok_args):
                self.call(3, op="dostep", t=t, h=h)
            elif self.m.bad:
                self.call(3, op="dostep", t=t, h=h)
                self.m.state = STEP_FAILED
            else:
                self.call(0, op="dostep", t=t, h=h)
                self.m.time = t + h
                self.m.steps += 1

        @precondition(lambda self: self.allowed({STEP}) and self.m.steps < 25)
        @rule(n=st.integers(1, 3))
        def valid_steps(self, n: int) -> None:
            """A few steps with valid arguments (the rule above mostly refuses)."""
            for _ in range(n):
                if self.m.state == STEP and self.m.steps < 25:
                    self.dostep(0.0, h0)

        @rule()
        def terminate(self) -> None:
            ok = self.allowed({STEP, STEP_FAILED})
            self.call(0 if ok else 3, op="terminate")
            if ok:
                self.m.state = TERMINATED

        @rule()
        def reset(self) -> None:
            ok = self.allowed(ANY)
            self.call(0 if ok else 3, op="reset")
            if ok:
                self.m = Model(logging=self.m.logging)

        @precondition(lambda self: self.alive and self.m.state != FATAL)
        @rule(draw=st.integers(0, 5))
        def fatal(self, draw: int) -> None:
            """Now and then (not to end every sequence in the fatal state)."""
            if draw == 0:
                self.call(4, op="fatal")
                self.m.state = FATAL

        @rule(var=st.sampled_from(reals), data=st.data())
        def set_real(self, var: Variable, data: st.DataObject) -> None:
            good = var.start if var.start is not None else 0.0
            value = data.draw(st.one_of(st.just(good), st.just(good), bad_value(var)))
            settable_now = (var.variability != "constant"
                            and var.causality in ("parameter", "input")
                            and not (self.m.state in (STEP, STEP_FAILED)
                                     and var.causality == "parameter"
                                     and var.variability != "tunable"))
            ok = self.allowed(fmi.set_ok) and settable_now
            self.call(0 if ok else 3, op="set", type="R", vrs=[var.vr], values=[value])
            if ok:
                bad = set(self.m.bad) - {var.name}
                if not (math.isfinite(value) and var.lo <= value <= var.hi):
                    bad.add(var.name)
                self.m.bad = frozenset(bad)

        @rule(vrs=st.lists(vr_choice, min_size=0, max_size=4))
        def get_real(self, vrs: list[int]) -> None:
            known = all(vr in by_vr and by_vr[vr].type == "R" for vr in vrs)
            if not vrs:
                expected = self.status_in(GET_OK)
            elif not (self.allowed(GET_OK) and known):
                expected = 3
            elif (self.m.state in (INIT, ERROR) and self.m.bad
                  and any(by_vr[vr].causality == "output" for vr in vrs)):
                expected = 3  # an output needs the model, which refuses the values
            else:
                expected = 0
            res = self.call(expected, op="get", type="R", vrs=vrs)
            if expected == 0:
                assert len(res["value"]) == len(vrs)

        @rule(kind=st.sampled_from(fmi.other_types), setter=st.booleans(),
              vrs=st.lists(vr_choice, min_size=0, max_size=3))
        def wrong_type(self, kind: str, setter: bool, vrs: list[int]) -> None:
            # FMI 3.0's Float32 & co. have no variables at all: checked in any state.
            states = ANY if kind == "F" else fmi.set_ok if setter else GET_OK
            expected = self.status_in(states) if not vrs else 3
            self.call(expected, op="set" if setter else "get", type=kind, vrs=vrs,
                      values=[1] * len(vrs))

        @rule(setter=st.booleans(), kind=st.sampled_from(["R", "S"]))
        def null_arrays(self, setter: bool, kind: str) -> None:
            vr = (reals[0] if kind == "R" else (strings or reals)[0]).vr
            self.call(3, op="set" if setter else "get", type=kind, vrs=[vr],
                      values=[0.0 if kind == "R" else "x"], null=True)

        @precondition(lambda self: bool(strings))
        @rule(setter=st.booleans(), on_real=st.booleans())
        def string_access(self, setter: bool, on_real: bool) -> None:
            var = reals[0] if on_real else strings[0]
            if on_real:
                expected = 3
            elif setter:
                expected = 0 if self.allowed({INSTANTIATED, INIT}) else 3
            else:
                expected = self.status_in(GET_OK)
            self.call(expected, op="set" if setter else "get", type="S", vrs=[var.vr],
                      values=[strings[0].start or ""])

        @rule(on=st.booleans(), cats=st.lists(st.sampled_from([*CATEGORIES, "noSuchCat"]),
                                              max_size=2))
        def debug_logging(self, on: bool, cats: list[str]) -> None:
            ok = self.allowed(ANY) and not (fmi.checks_categories and "noSuchCat" in cats)
            self.call(0 if ok else 3, op="debug", on=on, cats=cats)
            if ok:
                self.m.logging = on

        @rule()
        def get_state(self) -> None:
            ok = self.allowed(ANY)
            slot = self.new_id()
            self.call(0 if ok else 3, op="get_state", slot=slot)
            if ok:
                self.slots[slot] = replace(self.m)

        @precondition(lambda self: bool(self.slots) and self.alive)
        @rule(data=st.data())
        def set_state(self, data: st.DataObject) -> None:
            slot = data.draw(st.sampled_from(sorted(self.slots)))
            self.call(0, op="set_state", slot=slot)
            if self.m.state != FATAL:
                self.m = replace(self.slots[slot], logging=self.m.logging)

        @precondition(lambda self: bool(self.slots) and self.alive)
        @rule(data=st.data())
        def free_state(self, data: st.DataObject) -> None:
            slot = data.draw(st.sampled_from(sorted(self.slots)))
            self.call(0, op="free_state", slot=slot)
            del self.slots[slot]  # (after fatal the driver keeps it, never drawn again)

        @precondition(lambda self: bool(self.slots) and self.alive)
        @rule(data=st.data())
        def serialize(self, data: st.DataObject) -> None:
            slot = data.draw(st.sampled_from(sorted(self.slots)))
            blob = self.new_id()
            self.call(0, op="serialize", slot=slot, blob=blob)
            if self.m.state != FATAL:
                self.blobs[blob] = self.slots[slot]

        @precondition(lambda self: bool(self.blobs))
        @rule(data=st.data(), how=st.sampled_from(["good", "garbage", "flip", "short",
                                                   "foreign", "format"]))
        def deserialize(self, data: st.DataObject, how: str) -> None:
            blob = data.draw(st.sampled_from(sorted(self.blobs)))
            slot = self.new_id()
            ok = self.allowed(ANY) and how == "good"
            self.call(0 if ok else 3, op="deserialize", blob=blob, slot=slot, how=how)
            if ok:
                self.slots[slot] = self.blobs[blob]

        @invariant()
        def child_alive(self) -> None:
            assert self.child.proc.poll() is None, "the child process ended"

        def teardown(self) -> None:
            try:
                assert clean_run(self.child, unzipped, h0) == reference_run(unzipped, h0), \
                    "a fresh instance after the abuse differs from a clean process's run"
            finally:
                rc = self.child.close()
            assert rc == 0, f"the child exited with {rc}"

    FmiMachine.__name__ = f"FmiMachine{fmi.version}_{unzipped.name}"
    return FmiMachine


def run_machine(fmi: Fmi, unzipped: Path, examples: int, steps: int) -> None:
    run_state_machine_as_test(machine_for(fmi, unzipped), settings=settings(
        max_examples=examples, stateful_step_count=steps, deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large]))


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_random_fmi2_call_sequences(fmu_extracted, name: str) -> None:
    run_machine(FMI2, fmu_extracted[name], 12, 30)


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_random_fmi3_call_sequences(fmu3_extracted, name: str) -> None:
    run_machine(FMI3, fmu3_extracted[name], 12, 30)


@pytest.mark.parametrize("fmi", [FMI2, FMI3], ids=["fmi2", "fmi3"])
def test_random_call_sequences_quick(fmu_extracted, fmu3_extracted, fmi: Fmi) -> None:
    """The fast loop's share: a few sequences on the Drive FMU (the slow tests above run
    every FMU)."""
    run_machine(fmi, (fmu_extracted if fmi.version == 2 else fmu3_extracted)["Drive"], 3, 25)


@pytest.mark.parametrize("fmi", [FMI2, FMI3], ids=["fmi2", "fmi3"])
def test_model_of_the_state_machine_sees_a_real_difference(fmu_extracted, fmu3_extracted,
                                                           fmi: Fmi) -> None:
    """Guards the property test: its clean-run comparison fails for a perturbed run."""
    unzipped = (fmu_extracted if fmi.version == 2 else fmu3_extracted)["Drive"]
    _all_vars, h0 = variables(unzipped)
    ref = reference_run(unzipped, h0)
    child = Child(unzipped)
    other = clean_run(child, unzipped, 2 * h0)
    assert child.close() == 0
    assert other != ref
    assert len({tuple(row) for row in ref}) == CLEAN_STEPS  # the outputs move every step


def test_state_decoding_never_raises_into_pythonfmu() -> None:
    """pythonfmu decodes a serialized state on the class, where an exception reaching its
    C layer cannot be compensated (the crash after the second bad state in pythonfmu's
    own binary). Bad payloads become a state that fmi2SetFMUstate refuses instead."""
    from cranefmu.runtime.fmus.base import CraneSlave

    for blob in (b"", b"\xff\xfe garbage", b"[1, 2]", b'{"vars": {}}', b"null", b"{"):
        state = CraneSlave._fmu_state_from_bytes(blob)
        assert isinstance(state, dict) and "invalid" in state, blob
    good = {"vars": {"x": 1.5}, "hidden": None, "meta": [False, None, 0.0]}
    assert CraneSlave._fmu_state_from_bytes(CraneSlave._fmu_state_to_bytes(good)) == good


@pytest.mark.slow
def test_plain_pythonfmu_binary_survives_garbage_states(tmp_path) -> None:
    """Without the native wrapper (pythonfmu's own binary, as on Windows or without a C
    compiler) garbage FMU states three times in a row, then a refused restore, leave the
    process and the instance working (it crashed with SIGSEGV at the second)."""
    from fmpy import extract

    # Built in a child: building in this process would drop the running FMUs' bundle from
    # sys.modules (cranefmu.build cleans up the package it imported).
    subprocess.run([sys.executable, "-c", "from cranefmu.build import build_fmu; "
                    f"build_fmu('Drive', {str(tmp_path)!r}, native=False)"],
                   check=True, capture_output=True, timeout=300)
    unzipped = str(extract(str(tmp_path / "Drive.fmu"), str(tmp_path / "x")))
    code = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from conftest import FmuInstance
d = FmuInstance("Drive", {unzipped!r}, "plain")
d.initialize()
states = [d.slave.deSerializeFMUstate(b"\\x00garbage" * k) for k in (1, 2, 3)]
try:
    d.slave.setFMUstate(states[0])
except Exception as exc:
    print("refused", getattr(exc, "status", None))
d.set({{"F_ref": 100.0}})
d.step(0.01)
print("F", d.get(["F"])[0])
print("messages", repr(d.messages(3)))
d.free()
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stdout + res.stderr[-3000:]
    assert "refused 4" in res.stdout  # pythonfmu reports an exception as fmi2Fatal
    assert "the payload is not a cranefmu FMU state" in res.stdout
    assert float(res.stdout.split("F ")[1].split()[0]) > 0.0
