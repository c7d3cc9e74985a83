"""Disturbance observer and load-mass estimate."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cranefmu.runtime.control.observer import DisturbanceObserver, LoadMassEstimator


def _simulate(obs: DisturbanceObserver, m: float, d_of_t, u_of_t, h: float, T: float,
              substeps: int = 50) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass m (kg) under a known force u (held per sample) and a disturbance d(t); the mass
    is integrated finely (independent of the observer), the observer samples p = m v."""
    v = 0.3
    obs.reset(m * v)
    ts, d_true, d_hat = [0.0], [d_of_t(0.0)], [obs.d_hat]
    t = 0.0
    for _ in range(int(round(T / h))):
        u = u_of_t(t)
        hs = h / substeps
        for j in range(substeps):  # midpoint rule, exact for the linear force below
            v += hs * (u - d_of_t(t + (j + 0.5) * hs)) / m
        d_avg = sum(d_of_t(t + (j + 0.5) * hs) for j in range(substeps)) / substeps
        t += h
        obs.update(h, m * v, u)
        ts.append(t)
        d_true.append(d_avg)
        d_hat.append(obs.d_hat)
    return np.array(ts), np.array(d_true), np.array(d_hat)


@pytest.mark.parametrize("pole", [5.0, 25.0, 80.0])
def test_converges_to_constant_disturbance_at_the_designed_rate(pole: float) -> None:
    obs = DisturbanceObserver(pole, d_max=1e5)
    d0 = 640.0
    ts, d, dh = _simulate(obs, 1200.0, lambda t: d0, lambda t: 1500.0 * math.sin(3 * t),
                          1e-3, 5.0 / pole)
    err = d - dh
    for frac in (0.2, 0.5, 1.0):
        i = int(round(frac * (len(ts) - 1)))
        # e(t) = e(0) exp(-L t): first-order error dynamics with the designed pole.
        assert err[i] == pytest.approx(d0 * math.exp(-pole * ts[i]), rel=1e-6, abs=1e-6)
    assert abs(err[-1]) < 0.01 * d0


def test_ramp_disturbance_has_the_first_order_lag() -> None:
    """For d = r t the steady lag of a first-order estimator is r / L."""
    pole, r = 20.0, 300.0
    obs = DisturbanceObserver(pole, d_max=1e6)
    ts, d, dh = _simulate(obs, 6200.0, lambda t: r * t, lambda t: 0.0, 1e-3, 1.0)
    assert (d - dh)[-1] == pytest.approx(r / pole, rel=2e-2)


def test_estimate_is_clamped() -> None:
    obs = DisturbanceObserver(50.0, d_max=200.0)
    _, _, dh = _simulate(obs, 1200.0, lambda t: 1000.0, lambda t: 0.0, 1e-3, 0.5)
    assert dh.max() == pytest.approx(200.0)
    assert np.all(np.abs(dh) <= 200.0)


def test_observer_state_round_trips_through_json() -> None:
    a = DisturbanceObserver(20.0, 1e4)
    a.reset(10.0)
    a.update(1e-3, 10.2, 300.0)
    b = DisturbanceObserver(20.0, 1e4)
    b.set_state(json.loads(json.dumps(a.get_state())))
    assert a.update(1e-3, 10.5, 250.0) == b.update(1e-3, 10.5, 250.0)


def test_bad_pole_refused() -> None:
    with pytest.raises(ValueError, match="pole"):
        DisturbanceObserver(0.0, 1.0)


def test_load_mass_estimate_corrects_for_acceleration_and_clamps() -> None:
    g = 9.81
    est = LoadMassEstimator(tau=0.2, m_min=100.0, m_max=5100.0, g=g)
    acc = (0.4, -0.3, 0.25)
    F = 2100.0 * math.sqrt(0.4**2 + 0.3**2 + (0.25 + g) ** 2)  # rope force while accelerating
    est.reset(1000.0 * g, (0.0, 0.0, 0.0))
    assert est.m_hat == pytest.approx(1000.0)
    for _ in range(int(0.2 / 1e-3)):  # one time constant
        est.update(1e-3, F, acc)
    assert est.m_hat == pytest.approx(2100.0 - 1100.0 * math.exp(-1.0), rel=1e-9)
    for _ in range(3000):
        est.update(1e-3, F, acc)
    assert est.m_hat == pytest.approx(2100.0, rel=1e-6)
    est.reset(9000.0 * g, (0.0, 0.0, 0.0))
    assert est.m_hat == 5100.0
    est.reset(1.0, (0.0, 0.0, 0.0))
    assert est.m_hat == 100.0


def test_an_estimated_mass_is_held_over_the_step() -> None:
    # A load at constant speed with no force on it, its mass estimated with a ripple at a
    # 4 Hz rope bounce (±5 kg on 2.1 t, as the rope force gives it): m v̇ = 0, so the
    # estimate must stay at 0. Differencing the momentum m̂ v instead reads ṁ̂ v as a force,
    # 5 kg · 25 rad/s · 0.5 m/s ≈ 63 N in amplitude.
    h, v, w = 0.004, 0.5, 2.0 * math.pi * 4.0
    held, momentum = DisturbanceObserver(40.0, 1e4), DisturbanceObserver(40.0, 1e4)
    worst_held = worst_momentum = 0.0
    for k in range(1000):
        m = 2100.0 + 5.0 * math.sin(w * k * h)
        held.update(h, v, 0.0, m)
        momentum.update(h, m * v, 0.0)
        if k > 250:
            worst_held = max(worst_held, abs(held.d_hat))
            worst_momentum = max(worst_momentum, abs(momentum.d_hat))
    assert worst_held < 1e-9
    # The observer (40 1/s) passes |40/(40 + j 25)| = 0.85 of the 63 N ripple.
    assert 40.0 < worst_momentum < 70.0
