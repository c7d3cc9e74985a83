"""Physics of CranePlantModel against independent expectations.

Sympy Lagrange derivation, energy conservation, pendulum frequencies, the paper's eq. (1)
integrated with scipy, rigid-rod bridge skew, hoist lag and rope force, load change,
noise/quantisation, state save/restore, parameter/input/workspace refusals.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cranefmu.runtime.errors import InputError, ParameterError, WorkspaceLimitError
from cranefmu.runtime.friction import friction_force
from cranefmu.runtime.plant import PLANT_OUTPUTS, PLANT_PARAMS, CranePlantModel

REPO = Path(__file__).resolve().parents[1]
G = 9.81
_L_INDEX = 10  # rope length in CranePlantModel.x


def run(plant: CranePlantModel, t_end: float, h: float = 1e-3, F_trolley=0.0,
        F_bridge_right=0.0, F_bridge_left=0.0, v_hoist_ref=0.0, record=()):
    """Step ``plant`` from its time to ``t_end``; inputs may be callables of t."""
    def val(u, t):
        return u(t) if callable(u) else u

    rows = []
    t = plant.t
    n = round((t_end - t) / h)
    for _ in range(n):
        plant.step(t, h, val(F_trolley, t), val(F_bridge_right, t), val(F_bridge_left, t),
                   val(v_hoist_ref, t))
        t += h
        if record:
            out = plant.outputs()
            rows.append([t] + [out[k] if k != "energy" else plant.energy() for k in record])
    return np.array(rows)


def zero_crossing_period(t: np.ndarray, s: np.ndarray) -> float:
    """Mean period from linearly interpolated upward zero crossings."""
    idx = np.nonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))[0]
    tc = t[idx] - s[idx] * (t[idx + 1] - t[idx]) / (s[idx + 1] - s[idx])
    assert len(tc) >= 4, "too few oscillations to measure a period"
    return float((tc[-1] - tc[0]) / (len(tc) - 1))


# -- equations of motion ----------------------------------------------------------------

@pytest.mark.slow
def test_equations_match_sympy_lagrange() -> None:
    spec = importlib.util.spec_from_file_location("derive_plant",
                                                  REPO / "scripts" / "derive_plant.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    qdd_fn, tension_fn = mod.derive()
    rng = np.random.default_rng(7)
    for _ in range(10):
        plant = CranePlantModel(friction_scale=0.0, m_load=float(rng.uniform(100, 5100)),
                                m_trolley=float(rng.uniform(500, 3000)),
                                m_bridge=float(rng.uniform(2000, 9000)))
        q = [4.0 + rng.uniform(-0.02, 0.02), 4.0 + rng.uniform(-0.02, 0.02),
             rng.uniform(-4, 4), rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6)]
        qd = list(rng.uniform(-1, 1, 5))
        ln, ld, v_cmd = rng.uniform(0.5, 5), rng.uniform(-0.4, 0.4), rng.uniform(-0.5, 0.5)
        Ft, Fr, Fl = rng.uniform(-2e4, 2e4, 3)
        dx = plant._deriv([*q, *qd, ln, ld], Fr, Fl, Ft, v_cmd, want_tension=True)
        # Friction is off: the hoist follows its pure lag.
        assert dx[11] == pytest.approx((v_cmd - ld) / plant.T_h, rel=1e-12)
        args = (q, qd, ln, ld, dx[11], Fr, Fl, Ft, plant.m_b, plant.m_t, plant.m_l, plant.L,
                plant.g)
        np.testing.assert_allclose(dx[5:10], qdd_fn(*args), rtol=1e-9, atol=1e-9)
        assert dx[12] == pytest.approx(tension_fn(*args), rel=1e-9)
        np.testing.assert_allclose(plant._mass_matrix(q[2], q[1] - q[0], q[3], q[4], ln,
                                                      plant.m_l),
                                   plant._mass_matrix(q[2], q[1] - q[0], q[3], q[4], ln,
                                                      plant.m_l).T)


@pytest.mark.slow
def test_energy_conserved_3d_swing_60s() -> None:
    # Friction-free bridge yaw (skew) is a free mode that the swing slowly excites.
    plant = CranePlantModel(friction_scale=0.0, phi_x0=0.12, phi_y0=-0.08, l_rope0=3.0,
                            x_bridge0=15.0, skew_max=1.0)
    E0 = plant.energy()
    # Energy the swing exchanges: above the hanging-at-rest level.
    swing = E0 + plant.m_l * G * 3.0
    rec = run(plant, 60.0, record=("energy", "x_bridge_right", "x_bridge_left", "y_trolley"))
    drift = np.max(np.abs(rec[:, 1] - E0))
    assert drift / abs(E0) < 1e-6
    assert drift / swing < 1e-6
    # The swing really drives the bridge and the trolley (not a trivially frozen plant).
    assert np.ptp(rec[:, 2]) > 1e-3 and np.ptp(rec[:, 4]) > 1e-3
    # Nothing else acts on x: the bridge's mean position oscillates but does not drift off.
    assert abs(0.5 * (rec[-1, 2] + rec[-1, 3]) - 15.0) < 0.2


def test_power_balance_with_forces_friction_and_hoisting() -> None:
    """dE/dt = Σ (F_i − F_f,i) v_i − T l̇: drive power minus friction minus rope work."""
    plant = CranePlantModel(phi_x0=0.05, phi_y0=-0.03, l_rope0=3.0, y_trolley0=-0.5,
                            x_bridge0=10.0, skew_max=1.0)
    fr = {d: (plant.params[f"friction_{d}_coulomb"], plant.params[f"friction_{d}_viscous"],
              plant.params[f"friction_{d}_stribeck"], plant.params[f"friction_{d}_v_stribeck"],
              plant.params["friction_v_smooth"])
          for d in ("trolley", "bridge_right", "bridge_left")}

    def power(u: tuple[float, float, float, float]) -> float:
        Ft, Fr, Fl, v_cmd = u
        xr, xl, y, px, py, vr, vl, vy, wx, wy, ln, ld = plant.x
        T = plant._deriv(plant.x, Fr, Fl, Ft, v_cmd, want_tension=True)[-1]
        return ((Fr - friction_force(vr, *fr["bridge_right"])) * vr
                + (Fl - friction_force(vl, *fr["bridge_left"])) * vl
                + (Ft - friction_force(vy, *fr["trolley"])) * vy - T * ld)

    E0 = plant.energy()
    work = gross = 0.0
    t, h = 0.0, 1e-3
    for _ in range(4000):
        u = (3000.0 * math.sin(1.1 * t), 2500.0 * math.cos(0.7 * t),
             2600.0 * math.cos(0.7 * t), 0.3 * math.sin(0.9 * t))
        p0 = power(u)
        plant.step(t, h, *u)
        p1 = power(u)
        work += 0.5 * h * (p0 + p1)
        gross += 0.5 * h * (abs(p0) + abs(p1))
        t += h
    dE = plant.energy() - E0
    assert gross > 1e3 and abs(plant.x[_L_INDEX] - 3.0) > 0.1
    assert dE == pytest.approx(work, abs=1e-5 * gross)


@pytest.mark.parametrize("m_load,l_rope", [(2100.0, 2.0), (5100.0, 4.5), (100.0, 0.8)])
def test_sway_frequency_trolley_free(m_load: float, l_rope: float) -> None:
    plant = CranePlantModel(friction_scale=0.0, m_load=m_load, l_rope0=l_rope, phi_y0=0.01)
    rec = run(plant, 25.0, record=("phi_y",))
    m_t = plant.m_t
    omega = math.sqrt(G / l_rope * (1.0 + m_load / m_t))
    period = zero_crossing_period(rec[:, 0], rec[:, 1])
    assert 2 * math.pi / period == pytest.approx(omega, rel=5e-3)


def test_sway_frequency_bridge_free_x() -> None:
    # x sway moves trolley and bridge together (trolley at mid-span: no skew mode).
    plant = CranePlantModel(friction_scale=0.0, l_rope0=2.5, phi_x0=0.01, x_bridge0=10.0)
    rec = run(plant, 25.0, record=("phi_x", "x_bridge_left", "x_bridge_right"))
    omega = math.sqrt(G / 2.5 * (1.0 + plant.m_l / (plant.m_t + plant.m_b)))
    period = zero_crossing_period(rec[:, 0], rec[:, 1])
    assert 2 * math.pi / period == pytest.approx(omega, rel=5e-3)
    assert np.max(np.abs(rec[:, 2] - rec[:, 3])) < 1e-12


def eq1_reference(m_k: float, m_l: float, ls: float, s0: list[float],
                  segments: list[tuple[float, float, float]]):
    """Paper eq. (1) integrated with solve_ivp for piecewise-constant F_k; dense solutions."""
    def eq1(t, s, F):
        q1, q2, v1, v2 = s
        M = np.array([[m_l + m_k, m_l * ls * math.cos(q2)],
                      [m_l * ls * math.cos(q2), m_l * ls ** 2]])
        rhs = np.array([F + m_l * ls * v2 ** 2 * math.sin(q2), -m_l * G * ls * math.sin(q2)])
        return [v1, v2, *np.linalg.solve(M, rhs)]

    sols, s = [], s0
    for t0, t1, F in segments:
        ref = solve_ivp(eq1, (t0, t1), s, args=(F,), rtol=1e-10, atol=1e-12,
                        dense_output=True)
        sols.append(ref.sol)
        s = ref.y[:, -1]
    return sols


SEGMENTS = [(0.0, 1.0, 4000.0), (1.0, 2.5, -6000.0), (2.5, 4.0, 2500.0), (4.0, 6.0, 0.0)]


def test_pure_y_motion_matches_paper_eq1() -> None:
    """Eq. (1) with F_k piecewise constant (the plant holds inputs over a step)."""
    m_t, m_l, ls = 1200.0, 2100.0, 3.0
    plant = CranePlantModel(friction_scale=0.0, m_trolley=m_t, m_load=m_l, l_rope0=ls,
                            phi_y0=0.05, y_trolley0=-1.0)
    sols = eq1_reference(m_t, m_l, ls, [-1.0, 0.05, 0.0, 0.0], SEGMENTS)
    for (_, t1, F), sol in zip(SEGMENTS, sols, strict=True):
        rec = run(plant, t1, F_trolley=F, record=("y_trolley", "phi_y", "v_trolley", "phi_x",
                                                  "x_bridge_right"))
        expect = sol(rec[:, 0])
        assert np.max(np.abs(rec[:, 1] - expect[0])) < 1e-6
        assert np.max(np.abs(rec[:, 2] - expect[1])) < 1e-6
        assert np.max(np.abs(rec[:, 3] - expect[2])) < 1e-6
        assert np.all(rec[:, 4] == 0.0) and np.all(rec[:, 5] == plant.params["x_bridge0"])
    assert abs(plant.outputs()["y_trolley"] + 1.0) > 0.3  # it really moved


def test_pure_x_motion_matches_eq1_with_bridge_mass() -> None:
    """x axis (paper section 6): eq. (1) with m_k -> m_bridge + m_trolley, F split evenly,
    trolley at mid-span; phi_x plays the role of the paper's angle."""
    m_t, m_b, m_l, ls = 1200.0, 5000.0, 3000.0, 2.5
    plant = CranePlantModel(friction_scale=0.0, m_trolley=m_t, m_bridge=m_b, m_load=m_l,
                            l_rope0=ls, phi_x0=-0.04, x_bridge0=12.0)
    segs = [(t0, t1, 2.0 * F) for t0, t1, F in SEGMENTS]
    sols = eq1_reference(m_b + m_t, m_l, ls, [12.0, -0.04, 0.0, 0.0], segs)
    for (_, t1, F), sol in zip(segs, sols, strict=True):
        rec = run(plant, t1, F_bridge_right=F / 2, F_bridge_left=F / 2,
                  record=("x_trolley", "phi_x", "v_bridge_left", "phi_y", "y_trolley",
                          "x_bridge_right", "x_bridge_left"))
        expect = sol(rec[:, 0])
        assert np.max(np.abs(rec[:, 1] - expect[0])) < 1e-6
        assert np.max(np.abs(rec[:, 2] - expect[1])) < 1e-6
        assert np.max(np.abs(rec[:, 3] - expect[2])) < 1e-6
        assert np.max(np.abs(rec[:, 4:6])) < 1e-12  # no y motion, no skew
        assert np.max(np.abs(rec[:, 6] - rec[:, 7])) < 1e-12
    assert abs(plant.outputs()["x_trolley"] - 12.0) > 0.3


