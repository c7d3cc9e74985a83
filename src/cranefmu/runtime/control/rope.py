"""Online estimate of the rope's axial stiffness EA from the bounce in the measured rope force.

The load of mass ``m_l`` on a rope of unstretched length ``l`` and axial stiffness ``EA``
(the whole reeving) is a spring-mass system, ``k = EA/l``, with the vertical bounce

    ω_b = √(k/m_l) = √(EA/(l m_l))   [rad/s],   so   EA = ω_b² l m_l   [N].

The hoist is speed-controlled (the rope's upper end moves as commanded), so this is the
frequency the rope rings at unless the hoist's command follows the bounce (step 1). Every
acceleration of the hoist or the trolley
excites the bounce, and with the light damping of a steel rope (ζ ≈ 0.02) it rings for
about ``1/(ζ ω_b)`` ≈ 2 s. The measured rope force carries it on top of the smooth tension
``T = m_l |a_l − g_vec|`` and the sensor noise.

Frequency estimate (:class:`RopeStiffnessEstimator`), per sample of period ``h``:

1. Deviation ``d = F_rope − T_s`` from the smooth tension ``T_s`` the controller expects,
   so that the slow part of the force does not leak into step 2. ``T_s`` is the desired
   tension ``m̂_l |a_l,d − g_vec|`` through the notch :class:`Notch` at ω̂
   (damping ζ_f = 0.5): the mass estimate m̂_l, a filtered rope force, carries some of
   the bounce, and through the stretch model and the hoist that would move the rope's
   upper end with the bounce and shift its frequency (by 2–4 % in EA with
   ``m_load_tau`` 0.3 s and ``k_hoist`` 8 1/s, measured in closed loop). The
   controller's stretch model uses ``T_s`` too.
2. Band-pass: two cascaded 2nd-order band-passes ``B(s) = 2ζ_f ω̂ s/(s² + 2ζ_f ω̂ s +
   ω̂²)`` (ζ_f = 0.5, unit gain at ω̂, ``B = 1 − N`` with the notch
   :class:`Notch`), centred on the current estimate ``ω̂ = √(EA_hat/(l m̂_l))``.
   It passes the bounce over the whole clamp range (gain ≈ 0.4 at ω̂/1.8 and 1.8 ω̂) and
   rejects the slow part (gain 0.016 at ω̂/8) and most of the noise.
3. Zero crossings of the band-passed signal ``y`` (linear interpolation between samples).
   A linear time-invariant filter passes a damped sinusoid ``e^(−σt) sin(ω_d t)`` as a
   damped sinusoid of the same ``ω_d`` (only its amplitude and phase change), so once the
   filter's own transient has died out, successive zero crossings are ``π/ω_d`` apart
   whatever the centre ω̂; ``ω_d = ω_b √(1 − ζ²)`` differs from ω_b by 0.02 % at ζ = 0.02.
   A half period ``Δt`` is taken only for a free bounce clearly above the noise: the
   peaks ``|y|`` of its half cycle, of the one before and of the one after all exceed
   ``K_SIGMA`` times the band-passed noise's standard deviation ``σ_y`` (and ``A_MIN``),
   each within ``[DECAY_MIN, GROWTH_MAX]`` times the one before (a bounce being forced
   or kicked has crossings that follow the forcing and the filter's transient), and
   ``π/Δt`` lies within the clamp range's frequencies (with the margin ``GATE_MARGIN``).
   Otherwise the estimate is held.
   ``σ_y`` follows from the sensor noise σ of ``F_rope`` (white, estimated online from the
   second difference of ``d``: ``E[(Δ²d)²] = 6 σ²``; the bounce adds only ``(ω_b h)²`` of
   its amplitude to it) as ``σ_y² = σ² h ω̂/4`` (the cascade's noise bandwidth,
   ``∫|B(jω)|⁴ dω/2π = ω̂/4`` at ζ_f = 0.5).
4. Each accepted half period gives ``EA_m = (π/Δt)² l̄ m̂_l`` (``l̄`` the mean rope length
   over the half period, as the rope may be hoisted meanwhile), clamped to
   ``[EA_0/r, EA_0 r]`` around the modelled ``EA_0``, and the estimate follows it,
   ``EA_hat += w (1 − e^(−Δt/τ)) (EA_m − EA_hat)``: with the time constant ``τ`` for a
   clearly excited bounce, with less weight for a weaker one. A zero crossing of a sine of
   amplitude Â in noise σ_y is off by ``σ_y/(Â ω)`` rms, i.e. ``σ_y/(π Â)`` of the half
   period, so the weight is that inverse variance, ``w = min(1, (Â/(K_FULL A_thr))²)``
   with ``Â`` the smallest of the three peaks and ``A_thr`` the threshold of step 3.

Anything else in the loop that moves the rope's ends at the bounce shifts the frequency
it rings at, and the estimate with it: in ``sim_configs/realistic_xyz.toml`` the fast
load-force estimate (40 1/s, no notch at the bounce) drives the trolley at the bounce,
and with the rope half / 1.5 times as stiff as modelled the estimate settles 5 % low /
2.6 % high (within 0.2 % with a 10 1/s load-force observer; in-process over the
realistic path, tests/test_rope_stiffness.py).

With the estimate the static stretch the controller adds to the rope length,
``l T/EA_hat`` with ``T = m̂_l |a_l,d − g_vec|``, is ``|a_l,d − g_vec|/ω̂²``: the load-mass
estimate cancels, what matters is the measured frequency.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..errors import ParameterError

#: Damping of each of the two band-passes (the cascade's noise bandwidth is ω̂/4 at 0.5).
ZETA_FILTER = 0.5
#: A half cycle counts as bounce when its peak exceeds this many σ_y of the noise.
K_SIGMA = 5.0
#: A half period gets the full weight when its three peaks exceed this many thresholds (then
#: its timing error is below 0.2 % of it); below, the weight falls as the square of the
#: smallest peak (the inverse variance of its timing).
K_FULL = 32.0
#: Smallest peak that counts as bounce [N] (noise-free measurements).
A_MIN = 1.0
#: Samples of the noise estimate before the first half period is taken.
N_WARMUP = 25
#: Time constant of the noise estimate [s].
TAU_NOISE = 2.0
#: Range of the ratio of a half cycle's peak to the one before that is taken for a free
#: bounce: a free one decays by e^(−π ζ) per half cycle (0.94 at ζ = 0.02); one that
#: grows or drops faster is being forced (a kick, a change of the hoist's speed), and its
#: crossings follow the forcing and the band-pass's own transient.
GROWTH_MAX = 1.1
DECAY_MIN = 0.7
#: Margin of the frequency gate beyond the clamp range's frequencies (factor).
GATE_MARGIN = 1.2


class Notch:
    """Second-order notch ``N(s) = (s² + ω²)/(s² + 2 ζ ω s + ω²)`` on one or more signals,
    discretised by the bilinear transform prewarped at ω (exact zero at ω at any sample
    time), direct form I, with ω allowed to change from sample to sample.

    Unity gain at 0 and ∞; at low frequency its phase lag is ``2 ζ ω_s/ω`` rad at ω_s (a
    delay of ``2 ζ/ω`` s). ``x − N(x)`` is the band-pass ``2 ζ ω s/(s² + 2 ζ ω s + ω²)``
    with unit gain at ω.

    Args:
        zeta: damping ζ of the notch's poles (> 0; the −3 dB width is ``2 ζ ω``).
        n: number of signals filtered in parallel.
    """

    def __init__(self, zeta: float, n: int) -> None:
        self.zeta = float(zeta)
        #: Per signal the last two inputs and outputs ``[x1, x2, y1, y2]``; empty = reset.
        self.hist: list[list[float]] = [[] for _ in range(n)]

    def reset(self) -> None:
        """Forget the past: the next sample starts the filter in its steady state."""
        self.hist = [[] for _ in self.hist]

    def update(self, h: float, omega: float, x: list[float]) -> list[float]:
        """Filter one sample ``x`` (one value per signal) taken ``h`` s after the last one,
        with the notch at ``omega`` rad/s (``omega h < π``); return the outputs."""
        K = omega / math.tan(0.5 * omega * h)
        w2, K2, zw = omega * omega, K * K, 2.0 * self.zeta * omega * K
        D = K2 + zw + w2
        b0, b1 = (K2 + w2) / D, 2.0 * (w2 - K2) / D
        a2 = (K2 - zw + w2) / D
        out = []
        for i, xi in enumerate(x):
            s = self.hist[i]
            if not s:
                s = [xi, xi, xi, xi]
            y = b0 * (xi + s[1]) + b1 * (s[0] - s[2]) - a2 * s[3]
            self.hist[i] = [xi, s[0], y, s[2]]
            out.append(y)
        return out

    def get_state(self) -> list[list[float]]:
        """JSON-able hidden state."""
        return [list(s) for s in self.hist]

    def set_state(self, state: list[list[float]]) -> None:
        """Restore :meth:`get_state`."""
        self.hist = [[float(v) for v in s] for s in state]


class RopeStiffnessEstimator:
    """Rope stiffness EA from the frequency of the bounce in the rope force (module doc).

    Args:
        EA0: modelled stiffness, N (> 0): the start value and the centre of the clamp.
        ratio: clamp factor r (> 1): ``EA_hat`` stays within ``[EA0/r, EA0 r]``.
        tau: time constant of the estimate, s (> 0), counted over the half periods taken
            at full weight (step 4 of the module doc).
    """

    def __init__(self, EA0: float, ratio: float, tau: float) -> None:
        if not (EA0 > 0.0 and ratio > 1.0 and tau > 0.0):
            raise ValueError(f"need EA0 > 0, ratio > 1, tau > 0: got {EA0!r}, {ratio!r}, "
                             f"{tau!r}")
        self.EA0, self.ratio, self.tau = float(EA0), float(ratio), float(tau)
        self.bp = [Notch(ZETA_FILTER, 1), Notch(ZETA_FILTER, 1)]
        self.notch_T = Notch(ZETA_FILTER, 1)
        self.reset(0.0)

    def reset(self, T: float) -> None:
        """Back to the modelled stiffness with the smooth tension ``T`` (N); forget the
        signal's past."""
        #: The estimate [N].
        self.EA_hat = self.EA0
        #: Smooth tension T_s of the last sample [N].
        self.T_smooth = float(T)
        for n in (*self.bp, self.notch_T):
            n.reset()
        #: Last two deviations ``d`` [N] (newest first; empty after reset).
        self.d_prev: list[float] = []
        #: Noise variance of F_rope [N²] and the number of samples it was estimated from.
        self.var_noise = 0.0
        self.n_noise = 0
        #: Band-passed deviation of the last sample [N] (None after reset).
        self.y_prev: float | None = None
        #: Since the last zero crossing: time to the last sample [s], integral of the rope
        #: length [m·s], peak |y| [N].
        self.since = 0.0
        self.l_int = 0.0
        self.peak = 0.0
        #: Peaks of the last two half cycles [N] (−1: none yet), and the last one's half
        #: period [s] and mean rope length [m] (empty: none), judged at the next crossing.
        self.peaks = [-1.0, -1.0]
        self.pending: list[float] = []
        #: Accepted half periods since the reset.
        self.n_accepted = 0

    def omega(self, l: float, m_l: float) -> float:
        """Bounce ``√(EA_hat/(l m_l))`` in rad/s at the rope length ``l`` (m) and load mass
        ``m_l`` (kg) with the current estimate."""
        return math.sqrt(self.EA_hat / (l * m_l))

    def threshold(self, h: float, omega: float) -> float:
        """Peak |y| [N] above which a half cycle counts as bounce, at the sample period
        ``h`` (s) and the band-pass centre ``omega`` (rad/s)."""
        return max(A_MIN, K_SIGMA * math.sqrt(self.var_noise * h * omega / 4.0))

    def update(self, h: float, F_rope: float, T_d: float, l: float, m_l: float) -> float:
        """One sample ``h`` s after the last: measured rope force ``F_rope`` and desired
        tension ``T_d`` (N), rope length ``l`` (m), load-mass estimate ``m_l`` (kg);
        return ``EA_hat`` (N) and keep the smooth tension in :attr:`T_smooth`."""
        w = self.omega(l, m_l)
        w_f = min(w, 2.5 / h)  # the bilinear notch needs ω h < π
        self.T_smooth = self.notch_T.update(h, w_f, [T_d])[0]
        d = F_rope - self.T_smooth
        if len(self.d_prev) == 2:
            d2 = d - 2.0 * self.d_prev[0] + self.d_prev[1]
            self.n_noise += 1
            a = max(1.0 / self.n_noise, 1.0 - math.exp(-h / TAU_NOISE))
            self.var_noise += a * (d2 * d2 / 6.0 - self.var_noise)
        self.d_prev = [d, *self.d_prev[:1]]
        y1 = d - self.bp[0].update(h, w_f, [d])[0]
        y = y1 - self.bp[1].update(h, w_f, [y1])[0]
        y0, self.y_prev = self.y_prev, y
        if y0 is None or (y0 < 0.0) == (y < 0.0):
            self.since += h
            self.l_int += l * h
            self.peak = max(self.peak, abs(y))
            return self.EA_hat
        # Zero crossing at the fraction f of the step (linear interpolation): it closes a
        # half cycle; the one before is judged now that the peak after it is known.
        f = y0 / (y0 - y)
        half = self.since + f * h
        if self.pending and self.n_noise >= N_WARMUP:
            self._take(*self.pending, (*self.peaks, self.peak), self.threshold(h, w), m_l)
        self.pending = [half, (self.l_int + l * f * h) / half] if half > 0.0 else []
        self.peaks = [self.peaks[1], self.peak]
        self.peak = abs(y)
        self.since = (1.0 - f) * h
        self.l_int = l * self.since
        return self.EA_hat

    def _take(self, half: float, l_mean: float, peaks: tuple[float, float, float],
              thr: float, m_l: float) -> None:
        """Update from the half period ``half`` (s) at the mean rope length ``l_mean`` (m)
        if the peaks before, of and after it (N) show a free bounce above the threshold
        ``thr`` (N); ``m_l``: load mass (kg)."""
        p0, p1, p2 = peaks
        if not (min(peaks) >= thr and DECAY_MIN * p0 <= p1 <= GROWTH_MAX * p0
                and DECAY_MIN * p1 <= p2 <= GROWTH_MAX * p1):
            return
        w_m = math.pi / half
        EA_m = w_m * w_m * l_mean * m_l
        lo, hi = self.EA0 / self.ratio, self.EA0 * self.ratio
        if not lo / GATE_MARGIN ** 2 <= EA_m <= hi * GATE_MARGIN ** 2:
            return
        snr = min(peaks) / (K_FULL * thr)
        a = (1.0 - math.exp(-half / self.tau)) * min(1.0, snr * snr)
        self.EA_hat += a * (max(lo, min(hi, EA_m)) - self.EA_hat)
        self.n_accepted += 1

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state."""
        return {"EA_hat": self.EA_hat, "T_smooth": self.T_smooth,
                "bp": [n.get_state() for n in self.bp], "notch_T": self.notch_T.get_state(),
                "d_prev": list(self.d_prev), "var_noise": self.var_noise,
                "n_noise": self.n_noise, "y_prev": self.y_prev, "since": self.since,
                "l_int": self.l_int, "peak": self.peak, "peaks": list(self.peaks),
                "pending": list(self.pending), "n_accepted": self.n_accepted}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`."""
        self.EA_hat = float(state["EA_hat"])
        self.T_smooth = float(state["T_smooth"])
        self.notch_T.set_state(state["notch_T"])
        for n, s in zip(self.bp, state["bp"], strict=True):
            n.set_state(s)
        self.d_prev = [float(v) for v in state["d_prev"]]
        self.var_noise = float(state["var_noise"])
        self.n_noise = int(state["n_noise"])
        y = state["y_prev"]
        self.y_prev = None if y is None else float(y)
        self.since = float(state["since"])
        self.l_int = float(state["l_int"])
        self.peak = float(state["peak"])
        self.peaks = [float(v) for v in state["peaks"]]
        self.pending = [float(v) for v in state["pending"]]
        self.n_accepted = int(state["n_accepted"])


def rope_estimator(p: Mapping[str, float]) -> RopeStiffnessEstimator | None:
    """The estimator the controller parameters ``p`` ask for (``rope_EA_adapt``,
    ``rope_EA_adapt_range``, ``rope_EA_adapt_tau``, starting from ``model_rope_EA``), or
    None when it is off.

    Raises:
        ParameterError: ``rope_EA_adapt`` on without a rope model to start from.
    """
    if p["rope_EA_adapt"] == 0.0:
        return None
    if not p["model_rope_EA"] > 0.0:
        raise ParameterError(
            f"parameter 'rope_EA_adapt' = {p['rope_EA_adapt']:g} needs a rope model to start "
            f"from: 'model_rope_EA' = {p['model_rope_EA']:g} N must be in (0, 1e10] N")
    return RopeStiffnessEstimator(p["model_rope_EA"], p["rope_EA_adapt_range"],
                                  p["rope_EA_adapt_tau"])
