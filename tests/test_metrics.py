"""Metrics on synthetic results whose errors, sway and skew are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cranefmu.analysis.metrics import check_limits, compute_metrics, motion_end_time
from cranefmu.cosim.results import Results
from cranefmu.cosim.scenario import METRIC_NAMES

T = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 10)


def _ramp(t: np.ndarray, t0: float, t1: float, a: float, b: float) -> np.ndarray:
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return a + (b - a) * s


def synthetic(meta: dict | None = None) -> Results:
    """Reference moves x 0 -> 2 m over [1, 5] s; the load lags with known errors."""
    cols: dict[str, np.ndarray] = {}
    x_ref = _ramp(T, 1.0, 5.0, 0.0, 2.0)
    cols["traj.x_ref"] = x_ref
    cols["traj.y_ref"] = np.full_like(T, 1.0)
    cols["traj.z_ref"] = np.full_like(T, -2.0)
    v = np.where((T > 1.0) & (T < 5.0), 0.5, 0.0)
    cols["traj.x_ref_d1"] = v
    for a in "yz":
        cols[f"traj.{a}_ref_d1"] = np.zeros_like(T)
    # Errors: 3 mm in x and 4 mm in y while moving (|e| = 5 mm), then 0.6 mm in z only.
    ex = np.where(v != 0, 0.003, 0.0)
    ey = np.where(v != 0, -0.004, 0.0)
    ez = np.where(T >= 5.0, 0.0006, 0.0)
    cols["plant.x_load"] = x_ref + ex
    cols["plant.y_load"] = 1.0 + ey
    cols["plant.z_load"] = -2.0 + ez
    # Sway: phi_x = 0.02 rad while moving, then a decaying oscillation bounded by 1e-3 rad.
    cols["plant.phi_x"] = np.where(T < 5.0, 0.02 * (v != 0),
                                   1e-3 * np.exp(-(T - 5.0)) * np.cos(7 * (T - 5.0)))
    cols["plant.phi_y"] = np.zeros_like(T)
    cols["plant.x_bridge_right"] = x_ref
    cols["plant.x_bridge_left"] = x_ref + 0.002 * np.sin(T)
    cols["controller.F_trolley"] = 100.0 * np.sin(T) - 50.0
    cols["drive.F"] = -300.0 * np.ones_like(T)
    return Results(T, list(cols), np.column_stack(list(cols.values())),
                   meta or {"wall_time_s": 2.5, "algorithm": "gauss-seidel", "step": 0.01,
                            "order": ["traj", "plant", "controller"], "decimation": 1})


def test_tracking_errors() -> None:
    m = compute_metrics(synthetic())
    assert m["max_error_3d"] == pytest.approx(0.005)
    assert m["max_error_x"] == pytest.approx(0.003)
    assert m["max_error_y"] == pytest.approx(0.004)
    assert m["max_error_z"] == pytest.approx(0.0006)
    moving = (T > 1.0) & (T < 5.0)
    e2 = np.where(moving, 0.005**2, 0.0) + np.where(T >= 5.0, 0.0006**2, 0.0)
    assert m["rms_error_3d"] == pytest.approx(math.sqrt(e2.mean()))


def test_steady_window_starts_after_motion_end_plus_settle_time() -> None:
    r = synthetic()
    t_end = motion_end_time(r)
    assert t_end == pytest.approx(4.99)  # last sample with a non-zero x_ref_d1
    m = compute_metrics(r, {"settle_time": 2.0})
    assert m["t_motion_end"] == pytest.approx(4.99)
    assert m["steady_state_error"] == pytest.approx(0.0006)
    window = T >= 4.99 + 2.0 - 1e-9
    expected = np.degrees(np.abs(r["plant.phi_x"][window]).max())
    assert m["residual_sway_deg"] == pytest.approx(expected, rel=1e-9)
    assert m["residual_sway_deg"] < np.degrees(1e-3 * math.exp(-1.99)) + 1e-12


def test_residual_sway_combines_both_angles() -> None:
    r = synthetic()
    r.data[:, r.columns.index("plant.phi_x")] = 0.03
    r.data[:, r.columns.index("plant.phi_y")] = 0.04
    m = compute_metrics(r)
    assert m["residual_sway_deg"] == pytest.approx(
        math.degrees(math.acos(math.cos(0.03) * math.cos(0.04))))


def test_skew_forces_and_run_figures() -> None:
    m = compute_metrics(synthetic())
    assert m["max_skew"] == pytest.approx(0.002 * np.abs(np.sin(T)).max())
    assert m["peak_force.controller.F_trolley"] == pytest.approx(
        np.abs(100.0 * np.sin(T) - 50.0).max())
    assert m["peak_force.drive.F"] == 300.0
    assert m["wall_time_s"] == 2.5
    assert m["real_time_factor"] == pytest.approx(10.0 / 2.5)
    assert m["algorithm"] == "gauss-seidel" and m["order"] == ["traj", "plant", "controller"]


def test_a_true_skew_output_is_preferred_over_measured_positions() -> None:
    r = synthetic()
    assert compute_metrics(r)["max_skew_source"].endswith("(measured)")
    true = 0.001 * np.cos(T)
    r2 = Results(T, [*r.columns, "plant.skew_true"], np.column_stack([r.data, true]), r.meta)
    m = compute_metrics(r2)
    assert m["max_skew"] == pytest.approx(0.001) and m["max_skew_source"] == "skew_true"


def test_metrics_without_their_variables_are_left_out() -> None:
    r = synthetic()
    keep = ["traj.x_ref", "plant.phi_x"]
    idx = [r.columns.index(c) for c in keep]
    m = compute_metrics(Results(r.time, keep, r.data[:, idx], {}))
    for name in ("max_error_3d", "steady_state_error", "residual_sway_deg", "max_skew",
                 "wall_time_s", "real_time_factor"):
        assert name not in m
    # Without derivatives the motion ends at the last change of the reference position.
    assert m["t_motion_end"] == pytest.approx(5.0)


def test_a_run_too_short_for_the_steady_window_has_no_steady_metrics() -> None:
    m = compute_metrics(synthetic(), {"settle_time": 100.0})
    assert "steady_state_error" not in m and "residual_sway_deg" not in m
    assert "max_error_3d" in m


def test_check_limits_upper_and_lower_bounds() -> None:
    m = {"max_error_3d": 0.01, "real_time_factor": 5.0}
    rows = check_limits(m, {"max_error_3d": 0.02, "real_time_factor": 10.0, "max_skew": 1.0})
    assert rows == [("max_error_3d", 0.01, 0.02, True), ("real_time_factor", 5.0, 10.0, False),
                    ("max_skew", None, 1.0, False)]
    assert set(METRIC_NAMES) >= {"max_error_3d", "steady_state_error", "residual_sway_deg",
                                 "max_skew"}