def test_load_position_follows_angle_definitions() -> None:
    plant = CranePlantModel(phi_x0=0.2, phi_y0=-0.1, y_trolley0=2.0, l_rope0=3.0, skew_max=2.0)
    run(plant, 1.5, F_trolley=3000.0, F_bridge_right=2000.0, F_bridge_left=2500.0,
        v_hoist_ref=-0.2)
    o = plant.outputs()
    xt = o["x_bridge_right"] + (o["x_bridge_left"] - o["x_bridge_right"]) * (
        0.5 + o["y_trolley"] / 8.7)
    assert o["x_trolley"] == pytest.approx(xt, abs=1e-12)
    sx, cx = math.sin(o["phi_x"]), math.cos(o["phi_x"])
    sy, cy = math.sin(o["phi_y"]), math.cos(o["phi_y"])
    assert o["x_load"] == pytest.approx(xt + o["l_rope"] * sx * cy, abs=1e-12)
    assert o["y_load"] == pytest.approx(o["y_trolley"] + o["l_rope"] * sy, abs=1e-12)
    assert o["z_load"] == pytest.approx(-o["l_rope"] * cx * cy, abs=1e-12)
    assert set(o) == {v.name for v in PLANT_OUTPUTS}


# -- bridge ------------------------------------------------------------------------------

