"""Property-based FMI 2.0 conformance: random call sequences with random arguments.

A hypothesis ``RuleBasedStateMachine`` per FMU sends raw FMI calls to a child process
(tests/fmi_driver.py, ctypes straight onto the Linux binary) and predicts every status from
its own model of FMI 2.0.4's co-simulation state machine (section 4.2.4: which function in
which state, which variable may be set in which state) and of the documented refusals
(docs/using-the-fmus.md): unknown value references, wrong types, NULL arrays, non-finite or
negative times, step sizes <= 0, a doStep that does not start where the last ended, calls on
a freed instance, garbage / bit-flipped / truncated serialized states, NaN or out-of-range
parameters and inputs (refused at exitInitializationMode or doStep by the model).

Asserted for every call: no crash (the child answers), the predicted status, exactly one
error message with an error status (none otherwise, none for a freed instance, which has no
logger) whatever loggingOn says, and no Python exception text. At the end of every sequence
the same child runs a clean simulation in a fresh instance, which must be bit-identical to
the one of a child that never saw the abuse.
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
INSTANTIATED, INIT, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR = (
    "instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated", "error")
ANY = {INSTANTIATED, INIT, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR}
GET_OK = ANY - {INSTANTIATED}
SET_OK = {INSTANTIATED, INIT, STEP_COMPLETE}
CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
              "logAll")
UNKNOWN_VR = 99999
CLEAN_STEPS = 8
FORBIDDEN_TEXT = ("py exception", "PyObject", "Traceback", "KeyError")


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
    root = ET.parse(unzipped / "modelDescription.xml").getroot()
    out = []
    for sv in root.iter("ScalarVariable"):
        el = next(e for e in sv if e.tag in ("Real", "String"))
        kind = "R" if el.tag == "Real" else "S"
        start = el.get("start")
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


def reference_run(name: str, unzipped: Path, h: float) -> Any:
    """The clean run in a child that sees nothing else (once per FMU, step and session)."""
    if (name, h) not in _REFERENCE:
        child = Child(unzipped)
        value = clean_run(child, unzipped, h)
        assert child.close() == 0
        _REFERENCE[name, h] = value
    return _REFERENCE[name, h]


def machine_for(name: str, unzipped: Path) -> type[RuleBasedStateMachine]:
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
            res = self.child(**req)
            assert res["status"] == expected, (req, self.m, res)
            errors = [m for s, _c, m in res["log"] if s >= 3]
            if expected >= 3 and self.alive:
                assert len(errors) == 1, (req, res["log"])
                assert errors[0].startswith("fmi2"), errors
            elif expected < 3:
                assert not errors, (req, res["log"])
            text = " ".join(m for _s, _c, m in res["log"])
            assert not any(f in text for f in FORBIDDEN_TEXT), res["log"]
            if not self.m.logging:
                assert all(s >= 3 for s, _c, _m in res["log"]), res["log"]
            return res

        def allowed(self, states: set[str]) -> bool:
            return self.alive and self.m.state in states

        def status_in(self, states: set[str]) -> int:
            return 0 if self.allowed(states) else 3

        def new_id(self) -> int:
            self.next_id += 1
            return self.next_id

        # -- rules ------------------------------------------------------------------
        @initialize(logging=st.booleans())
        def start(self, logging: bool) -> None:
            self.alive = True
            self.call(0, op="instantiate", logging=logging)
            self.m = Model(logging=logging)

        @precondition(lambda self: not self.alive)
        @rule(logging=st.booleans())
        def instantiate(self, logging: bool) -> None:
            self.alive = True
            self.call(0, op="instantiate", logging=logging)
            self.m = Model(logging=logging)

        @precondition(lambda self: self.alive)
        @rule()
        def free(self) -> None:
            self.call(0, op="free")
            self.alive = False
            self.slots.clear()  # their pointers are not reused by this test

        @rule(t0=st.sampled_from([0.0, 0.5, -1.0, math.nan, math.inf]),
              stop_def=st.booleans(), stop_delta=st.sampled_from([1.0, -0.5, math.nan]),
              tol_def=st.booleans(), tol=st.sampled_from([1e-6, 0.0, -1.0, math.nan]))
        def setup(self, t0: float, stop_def: bool, stop_delta: float, tol_def: bool,
                  tol: float) -> None:
            stop = t0 + stop_delta
            ok = (self.allowed({INSTANTIATED}) and math.isfinite(t0) and t0 >= 0
                  and (not tol_def or (math.isfinite(tol) and tol > 0))
                  and (not stop_def or (math.isfinite(stop) and stop >= t0)))
            self.call(0 if ok else 3, op="setup", tol_def=tol_def, tol=tol, t0=t0,
                      stop_def=stop_def, stop=stop)
            if ok:
                self.m.t0, self.m.time = t0, t0
                self.m.stop = stop if stop_def else None

        @rule()
        def enter(self) -> None:
            ok = self.allowed({INSTANTIATED})
            self.call(0 if ok else 3, op="enter")
            if ok:
                self.m.state = INIT

        @rule()
        def exit(self) -> None:
            if not self.allowed({INIT}):
                self.call(3, op="exit")
            elif self.m.bad:
                self.call(3, op="exit")
                self.m.state = ERROR
            else:
                self.call(0, op="exit")
                self.m.state, self.m.time = STEP_COMPLETE, self.m.t0

        @precondition(lambda self: self.m.steps < 25)
        @rule(dt=st.sampled_from([0.0, 0.0, 0.0, 0.5, math.nan, -1.0]),
              h=st.sampled_from([h0, h0, 2 * h0, 0.0, -h0, math.nan, math.inf]))
        def dostep(self, dt: float, h: float) -> None:
            t = self.m.time + dt if dt != -1.0 else -1.0
            ok_args = (math.isfinite(t) and t >= 0 and math.isfinite(h) and h > 0
                       and dt == 0.0 and (self.m.stop is None or t + h <= self.m.stop))
            if not (self.allowed({STEP_COMPLETE}) and ok_args):
                self.call(3, op="dostep", t=t, h=h)
            elif self.m.bad:
                self.call(3, op="dostep", t=t, h=h)
                self.m.state = STEP_FAILED
            else:
                self.call(0, op="dostep", t=t, h=h)
                self.m.time = t + h
                self.m.steps += 1

        @rule()
        def terminate(self) -> None:
            ok = self.allowed({STEP_COMPLETE, STEP_FAILED})
            self.call(0 if ok else 3, op="terminate")
            if ok:
                self.m.state = TERMINATED

        @rule()
        def reset(self) -> None:
            ok = self.allowed(ANY)
            self.call(0 if ok else 3, op="reset")
            if ok:
                self.m = Model(logging=self.m.logging)

        @rule(var=st.sampled_from(reals), data=st.data())
        def set_real(self, var: Variable, data: st.DataObject) -> None:
            good = var.start if var.start is not None else 0.0
            value = data.draw(st.one_of(st.just(good), bad_value(var)))
            settable_now = (var.variability != "constant"
                            and var.causality in ("parameter", "input")
                            and not (self.m.state == STEP_COMPLETE
                                     and var.causality == "parameter"))
            ok = self.allowed(SET_OK) and settable_now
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

        @rule(kind=st.sampled_from(["I", "B"]), setter=st.booleans(),
              vrs=st.lists(vr_choice, min_size=0, max_size=3))
        def wrong_type(self, kind: str, setter: bool, vrs: list[int]) -> None:
            states = SET_OK if setter else GET_OK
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
            ok = self.allowed(ANY) and "noSuchCat" not in cats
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
            self.m = replace(self.slots[slot], logging=self.m.logging)

        @precondition(lambda self: bool(self.slots) and self.alive)
        @rule(data=st.data())
        def free_state(self, data: st.DataObject) -> None:
            slot = data.draw(st.sampled_from(sorted(self.slots)))
            self.call(0, op="free_state", slot=slot)
            del self.slots[slot]

        @precondition(lambda self: bool(self.slots) and self.alive)
        @rule(data=st.data())
        def serialize(self, data: st.DataObject) -> None:
            slot = data.draw(st.sampled_from(sorted(self.slots)))
            blob = self.new_id()
            self.call(0, op="serialize", slot=slot, blob=blob)
            self.blobs[blob] = self.slots[slot]

        @precondition(lambda self: bool(self.blobs))
        @rule(data=st.data(), how=st.sampled_from(["good", "garbage", "garbage", "flip",
                                                   "short"]))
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
                assert clean_run(self.child, unzipped, h0) == reference_run(
                    name, unzipped, h0), \
                    "a fresh instance after the abuse differs from a clean process's run"
            finally:
                rc = self.child.close()
            assert rc == 0, f"the child exited with {rc}"

    FmiMachine.__name__ = f"FmiMachine_{name}"
    return FmiMachine


@pytest.mark.slow
@pytest.mark.parametrize("name", MODELS)
def test_random_fmi_call_sequences(fmu_extracted, name: str) -> None:
    machine = machine_for(name, fmu_extracted[name])
    run_state_machine_as_test(machine, settings=settings(
        max_examples=12, stateful_step_count=30, deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large]))


def test_model_of_the_state_machine_sees_a_real_difference(fmu_extracted) -> None:
    """Guards the property test: its clean-run comparison fails for a perturbed run."""
    all_vars, h0 = variables(fmu_extracted["Drive"])
    ref = reference_run("Drive", fmu_extracted["Drive"], h0)
    child = Child(fmu_extracted["Drive"])
    other = clean_run(child, fmu_extracted["Drive"], 2 * h0)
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
