"""Reduced-order disturbance observer (paper §5, "DO"/"DC") and the load-mass estimate.

Disturbance observer. For each driven coordinate the generalised momentum ``p`` obeys

    ṗ = u − d                                                         (Lagrange, exact)

with ``u`` the known generalised force (drive force actually commanded, minus the
friction feedforward, plus the measured horizontal rope force on the trolley) and ``d``
the lumped unknown disturbance (friction the feedforward model missed, unmodelled
forces), modelled as constant (``ḋ = 0``). The reduced-order observer has a single state,

    ż = L (u − d̂),   d̂ = z − L p   ⇒   d/dt (d − d̂) = −L (d − d̂)   (for constant d),

i.e. first-order error dynamics with the designed pole ``−L``. Sampled with a force held
constant over the step (zero-order hold), the exact discrete form is

    d_meas = u − (p_k+1 − p_k)/h,   d̂_k+1 = d̂_k + (1 − e^(−L h)) (d_meas − d̂_k),

so a constant disturbance is tracked with the error ``e(t) = e(0) e^(−L t)`` at the sample
instants. Anti-windup: ``u`` is built from the force after saturation (what the drive is
asked for), and the estimate is clamped to ``±d_max``, so the estimate cannot run away
while a drive saturates.

Using the momentum and the measured rope force makes the observer independent of the
load mass and rope length (they enter only through the measured rope force); the
scheduling of its pole with the operating point is therefore not needed for its error
dynamics, and it is kept constant (a design parameter).

Load mass. The rope force of the load obeys ``T = m_l |a_l − g_vec|``; with the reference
load acceleration in place of the measured one (dynamic correction),
``m_raw = F_rope / |(ẍ_l,d, ÿ_l,d, z̈_l,d + g)|``, low-pass filtered (time constant
``tau``) and clamped to the scheduling range.
"""

from __future__ import annotations

import math
from typing import Any


class DisturbanceObserver:
    """Reduced-order disturbance observer of one generalised coordinate (see module doc).

    Args:
        pole: observer pole L, 1/s (> 0): the estimation error decays as e^(−L t).
        d_max: clamp of the estimate, in the unit of the generalised force (N or N·m).
    """

    def __init__(self, pole: float, d_max: float) -> None:
        if not pole > 0.0:
            raise ValueError(f"observer pole {pole!r} 1/s must be > 0")
        self.pole = float(pole)
        self.d_max = float(d_max)
        self.d_hat = 0.0
        self.p_prev: float | None = None

    def reset(self, p: float, d_hat: float = 0.0) -> None:
        """Start from momentum ``p`` (kg·m/s or kg·m²/s) and estimate ``d_hat``."""
        self.p_prev = float(p)
        self.d_hat = max(-self.d_max, min(self.d_max, float(d_hat)))

    def update(self, h: float, p: float, u: float, m: float = 1.0) -> float:
        """One sample: momentum ``p`` measured at the end of a step of ``h`` s over which the
        known generalised force ``u`` (N or N·m, mean over the step) acted; return d̂.

        With ``m`` ≠ 1, ``p`` is the velocity (m/s) of a body whose mass ``m`` (kg) is an
        estimate: ``d_meas = u − m (v_k+1 − v_k)/h`` uses this sample's ``m`` at both ends
        of the step, because the mass is a parameter of ``m v̇ = u − d``, not a state.
        Differencing ``m_k+1 v_k+1 − m_k v_k`` would read the estimate's own change,
        ``ṁ v``, as a force (the rope's bounce ripples a mass estimated from the rope
        force, and at the load's speed that ripple is a force of tens of N)."""
        if self.p_prev is None:
            self.p_prev = float(p)
            return self.d_hat
        d_meas = u - m * (p - self.p_prev) / h
        alpha = 1.0 - math.exp(-self.pole * h)
        d = self.d_hat + alpha * (d_meas - self.d_hat)
        self.d_hat = max(-self.d_max, min(self.d_max, d))
        self.p_prev = float(p)
        return self.d_hat

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state."""
        return {"d_hat": self.d_hat, "p_prev": self.p_prev}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`."""
        self.d_hat = float(state["d_hat"])
        p = state["p_prev"]
        self.p_prev = None if p is None else float(p)


class LoadMassEstimator:
    """Load mass from the rope force, dynamically corrected and filtered (see module doc).

    Args:
        tau: filter time constant, s (> 0).
        m_min: lower clamp (scheduling range), kg.
        m_max: upper clamp (scheduling range), kg.
        g: gravitational acceleration, m/s².
    """

    def __init__(self, tau: float, m_min: float, m_max: float, g: float = 9.81) -> None:
        self.tau = float(tau)
        self.m_min = float(m_min)
        self.m_max = float(m_max)
        self.g = float(g)
        self.m_hat = 0.5 * (self.m_min + self.m_max)

    def raw(self, F_rope: float, a_load: tuple[float, float, float]) -> float:
        """Unfiltered estimate ``F_rope / |a_l − g_vec|`` in kg (F_rope in N, a_load in m/s²)."""
        ax, ay, az = a_load
        return F_rope / math.sqrt(ax * ax + ay * ay + (az + self.g) ** 2)

    def reset(self, F_rope: float, a_load: tuple[float, float, float]) -> float:
        """Initialise from one rope-force sample; return the clamped estimate (kg)."""
        self.m_hat = self._clamp(self.raw(F_rope, a_load))
        return self.m_hat

    def update(self, h: float, F_rope: float, a_load: tuple[float, float, float]) -> float:
        """Filter one sample taken ``h`` s after the previous one; return m̂ (kg)."""
        alpha = 1.0 - math.exp(-h / self.tau)
        self.m_hat = self._clamp(self.m_hat + alpha * (self.raw(F_rope, a_load) - self.m_hat))
        return self.m_hat

    def _clamp(self, m: float) -> float:
        return max(self.m_min, min(self.m_max, m))

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state."""
        return {"m_hat": self.m_hat}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`."""
        self.m_hat = float(state["m_hat"])


class CoulombForm:
    """A disturbance estimate kept as a Coulomb coefficient ``c`` times the smoothed sign
    ``tanh(v/v_s)`` of the drive's speed, ``d̂ = c tanh(v/v_s)``.

    A friction force the model missed flips with the direction of motion at once; a
    reduced-order observer's estimate (constant-disturbance model) would push the wrong
    way for about 1/L after each reversal, which at rest, with the load leaning against
    gusts and the drive reversing often, shakes the drive. The coefficient follows the
    observer's estimate only while the drive clearly moves (``|tanh| > 0.9``), with the
    observer's own pole, and stays as it is at rest.

    Args:
        v_smooth: smoothing speed v_s of the sign (m/s, > 0; the friction model's).
    """

    def __init__(self, v_smooth: float) -> None:
        self.v_smooth = float(v_smooth)
        #: Coulomb coefficient [N].
        self.c = 0.0

    def sign(self, v: float) -> float:
        """``tanh(v/v_s)`` of a speed ``v`` (m/s)."""
        return math.tanh(v / self.v_smooth)

    def update(self, h: float, obs: DisturbanceObserver, v: float) -> None:
        """After ``obs`` was updated over ``h`` s, with the drive's (measured) speed ``v``."""
        s = self.sign(v)
        if abs(s) > 0.9:
            self.c += (1.0 - math.exp(-obs.pole * h)) * (obs.d_hat / s - self.c)

    def value(self, v: float) -> float:
        """Disturbance [N] at the speed ``v`` (m/s) the drive has now."""
        return self.c * self.sign(v)
