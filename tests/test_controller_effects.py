"""Controller extensions for real-crane effects, in-process against independent expectations.

Latency prediction against the plant itself, the command history's averages, the bridge
force limit, the load-force observer against a known force, the drive model, state
save/restore with every extension on, and refusals of bad values.
"""

from __future__ import annotations

import json
import math

import pytest

from cranefmu.runtime.control import bridge
from cranefmu.runtime.control.controller import CraneController
from cranefmu.runtime.control.prediction import CommandHistory, predict
from cranefmu.runtime.errors import ParameterError
from cranefmu.runtime.plant import CranePlantModel

MEAS = ("y_trolley", "v_trolley", "x_bridge_right", "x_bridge_left", "v_bridge_right",
        "v_bridge_left", "l_rope", "v_rope", "phi_x", "phi_y", "omega_x", "omega_y", "F_rope")
REST_REF = {f"{a}_ref{s}": 0.0 for a in "xyz" for s in ("", "_d1", "_d2", "_d3", "_d4")}


def test_command_history_segments_and_means() -> None:
    h = CommandHistory(horizon=1.0)
    for k, v in enumerate((10.0, 20.0, 40.0)):
        h.push(0.1 * k, {"F": v})
    segs = h.segments(0.05, 0.25)
    assert [round(d, 12) for d, _ in segs] == [0.05, 0.1, 0.05]
    assert [s["F"] for _, s in segs] == [10.0, 20.0, 40.0]
    assert h.mean(0.05, 0.25)["F"] == pytest.approx((0.5 + 2.0 + 2.0) / 0.2)
    # Before the first entry: the first command (the start).
    assert h.mean(-0.5, -0.1)["F"] == 10.0
    h.push(5.0, {"F": 1.0})
    # Older entries beyond the horizon are forgotten, but for the one still acting at its
    # start.
    assert [t for t, _ in h.entries] == [0.2, 5.0]


def test_prediction_matches_the_plant_over_the_latency() -> None:
    """From the plant's state at t0 and the forces applied over 20 ms, the prediction lands
    on the plant's state at t0 + 20 ms (friction off, both models agree but for 3-D
    coupling and bridge details)."""
    plant = CranePlantModel(friction_scale=0.0, phi_x0=0.03, phi_y0=-0.04, l_rope0=3.0,
                            y_trolley0=0.5)
    t, h = 0.0, 1e-3
    for _ in range(300):
        plant.step(t, h, 2000.0, 1500.0, 1500.0, 0.1)
        t += h
    m0 = {k: plant.outputs()[k] for k in MEAS}
    hist = CommandHistory(1.0)
    for k in range(20):
        F = 2500.0 + 100.0 * k
        hist.push(t, {"F_y": F, "F_r": 1400.0, "F_l": 1400.0, "ffc_y": 0.0, "ffc_r": 0.0,
                      "ffc_l": 0.0, "v_h": 0.1})
        plant.step(t, h, F, 1400.0, 1400.0, 0.1)
        t += h
    truth = plant.outputs()
    pred = predict(m0, hist.segments(t - 0.02, t), m_k=1200.0, m_b=5000.0, l_b=8.7,
                   m_l=2100.0, g=9.81, T_h=0.05, d_y=0.0, d_c=0.0, F_load=(0.0, 0.0))
    for name, tol in (("y_trolley", 1e-6), ("v_trolley", 2e-4), ("phi_y", 1e-5),
                      ("omega_y", 1e-3), ("x_bridge_right", 3e-5), ("phi_x", 1e-5),
                      ("l_rope", 1e-6), ("v_rope", 1e-4)):
        moved = abs(truth[name] - m0[name])
        assert pred[name] == pytest.approx(truth[name], abs=tol), name
        # The prediction does better than holding the delayed value by far.
        assert abs(pred[name] - truth[name]) < 0.05 * moved, name


def test_bridge_limit_keeps_the_difference() -> None:
    assert bridge.limit_forces(100.0, 300.0, 1000.0) == (100.0, 300.0)
    F_r, F_l = bridge.limit_forces(1500.0, 1900.0, 1000.0)
    assert F_l - F_r == pytest.approx(400.0) and max(abs(F_r), abs(F_l)) == 1000.0
    F_r, F_l = bridge.limit_forces(-3000.0, 3000.0, 1000.0)
    assert (F_r, F_l) == (-1000.0, 1000.0)


def _rest_inputs(plant: CranePlantModel) -> dict[str, float]:
    out = plant.outputs()
    ref = dict(REST_REF)
    ref.update(x_ref=out["x_load"], y_ref=out["y_load"], z_ref=out["z_load"])
    return {**{k: out[k] for k in MEAS}, **ref}


