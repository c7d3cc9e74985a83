"""Bad inputs through fmpy: NaN/inf on every input and values far outside physics.

Each case (in a child process, see ``robust_script.py``): initialise, two good steps of
10 ms, set the bad value, step from t = 0.02 s. What must hold:

* that doStep returns fmi2Error (3, not Discard or Fatal) and the FMU logs, with status
  error, a message naming the input, its value and the time ``t = 0.02``;
* a further doStep is refused as well (FMI: after an error only terminate/reset/free);
* terminate and freeInstance still succeed;
* afterwards a new instance of the same FMU in the same process gives the right answer
  (computed independently below), so the failure left nothing broken behind.
"""

from __future__ import annotations

import math

import pytest

from cranefmu.runtime.control.controller import CONTROLLER_INPUTS
from cranefmu.runtime.drive import DRIVE_INPUTS
from cranefmu.runtime.plant import PLANT_INPUTS
from robust_script import run_script

H = 0.01
NONFINITE = (math.nan, math.inf, -math.inf)


def value_texts(v: float) -> set[str]:
    """The ways a message may print ``v`` (repr, %g, %.6g)."""
    return {repr(v), f"{v:g}", f"{v:.6g}", str(v)}


def case_script(fmu: str, inst: str, name: str, value: float) -> list[dict]:
    """Steps 0..2 good, then the bad value; indices: 4 = failing step, 5 = repeated step."""
    return [
        {"op": "new", "inst": inst, "fmu": fmu},
        {"op": "init", "inst": inst},
        {"op": "step", "inst": inst, "h": H},
        {"op": "step", "inst": inst, "h": H},
        {"op": "set", "inst": inst, "values": {name: value}},
        {"op": "step", "inst": inst, "h": H},
        {"op": "step", "inst": inst, "h": H},
        {"op": "terminate", "inst": inst},
        {"op": "free", "inst": inst},
    ]


def run_cases(fmu_extracted, fmu: str, cases: list[tuple[str, float]],
              fresh: list[dict]) -> tuple[list, object]:
    """All ``cases`` of one FMU and then ``fresh`` (a new instance) in one child."""
    script: list[dict] = []
    starts = []
    for k, (name, value) in enumerate(cases):
        starts.append(len(script))
        script += case_script(fmu, f"case{k}", name, value)
    fresh_start = len(script)
    script += fresh
    out = run_script({fmu: fmu_extracted[fmu]}, script)
    assert len(out.reports) == len(script), out.describe()
    return starts, out, fresh_start


def check_case(out, base: int, name: str, value: float, what: str = "") -> None:
    where = f"{name} = {value!r}: {out.reports[base + 5]}"
    for j in range(4):  # new, init, two good steps
        assert out.status(base + j) == 0, f"{where}: call {j} {out.reports[base + j]}"
    assert out.status(base + 5) == 3, where
    msg = out.errors(base + 5)
    assert f"'{name}'" in msg or what in msg, where
    if not what:
        assert any(t in msg for t in value_texts(value)), where
    assert "t = 0.02" in msg, where
    assert out.status(base + 6) == 3, f"{name}: a step after the error was accepted"
    assert out.status(base + 7) == 0, f"{name}: terminate after the error: {out.reports[base + 7]}"
    assert out.status(base + 8) == 0, f"{name}: free after the error: {out.reports[base + 8]}"


def test_drive_refuses_nonfinite_and_absurd_commands(fmu_extracted) -> None:
    cases = [(v.name, x) for v in DRIVE_INPUTS for x in (*NONFINITE, 1e9, -1e12)]
    fresh = [{"op": "new", "inst": "fresh", "fmu": "Drive"},
             {"op": "init", "inst": "fresh", "params": {"T_drive": 0.01}},
             {"op": "set", "inst": "fresh", "values": {"F_ref": 100.0}},
             {"op": "step", "inst": "fresh", "h": H},
             {"op": "get", "inst": "fresh", "names": ["F"]}]
    starts, out, f0 = run_cases(fmu_extracted, "Drive", cases, fresh)
    for base, (name, value) in zip(starts, cases, strict=True):
        check_case(out, base, name, value)
    # First-order lag over one step of h = T: F = F_ref (1 - e^-1); the rate limit
    # (2e5 N/s * 10 ms = 2 kN) is not reached.
    assert all(out.status(f0 + j) == 0 for j in range(5)), out.describe()
    assert out.reports[f0 + 4]["value"][0] == pytest.approx(100.0 * (1 - math.exp(-1)),
                                                           rel=1e-12)


