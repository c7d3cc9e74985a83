"""Observer of the horizontal force on the load (wind, a worker guiding it).

The load's horizontal momentum balance, per axis (x, y), with the rope direction ``e`` of
the interface contract and the measured rope force ``T``:

    m̂_l v̇_l = −T e_h + F_e,

``v_l`` from the measured trolley velocity, rope length and rate, rope angles and their
rates (rigid-pendulum kinematics). Two reduced-order observers
(:class:`.observer.DisturbanceObserver`, ``d = −F_e``) estimate ``F_e``. The mass
estimate is held over each step (``DisturbanceObserver.update(..., m)``): it comes from
the rope force, so the rope's bounce ripples it, and differencing ``m̂_l v_l`` would read
that ripple times the load's speed as a force (fed back, a loop at the bounce).

A rope-angle sensor with the lag ``T_a ẏ = u − y`` delivers lagged angles and rates; the
trolley velocities and the rope force, which do not lag, are passed through the same lag,
so that every term of the balance is seen through one filter and the observer estimates
the lagged force instead of reading the sensor's phase as a force.

The estimate then passes a critically damped second-order filter (double pole ``w``),
which gives it a rate for the state transformation:
``f̈ = w² (F̂ − f) − 2 w ḟ``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..sensors import first_order_lag
from . import bridge
from .observer import DisturbanceObserver


class LoadForceObserver:
    """Estimate of the horizontal force on the load and its filtered value and rate.

    Args:
        pole: observer pole, 1/s (> 0).
        limit: clamp of the estimate, N.
        filter_pole: double pole ``w`` of the rate filter, 1/s.
        angle_lag: the angle sensor's lag ``T_a`` as modelled, s (0 = none).
        l_bridge: bridge span, m (the trolley's x velocity from the two drives').
    """

    def __init__(self, pole: float, limit: float, filter_pole: float, angle_lag: float,
                 l_bridge: float) -> None:
        self.obs_x = DisturbanceObserver(pole, limit)
        self.obs_y = DisturbanceObserver(pole, limit)
        self.filter_pole = float(filter_pole)
        self.angle_lag = float(angle_lag)
        self.l_b = float(l_bridge)
        #: Horizontal rope force on the load at the last sample, −T e_x and −T e_y [N].
        self._rope_load = (0.0, 0.0)
        #: Filtered load force (x, y), each [F, dF/dt, d²F/dt²] (N, N/s, N/s²).
        self.filtered = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        #: Lag of the unlagged signals (v_xk, v_y, F_rope): outputs and the inputs at the
        #: last sample (m/s, m/s, N); empty until the first sample.
        self._lag: list[list[float]] = []

    def force(self) -> tuple[float, float]:
        """Estimated horizontal force on the load (x, y) in N."""
        return -self.obs_x.d_hat, -self.obs_y.d_hat

    def reset(self, m: Mapping[str, float]) -> None:
        """Start from the measurement ``m`` (controller inputs) with a zero estimate."""
        self._lag = []
        (vlx, vly), self._rope_load = self._terms(m)
        self.obs_x.reset(vlx)
        self.obs_y.reset(vly)
        self.filtered = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]

    def update(self, dt: float, m: Mapping[str, float], m_load: float) -> None:
        """One sample: the measurement ``m`` taken ``dt`` s after the last one, with the
        load mass estimate ``m_load`` (kg)."""
        (vlx, vly), rope_load = self._terms(m, dt)
        rx0, ry0 = self._rope_load
        self.obs_x.update(dt, vlx, 0.5 * (rx0 + rope_load[0]), m_load)
        self.obs_y.update(dt, vly, 0.5 * (ry0 + rope_load[1]), m_load)
        self._rope_load = rope_load
        w = self.filter_pole
        for f, F_hat in zip(self.filtered, self.force(), strict=True):
            # Symplectic Euler (w dt << 1).
            f[2] = w * w * (F_hat - f[0]) - 2.0 * w * f[1]
            f[1] += dt * f[2]
            f[0] += dt * f[1]

    def _terms(self, m: Mapping[str, float], dt: float = 0.0
               ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Horizontal load velocity ``v_l`` (x, y) in m/s and the rope force on the load
        ``−T e`` (x, y) in N from the measurements; the unlagged signals advanced through
        the modelled angle lag by ``dt`` s (0 = reset)."""
        F, px, py = m["F_rope"], m["phi_x"], m["phi_y"]
        ln, lnd, wx, wy = m["l_rope"], m["v_rope"], m["omega_x"], m["omega_y"]
        sx, cx, sy, cy = math.sin(px), math.cos(px), math.sin(py), math.cos(py)
        y, v_y = m["y_trolley"], m["v_trolley"]
        v_xk = bridge.trolley_x_rate(m["x_bridge_right"], m["x_bridge_left"],
                                     m["v_bridge_right"], m["v_bridge_left"], y, v_y, self.l_b)
        if self.angle_lag > 0.0:
            u = [v_xk, v_y, F]
            if not self._lag or dt <= 0.0:
                self._lag = [list(u), list(u)]
            else:
                self._lag = [first_order_lag(self._lag[0], self._lag[1], u, dt,
                                             self.angle_lag), u]
            v_xk, v_y, F = self._lag[0]
        v_lx = v_xk + lnd * sx * cy + ln * (cx * cy * wx - sx * sy * wy)
        v_ly = v_y + lnd * sy + ln * cy * wy
        return (v_lx, v_ly), (-F * sx * cy, -F * sy)

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state (the keys the controller's state has always used)."""
        return {"obs_lx": self.obs_x.get_state(), "obs_ly": self.obs_y.get_state(),
                "rope_load": list(self._rope_load),
                "load_filter": [list(f) for f in self.filtered],
                "lag_obs": [list(v) for v in self._lag]}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`get_state` (extra keys are ignored)."""
        self.obs_x.set_state(state["obs_lx"])
        self.obs_y.set_state(state["obs_ly"])
        rx, ry = state["rope_load"]
        self._rope_load = (float(rx), float(ry))
        self.filtered = [[float(v) for v in f] for f in state["load_filter"]]
        self._lag = [[float(x) for x in v] for v in state["lag_obs"]]
