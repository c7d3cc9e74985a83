"""Feedforward: jet arithmetic, state transformation, inverse dynamics (open loop on the plant)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

import jets
from cranefmu.runtime.control.bridge import force_split
from cranefmu.runtime.control.feedforward import (
    inverse_dynamics_linear,
    inverse_dynamics_x,
    inverse_dynamics_y,
    state_transformation,
    state_transformation_linear,
    u_ff,
    yaw_torque_feedforward,
)
from cranefmu.runtime.control.pbc import AxisModel, u_pbc
from cranefmu.runtime.control.scheduling import GainSchedule
from cranefmu.runtime.friction import friction_force
from cranefmu.runtime.plant import CranePlantModel
from cranefmu.runtime.trajectory import Trajectory
from jets import Jet

REFERENCE_PATH = [
    {"t": 0, "x": 4.0, "y": -2.0, "z": -3.5}, {"t": 1, "x": 4.0, "y": -2.0, "z": -3.5},
    {"t": 13, "x": 9.0, "y": 2.0, "z": -1.5}, {"t": 17, "x": 9.0, "y": 2.0, "z": -1.5},
    {"t": 27, "x": 6.0, "y": 0.0, "z": -2.5},
]
G = 9.81


# -- jets ---------------------------------------------------------------------------------

@pytest.mark.slow
def test_jets_match_symbolic_derivatives() -> None:
    """Derivatives 0..4 of a composite expression equal sympy's, at a point."""
    t = sp.symbols("t")
    rng = np.random.default_rng(3)
    ca, cb, cc = (rng.uniform(-1, 1, 5) for _ in range(3))
    cc[0] = 3.0  # keep the denominator away from zero
    ea = sum(sp.Float(c) * t**k for k, c in enumerate(ca))
    eb = sum(sp.Float(c) * t**k for k, c in enumerate(cb)) / 4
    ec = sum(sp.Float(c) * t**k for k, c in enumerate(cc))
    t0 = 0.3

    def jet_of(expr: sp.Expr) -> Jet:
        return Jet.from_derivatives([float(sp.diff(expr, t, k).subs(t, t0)) for k in range(5)])

    a, b, c = jet_of(ea), jet_of(eb), jet_of(ec)
    cases = [
        (a * b - c / a + 2.0 * c - 1.5, ea * eb - ec / ea + 2 * ec - sp.Rational(3, 2)),
        (jets.sqrt(a * a + b * b + c * c) / c, sp.sqrt(ea**2 + eb**2 + ec**2) / ec),
        (jets.asin(b / jets.sqrt(a * a + b * b + c * c)), sp.asin(eb / sp.sqrt(ea**2 + eb**2
                                                                              + ec**2))),
        (jets.atan(-a / c), sp.atan(-ea / ec)),
        (1.0 / c - b, 1 / ec - eb),
    ]
    for jet, expr in cases:
        want = [float(sp.diff(expr, t, k).subs(t, t0)) for k in range(5)]
        np.testing.assert_allclose(jet.derivatives(), want, rtol=1e-10, atol=1e-12)


def test_jet_domain_errors() -> None:
    with pytest.raises(ValueError, match="sqrt"):
        jets.sqrt(Jet.constant(-1.0))
    with pytest.raises(ValueError, match="asin"):
        jets.asin(Jet.constant(1.5))
    with pytest.raises(ZeroDivisionError):
        Jet.constant(1.0) / Jet.constant(0.0)


# -- state transformation -----------------------------------------------------------------

@pytest.fixture(scope="module")
def traj() -> Trajectory:
    return Trajectory.from_path(REFERENCE_PATH)


def _ds_vector(ds) -> np.ndarray:
    return np.array([[q.d0, q.d1, q.d2] for q in (ds.x_k, ds.y_k, ds.l, ds.phi_x, ds.phi_y)])


@pytest.mark.parametrize("t", [2.0, 4.3, 7.0, 11.5, 19.0, 22.0, 25.8])
def test_state_transformation_rates_match_numerical_differentiation(traj: Trajectory,
                                                                    t: float) -> None:
    """Rates/accelerations of trolley positions, rope length, angles vs central differences."""
    dt = 1e-4
    v = [_ds_vector(state_transformation(traj.evaluate(t + k * dt), G)) for k in (-1, 0, 1)]
    d1_num = (v[2][:, 0] - v[0][:, 0]) / (2 * dt)
    d2_num = (v[2][:, 1] - v[0][:, 1]) / (2 * dt)
    scale1 = np.abs(v[1][:, 1]).max()
    scale2 = np.abs(v[1][:, 2]).max()
    np.testing.assert_allclose(v[1][:, 1], d1_num, atol=1e-6 * scale1 + 1e-9)
    np.testing.assert_allclose(v[1][:, 2], d2_num, atol=1e-5 * scale2 + 1e-9)
    assert scale1 > 1e-3  # a moving instant, not a hold


