"""The plant's sensors: rope-angle sensor lag, noise, quantisation and transport delay.

Every measured output passes, per communication step, through

1. a first-order lag on the rope angles and their rates (``angle_sensor_lag`` = T, s):
   ``T ẏ = u − y``, discretised exactly for an input that is linear in time over the step
   (first-order hold): with ``e = exp(−h/T)`` and ``r = (u₁ − u₀)/h``,
   ``y₁ = u₁ − r T + (y₀ − u₀ + r T) e``; the sensor starts in equilibrium (``y = u``);
2. seeded Gaussian noise and quantisation (see :data:`MEASURED`), drawn once per step;
3. a transport delay (``sensor_delay`` = τ, s): the value delivered at ``t`` is the one
   measured at ``t − τ``, taken from a buffer of the samples of the last τ seconds. When
   ``t − τ`` is a sample instant (τ a multiple of the communication step) the delay is
   exact, bit for bit; between sample instants the two neighbouring samples are
   interpolated linearly. Until τ has passed, the values at the start time are delivered.
   The buffer holds one sample per step, so τ is bounded (:data:`SENSOR_DELAY_MAX`).

The true load position is not a sensor and never passes through here.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from .params import ParamSpec

#: Longest sensor delay the buffer accepts [s].
SENSOR_DELAY_MAX = 0.5
#: Two times closer than this are the same sample instant [s].
_T_EPS = 1e-9

#: Measured outputs in plant output order: (name, noise std parameter, quantisation parameter).
MEASURED: tuple[tuple[str, str, str | None], ...] = (
    ("y_trolley", "noise_std_position", "quantisation_position"),
    ("v_trolley", "noise_std_velocity", None),
    ("x_bridge_right", "noise_std_position", "quantisation_position"),
    ("x_bridge_left", "noise_std_position", "quantisation_position"),
    ("v_bridge_right", "noise_std_velocity", None),
    ("v_bridge_left", "noise_std_velocity", None),
    ("l_rope", "noise_std_position", "quantisation_position"),
    ("v_rope", "noise_std_velocity", None),
    ("phi_x", "noise_std_angle", "quantisation_angle"),
    ("phi_y", "noise_std_angle", "quantisation_angle"),
    ("omega_x", "noise_std_rate", None),
    ("omega_y", "noise_std_rate", None),
    ("F_rope", "noise_std_force", None),
)
MEASURED_NAMES = tuple(name for name, _, _ in MEASURED)
#: Positions in :data:`MEASURED` of phi_x, phi_y, omega_x, omega_y (the lagged signals).
_ANGLE_SLICE = slice(8, 12)

SENSOR_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("sensor_delay", 0.0, "s",
              "transport delay of every measured output (fieldbus, sensor electronics); the "
              "true load position is not delayed. Exact when a multiple of the communication "
              "step, linearly interpolated otherwise; 0 = none", 0.0, SENSOR_DELAY_MAX),
    ParamSpec("angle_sensor_lag", 0.0, "s",
              "time constant of a first-order lag on the measured rope angles and their "
              "rates (angle sensor filter); 0 = none", 0.0, 1.0),
)


def first_order_lag(y0: Sequence[float], u0: Sequence[float], u1: Sequence[float], h: float,
                    T: float) -> list[float]:
    """One step of ``h`` s (> 0) of the lag ``T ẏ = u − y`` (T in s, > 0), exact for an input
    linear in time from ``u0`` to ``u1`` (first-order hold, module docstring); ``y0`` the
    outputs at the start. Element-wise over the sequences; returns the outputs at the end."""
    e = math.exp(-h / T)
    out = []
    for y, a, u in zip(y0, u0, u1, strict=True):
        rT = (u - a) / h * T
        out.append(u - rT + (y - a + rT) * e)
    return out


class Sensors:
    """Lag, noise, quantisation and delay of the measured outputs (module docstring).

    Args:
        p: Checked plant parameters (the noise, quantisation and :data:`SENSOR_PARAMS`
            entries are used).
        t0: Start time [s].
        true0: True values of the measured outputs at ``t0``, in :data:`MEASURED` order.
    """

    def __init__(self, p: dict[str, float], t0: float, true0: Sequence[float]) -> None:
        self._noise_std = [p[std] for _, std, _ in MEASURED]
        self._quant = [p[q] if q else 0.0 for _, _, q in MEASURED]
        self._noisy = any(v > 0.0 for v in self._noise_std)
        self._quantised = any(v > 0.0 for v in self._quant)
        self.rng = np.random.default_rng(int(p["noise_seed"]))
        self.T_lag = p["angle_sensor_lag"]
        self.tau = p["sensor_delay"]
        #: Lag state and the lag's input at the last sample (phi_x, phi_y, omega_x, omega_y).
        self._lag_y = list(true0[_ANGLE_SLICE])
        self._lag_u = list(true0[_ANGLE_SLICE])
        #: (time, measured values) of the last τ seconds, oldest first.
        self._buf: deque[tuple[float, list[float]]] = deque()
        self._t0 = t0

    def measure(self, t: float, h: float, true: Sequence[float]) -> list[float]:
        """Measured values delivered at ``t`` [s] after a step of ``h`` s (0 at the start)
        from the true values ``true`` (SI units, :data:`MEASURED` order)."""
        meas = true
        if self.T_lag > 0.0:
            meas = list(true)
            meas[_ANGLE_SLICE] = self._lag(h, true[_ANGLE_SLICE])
        if self._noisy:
            # tolist(): the same doubles as Python floats (numpy scalar arithmetic on 13
            # values cost more than the rest of the outputs; profiled).
            e = self.rng.standard_normal(len(meas)).tolist()
            meas = [m + s * ei for m, s, ei in zip(meas, self._noise_std, e, strict=True)]
        if self._quantised:
            meas = [round(m / q) * q if q > 0.0 else m
                    for m, q in zip(meas, self._quant, strict=True)]
        if self.tau > 0.0:
            meas = self._delay(t, meas)
        return meas

    def _lag(self, h: float, u1: list[float]) -> list[float]:
        if h > 0.0:
            self._lag_y = first_order_lag(self._lag_y, self._lag_u, u1, h, self.T_lag)
        self._lag_u = list(u1)
        return list(self._lag_y)

    def _delay(self, t: float, meas: list[float]) -> list[float]:
        buf = self._buf
        buf.append((t, meas))
        target = t - self.tau
        while len(buf) > 1 and buf[1][0] <= target + _T_EPS:
            buf.popleft()
        t0, v0 = buf[0]
        if target <= t0 + _T_EPS or len(buf) == 1:
            return list(v0)
        t1, v1 = buf[1]
        w = (target - t0) / (t1 - t0)
        return [a + w * (b - a) for a, b in zip(v0, v1, strict=True)]

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state (noise RNG, lag, delay buffer)."""
        return {"rng": self.rng.bit_generator.state, "lag_y": list(self._lag_y),
                "lag_u": list(self._lag_u), "buf": [[t, list(v)] for t, v in self._buf]}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (bit-exact)."""
        self.rng.bit_generator.state = state["rng"]
        self._lag_y = [float(v) for v in state["lag_y"]]
        self._lag_u = [float(v) for v in state["lag_u"]]
        self._buf = deque((float(t), [float(x) for x in v]) for t, v in state["buf"])
