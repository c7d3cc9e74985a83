"""Closed loop through the FMUs: trajectory -> plant -> controller, Gauss-Seidel, 1 ms.

The plant carries the realistic mismatch of the shared reference scenario (friction 30 %
above the controller's model, left bridge drive Coulomb friction 25 % above the right
one, seeded sensor noise). Accuracy is judged on the TRUE load position of the plant
against the planner's reference (the controller never sees the true load position).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cranefmu.cosim.master import FmuSpec, System, simulate_system

REFERENCE_PATH = [
    {"t": 0, "x": 4.0, "y": -2.0, "z": -3.5}, {"t": 1, "x": 4.0, "y": -2.0, "z": -3.5},
    {"t": 13, "x": 9.0, "y": 2.0, "z": -1.5}, {"t": 17, "x": 9.0, "y": 2.0, "z": -1.5},
    {"t": 27, "x": 6.0, "y": 0.0, "z": -2.5},
]
MISMATCH = {
    "friction_scale": 1.3,                  # plant friction 30 % above the model
    "friction_bridge_left_coulomb": 750.0,  # left drive 25 % above the right (600 N)
    "noise_seed": 11.0,
    "noise_std_position": 1e-4,
    "noise_std_velocity": 1e-4,
    "noise_std_angle": 1e-5,
    "noise_std_rate": 1e-5,
    "noise_std_force": 20.0,
}
RECORD = ["plant.x_load", "plant.y_load", "plant.z_load", "traj.x_ref", "traj.y_ref",
          "traj.z_ref", "plant.phi_x", "plant.phi_y", "plant.x_bridge_left",
          "plant.x_bridge_right", "ctrl.F_bridge_right", "ctrl.F_bridge_left",
          "ctrl.F_trolley", "ctrl.m_load_hat"]


def _run(fmu_paths: dict[str, Path], path: list[dict[str, float]], plant: dict[str, float],
         stop: float) -> dict[str, np.ndarray]:
    pp = dict(plant)
    pp.update(MISMATCH)
    system = System(
        fmus=[FmuSpec("traj", fmu_paths["CraneTrajectory"], {"path": json.dumps(path)}),
              FmuSpec("plant", fmu_paths["CranePlant"], pp),
              FmuSpec("ctrl", fmu_paths["CraneController"], {})],
        step=1e-3, stop=stop, record=RECORD)
    res = simulate_system(system)
    assert res.meta["unconnected_inputs"] == []
    assert res.meta["order"] == ["traj", "plant", "ctrl"]
    return {c: res[c] for c in RECORD} | {"time": res.time}


def _metrics(r: dict[str, np.ndarray], t_settled: float) -> dict[str, float]:
    err = np.sqrt((r["plant.x_load"] - r["traj.x_ref"]) ** 2
                  + (r["plant.y_load"] - r["traj.y_ref"]) ** 2
                  + (r["plant.z_load"] - r["traj.z_ref"]) ** 2)
    late = r["time"] >= t_settled
    sway = np.maximum(np.abs(r["plant.phi_x"]), np.abs(r["plant.phi_y"]))
    return {
        "max_error": float(err.max()),
        "steady_state_error": float(err[late].max()),
        "residual_sway_deg": math.degrees(float(sway[late].max())),
        "max_skew": float(np.abs(r["plant.x_bridge_left"] - r["plant.x_bridge_right"]).max()),
    }


def _check(m: dict[str, float]) -> None:
    # The project's targets (skew from the MEASURED drive positions, i.e. with 0.1 mm noise).
    assert m["max_error"] <= 0.02, m
    assert m["steady_state_error"] <= 1e-3, m
    assert m["residual_sway_deg"] <= 0.1, m
    assert m["max_skew"] <= 5e-3, m
    # Regression guard: measured max errors are 0.2-0.4 mm; ten times that is a defect.
    assert m["max_error"] <= 4e-3, m


@pytest.mark.slow
def test_reference_scenario_accuracy(fmu_paths: dict[str, Path]) -> None:
    """The paper's Fig. 3 path: 3-D motion with hoisting, 2100 kg, mismatch and noise."""
    r = _run(fmu_paths, REFERENCE_PATH,
             {"x_bridge0": 4.0, "y_trolley0": -2.0, "l_rope0": 3.5, "m_load": 2100.0}, 32.0)
    m = _metrics(r, t_settled=30.0)
    print("reference scenario:", m)
    _check(m)
    # The loop did real work: the load travelled 5 m in x, 4 m in y, 2 m in z...
    assert np.ptp(r["plant.x_load"]) > 4.9 and np.ptp(r["plant.z_load"]) > 1.9
    # ...the bridge drives had to differ (unequal friction, eccentric trolley)...
    dF = r["ctrl.F_bridge_left"] - r["ctrl.F_bridge_right"]
    assert np.abs(dF).max() > 100.0
    # ...and the load mass was identified from the rope force.
    assert abs(r["ctrl.m_load_hat"][-1] - 2100.0) < 50.0


@pytest.mark.slow
@pytest.mark.parametrize(("m_load", "rope"), [(100.0, 0.5), (5100.0, 5.0)])
def test_scheduling_range_corners(fmu_paths: dict[str, Path], m_load: float,
                                  rope: float) -> None:
    """Lightest load on the shortest rope and heaviest on the longest, x-y move."""
    z = -rope
    path = [{"t": 0, "x": 4.0, "y": -1.0, "z": z}, {"t": 0.5, "x": 4.0, "y": -1.0, "z": z},
            {"t": 8.5, "x": 7.0, "y": 1.0, "z": z}]
    r = _run(fmu_paths, path, {"x_bridge0": 4.0, "y_trolley0": -1.0, "l_rope0": rope,
                               "m_load": m_load}, 12.0)
    m = _metrics(r, t_settled=11.5)
    print(f"corner m_load = {m_load} kg, rope {rope} m:", m)
    _check(m)
    assert abs(r["ctrl.m_load_hat"][-1] - m_load) < 50.0
