"""Real-crane effects in closed loop through the FMUs (fmpy master, Gauss-Seidel, 1 ms).

* 10 ms of sensor latency on the reference path: the controller's compensation makes the
  max 3-D error at least 4x smaller than without it;
* a constant 50 N on the load along y: with the load-force observer no steady-state
  error beyond 1 mm (without it the load is pushed aside by several mm);
* a trolley force limit that bites during acceleration: the error stays bounded, the
  load arrives (steady state within 1 mm) and the observer does not wind up.

Accuracy is judged on the plant's true load position against the reference.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cranefmu.cosim.master import FmuSpec, System, simulate_system

REFERENCE_PATH = [
    {"t": 0, "x": 4.0, "y": -2.0, "z": -3.5}, {"t": 1, "x": 4.0, "y": -2.0, "z": -3.5},
    {"t": 13, "x": 9.0, "y": 2.0, "z": -1.5}, {"t": 17, "x": 9.0, "y": 2.0, "z": -1.5},
    {"t": 27, "x": 6.0, "y": 0.0, "z": -2.5},
]
REFERENCE_PLANT = {"x_bridge0": 4.0, "y_trolley0": -2.0, "l_rope0": 3.5, "m_load": 2100.0,
                   "friction_scale": 1.3, "friction_bridge_left_coulomb": 750.0,
                   "noise_seed": 1.0, "noise_std_position": 1e-4, "noise_std_angle": 1e-5,
                   "noise_std_force": 20.0}
#: A short y move: 2 s at rest, 3 m in 8 s, then 6 s to settle.
Y_PATH = [{"t": 0, "x": 4.0, "y": -1.5, "z": -2.5}, {"t": 2, "x": 4.0, "y": -1.5, "z": -2.5},
          {"t": 10, "x": 4.0, "y": 1.5, "z": -2.5}]
Y_PLANT = {**REFERENCE_PLANT, "y_trolley0": -1.5, "l_rope0": 2.5}
RECORD = ["plant.x_load", "plant.y_load", "plant.z_load", "traj.x_ref", "traj.y_ref",
          "traj.z_ref", "ctrl.F_trolley", "ctrl.F_dist_hat_y"]

pytestmark = pytest.mark.slow


def run(fmu_paths: dict[str, Path], path: list[dict[str, float]], plant: dict[str, float],
        ctrl: dict[str, float], stop: float) -> dict[str, np.ndarray]:
    system = System(
        fmus=[FmuSpec("traj", fmu_paths["CraneTrajectory"], {"path": json.dumps(path)}),
              FmuSpec("plant", fmu_paths["CranePlant"], plant),
              FmuSpec("ctrl", fmu_paths["CraneController"], ctrl)],
        step=1e-3, stop=stop, record=RECORD)
    res = simulate_system(system)
    out = {c: res[c] for c in RECORD}
    out["time"] = res.time
    out["err"] = np.sqrt(sum((out[f"plant.{a}_load"] - out[f"traj.{a}_ref"]) ** 2
                             for a in "xyz"))
    return out


def test_latency_compensation_cuts_the_error_at_least_four_times(fmu_paths) -> None:
    plant = {**REFERENCE_PLANT, "sensor_delay": 0.01}
    raw = run(fmu_paths, REFERENCE_PATH, plant, {}, 32.0)
    comp = run(fmu_paths, REFERENCE_PATH, plant, {"measurement_delay": 0.01}, 32.0)
    e_raw, e_comp = raw["err"].max(), comp["err"].max()
    print(f"10 ms latency: max 3-D error {e_raw * 1e3:.2f} mm uncompensated, "
          f"{e_comp * 1e3:.2f} mm compensated")
    assert e_raw > 5e-3  # the latency really hurts (issue: 13.7 mm)
    assert e_comp * 4.0 <= e_raw
    assert comp["err"][comp["time"] >= 30.0].max() <= 1e-3


def test_constant_force_on_the_load_leaves_no_steady_state_error(fmu_paths) -> None:
    plant = {**Y_PLANT, "load_force_y": 50.0}
    without = run(fmu_paths, Y_PATH, plant, {}, 16.0)
    with_obs = run(fmu_paths, Y_PATH, plant, {"observer_pole_load": 5.0}, 16.0)
    late = with_obs["time"] >= 14.0
    ss_without = without["err"][late].max()
    ss_with = with_obs["err"][late].max()
    print(f"50 N on the load: steady-state error {ss_without * 1e3:.2f} mm without the "
          f"load-force observer, {ss_with * 1e3:.3f} mm with it")
    # Static deflection without it: the controller holds the trolley, not the load.
    assert ss_without > 3e-3
    assert ss_with <= 1e-3


def test_force_limit_biting_in_acceleration_recovers(fmu_paths) -> None:
    free = run(fmu_paths, Y_PATH, Y_PLANT, {}, 16.0)
    peak = np.abs(free["ctrl.F_trolley"]).max()
    limit = 0.85 * peak
    lim = run(fmu_paths, Y_PATH, Y_PLANT, {"F_trolley_max": limit}, 16.0)
    F = lim["ctrl.F_trolley"]
    bites = np.abs(F) >= limit * (1 - 1e-12)
    y_end = Y_PATH[-1]["y"]
    overshoot = lim["plant.y_load"].max() - y_end
    print(f"trolley limit {limit:.0f} N (free peak {peak:.0f} N): bites {bites.sum()} ms, "
          f"max error {lim['err'].max() * 1e3:.1f} mm, overshoot {overshoot * 1e3:.1f} mm "
          f"(free {(free['plant.y_load'].max() - y_end) * 1e3:.2f} mm)")
    assert bites.sum() >= 100  # the limit really bites, for at least 0.1 s
    assert np.abs(F).max() <= limit * (1 + 1e-12)
    # Bounded: the load lags while the limit bites and then arrives without running far
    # past the target, and settles as without the limit.
    assert lim["err"].max() < 0.25
    assert overshoot < 5e-3
    late = lim["time"] >= 14.0
    assert lim["err"][late].max() <= 1e-3
    # No wind-up: the disturbance estimate stays within what it is without the limit (the
    # observer is fed the limited force; at rest it holds some Coulomb friction, which
    # may take any value within the friction band).
    d_free, d_lim = free["ctrl.F_dist_hat_y"], lim["ctrl.F_dist_hat_y"]
    assert np.abs(d_lim).max() <= 1.2 * np.abs(d_free).max()