def test_bridge_equal_forces_equal_friction_no_skew() -> None:
    plant = CranePlantModel(x_bridge0=5.0)
    rec = run(plant, 2.0, F_bridge_right=3000.0, F_bridge_left=3000.0,
              record=("x_bridge_right", "x_bridge_left"))
    assert rec[-1, 1] - 5.0 > 0.1
    assert np.max(np.abs(rec[:, 2] - rec[:, 1])) < 1e-12


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_bridge_unequal_friction_skews_to_predicted_side(direction: float) -> None:
    """More friction on the right: the right side lags in the direction of travel.

    With the trolley at mid-span the skew mode of the uniform rod decouples:
    ``d̈ = 6 (Q_l − Q_r)/m_b`` with Q the net drive forces, so a Coulomb difference ΔF
    gives ``d(t) ≈ 3 ΔF t²/m_b`` once both sides slide.
    """
    dF = 600.0
    plant = CranePlantModel(x_bridge0=15.0, friction_bridge_right_coulomb=600.0 + dF,
                            friction_bridge_left_coulomb=600.0, skew_max=1.0)
    F = direction * 6000.0
    T = 0.4
    run(plant, T, F_bridge_right=F, F_bridge_left=F)
    o = plant.outputs()
    skew = o["x_bridge_left"] - o["x_bridge_right"]
    assert direction * (o["x_bridge_right"] - 15.0) > 0.01  # both sides travel
    assert direction * skew > 0.0
    assert skew == pytest.approx(direction * 3.0 * dF * T ** 2 / plant.m_b, rel=0.1)


