"""External horizontal force on the load: a mean force plus seeded gusts.

Air through an open hall door or a worker guiding the load push on it with

    F_a(t) = F̄_a + g_a(t),   a = x, y,

where each gust ``g_a`` is an independent Ornstein-Uhlenbeck process (first-order
filtered white noise) with rms ``σ`` and correlation time ``τ``: autocorrelation
``E[g(t) g(t+Δ)] = σ² exp(−|Δ|/τ)``. It is sampled exactly at the communication steps,

    g_k+1 = e g_k + σ √(1 − e²) w_k,   e = exp(−h/τ),   w_k ~ N(0, 1),

and starts from its stationary distribution (``g_0 ~ N(0, σ²)``), so the statistics hold
from the first step on. The force is held over each step. Its own seeded generator
(``gust_seed``) keeps the sensor noise sequence unchanged when gusts are switched on.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .params import ParamSpec

LOAD_FORCE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("load_force_x", 0.0, "N",
              "mean external force on the load along x (wind, a worker guiding the load)",
              -1e5, 1e5),
    ParamSpec("load_force_y", 0.0, "N", "mean external force on the load along y", -1e5, 1e5),
    ParamSpec("gust_std", 0.0, "N",
              "rms of the gusts on the load, each of x and y (first-order filtered noise; "
              "0 = none)", 0.0, 1e5),
    ParamSpec("gust_tau", 2.0, "s", "correlation time of the gusts (autocorrelation "
              "exp(-|dt|/gust_tau))", 1e-3, 1e4),
    ParamSpec("gust_seed", 0.0, "1", "seed of the gust generator (integer)", 0.0, 4294967295.0),
)


class LoadForce:
    """Mean force plus Ornstein-Uhlenbeck gusts (module docstring).

    Args:
        p: Checked plant parameters (the :data:`LOAD_FORCE_PARAMS` entries are used).
    """

    def __init__(self, p: dict[str, float]) -> None:
        self.mean = (p["load_force_x"], p["load_force_y"])
        self.std = p["gust_std"]
        self.tau = p["gust_tau"]
        self.rng = np.random.default_rng(int(p["gust_seed"]))
        self.gust = (self.rng.standard_normal(2) * self.std).tolist() if self.std > 0 else [
            0.0, 0.0]
        #: Whether any force is generated at all (the plant skips everything otherwise).
        self.active = self.std > 0.0 or self.mean != (0.0, 0.0)

    def force(self) -> tuple[float, float]:
        """Generated force on the load over the current step, (x, y) in N."""
        return self.mean[0] + self.gust[0], self.mean[1] + self.gust[1]

    def advance(self, h: float) -> None:
        """Move the gusts on by one step of ``h`` s."""
        if self.std > 0.0:
            e = math.exp(-h / self.tau)
            s = self.std * math.sqrt(1.0 - e * e)
            w = self.rng.standard_normal(2).tolist()
            self.gust = [e * self.gust[0] + s * w[0], e * self.gust[1] + s * w[1]]

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state."""
        return {"gust": list(self.gust), "rng": self.rng.bit_generator.state}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (bit-exact)."""
        self.gust = [float(v) for v in state["gust"]]
        self.rng.bit_generator.state = state["rng"]
