"""Gain schedule: pole bound and design conditions over the whole range, both axes.

Expectations are independent of the schedule's own arithmetic: poles are eigenvalues of the
linearised loop, which is itself checked against a finite-difference Jacobian of the nonlinear
axis model (paper eq. 1) closed with :func:`u_pbc`; a nonlinear simulation checks the decay.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from cranefmu.runtime.control.pbc import (
    AxisModel,
    PbcGains,
    check_design_conditions,
    design_quantities,
    linearised_axis_closed_loop,
    u_pbc,
)
from cranefmu.runtime.control.scheduling import (
    CONTROL_DESIGN_PARAMS,
    REAL_PART_MAX,
    ZETA_MIN,
    GainSchedule,
    closed_loop_poles,
    paper_fixed_gains,
    worst_pole,
)
from cranefmu.runtime.errors import DesignConditionError, InputError, ParameterError

AXES = {"y": 1200.0, "x": 5000.0 + 1200.0}
M_RANGE = (100.0, 5100.0)
L_RANGE = (0.5, 5.0)


@pytest.fixture(scope="module", params=sorted(AXES))
def axis(request: pytest.FixtureRequest) -> tuple[str, GainSchedule]:
    return request.param, GainSchedule(AXES[request.param])


def nonlinear_rhs(t: float, x: np.ndarray, model: AxisModel, gains: PbcGains,
                  q1d: float = 0.0) -> np.ndarray:
    """Paper eq. (1) (full cos q2 mass matrix) with F = u_pbc about a set point q1d."""
    q1, q2, dq1, dq2 = x
    m0, ml, ls = model.m_l + model.m_k, model.m_l, model.l_s
    c, s = math.cos(q2), math.sin(q2)
    mass = np.array([[m0, ml * ls * c], [ml * ls * c, ml * ls * ls]])
    force = u_pbc(model, gains, q1, q2, dq1, dq2, q1d, 0.0)
    rhs = np.array([force + ml * ls * dq2 * dq2 * s, -ml * model.g * ls * s])
    return np.concatenate(([dq1, dq2], np.linalg.solve(mass, rhs)))


def damping(poles: np.ndarray) -> np.ndarray:
    return -poles.real / np.abs(poles)


def test_worst_pole_over_15x15_grid_meets_bound(axis: tuple[str, GainSchedule]) -> None:
    _, sched = axis
    m_vals, l_vals = np.linspace(*M_RANGE, 15), np.linspace(*L_RANGE, 15)
    rep = worst_pole(sched.gains, sched.m_k, m_vals, l_vals)
    assert rep.min_damping >= ZETA_MIN
    assert rep.max_real <= REAL_PART_MAX
    assert rep.meets()


def test_off_grid_points_meet_bound(axis: tuple[str, GainSchedule]) -> None:
    _, sched = axis
    m10, l10 = np.linspace(*M_RANGE, 10), np.linspace(*L_RANGE, 10)
    mids_m, mids_l = (m10[:-1] + m10[1:]) / 2, (l10[:-1] + l10[1:]) / 2
    assert worst_pole(sched.gains, sched.m_k, mids_m, mids_l).meets()
    rng = np.random.default_rng(7)
    for m_l, l_s in zip(rng.uniform(*M_RANGE, 200), rng.uniform(*L_RANGE, 200), strict=True):
        poles = closed_loop_poles(AxisModel(sched.m_k, m_l, l_s), sched.gains(m_l, l_s))
        assert damping(poles).min() >= ZETA_MIN
        assert poles.real.max() <= REAL_PART_MAX


def test_poles_are_the_designed_ones(axis: tuple[str, GainSchedule]) -> None:
    _, sched = axis
    for m_l in (100.0, 1234.0, 5100.0):
        for l_s in (0.5, 2.2, 5.0):
            got = np.sort_complex(closed_loop_poles(sched.model(m_l, l_s),
                                                    sched.gains(m_l, l_s)))
            want = np.sort_complex(sched.target_poles(m_l, l_s))
            np.testing.assert_allclose(got, want, rtol=1e-7)
            # Designed damping and bandwidth scale with the open-loop sway frequency.
            w0 = math.sqrt(9.81 / l_s)
            wp = w0 * math.sqrt(1 + m_l / sched.m_k)
            # pbc_f_sway = 1, pbc_f_pos = 1.2
            np.testing.assert_allclose(sorted(set(np.round(np.abs(want), 9))),
                                       sorted((round(wp, 9), round(1.2 * w0, 9))), rtol=1e-9)
            assert damping(want).min() == pytest.approx(0.7)


def test_linearisation_matches_nonlinear_axis_model(axis: tuple[str, GainSchedule]) -> None:
    _, sched = axis
    for m_l, l_s in ((100.0, 0.5), (2100.0, 3.5), (5100.0, 5.0)):
        model, gains = sched.model(m_l, l_s), sched.gains(m_l, l_s)
        a = linearised_axis_closed_loop(model, gains)
        jac = np.zeros((4, 4))
        steps = np.array([1e-6, 1e-7, 1e-6, 1e-7])
        for i in range(4):
            e = np.zeros(4)
            e[i] = steps[i]
            diff = nonlinear_rhs(0.0, e, model, gains) - nonlinear_rhs(0.0, -e, model, gains)
            jac[:, i] = diff / (2 * steps[i])
        np.testing.assert_allclose(jac, a, rtol=1e-5, atol=1e-6 * np.abs(a).max())


def test_nonlinear_closed_loop_settles_at_designed_rate(axis: tuple[str, GainSchedule]) -> None:
    _, sched = axis
    for m_l, l_s in ((100.0, 5.0), (5100.0, 0.5), (2100.0, 3.5)):
        model, gains = sched.model(m_l, l_s), sched.gains(m_l, l_s)
        sigma = -sched.target_poles(m_l, l_s).real.max()
        # 0.2 m position error and 2 deg sway, towards the set point q1d = 1.5 m
        x0 = np.array([1.7, math.radians(2.0), 0.0, 0.0])
        t_end = 8.0 / sigma
        sol = solve_ivp(nonlinear_rhs, (0, t_end), x0, args=(model, gains, 1.5),
                        rtol=1e-9, atol=1e-12, dense_output=True)
        assert sol.success
        a = linearised_axis_closed_loop(model, gains)
        ts = np.linspace(0.0, t_end, 40)
        err0 = x0 - [1.5, 0.0, 0.0, 0.0]
        lin = np.array([expm(a * t) @ err0 for t in ts]).T
        nonlin = sol.sol(ts) - np.array([[1.5], [0.0], [0.0], [0.0]])
        # The nonlinear loop (cos q2 in M, sin q2 in u_ev) follows the linear prediction ...
        assert np.abs(nonlin[0] - lin[0]).max() < 0.05 * 0.2
        assert np.abs(nonlin[1] - lin[1]).max() < 0.05 * 0.2 / l_s
        # ... and the load settles at the designed rate: after 8 time constants of the
        # slowest pole the load error is below the envelope C (1 + sigma t) e^(-sigma t) of
        # two nearby pole pairs, with a mode-shape factor C = 2.
        load_err = nonlin[0, -1] + l_s * math.sin(nonlin[1, -1])
        assert abs(load_err) < 2.0 * (1.0 + 8.0) * math.exp(-8.0) * 0.2


def test_design_conditions_hold_everywhere(axis: tuple[str, GainSchedule]) -> None:
    _, sched = axis
    sched.check(n=25)
    rng = np.random.default_rng(3)
    for m_l, l_s in zip(rng.uniform(*M_RANGE, 300), rng.uniform(*L_RANGE, 300), strict=True):
        gains = sched.gains(m_l, l_s)
        model = AxisModel(sched.m_k, m_l, l_s)
        check_design_conditions(model, gains)
        d = design_quantities(model, gains)
        assert d["gamma"] > 0 and d["P"] < 0 and d["det_Md"] > 0
        assert gains.a1 > 0 and gains.K > 0 and gains.Kd > 0


def _paper_gains_meeting_conditions(m_k: float, candidates: int,
                                    seed: int) -> list[PbcGains]:
    rng = np.random.default_rng(seed)
    m_vals, l_vals = np.linspace(*M_RANGE, 5), np.linspace(*L_RANGE, 5)
    out = []
    for _ in range(candidates):
        c, m, K, Kd = np.exp(rng.uniform([-2, -6, -4, -4], [18, 12, 22, 16]))
        gains = paper_fixed_gains(c, m, K, Kd, l_max=L_RANGE[1])
        try:
            for m_l in m_vals:
                for l_s in l_vals:
                    check_design_conditions(AxisModel(m_k, m_l, l_s), gains)
        except DesignConditionError:
            continue
        out.append(gains)
    return out


def test_fixed_paper_gains_miss_the_bound(axis: tuple[str, GainSchedule]) -> None:
    name, sched = axis
    m_vals, l_vals = np.linspace(*M_RANGE, 5), np.linspace(*L_RANGE, 5)
    # One hand-picked choice per axis (best of a random search, scripts/pole_grid.py) ...
    c, m, K, Kd = {"y": (0.25, 0.009, 5.7e5, 0.025), "x": (1.77e4, 0.29, 14.0, 2.3e3)}[name]
    fixed = paper_fixed_gains(c, m, K, Kd, l_max=5.0)
    for m_l in m_vals:
        for l_s in l_vals:
            check_design_conditions(AxisModel(sched.m_k, m_l, l_s), fixed)
    rep = worst_pole(lambda m_l, l_s: fixed, sched.m_k, m_vals, l_vals)
    assert rep.max_real < 0  # stable (the conditions hold) ...
    assert not rep.meets()  # ... but poorly damped somewhere
    # ... and every other admissible fixed choice of a random search.
    admissible = _paper_gains_meeting_conditions(sched.m_k, 400, seed=11)
    assert len(admissible) > 20
    for gains in admissible:
        assert not worst_pole(lambda m_l, l_s, g=gains: g, sched.m_k, m_vals, l_vals).meets()
    # Freezing the scheduled gains of the mid-range point is not enough either.
    frozen = sched.gains(2600.0, 2.75)
    assert not worst_pole(lambda m_l, l_s: frozen, sched.m_k, m_vals, l_vals).meets()
    assert worst_pole(sched.gains, sched.m_k, m_vals, l_vals).meets()


@pytest.mark.parametrize(
    ("gains", "condition"),
    [
        (PbcGains(a1=10.0, a2=0.1, a3=10.0, K=-1.0, Kd=1.0), "K > 0"),
        (PbcGains(a1=10.0, a2=0.1, a3=10.0, K=1.0, Kd=0.0), "Kd > 0"),
        (PbcGains(a1=-10.0, a2=0.1, a3=-10.0, K=1.0, Kd=1.0), "a1 > 0"),
        (PbcGains(a1=1.0, a2=2.0, a3=3.0, K=1.0, Kd=1.0), "a1 a3 > a2^2"),
        (PbcGains(a1=400.0, a2=5.0, a3=6.0, K=1.0, Kd=1.0), "P < 0"),
        (PbcGains(a1=100.0, a2=5.0, a3=9.0, K=1.0, Kd=1.0), "gamma > 0"),
    ],
)
def test_check_design_conditions_names_the_condition(gains: PbcGains, condition: str) -> None:
    # m_l = 2000, m_k = 1200, l_s = 2: P < 0 needs a3 > 1.25 a2, gamma > 0 needs a3 > 2 a2.
    model = AxisModel(1200.0, 2000.0, 2.0)
    with pytest.raises(DesignConditionError) as info:
        check_design_conditions(model, gains)
    msg = str(info.value)
    assert condition in msg
    assert "m_l = 2000 kg" in msg and "l_s = 2 m" in msg and "a2 = " in msg


def test_schedule_refuses_parameters_that_break_a_condition() -> None:
    # f_sway f_pos (1 + m_l/m_k) <= 1 somewhere makes gamma > 0 impossible.
    with pytest.raises(DesignConditionError) as info:
        GainSchedule(1200.0, pbc_f_sway=0.6, pbc_f_pos=0.6)
    msg = str(info.value)
    assert "gamma > 0" in msg and "m_l = 100 kg" in msg and "l_s = " in msg
    # Poles too slow at long ropes break the pole bound (real part <= -0.3 1/s).
    with pytest.raises(DesignConditionError) as info:
        GainSchedule(6200.0, pbc_zeta_sway=0.45, pbc_zeta_pos=0.45, pbc_f_sway=3.0,
                     pbc_f_pos=0.45)
    msg = str(info.value)
    assert "real part" in msg and "m_l = 100 kg" in msg and "zeta = 0.45" in msg
    # A design parameter outside its declared range is a ParameterError naming it.
    with pytest.raises(ParameterError, match="pbc_zeta_pos"):
        GainSchedule(1200.0, pbc_zeta_pos=0.3)
    with pytest.raises(ParameterError, match="unknown"):
        GainSchedule(1200.0, pbc_bogus=1.0)


def test_design_param_specs_are_complete() -> None:
    names = [p.name for p in CONTROL_DESIGN_PARAMS]
    assert len(set(names)) == len(names)
    for p in CONTROL_DESIGN_PARAMS:
        assert p.name.startswith("pbc_") and p.unit and p.description
        assert p.min <= p.default <= p.max
        GainSchedule(1200.0, **{p.name: p.default})


def test_scheduling_variables_are_clamped_and_checked() -> None:
    sched = GainSchedule(1200.0)
    assert sched.gains(50.0, 0.3) == sched.gains(100.0, 0.5)
    assert sched.gains(9000.0, 7.0) == sched.gains(5100.0, 5.0)
    with pytest.raises(InputError, match="m_l"):
        sched.gains(math.nan, 2.0)


def test_omega_floor_raises_slow_position_poles() -> None:
    sched = GainSchedule(6200.0, pbc_omega_pos_min=2.5)
    poles = sched.target_poles(100.0, 5.0)
    assert np.abs(poles).max() == pytest.approx(2.5)
    m_vals, l_vals = np.linspace(*M_RANGE, 12), np.linspace(*L_RANGE, 12)
    assert worst_pole(sched.gains, sched.m_k, m_vals, l_vals).meets()


def test_robust_to_drive_lag_and_load_mass_estimate(axis: tuple[str, GainSchedule]) -> None:
    # The drive (10 ms lag) and the load-mass estimate (+-20 %) are not in the design model;
    # the scheduled loop keeps the bound with them (figures: scripts/pole_grid.py).
    _, sched = axis
    m_vals, l_vals = np.linspace(*M_RANGE, 10), np.linspace(*L_RANGE, 10)
    model, gains = sched.model(2100.0, 3.5), sched.gains(2100.0, 3.5)
    assert linearised_axis_closed_loop(model, gains, drive_lag=0.01).shape == (5, 5)
    np.testing.assert_array_equal(linearised_axis_closed_loop(model, gains, plant=model),
                                  linearised_axis_closed_loop(model, gains))
    assert worst_pole(sched.gains, sched.m_k, m_vals, l_vals, drive_lag=0.01).meets()
    for scale in (0.8, 1.2):
        assert worst_pole(sched.gains, sched.m_k, m_vals, l_vals,
                          plant_scale=(scale, 1.0)).meets()
    # A drive five times slower is no longer covered: the lag is a real effect here.
    assert not worst_pole(sched.gains, sched.m_k, m_vals, l_vals, drive_lag=0.05).meets()