@pytest.mark.slow
def test_load_force_observer_estimates_a_known_force() -> None:
    plant = CranePlantModel(l_rope0=2.5, load_force_x=-40.0, load_force_y=60.0)
    ctrl = CraneController(observer_pole_load=10.0)
    inp = _rest_inputs(plant)
    ref = {k: inp[k] for k in REST_REF}
    cmd = ctrl.initial_outputs(inp)
    t, h = 0.0, 1e-3
    for _ in range(8000):
        plant.step(t, h, cmd["F_trolley"], cmd["F_bridge_right"], cmd["F_bridge_left"],
                   cmd["v_hoist_ref"])
        cmd = ctrl.step(t, h, {**{k: plant.outputs()[k] for k in MEAS}, **ref})
        t += h
    fx, fy = ctrl.load_force_hat()
    assert fx == pytest.approx(-40.0, abs=1.0) and fy == pytest.approx(60.0, abs=1.0)
    # Held in place: the rope leans against the force, the load stays at the reference.
    out = plant.outputs()
    assert abs(out["y_load"] - ref["y_ref"]) < 1e-3 and abs(out["x_load"] - ref["x_ref"]) < 1e-3
    assert out["phi_y"] == pytest.approx(60.0 / (2100.0 * 9.81), rel=0.05)


def test_drive_model_delivers_the_lagged_force() -> None:
    ctrl = CraneController(model_T_drive=0.02, model_T_dead=0.005)
    plant = CranePlantModel(l_rope0=2.5)
    inp = _rest_inputs(plant)
    ctrl.initial_outputs(inp)
    F = [ctrl._drive_mean("F_y", k * 1e-3, 1000.0) for k in range(40)]
    # Nothing for the dead time, then the lag's exponential approach (trapezoid means).
    # Force at the end of the k-th millisecond: nothing for the dead time, then the lag.
    def end(k: int) -> float:
        return 1000.0 * (1 - math.exp(-(k - 5) * 1e-3 / 0.02)) if k > 5 else 0.0

    assert F[:5] == [0.0] * 5
    assert F == pytest.approx([0.5 * (end(k) + end(k + 1)) for k in range(40)], rel=1e-9)


ALL = {"measurement_delay": 0.007, "observer_pole_load": 5.0, "model_rope_EA": 4.6e6,
       "model_T_drive": 0.02, "model_T_dead": 0.005, "Ts": 0.002,
       "model_angle_sensor_lag": 0.005, "axis_observer_coulomb": 1.0,
       "skew_observer_coulomb": 1.0}


def test_state_roundtrip_with_every_extension_on() -> None:
    plant = CranePlantModel(l_rope0=2.5, load_force_y=30.0)

    def go(ctrl: CraneController, n: int, t0: float) -> list[dict[str, float]]:
        rows = []
        for k in range(n):
            t = t0 + k * 1e-3
            inp = _rest_inputs(plant)
            inp["y_ref"] += 0.01 * math.sin(5 * t)
            inp["y_ref_d1"] = 0.05 * math.cos(5 * t)
            rows.append(ctrl.step(t, 1e-3, inp))
        return rows

    a = CraneController(**ALL)
    a.initial_outputs(_rest_inputs(plant))
    go(a, 40, 0.0)
    state = json.loads(json.dumps(a.get_state()))
    first = go(a, 30, 0.04)
    b = CraneController(**ALL)
    b.set_state(state)
    assert go(b, 30, 0.04) == first


@pytest.mark.parametrize(("kw", "words"), [
    ({"measurement_delay": -0.01}, ["measurement_delay", "-0.01", "[0, 0.5] s"]),
    ({"measurement_delay": 0.8}, ["measurement_delay", "0.8", "[0, 0.5] s"]),
    ({"model_rope_EA": -1.0}, ["model_rope_EA", "[0, 1e+10] N"]),
    ({"observer_pole_load": -2.0}, ["observer_pole_load", "[0, 1000] 1/s"]),
    ({"model_T_dead": 2.0}, ["model_T_dead", "[0, 1] s"]),
    ({"model_angle_sensor_lag": -0.001}, ["model_angle_sensor_lag", "[0, 1] s"]),
    ({"load_force_filter_pole": 0.0}, ["load_force_filter_pole", "[0.1, 1000] 1/s"]),
])
def test_bad_values_refused(kw: dict, words: list[str]) -> None:
    with pytest.raises(ParameterError) as exc:
        CraneController(**kw)
    for w in words:
        assert w in str(exc.value)