def test_eccentric_trolley_skews_bridge_towards_light_side() -> None:
    # Trolley near the right drive: the right side carries more mass and lags.
    plant = CranePlantModel(friction_scale=0.0, y_trolley0=-3.5, skew_max=1.0)
    run(plant, 0.5, F_bridge_right=3000.0, F_bridge_left=3000.0)
    o = plant.outputs()
    assert o["x_bridge_left"] > o["x_bridge_right"] + 1e-4


# -- hoist and rope force --------------------------------------------------------------

def test_hoist_lag_saturation_and_dynamic_rope_force() -> None:
    plant = CranePlantModel(friction_scale=0.0, l_rope0=1.0, v_hoist_max=0.4, T_hoist=0.1)
    m_l = plant.m_l
    rec = run(plant, 1.0, v_hoist_ref=0.9, record=("l_rope", "v_rope", "F_rope"))
    t = rec[:, 0]
    v_cmd = 0.4  # saturated
    v_exp = v_cmd * (1 - np.exp(-t / 0.1))
    l_exp = 1.0 + v_cmd * (t - 0.1 * (1 - np.exp(-t / 0.1)))
    np.testing.assert_allclose(rec[:, 2], v_exp, atol=1e-9)
    np.testing.assert_allclose(rec[:, 1], l_exp, atol=1e-9)
    # Paying out accelerates the load downwards: T = m_l (g − l̈).
    np.testing.assert_allclose(rec[:, 3], m_l * (G - v_cmd / 0.1 * np.exp(-t / 0.1)),
                               rtol=1e-9)


