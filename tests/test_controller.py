"""CraneController: refusals, limits, feedforward consistency, state, timing, FMU refusal."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cranefmu.runtime.control.controller import (
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    CraneController,
)
from cranefmu.runtime.control.feedforward import state_transformation
from cranefmu.runtime.errors import DesignConditionError, ParameterError, TrajectoryError
from cranefmu.runtime.trajectory import Trajectory

G = 9.81
PATH = [{"t": 0, "x": 4.0, "y": -2.0, "z": -3.5}, {"t": 1, "x": 4.0, "y": -2.0, "z": -3.5},
        {"t": 13, "x": 9.0, "y": 2.0, "z": -1.5}]


@pytest.fixture(scope="module")
def ctrl_default() -> CraneController:
    return CraneController()


def _on_trajectory(t: float, m_load: float = 2100.0) -> dict[str, float]:
    """Inputs of a plant that is exactly on the desired state of the reference at t."""
    ref = Trajectory.from_path(PATH).evaluate(t)
    ds = state_transformation(ref, G)
    y = ds.y_k.d0
    inp = dict(ref)
    inp.update({
        "y_trolley": y, "v_trolley": ds.y_k.d1,
        "x_bridge_right": ds.x_k.d0, "x_bridge_left": ds.x_k.d0,
        "v_bridge_right": ds.x_k.d1, "v_bridge_left": ds.x_k.d1,
        "l_rope": ds.l.d0, "v_rope": ds.l.d1, "phi_x": ds.phi_x.d0, "phi_y": ds.phi_y.d0,
        "omega_x": ds.phi_x.d1, "omega_y": ds.phi_y.d1,
        "F_rope": m_load * math.sqrt(ref["x_ref_d2"] ** 2 + ref["y_ref_d2"] ** 2
                                     + (ref["z_ref_d2"] + G) ** 2),
    })
    return inp


def test_tables_follow_the_contract() -> None:
    names_in = [v.name for v in CONTROLLER_INPUTS]
    assert names_in[:13] == ["y_trolley", "v_trolley", "x_bridge_right", "x_bridge_left",
                             "v_bridge_right", "v_bridge_left", "l_rope", "v_rope", "phi_x",
                             "phi_y", "omega_x", "omega_y", "F_rope"]
    assert {f"{a}_ref_d{k}" for a in "xyz" for k in range(1, 5)} <= set(names_in)
    out = [v.name for v in CONTROLLER_OUTPUTS]
    for n in ("F_trolley", "F_bridge_right", "F_bridge_left", "v_hoist_ref", "m_load_hat",
              "skew"):
        assert n in out
    for a in "xy":
        for n in ("u_pbc", "u_id", "u_ffc", "u_ff", "u_dc", "F_dist_hat"):
            assert f"{n}_{a}" in out


def test_design_condition_refused_with_clear_message() -> None:
    # f_sway * f_pos * (1 + m_l/m_k) < 1 for the light load: gamma > 0 fails.
    with pytest.raises(DesignConditionError) as exc:
        CraneController(pbc_f_sway=0.9, pbc_f_pos=1.0)
    msg = str(exc.value)
    assert "y-axis" in msg and "gamma > 0" in msg
    assert "m_l = 100 kg" in msg and "m_k = 1200 kg" in msg and "l_s = 0.5 m" in msg


def test_inconsistent_parameters_refused() -> None:
    with pytest.raises(ParameterError, match="'m_load_min' = 3000 kg must be smaller than "
                                             "'m_load_max' = 2000 kg"):
        CraneController(m_load_min=3000.0, m_load_max=2000.0)
    with pytest.raises(ParameterError, match="F_trolley_max"):
        CraneController(F_trolley_max=-1.0)
    with pytest.raises(ParameterError, match="unknown parameter"):
        CraneController(not_a_parameter=1.0)


def test_on_the_trajectory_only_feedforward_acts(ctrl_default: CraneController) -> None:
    """Plant exactly on the desired state: the feedback and u_FF cancel, the drives get the
    inverse dynamics plus the friction model, the hoist the rope-speed feedforward."""
    c = CraneController()
    for t in (0.5, 4.0, 7.5):
        inp = _on_trajectory(t)
        out = c.initial_outputs(inp)
        ds = state_transformation(inp, G)
        for a in "xy":
            assert out[f"u_pbc_{a}"] + out[f"u_ff_{a}"] == pytest.approx(
                0.0, abs=1e-6 * (1.0 + abs(out[f"u_pbc_{a}"])))
            assert out[f"u_dc_{a}"] == 0.0
        assert out["F_trolley"] == pytest.approx(out["u_id_y"] + out["u_ffc_y"], abs=1e-6)
        assert (out["F_bridge_right"] + out["F_bridge_left"] == pytest.approx(
            out["u_id_x"] + out["u_ffc_x"], abs=1e-6))
        # Inverse dynamics from Newton: m_k y_k'' + m_l y_l''.
        assert out["u_id_y"] == pytest.approx(1200.0 * ds.y_k.d2 + 2100.0 * inp["y_ref_d2"])
        assert out["m_load_hat"] == pytest.approx(2100.0)
        assert out["v_hoist_ref"] == pytest.approx(ds.l.d1 + 0.05 * ds.l.d2, abs=1e-12)
        # The drive at the trolley's side carries more of the load's inertial force.
        if abs(inp["x_ref_d2"]) > 0.05:
            more_left = (out["F_bridge_left"] - out["F_bridge_right"]) * inp["x_ref_d2"]
            assert (more_left > 0) == (inp["y_trolley"] > 0)


def test_at_rest_on_target_commands_vanish() -> None:
    c = CraneController()
    out = c.initial_outputs(_on_trajectory(0.0))
    for n in ("F_trolley", "F_bridge_right", "F_bridge_left", "v_hoist_ref"):
        assert out[n] == pytest.approx(0.0, abs=1e-9)


def test_outputs_finite_and_force_limits_respected() -> None:
    c = CraneController(F_trolley_max=3000.0, F_bridge_max=5000.0, v_hoist_max=0.2,
                        observer_limit_y=800.0)
    rng = np.random.default_rng(5)
    base = _on_trajectory(3.0)
    saw_limit = False
    c.initial_outputs(base)
    for k in range(400):
        inp = dict(base)
        inp["y_trolley"] += rng.uniform(-1.5, 1.5)
        inp["x_bridge_right"] += rng.uniform(-1.0, 1.0)
        inp["x_bridge_left"] = inp["x_bridge_right"] + rng.uniform(-0.02, 0.02)
        inp["phi_x"] += rng.uniform(-0.1, 0.1)
        inp["phi_y"] += rng.uniform(-0.1, 0.1)
        inp["v_trolley"] += rng.uniform(-0.5, 0.5)
        inp["l_rope"] += rng.uniform(-0.5, 0.5)
        inp["F_rope"] *= rng.uniform(0.5, 1.5)
        out = c.step(k * 1e-3, 1e-3, inp)
        assert all(math.isfinite(v) for v in out.values())
        assert abs(out["F_trolley"]) <= 3000.0
        assert abs(out["F_bridge_right"]) <= 5000.0 and abs(out["F_bridge_left"]) <= 5000.0
        assert abs(out["v_hoist_ref"]) <= 0.2
        assert abs(out["u_dc_y"]) <= 800.0  # anti-windup clamp of the observer
        saw_limit = saw_limit or abs(out["F_trolley"]) == 3000.0
    assert saw_limit


def test_blocked_trolley_does_not_wind_up() -> None:
    """Trolley held still while the reference moves away: the command saturates, the
    observer sees the saturated force only and stays within its clamp."""
    c = CraneController(F_trolley_max=4000.0, observer_limit_y=2000.0)
    held = _on_trajectory(1.0)
    c.initial_outputs(held)
    traj = Trajectory.from_path(PATH)
    for k in range(3000):
        t = 1.0 + k * 1e-3
        inp = dict(held)
        inp.update(traj.evaluate(t + 1e-3))
        out = c.step(t, 1e-3, inp)
    assert abs(out["F_trolley"]) == pytest.approx(4000.0)
    assert abs(out["u_dc_y"]) <= 2000.0


@pytest.mark.parametrize(("key", "value", "what"), [
    ("y_ref", 4.6, "desired trolley y"),
    ("x_ref", -0.5, "desired trolley x"),
    ("z_ref", -6.0, "desired rope length"),
])
def test_reference_outside_workspace_refused(key: str, value: float, what: str) -> None:
    c = CraneController()
    inp = _on_trajectory(0.0)
    c.initial_outputs(inp)
    inp[key] = value
    with pytest.raises(TrajectoryError) as exc:
        c.step(2.0, 1e-3, inp)
    assert what in str(exc.value) and "t = 2.001 s" in str(exc.value)


def test_state_round_trip_is_exact() -> None:
    a = CraneController()
    inp = _on_trajectory(2.0)
    a.initial_outputs(inp)
    rng = np.random.default_rng(1)
    for k in range(20):
        inp["v_trolley"] += rng.normal(0, 1e-3)
        a.step(k * 1e-3, 1e-3, inp)
    b = CraneController()
    b.set_state(json.loads(json.dumps(a.get_state())))
    inp["y_trolley"] += 0.01
    assert a.step(0.02, 1e-3, inp) == b.step(0.02, 1e-3, inp)


def test_sample_time_holds_outputs() -> None:
    c = CraneController(Ts=5e-3)
    inp = _on_trajectory(2.0)
    c.initial_outputs(inp)
    outs = []
    for k in range(10):
        inp = dict(inp)
        inp["y_trolley"] += 1e-3  # every call sees a new measurement
        outs.append(c.step(k * 1e-3, 1e-3, inp)["F_trolley"])
    changes = [i for i in range(1, 10) if outs[i] != outs[i - 1]]
    assert changes == [4, 9]


_FMU_RUNNER = textwrap.dedent(
    """
    import json, os, sys
    import fmpy
    fmu, start = sys.argv[1], json.loads(sys.argv[2])
    messages = []
    def logger(component, instance, status, category, message):
        messages.append(message.decode("utf-8", "replace"))
    raised = None
    try:
        fmpy.simulate_fmu(fmu, stop_time=0.01, step_size=1e-3, start_values=start,
                          debug_logging=True, logger=logger)
    except Exception as exc:
        raised = repr(exc)
    print(json.dumps({"raised": raised, "messages": messages}))
    sys.stdout.flush()
    os._exit(0)  # pythonfmu 0.7.0 teardown may abort after fmpy unloads the library
    """
)


def test_fmu_refuses_design_parameters_with_the_message_in_its_log(
        fmu_paths: dict[str, Path]) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _FMU_RUNNER, str(fmu_paths["CraneController"]),
         json.dumps({"pbc_f_sway": 0.9, "pbc_f_pos": 1.0})],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["raised"] is not None
    assert any("gamma > 0" in m for m in report["messages"]), report["messages"]


# -- hoist ------------------------------------------------------------------------------

def test_hoist_integral_removes_speed_droop_and_does_not_wind_up() -> None:
    """First-order hoist drive with a constant speed droop (its friction against its speed
    loop): P control alone leaves e = droop / k, the integral removes it; a saturated
    command does not wind the integral up."""
    from cranefmu.runtime.control.hoist import HoistController

    def run(k_i: float, v_max: float, l_target: float, T: float) -> tuple[float, float]:
        hc = HoistController(k_hoist=8.0, k_hoist_i=k_i, T_hoist=0.05, v_max=v_max,
                             i_max=0.05)
        l, ld, h, droop = 2.0, 0.0, 1e-3, 0.004
        for _ in range(int(T / h)):
            v = hc.command(h, l_target, 0.0, 0.0, l)
            ld += h * (v - droop - ld) / 0.05
            l += h * ld
        return l_target - l, hc.v_int

    e_p, _ = run(0.0, 0.5, 2.0, 5.0)
    assert e_p == pytest.approx(0.004 / 8.0, rel=0.02)  # droop / k_hoist, rope too short
    e_pi, v_int = run(16.0, 0.5, 2.0, 5.0)
    assert abs(e_pi) < 1e-5 and v_int == pytest.approx(0.004, rel=0.01)
    # 3 m away with a 0.1 m/s limit: saturated for ~30 s, the integral stays near zero.
    _, v_int_sat = run(16.0, 0.1, 5.0, 10.0)
    assert abs(v_int_sat) < 1e-3


# -- bridge synchronisation -------------------------------------------------------------

def test_skew_stays_small_with_unequal_drive_friction_and_eccentric_trolley() -> None:
    """In-process closed loop (plant model, no FMI): x travel with the trolley near the
    left drive, left drive friction 2.5x the right one (the controller models them
    equal): the true skew stays far below 5 mm and the skew observer finds the friction
    difference (positive: left needs more force)."""
    from cranefmu.runtime.plant import CranePlantModel
    from cranefmu.tools.closed_loop import ClosedLoop

    path = [{"t": 0, "x": 4.0, "y": 3.5, "z": -2.0}, {"t": 0.5, "x": 4.0, "y": 3.5, "z": -2.0},
            {"t": 9.5, "x": 8.0, "y": 3.5, "z": -2.0}]
    traj = Trajectory.from_path(path)
    plant = CranePlantModel(x_bridge0=4.0, y_trolley0=3.5, l_rope0=2.0, m_load=3000.0,
                            friction_bridge_left_coulomb=1500.0,
                            friction_bridge_left_viscous=1250.0)
    loop = ClosedLoop(plant, CraneController(), traj, 1e-3)
    skew_max, dist = 0.0, []
    for t in loop.run(int(10.5 / loop.h)):
        skew_max = max(skew_max, abs(plant.x[1] - plant.x[0]))
        if 3.0 < t < 7.0:
            dist.append(loop.commands["F_dist_hat_skew"])
    assert skew_max < 1e-3
    # Half the friction difference at ~0.7-1 m/s: (900 + 750 v)/2 N, above 700 N.
    assert np.mean(dist) > 700.0
    out = plant.outputs()
    assert math.dist((out["x_load"], out["y_load"]), (8.0, 3.5)) < 1e-3


@pytest.mark.parametrize(("key", "value"), [("phi_y", 1.7), ("l_rope", -0.1),
                                            ("F_rope", float("nan"))])
def test_implausible_measurement_refused(key: str, value: float) -> None:
    from cranefmu.runtime.errors import InputError

    c = CraneController()
    inp = _on_trajectory(0.0)
    c.initial_outputs(inp)
    inp[key] = value
    with pytest.raises(InputError) as exc:
        c.step(1.0, 1e-3, inp)
    assert f"'{key}'" in str(exc.value) and "t = 1.001 s" in str(exc.value)
