"""Friction model: the function itself and its effect on the plant's trolley."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranefmu.runtime.friction import friction_force, friction_param_specs, friction_slope_max
from cranefmu.runtime.plant import CranePlantModel

FC, CV, FS, VS, VE = 400.0, 300.0, 150.0, 0.02, 1e-3


def F(v: float, scale: float = 1.0) -> float:
    return friction_force(v, FC, CV, FS, VS, VE, scale)


def test_odd_and_zero_at_rest() -> None:
    assert F(0.0) == 0.0
    for v in (1e-4, 3e-3, 0.05, 1.0):
        assert F(-v) == -F(v)
        assert F(v) > 0.0


def test_sliding_limit_is_coulomb_plus_viscous() -> None:
    # Far above v_s and v_eps: F = F_c + c_v v.
    for v in (0.3, 1.0, 2.0):
        assert F(v) == pytest.approx(FC + CV * v, rel=1e-9)


def test_breakaway_peak_near_rest() -> None:
    v = np.linspace(1e-5, 0.2, 20001)
    f = np.array([F(x) for x in v])
    peak = f.max()
    # The peak is close to F_c + F_s, reached a few v_eps above zero, and decays after it.
    assert FC + 0.9 * FS < peak <= FC + FS + CV * v[f.argmax()]
    assert v[f.argmax()] < 5 * VS
    assert f[-1] < peak


def test_stribeck_curve_between_rest_and_sliding() -> None:
    # tanh has saturated at v = v_s; the Stribeck term is then F_s e^{-1}.
    assert F(VS) == pytest.approx(FC + FS * math.exp(-1.0) + CV * VS, rel=1e-6)


def test_scale_multiplies_everything() -> None:
    for v in (-0.5, 1e-3, 0.01):
        assert F(v, 1.3) == pytest.approx(1.3 * F(v), rel=1e-12)
    assert F(0.7, 0.0) == 0.0


def test_slope_max_matches_finite_difference() -> None:
    dv = 1e-9
    fd = (F(dv) - F(-dv)) / (2 * dv)
    assert friction_slope_max(FC, CV, FS, VE) == pytest.approx(fd, rel=1e-5)
    v = np.linspace(-0.1, 0.1, 2001)
    slopes = np.gradient([F(x) for x in v], v)
    assert np.max(slopes) <= friction_slope_max(FC, CV, FS, VE) * (1 + 1e-6)


def test_param_specs_names_and_ranges() -> None:
    specs = friction_param_specs("trolley", FC, CV, FS, VS)
    names = [s.name for s in specs]
    assert names == ["friction_trolley_coulomb", "friction_trolley_viscous",
                     "friction_trolley_stribeck", "friction_trolley_v_stribeck"]
    assert [s.default for s in specs] == [FC, CV, FS, VS]
    assert [s.unit for s in specs] == ["N", "N/(m/s)", "N", "m/s"]
    model = friction_param_specs("bridge_left", 1, 2, 3, 0.1, prefix="model_friction")
    assert model[0].name == "model_friction_bridge_left_coulomb"


# -- in the plant ---------------------------------------------------------------------

def _trolley_run(F_trolley: float, T: float, **kw) -> tuple[np.ndarray, CranePlantModel]:
    plant = CranePlantModel(**kw)
    h = 1e-3
    rows = []
    t = 0.0
    for _ in range(round(T / h)):
        plant.step(t, h, F_trolley, 0.0, 0.0, 0.0)
        t += h
        o = plant.outputs()
        rows.append((t, o["y_trolley"], o["v_trolley"], o["phi_y"], o["omega_y"], o["l_rope"]))
    return np.array(rows), plant


def test_force_below_breakaway_leaves_trolley_nearly_at_rest() -> None:
    # 200 N against F_c + F_s = 550 N: only the smoothing's creep, ≈ v_eps·atanh(200/550).
    rec, plant = _trolley_run(200.0, 3.0)
    creep = VE * math.atanh(200.0 / (FC + FS))
    assert np.max(np.abs(rec[:, 2])) < 1.5 * creep
    assert abs(rec[-1, 1]) < 1.5 * creep * 3.0
    assert abs(rec[-1, 1]) < 2e-3  # "at rest" at the scale of the crane
    assert np.max(np.abs(rec[:, 3])) < 1e-4  # the load barely notices


def test_force_above_breakaway_accelerates_by_friction_model() -> None:
    """Horizontal momentum of trolley + load in y grows by ∫(F − F_f(v_t)) dt."""
    Fd = 2500.0
    rec, plant = _trolley_run(Fd, 2.0)
    t, y, v, phi, om, ln = rec.T
    assert v[-1] > 0.3
    v_load = v + ln * np.cos(phi) * om  # rope length constant
    p = plant.m_t * v + plant.m_l * v_load
    # Integrate F − friction along the recorded velocity (trapezoid on the 1 ms grid).
    t0 = np.concatenate(([0.0], t))
    f0 = np.concatenate(([0.0], [F(x) for x in v]))
    impulse = np.concatenate(([0.0], np.cumsum(np.diff(t0) * (Fd - 0.5 * (f0[1:] + f0[:-1])))))
    np.testing.assert_allclose(p, impulse[1:], rtol=2e-3, atol=5.0)
    # And it is clearly less than without friction.
    assert p[-1] < Fd * 2.0 - 0.9 * (FC * 2.0)


def test_trolley_stops_and_sticks_after_force_is_removed() -> None:
    plant = CranePlantModel(m_load=100.0)
    t, h = 0.0, 1e-3
    for k in range(6000):
        plant.step(t, h, 3000.0 if k < 500 else 0.0, 0.0, 0.0, 0.0)
        t += h
    o = plant.outputs()
    # Stuck: what is left is the smoothing's creep under the load's swing force.
    assert abs(o["v_trolley"]) < 0.5 * VE
    y_stop = o["y_trolley"]
    assert y_stop > 0.1
    for _ in range(1000):
        plant.step(t, h, 0.0, 0.0, 0.0, 0.0)
        t += h
    assert abs(plant.outputs()["y_trolley"] - y_stop) < 5e-4