def test_hoist_friction_gives_speed_droop() -> None:
    plant = CranePlantModel(l_rope0=1.0)
    run(plant, 1.0, v_hoist_ref=0.3)
    v = plant.outputs()["v_rope"]
    c, cv, k = 300.0, 1000.0, 2.0e5
    assert v == pytest.approx((0.3 - c / k) / (1 + cv / k), rel=1e-4)


def test_rope_force_of_swinging_pendulum() -> None:
    # At the lowest point of a swing T = m_l (g cos φ + l ω²) = m_l (g + l ω²) at φ = 0,
    # with the trolley held by friction-free inertia: use a very heavy trolley.
    plant = CranePlantModel(friction_scale=0.0, m_trolley=1e5, phi_y0=0.3, l_rope0=2.0)
    rec = run(plant, 3.0, record=("phi_y", "omega_y", "F_rope"))
    i = int(np.argmin(np.abs(rec[:, 1])))
    m_l = plant.m_l
    assert rec[i, 3] == pytest.approx(m_l * (G + 2.0 * rec[i, 2] ** 2), rel=2e-2)
    # Energy of the pendulum: ω² l² = 2 g l (1 − cos φ0) at the bottom.
    assert rec[i, 2] ** 2 == pytest.approx(2 * G / 2.0 * (1 - math.cos(0.3)), rel=3e-2)


# -- load change -----------------------------------------------------------------------

def test_load_change_jumps_mass_keeps_velocities() -> None:
    plant = CranePlantModel(friction_scale=0.0, m_load=2100.0, m_load_after=500.0,
                            load_change_time=0.5005, phi_y0=0.1)
    rec = run(plant, 1.0, record=("F_rope", "omega_y", "y_trolley"))
    t = rec[:, 0]
    before = rec[t <= 0.5005 - 1e-9]
    after = rec[t > 0.5005 + 1e-9]
    assert plant.m_l == 500.0 and plant.load_changed
    # Rope force drops by the mass ratio (same kinematics at the jump).
    assert after[0, 1] / before[-1, 1] == pytest.approx(500.0 / 2100.0, rel=0.05)
    # The swing rate is continuous across the change.
    dw_jump = abs(after[0, 2] - before[-1, 2])
    dw_typ = np.max(np.abs(np.diff(before[:, 2])))
    assert dw_jump < 3 * dw_typ


# -- integration -----------------------------------------------------------------------

def test_communication_step_does_not_change_result() -> None:
    kw = dict(phi_x0=0.1, phi_y0=0.05, skew_max=1.0)
    a, b = CranePlantModel(**kw), CranePlantModel(**kw)
    run(a, 2.0, h=1e-3, F_trolley=2000.0, F_bridge_right=3000.0, F_bridge_left=3000.0)
    run(b, 2.0, h=1e-2, F_trolley=2000.0, F_bridge_right=3000.0, F_bridge_left=3000.0)
    for k, v in a.outputs().items():
        assert b.outputs()[k] == pytest.approx(v, abs=1e-9), k


