"""Tracking metrics of a crane co-simulation (what ``metrics.json`` holds).

Variables are found by name in any instance (the FMU interface contract's names,
docs/interface.md); a metric whose variables were not recorded is left out. With
``e(t) = p_load(t) − p_ref(t)`` (``p_load = (x_load, y_load, z_load)`` true load position of
the plant, ``p_ref = (x_ref, y_ref, z_ref)`` of the trajectory, m):

* ``max_error_3d = max_t |e|``, ``rms_error_3d = sqrt(mean_t |e|²)``, ``max_error_a =
  max_t |e_a|`` for a = x, y, z (m).
* End of the reference motion ``t_motion_end``: the last recorded time at which any
  reference derivative ``*_ref_d1 … *_ref_d4`` is non-zero (without derivatives: the last
  change of ``p_ref``). Steady window: ``t >= t_motion_end + settle_time``.
* ``steady_state_error = max |e|`` over the steady window (m).
* ``residual_sway_deg``: largest angle of the rope from the vertical over the steady
  window, ``acos(cos phi_x cos phi_y)`` (evaluated with atan2), in degrees (from the
  plant's measured angles).
* ``max_skew = max_t |x_bridge_left − x_bridge_right|`` (m), from a true-skew output
  ``skew_true`` when an FMU provides one, else from the plant's measured drive positions
  (which carry the sensor noise: with 0.1 mm position noise that alone reaches ~0.6 mm),
  else the controller's ``skew``; ``max_skew_source`` names the source.
* ``peak_force.<inst>.<var>``: ``max_t |F|`` of every force output recorded (controller
  commands ``F_trolley``, ``F_bridge_right``, ``F_bridge_left`` and drive outputs ``F``), N.
* ``wall_time_s`` (s) and ``real_time_factor`` = simulated time / wall time, plus the
  master settings (``algorithm``, ``step``, ``order``, ``decimation``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..cosim.results import Results
from ..cosim.scenario import (
    DEFAULT_SETTLE_TIME,
    LOWER_BOUNDS,
    MetricSettings,
    Scenario,
)

FORCE_OUTPUTS: tuple[str, ...] = ("F_trolley", "F_bridge_right", "F_bridge_left")


#: What :func:`compute_metrics` takes as its settings.
Settings = Scenario | MetricSettings | Mapping[str, Any] | None


def _settle_time(settings: Settings) -> float:
    if settings is None:
        return DEFAULT_SETTLE_TIME
    if isinstance(settings, Scenario):
        settings = settings.metrics
    if isinstance(settings, MetricSettings):
        return float(settings.settle_time)
    return float(settings.get("settle_time", DEFAULT_SETTLE_TIME))


def _col(results: Results, var: str) -> np.ndarray | None:
    name = results.column_of(var)
    return None if name is None else results[name]


def bridge_skew(results: Results) -> tuple[np.ndarray | None, str]:
    """Bridge skew (m) and where it came from: a true-skew output when the plant has one,
    else the measured drive positions (these include the sensor noise)."""
    true = _col(results, "skew_true")
    if true is not None:
        return true, "skew_true"
    xr, xl = _col(results, "x_bridge_right"), _col(results, "x_bridge_left")
    if xr is not None and xl is not None:
        return xl - xr, "x_bridge_left - x_bridge_right (measured)"
    return _col(results, "skew"), "skew"


def motion_end_time(results: Results) -> float | None:
    """Last recorded time (s) at which the reference still moves (module docstring)."""
    t = results.time
    moving = np.zeros(len(t), dtype=bool)
    found = False
    for a in "xyz":
        for k in range(1, 5):
            c = _col(results, f"{a}_ref_d{k}")
            if c is not None:
                moving |= c != 0.0
                found = True
    if not found:
        for a in "xyz":
            c = _col(results, f"{a}_ref")
            if c is not None and len(c) > 1:
                moving[1:] |= np.diff(c) != 0.0
                found = True
    if not found:
        return None
    idx = np.flatnonzero(moving)
    return float(t[idx[-1]]) if len(idx) else float(t[0])


def compute_metrics(results: Results, settings: Settings = None) -> dict[str, Any]:
    """Metrics of ``results`` (module docstring).

    Args:
        results: Recorded results of a run.
        settings: A :class:`cranefmu.cosim.scenario.Scenario`, its ``MetricSettings``, a mapping
            with ``settle_time`` (s), or None (``settle_time`` = 3 s).

    Returns:
        Metric name -> value (floats in SI units unless the name says otherwise), plus the
        master settings; metrics whose variables are absent are left out.
    """
    out: dict[str, Any] = {}
    t = results.time
    settle = _settle_time(settings)
    load = [_col(results, f"{a}_load") for a in "xyz"]
    ref = [_col(results, f"{a}_ref") for a in "xyz"]
    t_end = motion_end_time(results)
    steady = None
    if t_end is not None and len(t):
        out["t_motion_end"] = t_end
        steady = t >= t_end + settle - 1e-9
        if not steady.any():
            steady = None
    if all(c is not None for c in load + ref) and len(t):
        e = np.column_stack([lc - rc for lc, rc in zip(load, ref, strict=True)])
        norm = np.sqrt(np.sum(e * e, axis=1))
        out["max_error_3d"] = float(norm.max())
        out["rms_error_3d"] = float(np.sqrt(np.mean(norm * norm)))
        for i, a in enumerate("xyz"):
            out[f"max_error_{a}"] = float(np.abs(e[:, i]).max())
        if steady is not None:
            out["steady_state_error"] = float(norm[steady].max())
    phi_x, phi_y = _col(results, "phi_x"), _col(results, "phi_y")
    if steady is not None and phi_x is not None and phi_y is not None:
        px, py = phi_x[steady], phi_y[steady]
        # atan2 of the rope's horizontal and vertical parts: acos loses digits near 0.
        horiz = np.hypot(np.sin(px) * np.cos(py), np.sin(py))
        ang = np.arctan2(horiz, np.cos(px) * np.cos(py))
        out["residual_sway_deg"] = float(np.degrees(ang.max()))
    skew, source = bridge_skew(results)
    if skew is not None and len(skew):
        out["max_skew"] = float(np.abs(skew).max())
        out["max_skew_source"] = source
    for col in results.columns:
        inst, _, var = col.partition(".")
        if var in FORCE_OUTPUTS or var == "F":
            out[f"peak_force.{col}"] = float(np.abs(results[col]).max()) if len(t) else 0.0
    meta = results.meta
    wall = meta.get("wall_time_s")
    if wall is not None:
        out["wall_time_s"] = float(wall)
        sim = float(t[-1] - t[0]) if len(t) else 0.0
        out["real_time_factor"] = sim / wall if wall > 0 else math.inf
    for k in ("algorithm", "step", "order", "decimation", "status"):
        if k in meta:
            out[k] = meta[k]
    out["settle_time"] = settle
    return out


def check_limits(metrics: Mapping[str, Any], limits: Mapping[str, float]
                 ) -> list[tuple[str, float | None, float, bool]]:
    """Compare metrics with limits: ``(name, value or None if absent, limit, ok)`` each.

    ``real_time_factor`` is a lower bound, every other limit an upper bound.
    """
    rows = []
    for name, lim in limits.items():
        v = metrics.get(name)
        if v is None:
            rows.append((name, None, float(lim), False))
            continue
        ok = v >= lim if name in LOWER_BOUNDS else v <= lim
        rows.append((name, float(v), float(lim), bool(ok)))
    return rows
