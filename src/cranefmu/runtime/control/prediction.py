"""Measurement-latency compensation: predict the measured state over the latency τ.

The controller's measurements arrive τ late (fieldbus, sensor electronics): at the
sample instant ``t`` it sees the state of ``t − τ``. It knows what acted since then: the
commands it sent itself (:class:`CommandHistory`, piecewise constant between samples) and
its estimates of friction and of the force on the load. :func:`predict` integrates its
own model over ``[t − τ, t]`` from the measured state and returns the measurements as
they would read at ``t``; the control law then runs on those, undelayed. The observers
are fed the delayed measurements together with the mean of the forces that acted over
the same delayed interval (:meth:`CommandHistory.mean`), so they stay consistent.

Prediction model, per horizontal axis (y: trolley mass m_k; x: bridge plus trolley, at
the trolley's x position, eq. 26), the planar pendulum of the paper's eq. (1) with a
varying rope length ``l`` and a force ``F_e`` on the load. Tangential and radial
equations of the load and the trolley's equation give, with ``F`` the net drive force
(command minus estimated friction)::

    (m_k + m_l sin²φ) q̈ = F + m_l sinφ (g cosφ − l̈ + l φ̇²) + F_e sin²φ
    l φ̈ = −g sinφ − q̈ cosφ − 2 l̇ φ̇ + (F_e/m_l) cosφ

Hoist: ``T_h l̈ = v_cmd − l̇``. Bridge skew: constant skew rate over τ (the fast
synchronisation loop keeps it small). Integrated with RK4, one substep per command
segment and at most :data:`MAX_SUBSTEP` long.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

#: Longest RK4 substep of the prediction [s].
MAX_SUBSTEP = 2e-3
#: Two times closer than this are the same instant [s].
_T_EPS = 1e-9


class CommandHistory:
    """What the controller commanded, with the time each command started to act.

    Entries are ``(t_i, values_i)``; ``values_i`` acts on ``[t_i, t_i+1)``. The first entry
    also stands for everything before it (the start).

    Args:
        horizon: How far back entries are needed [s] (the latency plus a sample).
    """

    def __init__(self, horizon: float) -> None:
        self.horizon = float(horizon)
        self.entries: list[tuple[float, dict[str, float]]] = []

    def push(self, t: float, values: Mapping[str, float]) -> None:
        """Record ``values`` acting from ``t`` [s] on; forget what ended before ``t − horizon``."""
        self.entries.append((float(t), dict(values)))
        cut = t - self.horizon
        while len(self.entries) > 1 and self.entries[1][0] <= cut:
            self.entries.pop(0)

    def segments(self, t0: float, t1: float) -> list[tuple[float, dict[str, float]]]:
        """``(duration, values)`` of the pieces covering ``[t0, t1]`` (s), in order."""
        out: list[tuple[float, dict[str, float]]] = []
        e = self.entries
        start = t0
        for i, (_, vals) in enumerate(e):
            end = min(e[i + 1][0] if i + 1 < len(e) else math.inf, t1)
            if end - start > _T_EPS:
                out.append((end - start, vals))
                start = end
            if end >= t1 - _T_EPS:
                break
        return out

    def mean(self, t0: float, t1: float) -> dict[str, float]:
        """Time average of every value over ``[t0, t1]`` (s); the latest entry if empty."""
        segs = self.segments(t0, t1)
        if not segs:
            return dict(self.entries[-1][1])
        total = sum(d for d, _ in segs)
        return {k: sum(d * v[k] for d, v in segs) / total for k in segs[0][1]}

    def get_state(self) -> list[list[object]]:
        """JSON-able state."""
        return [[t, dict(v)] for t, v in self.entries]

    def set_state(self, state: list[list[object]]) -> None:
        """Restore :meth:`get_state`."""
        self.entries = [(float(t), {k: float(x) for k, x in v.items()})  # type: ignore
                        for t, v in state]


def _axis_rhs(s: tuple[float, ...], F: float, Fe: float, v_cmd: float, m_k: float,
              m_l: float, g: float, T_h: float) -> tuple[float, ...]:
    """Derivative of ``(q, q̇, φ, φ̇, l, l̇)`` of the planar model (module docstring)."""
    _, qd, ph, phd, ln, lnd = s
    sp, cp = math.sin(ph), math.cos(ph)
    ldd = (v_cmd - lnd) / T_h if T_h > 0.0 else 0.0
    qdd = (F + m_l * sp * (g * cp - ldd + ln * phd * phd) + Fe * sp * sp) / (m_k + m_l * sp * sp)
    phdd = (-g * sp - qdd * cp - 2.0 * lnd * phd + Fe / m_l * cp) / ln
    return (qd, qdd, phd, phdd, lnd, ldd)


def predict_axis(s0: tuple[float, ...], segments: list[tuple[float, float, float]],
                 Fe: float, m_k: float, m_l: float, g: float, T_h: float
                 ) -> tuple[float, ...]:
    """Integrate one axis over ``segments`` of ``(duration s, net force N, hoist command
    m/s)`` from ``s0 = (q, q̇, φ, φ̇, l, l̇)`` (m, m/s, rad, rad/s, m, m/s) with RK4.

    With ``T_h = 0`` the rope rate is held (the hoist model is off)."""
    s = s0
    for dur, F, v_cmd in segments:
        n = max(1, math.ceil(dur / MAX_SUBSTEP - 1e-9))
        h = dur / n
        for _ in range(n):
            k1 = _axis_rhs(s, F, Fe, v_cmd, m_k, m_l, g, T_h)
            k2 = _axis_rhs(tuple(a + 0.5 * h * b for a, b in zip(s, k1, strict=True)),
                           F, Fe, v_cmd, m_k, m_l, g, T_h)
            k3 = _axis_rhs(tuple(a + 0.5 * h * b for a, b in zip(s, k2, strict=True)),
                           F, Fe, v_cmd, m_k, m_l, g, T_h)
            k4 = _axis_rhs(tuple(a + h * b for a, b in zip(s, k3, strict=True)),
                           F, Fe, v_cmd, m_k, m_l, g, T_h)
            s = tuple(a + h / 6.0 * (b + 2.0 * (c + d) + e)
                      for a, b, c, d, e in zip(s, k1, k2, k3, k4, strict=True))
    return s


def predict(m: Mapping[str, float], segments: list[tuple[float, dict[str, float]]],
            *, m_k: float, m_b: float, l_b: float, m_l: float, g: float, T_h: float,
            d_y: float, d_c: float, F_load: tuple[float, float]) -> dict[str, float]:
    """The measurements ``m`` (valid ``Σ durations`` ago) predicted to now.

    Args:
        m: Delayed measurements (controller input names, SI units).
        segments: ``(duration, commands)`` since the measurement instant, commands with the
            keys ``F_y, F_r, F_l, ffc_y, ffc_r, ffc_l, v_h`` (N, m/s) as recorded by the
            controller.
        m_k, m_b, l_b: trolley mass, bridge mass [kg], span [m].  m_l: load mass [kg].
        g: [m/s²].  T_h: hoist time constant [s].
        d_y, d_c: observed disturbances of the trolley and the bridge centre [N] (friction
            the feedforward missed), subtracted from the commanded forces.
        F_load: estimated force on the load (x, y) [N].

    Returns:
        A copy of ``m`` with positions, velocities, rope length and rate, angles and rates
        replaced by their predicted values (``F_rope`` stays the measured one).
    """
    out = dict(m)
    if not segments:
        return out
    tau = sum(d for d, _ in segments)
    y, vy = m["y_trolley"], m["v_trolley"]
    xr, xl = m["x_bridge_right"], m["x_bridge_left"]
    vr, vl = m["v_bridge_right"], m["v_bridge_left"]
    ln, lnd = m["l_rope"], m["v_rope"]
    seg_y = [(d, c["F_y"] - c["ffc_y"] - d_y, c["v_h"]) for d, c in segments]
    sy = predict_axis((y, vy, m["phi_y"], m["omega_y"], ln, lnd), seg_y, F_load[1],
                      m_k, m_l, g, T_h)
    x_k = xr + (xl - xr) * (0.5 + y / l_b)
    v_xk = vr + (vl - vr) * (0.5 + y / l_b) + (xl - xr) * vy / l_b
    seg_x = [(d, c["F_r"] + c["F_l"] - c["ffc_r"] - c["ffc_l"] - d_c, c["v_h"])
             for d, c in segments]
    sx = predict_axis((x_k, v_xk, m["phi_x"], m["omega_x"], ln, lnd), seg_x, F_load[0],
                      m_b + m_k, m_l, g, T_h)
    # Bridge drives: the trolley's x motion plus the skew moving at its measured rate.
    dx, dv = sx[0] - x_k, sx[1] - v_xk
    dd = (vl - vr) * tau
    out.update({
        "y_trolley": sy[0], "v_trolley": sy[1], "phi_y": sy[2], "omega_y": sy[3],
        "l_rope": sy[4], "v_rope": sy[5], "phi_x": sx[2], "omega_x": sx[3],
        "x_bridge_right": xr + dx - 0.5 * dd, "x_bridge_left": xl + dx + 0.5 * dd,
        "v_bridge_right": vr + dv, "v_bridge_left": vl + dv,
    })
    return out