def test_stiff_friction_smoothing_stays_stable() -> None:
    """A 10x sharper friction sign forces a smaller substep; the result is converged.

    The bridge drives push below breakaway, so the bridge sits in the stiff near-rest
    region of the smoothed friction, where RK4 at 1 ms would chatter.
    """
    kw = dict(friction_v_smooth=1e-4, friction_scale=1.5, phi_y0=0.05, phi_x0=0.02)
    names = ("y_trolley", "v_trolley", "v_bridge_right", "v_bridge_left")

    def force(t: float) -> float:
        return 3000.0 if t < 0.2 else 0.0

    def sim(max_substep: float | None = None) -> np.ndarray:
        plant = CranePlantModel(**kw)
        if max_substep is not None:
            plant.max_substep = max_substep  # bypass the stability bound on purpose
        return run(plant, 1.0, h=1e-2, F_trolley=force, F_bridge_right=300.0,
                   F_bridge_left=300.0, record=names)

    auto = CranePlantModel(**kw).max_substep
    assert auto < 1e-3  # the stability bound is active
    rec, ref, naive = sim(), sim(auto / 4), sim(1e-3)
    assert np.ptp(rec[:, 1]) > 0.1  # the trolley moved
    np.testing.assert_allclose(rec[:, 1:3], ref[:, 1:3], atol=1e-5)
    err = np.max(np.abs(rec[:, 3:] - ref[:, 3:]))
    err_naive = np.max(np.abs(naive[:, 3:] - ref[:, 3:]))
    assert err < 2e-6
    assert err_naive > 10 * err


# -- noise, quantisation, state ----------------------------------------------------------

NOISE = dict(noise_seed=42.0, noise_std_position=1e-4, noise_std_velocity=1e-3,
             noise_std_angle=1e-5, noise_std_rate=1e-4, noise_std_force=20.0)


def test_noise_statistics_and_true_load_position_exact() -> None:
    plant = CranePlantModel(**NOISE)
    rec = run(plant, 2.0, record=("y_trolley", "phi_y", "F_rope", "y_load", "z_load"))
    assert np.std(rec[:, 1]) == pytest.approx(1e-4, rel=0.1)
    assert np.std(rec[:, 2]) == pytest.approx(1e-5, rel=0.1)
    assert np.std(rec[:, 3]) == pytest.approx(20.0, rel=0.1)
    assert np.mean(rec[:, 3]) == pytest.approx(plant.m_l * G, abs=3.0)
    assert np.all(rec[:, 4] == 0.0) and np.all(rec[:, 5] == -2.0)


def test_quantisation() -> None:
    plant = CranePlantModel(quantisation_position=1e-3, quantisation_angle=1e-4, phi_y0=0.05)
    rec = run(plant, 0.5, F_trolley=3000.0, record=("y_trolley", "phi_y", "y_load"))
    for col, q in ((1, 1e-3), (2, 1e-4)):
        np.testing.assert_allclose(rec[:, col] / q, np.round(rec[:, col] / q), atol=1e-6)
    assert len(np.unique(rec[:, 3])) > 100  # true outputs are not quantised


def test_state_roundtrip_through_json_is_bit_exact() -> None:
    kw = dict(NOISE, phi_x0=0.1, load_change_time=0.3, m_load_after=3000.0)
    a = CranePlantModel(**kw)
    run(a, 0.2, F_trolley=2000.0)
    saved = json.dumps(a.get_state())
    rec_a = run(a, 0.4, F_trolley=2000.0, record=tuple(v.name for v in PLANT_OUTPUTS))
    b = CranePlantModel(**kw)
    b.set_state(json.loads(saved))
    rec_b = run(b, 0.4, F_trolley=2000.0, record=tuple(v.name for v in PLANT_OUTPUTS))
    assert np.array_equal(rec_a, rec_b)
    assert b.m_l == 3000.0


def test_same_seed_same_noise_other_seed_other_noise() -> None:
    def first(seed):
        p = CranePlantModel(**dict(NOISE, noise_seed=seed))
        run(p, 0.01)
        return p.outputs()["y_trolley"]
    assert first(1.0) == first(1.0) != first(2.0)


# -- refusals ----------------------------------------------------------------------------