@pytest.mark.parametrize("t", [3.0, 7.0, 12.2, 21.0])
def test_state_transformation_geometry(traj: Trajectory, t: float) -> None:
    """Independent check: the contract's angle definitions put the load on the reference,
    and the rope lies along the load's acceleration minus gravity."""
    ref = traj.evaluate(t)
    ds = state_transformation(ref, G)
    l, px, py = ds.l.d0, ds.phi_x.d0, ds.phi_y.d0
    load = np.array([ds.x_k.d0 + l * math.sin(px) * math.cos(py), ds.y_k.d0 + l * math.sin(py),
                     -l * math.cos(px) * math.cos(py)])
    np.testing.assert_allclose(load, [ref["x_ref"], ref["y_ref"], ref["z_ref"]], atol=1e-12)
    rope_up = np.array([ds.x_k.d0, ds.y_k.d0, 0.0]) - load
    acc = np.array([ref["x_ref_d2"], ref["y_ref_d2"], ref["z_ref_d2"] + G])
    np.testing.assert_allclose(np.cross(rope_up, acc), 0.0, atol=1e-12)
    assert np.dot(rope_up, acc) > 0


def test_state_transformation_reduces_to_eq24_for_small_accelerations() -> None:
    """Constant rope, accelerations ~1e-3 g: exact form = eq. (24) up to (a/g)^2."""
    rope = 3.0
    ref = {"x_ref": 5.0, "x_ref_d1": 0.02, "x_ref_d2": 0.011, "x_ref_d3": -0.004,
           "x_ref_d4": 0.003, "y_ref": -1.0, "y_ref_d1": -0.01, "y_ref_d2": -0.008,
           "y_ref_d3": 0.005, "y_ref_d4": -0.002, "z_ref": -rope, "z_ref_d1": 0.0,
           "z_ref_d2": 0.0, "z_ref_d3": 0.0, "z_ref_d4": 0.0}
    ds = state_transformation(ref, G)
    for axis, tk, tphi in (("x", ds.x_k, ds.phi_x), ("y", ds.y_k, ds.phi_y)):
        derivs = [ref[f"{axis}_ref"]] + [ref[f"{axis}_ref_d{k}"] for k in range(1, 5)]
        lin_k, lin_phi = state_transformation_linear(*derivs, l_s=rope, g=G)
        for exact, lin in ((tk, lin_k), (tphi, lin_phi)):
            for e, li in zip((exact.d0, exact.d1, exact.d2), (lin.d0, lin.d1, lin.d2),
                             strict=True):
                assert e == pytest.approx(li, rel=1e-5, abs=1e-9)
    # The trolley leads the load by l/g * acceleration, the angle is -a/g.
    assert ds.y_k.d0 - ref["y_ref"] == pytest.approx(rope / G * ref["y_ref_d2"], rel=1e-5)
    assert ds.phi_y.d0 == pytest.approx(-ref["y_ref_d2"] / G, rel=1e-5)
    assert ds.l.d0 == pytest.approx(rope, rel=1e-5)


def test_state_transformation_refuses_slack_rope() -> None:
    ref = {f"{a}_ref{s}": 0.0 for a in "xyz" for s in ("", "_d1", "_d2", "_d3", "_d4")}
    ref["z_ref"] = -2.0
    ref["z_ref_d2"] = -G
    with pytest.raises(ValueError, match="slack"):
        state_transformation(ref, G)
    ref["z_ref_d2"] = 0.0
    ref["z_ref"] = 0.5
    with pytest.raises(ValueError, match="below the trolley"):
        state_transformation(ref, G)


# -- inverse dynamics ---------------------------------------------------------------------

