"""Real-crane effects of CranePlantModel against independent expectations.

Sensor delay (outputs equal the undelayed run's outputs τ earlier), rope-angle sensor lag
(scipy's own first-order simulation), elastic rope (bounce frequency √(k/m), energy with
zero damping), the external force on the load (power balance, gust statistics), refusals
and state save/restore with every effect on.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import signal

from cranefmu.runtime.errors import ParameterError
from cranefmu.runtime.load_forces import LoadForce
from cranefmu.runtime.plant import PLANT_PARAMS, CranePlantModel
from cranefmu.runtime.sensors import MEASURED_NAMES

H = 1e-3
TRUE = ("x_load", "y_load", "z_load", "skew_true")
ALL_EFFECTS = {"sensor_delay": 0.005, "angle_sensor_lag": 0.005, "rope_elastic": 1.0,
               "load_force_x": 20.0, "load_force_y": -10.0, "gust_std": 30.0,
               "gust_tau": 0.5, "gust_seed": 3.0}


def inputs(t: float) -> tuple[float, ...]:
    """Time-varying drive forces, hoist command and wind force (all inputs move)."""
    return (1500.0 * math.sin(1.3 * t), 2000.0 * math.sin(0.9 * t) + 30.0,
            2000.0 * math.sin(0.9 * t) - 30.0, 0.2 * math.sin(2.0 * t),
            40.0 * math.cos(1.7 * t), 25.0 * math.sin(2.3 * t))


def run(plant: CranePlantModel, n: int, h: float = H) -> list[dict[str, float]]:
    rows = []
    t = plant.t
    for _ in range(n):
        plant.step(t, h, *inputs(t))
        t += h
        rows.append(plant.outputs())
    return rows


NOISY = {"noise_seed": 5.0, "noise_std_position": 1e-4, "noise_std_angle": 1e-5,
         "noise_std_force": 20.0, "l_rope0": 3.0, "y_trolley0": -1.0, "skew_max": 1.0}


@pytest.mark.parametrize("delay_steps", [1, 10, 37])
def test_sensor_delay_is_exact_in_steps(delay_steps: int) -> None:
    ref = CranePlantModel(**NOISY)
    out0 = ref.outputs()
    a = run(ref, 400)
    plant = CranePlantModel(**NOISY, sensor_delay=delay_steps * H)
    b = run(plant, 400)
    for k in range(400):
        src = a[k - delay_steps] if k >= delay_steps else out0
        for name in (*MEASURED_NAMES, "x_trolley"):
            assert b[k][name] == pytest.approx(src[name], abs=1e-12, rel=0), (k, name)
        for name in TRUE:  # the true load position is never delayed
            assert b[k][name] == a[k][name]
    # The delay matters (the signals move by far more than 1e-12 per step).
    assert abs(b[300]["y_trolley"] - a[300]["y_trolley"]) > 1e-6


def test_sensor_delay_between_samples_interpolates() -> None:
    a = run(CranePlantModel(**NOISY), 200)
    b = run(CranePlantModel(**NOISY, sensor_delay=10.5 * H), 200)
    for k in (50, 120, 199):
        for name in MEASURED_NAMES:
            expect = 0.5 * (a[k - 10][name] + a[k - 11][name])
            assert b[k][name] == pytest.approx(expect, abs=1e-12 * max(1.0, abs(expect)))


@pytest.mark.parametrize("value", [-0.001, 0.6, math.inf])
def test_sensor_delay_out_of_range_refused(value: float) -> None:
    with pytest.raises(ParameterError) as exc:
        CranePlantModel(sensor_delay=value)
    msg = str(exc.value)
    assert "sensor_delay" in msg and "[0, 0.5] s" in msg


def test_angle_sensor_lag_matches_scipy_first_order() -> None:
    T = 0.02
    kw = {"l_rope0": 2.5, "phi_y0": 0.05, "phi_x0": -0.03, "skew_max": 1.0}
    a = run(CranePlantModel(**kw), 1500)
    b = run(CranePlantModel(**kw, angle_sensor_lag=T), 1500)
    t = np.arange(1501) * H
    lag = signal.lti([1.0], [T, 1.0])
    for name in ("phi_x", "phi_y", "omega_x", "omega_y"):
        u = np.array([CranePlantModel(**kw).outputs()[name]] + [r[name] for r in a])
        # lsim interpolates the input linearly between samples (first-order hold), starting
        # from the sensor in equilibrium.
        _, y, _ = signal.lsim(lag, u, t, X0=[u[0] * T], interp=True)
        got = np.array([r[name] for r in b])
        scale = np.ptp(u)
        assert scale > 1e-3
        np.testing.assert_allclose(got, y[1:], atol=1e-9 * scale)
        # A lag, really: behind the true signal.
        assert np.max(np.abs(got - u[1:])) > 0.01 * scale
    # Positions are not lagged.
    assert [r["y_trolley"] for r in b] == [r["y_trolley"] for r in a]


def _bounce(m_after: float, EA: float, l0: float
            ) -> tuple[CranePlantModel, np.ndarray, np.ndarray]:
    plant = CranePlantModel(rope_elastic=1.0, rope_EA=EA, rope_damping_ratio=0.0,
                            friction_scale=0.0, l_rope0=l0, m_load=2100.0,
                            m_load_after=m_after, load_change_time=0.1)
    t, F = [], []
    for k in range(3000):
        plant.step(k * H, H, 0.0, 0.0, 0.0, 0.0)
        t.append((k + 1) * H)
        F.append(plant.outputs()["F_rope"])
    return plant, np.array(t), np.array(F)


@pytest.mark.parametrize(("EA", "l0"), [(4.6e6, 3.5), (2.0e6, 1.5)])
def test_elastic_rope_bounce_frequency(EA: float, l0: float) -> None:
    m = 2600.0
    plant, t, F = _bounce(m, EA, l0)
    g = plant.g
    keep = t > 0.12
    s = F[keep] - m * g  # oscillates about the new static force
    idx = np.nonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))[0]
    tt = t[keep]
    tc = tt[idx] - s[idx] * (tt[idx + 1] - tt[idx]) / (s[idx + 1] - s[idx])
    period = (tc[-1] - tc[0]) / (len(tc) - 1)
    omega = math.sqrt(EA / plant.x[10] / m)  # k = EA / (the hoist's unstretched rope)
    assert len(tc) >= 5
    assert 2.0 * math.pi / period == pytest.approx(omega, rel=0.01)
    # Undamped: the swing of the rope force keeps its amplitude (2 x 500 kg x g).
    assert np.ptp(s[-500:]) == pytest.approx(2 * 500.0 * g, rel=0.02)


def test_elastic_rope_static_stretch_and_damping() -> None:
    plant = CranePlantModel(rope_elastic=1.0, l_rope0=3.0, friction_scale=0.0)
    k = plant.EA / plant.x[10]
    assert plant.x[12] == 3.0  # the load hangs at l_rope0
    assert plant.x[12] - plant.x[10] == pytest.approx(plant.m_l * plant.g / k, rel=1e-12)
    assert plant.outputs()["l_rope"] == plant.x[10] < 3.0 - 0.01
    assert plant.outputs()["F_rope"] == pytest.approx(plant.m_l * plant.g, rel=1e-12)
    # With damping the bounce after a load change dies away.
    plant = CranePlantModel(rope_elastic=1.0, rope_damping_ratio=0.1, friction_scale=0.0,
                            m_load_after=2600.0, load_change_time=0.05)
    F = [o["F_rope"] for o in run_free(plant, 2500)]
    assert np.ptp(F[-200:]) < 0.02 * np.ptp(F[:300])


def run_free(plant: CranePlantModel, n: int) -> list[dict[str, float]]:
    rows = []
    for k in range(n):
        plant.step(k * H, H, 0.0, 0.0, 0.0, 0.0)
        rows.append(plant.outputs())
    return rows


def test_elastic_rope_energy_conserved_without_damping() -> None:
    plant = CranePlantModel(rope_elastic=1.0, rope_damping_ratio=0.0, friction_scale=0.0,
                            phi_x0=0.12, phi_y0=-0.08, l_rope0=3.0, x_bridge0=15.0,
                            skew_max=1.0)
    E0 = plant.energy()
    swing = E0 + plant.m_l * plant.g * 3.0
    E, rho = [], []
    for k in range(15000):
        plant.step(k * H, H, 0.0, 0.0, 0.0, 0.0)
        E.append(plant.energy())
        rho.append(plant.x[12] - plant.x[10])
    drift = np.max(np.abs(np.array(E) - E0))
    assert drift / abs(E0) < 1e-6 and drift / swing < 1e-6
    # The swing's varying tension really stretches the rope (the bounce mode is excited).
    assert np.ptp(rho) > 1e-4


def test_load_force_power_balance() -> None:
    """dE/dt = Σ F_i v_i + F_load · v_load (no friction, hoist at rest)."""
    plant = CranePlantModel(friction_scale=0.0, phi_y0=0.02, l_rope0=3.0, skew_max=1.0,
                            load_force_x=40.0, load_force_y=-30.0, gust_std=50.0,
                            gust_tau=0.3, gust_seed=9.0)

    def load_velocity() -> tuple[float, float]:
        x0 = plant.outputs()
        return x0["x_load"], x0["y_load"]

    E0 = plant.energy()
    work = gross = 0.0
    t = 0.0
    for _ in range(3000):
        Ft, Fr, Fl = 800.0 * math.sin(t), 500.0 * math.cos(0.7 * t), 450.0 * math.cos(0.7 * t)
        wx, wy = 60.0 * math.sin(2.0 * t), 35.0
        gx, gy = plant.load_force.force()
        xr0, xl0, y0 = plant.x[0], plant.x[1], plant.x[2]
        lx0, ly0 = load_velocity()
        plant.step(t, H, Ft, Fr, Fl, 0.0, wx, wy)
        lx1, ly1 = load_velocity()
        # Forces held over the step: work = F · displacement.
        dw = (Fr * (plant.x[0] - xr0) + Fl * (plant.x[1] - xl0) + Ft * (plant.x[2] - y0)
              + (gx + wx) * (lx1 - lx0) + (gy + wy) * (ly1 - ly0))
        work += dw
        gross += abs(dw)
        t += H
    assert gross > 10.0
    assert plant.energy() - E0 == pytest.approx(work, abs=1e-6 * gross)


def test_gust_statistics() -> None:
    std, tau, h, n = 30.0, 0.05, 1e-3, 1_000_000
    p = {"load_force_x": 20.0, "load_force_y": 0.0, "gust_std": std, "gust_tau": tau,
         "gust_seed": 11.0}
    lf = LoadForce(p)
    fx = np.empty(n)
    fy = np.empty(n)
    for k in range(n):
        fx[k], fy[k] = lf.force()
        lf.advance(h)
    for f, mean in ((fx, 20.0), (fy, 0.0)):
        g = f - mean
        assert abs(np.mean(f) - mean) < 0.05 * std
        assert np.std(g) == pytest.approx(std, rel=0.05)
        lag = round(tau / h)
        rho = np.mean(g[:-lag] * g[lag:]) / np.var(g)
        assert -tau / math.log(rho) == pytest.approx(tau, rel=0.05)
    # x and y independent.
    assert abs(np.corrcoef(fx, fy)[0, 1]) < 0.05


def test_gusts_do_not_change_sensor_noise() -> None:
    """The gusts have their own generator: the noise drawn on the measurements (measured
    minus true value) is the same sequence with and without them."""
    def noise(plant: CranePlantModel) -> list[float]:
        out = []
        for k in range(50):
            plant.step(k * H, H, *inputs(k * H))
            out.append(plant.outputs()["y_trolley"] - plant.x[2])
        return out

    a = CranePlantModel(**NOISY)
    b = CranePlantModel(**NOISY, gust_std=50.0, gust_tau=0.1)
    na, nb = noise(a), noise(b)
    assert nb == pytest.approx(na, abs=1e-15)
    assert a.x[2] != b.x[2]  # while the gusts do move the crane


@pytest.mark.parametrize(("kw", "words"), [
    ({"rope_EA": 0.0}, ["rope_EA", "0", "(0, 1e+10] N"]),
    ({"rope_EA": -5.0}, ["rope_EA", "-5"]),
    ({"rope_damping_ratio": -0.1}, ["rope_damping_ratio", "[0, 2]"]),
    ({"angle_sensor_lag": -1.0}, ["angle_sensor_lag", "[0, 1] s"]),
    ({"gust_std": -1.0}, ["gust_std", "[0, 100000] N"]),
    ({"gust_tau": 0.0}, ["gust_tau", "[0.001, 10000] s"]),
])
def test_bad_effect_parameters_refused(kw: dict, words: list[str]) -> None:
    with pytest.raises(ParameterError) as exc:
        CranePlantModel(**kw)
    for w in words:
        assert w in str(exc.value)


def test_effects_off_by_default() -> None:
    names = {"sensor_delay", "angle_sensor_lag", "rope_elastic", "load_force_x",
             "load_force_y", "gust_std"}
    assert {p.name: p.default for p in PLANT_PARAMS if p.name in names} == dict.fromkeys(
        names, 0.0)


def test_state_roundtrip_with_every_effect_on() -> None:
    a = CranePlantModel(**NOISY, **ALL_EFFECTS)
    run(a, 50)
    state = json.loads(json.dumps(a.get_state()))
    first = run(a, 60)
    b = CranePlantModel(**NOISY, **ALL_EFFECTS)
    b.set_state(state)
    assert run(b, 60) == first


def test_elastic_rope_equals_rigid_rope_moved_by_its_own_stretch() -> None:
    """The elastic plant's accelerations equal the rigid plant's when the rigid rope's
    length is driven along the load distance ρ with l̈ = ρ̈, and its constraint force equals
    the spring force k (ρ − l)."""
    rng = np.random.default_rng(4)
    el = CranePlantModel(rope_elastic=1.0, rope_damping_ratio=0.0, friction_scale=0.0)
    rigid = CranePlantModel(friction_scale=0.0)
    for _ in range(5):
        q = [4.0 + rng.uniform(-0.02, 0.02), 4.0 + rng.uniform(-0.02, 0.02),
             rng.uniform(-3, 3), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)]
        qd = list(rng.uniform(-0.5, 0.5, 5))
        lh, stretch, rho_d = rng.uniform(1, 4), rng.uniform(1e-3, 6e-3), rng.uniform(-.1, .1)
        fex, fey = rng.uniform(-100, 100, 2)
        de = el._deriv([*q, *qd, lh, 0.0, lh + stretch, rho_d], 0.0, 0.0, 0.0, 0.0, fex, fey,
                       want_tension=True)
        v_cmd = rho_d + rigid.T_h * de[13]  # the rigid hoist's lag then gives l̈ = ρ̈
        dr = rigid._deriv([*q, *qd, lh + stretch, rho_d], 0.0, 0.0, 0.0, v_cmd, fex, fey,
                          want_tension=True)
        np.testing.assert_allclose(de[5:10], dr[5:10], rtol=1e-9, atol=1e-9)
        assert dr[11] == pytest.approx(de[13], rel=1e-9)
        assert de[14] == pytest.approx(el.EA / lh * stretch, rel=1e-12)
        assert dr[12] == pytest.approx(de[14], rel=1e-9)