@pytest.mark.parametrize("kw,words", [
    (dict(m_load=6000.0), ["m_load", "6000", "[100, 5100] kg"]),
    (dict(l_rope0=0.2), ["l_rope0", "0.2", "[0.5, 5] m"]),
    (dict(y_trolley0=4.34), ["y_trolley0", "4.34", "[-4.3, 4.3] m"]),
    (dict(l_rope_min=1.0, l_rope0=0.8), ["l_rope0", "0.8", "[1, 5.5] m"]),
    (dict(x_bridge0=31.0), ["x_bridge0", "31", "[0, 30] m"]),
    (dict(x_min=10.0, x_max=5.0), ["x_max", "5", "x_min"]),
    (dict(friction_trolley_coulomb=-1.0), ["friction_trolley_coulomb", "-1", "[0, 100000] N"]),
    (dict(noise_seed=1.5), ["noise_seed", "1.5", "integer"]),
    (dict(bogus=1.0), ["bogus", "unknown"]),
])
def test_bad_parameters_refused_with_field_and_range(kw: dict, words: list[str]) -> None:
    with pytest.raises(ParameterError) as exc:
        CranePlantModel(**kw)
    for w in words:
        assert w in str(exc.value)


def test_every_parameter_has_unit_description_and_range() -> None:
    for p in PLANT_PARAMS:
        assert p.unit and p.description
        assert math.isfinite(p.min) and math.isfinite(p.max), p.name
        assert p.check(p.default) == p.default
    CranePlantModel()  # the defaults are consistent with each other


@pytest.mark.parametrize("inputs,words", [
    ((float("nan"), 0.0, 0.0, 0.0), ["F_trolley", "nan", "t = 0.5"]),
    ((0.0, 2e7, 0.0, 0.0), ["F_bridge_right", "2e+07", "1e+07"]),
    ((0.0, 0.0, float("inf"), 0.0), ["F_bridge_left", "inf"]),
    ((0.0, 0.0, 0.0, 11.0), ["v_hoist_ref", "11", "10"]),
])
def test_bad_inputs_refused_with_name_value_and_time(inputs, words) -> None:
    plant = CranePlantModel()
    with pytest.raises(InputError) as exc:
        plant.step(0.5, 1e-3, *inputs)
    for w in words:
        assert w in str(exc.value)


def _limit_time(plant: CranePlantModel, **inputs) -> tuple[float, str]:
    t = 0.0
    with pytest.raises(WorkspaceLimitError) as exc:
        while t < 20.0:
            plant.step(t, 1e-3, **inputs)
            t += 1e-3
    msg = str(exc.value)
    t_msg = float(msg.rsplit("t = ", 1)[1].split()[0])
    assert t <= t_msg <= t + 1e-3 + 1e-12  # the substep where it happened
    return t_msg, msg


def test_end_stop_reported_with_time() -> None:
    plant = CranePlantModel(friction_scale=0.0, m_load=100.0, y_trolley0=4.0)
    F = 1300.0
    t_msg, msg = _limit_time(plant, F_trolley=F, F_bridge_right=0.0, F_bridge_left=0.0,
                             v_hoist_ref=0.0)
    assert "end stop" in msg and "y_trolley" in msg and "4.3" in msg
    # Light load: nearly free trolley+load, y = 4 + F t²/(2 (m_t + m_l)).
    assert t_msg == pytest.approx(math.sqrt(2 * 0.3 * 1300.0 / F), rel=0.05)


def test_rope_limit_reported_with_time() -> None:
    plant = CranePlantModel(friction_scale=0.0, l_rope0=5.0, T_hoist=0.05)
    t_msg, msg = _limit_time(plant, F_trolley=0.0, F_bridge_right=0.0, F_bridge_left=0.0,
                             v_hoist_ref=0.5)
    assert "l_rope" in msg and "5.5" in msg
    assert t_msg == pytest.approx(1.05, abs=2e-3)  # 0.5 m at 0.5 m/s after a 50 ms lag


def test_skew_limit_reported() -> None:
    plant = CranePlantModel(x_bridge0=10.0)
    _, msg = _limit_time(plant, F_trolley=0.0, F_bridge_right=0.0, F_bridge_left=5000.0,
                         v_hoist_ref=0.0)
    assert "skew" in msg and "0.05" in msg


def test_runway_limit_reported() -> None:
    plant = CranePlantModel(x_bridge0=29.9)
    _, msg = _limit_time(plant, F_trolley=0.0, F_bridge_right=8000.0, F_bridge_left=8000.0,
                         v_hoist_ref=0.0)
    assert "runway" in msg and "[0, 30] m" in msg