def test_linear_inverse_dynamics_is_the_small_angle_limit() -> None:
    """Exact u_ID along eq. (24)'s trolley acceleration = the linearised flat form."""
    m_k, m_l, l_s = 1200.0, 2100.0, 3.0
    ydd, y4 = 0.2, -0.7
    lin_k, _ = state_transformation_linear(0.0, 0.0, ydd, 0.0, y4, l_s=l_s, g=G)
    assert inverse_dynamics_y(m_k, m_l, lin_k.d2, ydd) == pytest.approx(
        inverse_dynamics_linear(m_k, m_l, l_s, ydd, y4, G), rel=1e-12)
    assert inverse_dynamics_x(5000.0, m_k, m_l, lin_k.d2, ydd) == pytest.approx(
        inverse_dynamics_linear(6200.0, m_l, l_s, ydd, y4, G), rel=1e-12)


def test_u_ff_cancels_u_pbc_on_the_trajectory(traj: Trajectory) -> None:
    """When the plant is exactly on the desired state, u_PBC + u_FF = 0."""
    sched = GainSchedule(1200.0)
    ds = state_transformation(traj.evaluate(6.0), G)
    model = AxisModel(1200.0, 2100.0, ds.l.d0, G)
    gains = sched.gains(2100.0, ds.l.d0)
    fb = u_pbc(model, gains, ds.y_k.d0, ds.phi_y.d0, ds.y_k.d1, ds.phi_y.d1, ds.y_k.d0,
               ds.phi_y.d0)
    ff = u_ff(model, gains, ds.y_k, ds.phi_y)
    assert abs(fb) > 1.0  # not trivially zero
    assert fb + ff == pytest.approx(0.0, abs=1e-9 * abs(fb))


def test_inverse_dynamics_open_loop_drives_the_plant_along_the_reference() -> None:
    """u_ID (+ the plant's own friction at the desired speeds, + yaw feedforward, hoist
    speed feedforward) applied OPEN LOOP to CranePlantModel makes the true load follow a
    3-D reference with hoisting to within a few mm (no feedback at all)."""
    path = [{"t": 0, "x": 4.0, "y": -1.0, "z": -3.0}, {"t": 0.5, "x": 4.0, "y": -1.0, "z": -3.0},
            {"t": 8.5, "x": 6.0, "y": 1.0, "z": -2.0}]
    tr = Trajectory.from_path(path)
    m_t, m_b, m_l, L = 1200.0, 5000.0, 2100.0, 8.7
    plant = CranePlantModel(x_bridge0=4.0, y_trolley0=-1.0, l_rope0=3.0, m_load=m_l,
                            friction_hoist_coulomb=0.0, friction_hoist_viscous=0.0)
    fr = {d: (plant.params[f"friction_{d}_coulomb"], plant.params[f"friction_{d}_viscous"],
              plant.params[f"friction_{d}_stribeck"], plant.params[f"friction_{d}_v_stribeck"],
              plant.params["friction_v_smooth"])
          for d in ("trolley", "bridge_right", "bridge_left")}
    T_h = plant.params["T_hoist"]
    h = 1e-3
    err_max = 0.0
    for i in range(int(9.5 / h)):
        t = i * h
        ref = tr.evaluate(t)
        ds = state_transformation(ref, G)
        F_t = inverse_dynamics_y(m_t, m_l, ds.y_k.d2, ref["y_ref_d2"]) + friction_force(
            ds.y_k.d1, *fr["trolley"])
        u_x = inverse_dynamics_x(m_b, m_t, m_l, ds.x_k.d2, ref["x_ref_d2"])
        m_phi = yaw_torque_feedforward(m_t, m_l, ds.y_k.d0, ds.x_k.d2, ref["x_ref_d2"])
        F_r, F_l = force_split(u_x, m_phi, L)
        F_r += friction_force(ds.x_k.d1, *fr["bridge_right"])
        F_l += friction_force(ds.x_k.d1, *fr["bridge_left"])
        plant.step(t, h, F_t, F_r, F_l, ds.l.d1 + T_h * ds.l.d2)
        out = plant.outputs()
        ref1 = tr.evaluate(t + h)
        err_max = max(err_max, math.dist((out["x_load"], out["y_load"], out["z_load"]),
                                         (ref1["x_ref"], ref1["y_ref"], ref1["z_ref"])))
    assert math.dist((out["x_load"], out["y_load"]), (6.0, 1.0)) < 5e-3
    assert err_max < 5e-3
    assert abs(plant.x[1] - plant.x[0]) < 1e-3  # the yaw feedforward kept the skew small
