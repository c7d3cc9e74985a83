"""The controller design of ``sim_configs/realistic_xyz.toml`` against independent
expectations: the building blocks (the angle-sensor lag seen by the load-force observer,
the friction observers' Coulomb form), the linear delay
margin of the bridge's skew loop, and (slow) the scenario in closed loop through the FMUs.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cranefmu.analysis.metrics import compute_metrics
from cranefmu.cosim.config import load_config, read_toml
from cranefmu.cosim.master import simulate_system
from cranefmu.runtime.control.observer import CoulombForm, DisturbanceObserver
from cranefmu.runtime.sensors import first_order_lag

REPO = Path(__file__).resolve().parents[1]
REALISTIC = REPO / "sim_configs" / "realistic_xyz.toml"


def test_first_order_lag_is_exact_for_a_linear_input() -> None:
    # Exact discretisation: one step of h equals 1000 steps of h/1000 along the same ramp.
    T, h, u0, u1, y0 = 0.005, 0.004, 2.0, 3.0, 1.0
    one = first_order_lag([y0], [u0], [u1], h, T)[0]
    y, n = [y0], 1000
    for k in range(n):
        a, b = u0 + (u1 - u0) * k / n, u0 + (u1 - u0) * (k + 1) / n
        y = first_order_lag(y, [a], [b], h / n, T)
    assert one == pytest.approx(y[0], rel=1e-12)
    # and the analytic ramp response of T y' = u − y: y = u − r T + (y0 − u0 + r T) e^(−t/T)
    r = (u1 - u0) / h
    assert one == pytest.approx(u1 - r * T + (y0 - u0 + r * T) * math.exp(-h / T), rel=1e-14)


def test_coulomb_form_flips_with_the_direction_and_holds_at_rest() -> None:
    obs = DisturbanceObserver(100.0, 1e4)
    cf = CoulombForm(1e-3)
    obs.d_hat = 150.0  # what the observer learned while moving forward
    for _ in range(200):
        cf.update(0.004, obs, 0.1)
    assert cf.c == pytest.approx(150.0, rel=1e-6)
    # Reversal: the compensation flips at once, the held estimate would still push +150 N.
    assert cf.value(-0.1) == pytest.approx(-150.0, rel=1e-6)
    # At rest the estimate does not tell the coefficient: it is kept.
    obs.d_hat = -20.0
    cf.update(0.004, obs, 1e-5)
    assert cf.c == pytest.approx(150.0, rel=1e-6)
    assert abs(cf.value(0.0)) == 0.0


def skew_phase_margin(K_p: float, K_d: float, delay: float, lag: float) -> float:
    """Phase margin (deg) of the skew loop, linear: the bridge's yaw ``m_b l²/12 φ̈ = m_φ``
    (m_b 5000 kg, l 8.7 m, as the controller's defaults) under the sync PD
    ``m_φ = −(K_p φ + K_d φ̇)`` behind a dead time ``delay`` and a first-order ``lag`` (s):
    ``L(jω) = (K_p + j ω K_d) e^(−jωτ) / (J (jω)² (1 + jωT))``, PM = atan(ω K_d/K_p) − ωτ −
    atan(ωT) at the crossover |L| = 1 (found by bisection: |L| falls with ω)."""
    J = 5000.0 * 8.7 ** 2 / 12.0

    def mag(w: float) -> float:
        return math.hypot(K_p, w * K_d) / (J * w * w * math.hypot(1.0, w * lag))

    lo, hi = 1e-2, 1e3
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if mag(mid) > 1.0 else (lo, mid)
    w = lo
    return math.degrees(math.atan2(w * K_d, K_p) - w * delay - math.atan(w * lag))


def test_skew_loop_delay_margin_of_the_config_gains() -> None:
    c = read_toml(REALISTIC)["fmus"]["controller"]["parameters"]
    K_p, K_d = c["sync_K_p"], c["sync_K_d"]
    # Loop delay: latency + drive dead time + half a 4 ms sample; the drives' lag.
    nominal = skew_phase_margin(K_p, K_d, 0.010 + 0.005 + 0.002, 0.020)
    corner = skew_phase_margin(K_p, K_d, 0.020 + 0.005 + 0.002, 0.040)
    assert nominal > 40.0 and corner > 25.0  # 47 and 28 deg
    # The former gains 3e6/4.5e5 had half of that margin at the corner, 6e6/3e5 none.
    assert skew_phase_margin(3.0e6, 4.5e5, 0.027, 0.040) < 15.0
    assert skew_phase_margin(6.0e6, 3.0e5, 0.027, 0.040) < 0.0


@pytest.mark.slow
def test_realistic_xyz_through_the_fmus(fmu_dir: Path) -> None:
    sc = load_config(REALISTIC, fmu_dir=fmu_dir)
    m = compute_metrics(simulate_system(sc.system), sc)
    # All four targets of the config (measured 1.02 mm, 0.63 mm, 0.092 deg, 2.5 mm; the
    # former design with a notch and a 10 1/s load-force observer: 1.87 mm, 1.27 mm,
    # 0.125 deg, 2.3 mm); README, "Real-crane effects".
    for name in ("max_error_3d", "steady_state_error", "residual_sway_rel_deg", "max_skew"):
        assert m[name] <= sc.metrics.limits[name], name