def test_plant_refuses_nonfinite_and_absurd_inputs(fmu_extracted) -> None:
    cases = [(v.name, x) for v in PLANT_INPUTS for x in NONFINITE]
    cases += [("F_trolley", 1e9), ("F_bridge_right", -1e9), ("F_bridge_left", 1e9),
              ("v_hoist_ref", 1e3), ("v_hoist_ref", -1e3)]
    fresh = [{"op": "new", "inst": "fresh", "fmu": "CranePlant"},
             {"op": "init", "inst": "fresh"},
             {"op": "step", "inst": "fresh", "h": H},
             {"op": "get", "inst": "fresh", "names": ["y_trolley", "l_rope", "z_load",
                                                       "F_rope"]}]
    starts, out, f0 = run_cases(fmu_extracted, "CranePlant", cases, fresh)
    for base, (name, value) in zip(starts, cases, strict=True):
        check_case(out, base, name, value)
    assert all(out.status(f0 + j) == 0 for j in range(4)), out.describe()
    y, ln, z, F = out.reports[f0 + 3]["value"]
    # No force, load hanging at rest (defaults: 2 m rope, 2100 kg): nothing moves and the
    # rope carries the load's weight.
    assert y == pytest.approx(0.0, abs=1e-12)
    assert ln == pytest.approx(2.0, abs=1e-12) and z == pytest.approx(-2.0, abs=1e-12)
    assert F == pytest.approx(2100.0 * 9.81, rel=1e-9)


def test_plant_rope_speed_command_below_the_hook_limit_is_an_error(fmu_extracted) -> None:
    # Hauling in at the 0.5 m/s speed limit from 0.5 m with l_rope_min = 0.3 m: behind the
    # hoist's 50 ms lag (and a speed droop below 1 %) the rope reaches 0.3 m at about
    # 0.2 / 0.5 + 0.05 = 0.45 s, inside the fifth step of 0.1 s.
    script = [{"op": "new", "inst": "a", "fmu": "CranePlant"},
              {"op": "init", "inst": "a", "params": {"l_rope0": 0.5}},
              {"op": "set", "inst": "a", "values": {"v_hoist_ref": -0.5}},
              *[{"op": "step", "inst": "a", "h": 0.1} for _ in range(5)],
              {"op": "terminate", "inst": "a"}, {"op": "free", "inst": "a"}]
    out = run_script({"CranePlant": fmu_extracted["CranePlant"]}, script)
    assert len(out.reports) == len(script), out.describe()
    statuses = [out.status(i) for i in range(3, 8)]
    assert 3 in statuses, statuses
    assert statuses == [0, 0, 0, 0, 3], statuses
    msg = out.errors(7)
    assert "l_rope" in msg and "0.3" in msg and "t = 0.4" in msg, msg
    assert out.status(8) == 0 and out.status(9) == 0


@pytest.mark.slow
def test_controller_refuses_nonfinite_on_every_input(fmu_extracted) -> None:
    cases = [(v.name, x) for v in CONTROLLER_INPUTS for x in NONFINITE]
    fresh = [{"op": "new", "inst": "fresh", "fmu": "CraneController"},
             {"op": "init", "inst": "fresh"},
             {"op": "step", "inst": "fresh", "h": H},
             {"op": "get", "inst": "fresh", "names": ["F_trolley", "F_bridge_right",
                                                       "F_bridge_left", "v_hoist_ref"]}]
    starts, out, f0 = run_cases(fmu_extracted, "CraneController", cases, fresh)
    for base, (name, value) in zip(starts, cases, strict=True):
        check_case(out, base, name, value)
    assert all(out.status(f0 + j) == 0 for j in range(4)), out.describe()
    # Default inputs are the crane at rest at its reference: no force, no hoisting.
    assert out.reports[f0 + 3]["value"] == pytest.approx([0.0] * 4, abs=1e-6)


#: Measurements no crane can produce (a broken sensor or a wrong connection).
ABSURD_MEASUREMENTS = [("y_trolley", 1e9), ("v_trolley", -1e6), ("x_bridge_right", 1e9),
                       ("v_bridge_left", 1e6), ("l_rope", -5.0), ("l_rope", 1e6),
                       ("v_rope", 1e5), ("phi_x", 100.0), ("omega_y", -1e5),
                       ("F_rope", -1e12), ("F_rope", 1e12)]


def test_controller_refuses_measurements_far_outside_physics(fmu_extracted) -> None:
    _starts, out, _ = run_cases(fmu_extracted, "CraneController", ABSURD_MEASUREMENTS, [])
    for base, (name, value) in zip(_starts, ABSURD_MEASUREMENTS, strict=True):
        check_case(out, base, name, value)


def test_controller_refuses_bad_inputs_already_at_initialisation(fmu_extracted) -> None:
    # The controller's initial outputs are computed from its inputs at exitInitialization-
    # Mode: a NaN or an impossible measurement there is refused the same way.
    cases = [("F_rope", math.nan), ("y_trolley", math.inf), ("x_ref_d2", math.nan),
             ("l_rope", -5.0), ("y_trolley", 1e9), ("omega_x", -1e5)]
    script: list[dict] = []
    for k, (name, value) in enumerate(cases):
        i = f"c{k}"
        script += [{"op": "new", "inst": i, "fmu": "CraneController"},
                   {"op": "set", "inst": i, "values": {name: value}},
                   {"op": "init", "inst": i}, {"op": "free", "inst": i}]
    out = run_script({"CraneController": fmu_extracted["CraneController"]}, script)
    assert len(out.reports) == len(script), out.describe()
    for k, (name, value) in enumerate(cases):
        b = 4 * k
        assert [out.status(b + j) for j in range(4)] == [0, 0, 3, 0], (name, out.reports[b + 2])
        msg = out.errors(b + 2)
        assert f"'{name}'" in msg and "t = 0 s" in msg, msg
        assert any(t in msg for t in value_texts(value)), msg
