"""Feedforward from the flat output: state transformation ST, inverse dynamics u_ID, u_FF.

The crane is differentially flat with the load position as flat output (paper §5). From
the desired load position and its derivatives up to order four the state transformation
gives the desired trolley positions, rope angles and rope length and their rates; the
inverse dynamics then give the drive forces that move the design model along it.

Exact 3-D form (used by the controller). The rope is massless and straight, so the rope
force on the load is along the rope and Newton's law for the load,
``m_l a_l = m_l g_vec + T_vec`` with ``g_vec = (0, 0, −g)``, makes the rope direction
(trolley − load) parallel to ``(ẍ_l, ÿ_l, z̈_l + g)``. With the suspension point at
``z = 0``::

    x_k = x_l + (−z_l) ẍ_l / (z̈_l + g)        y_k = y_l + (−z_l) ÿ_l / (z̈_l + g)
    l   = (−z_l) N / (z̈_l + g),   N = |(ẍ_l, ÿ_l, z̈_l + g)|
    φ_y = asin(−ÿ_l / N)          φ_x = atan(−ẍ_l / (z̈_l + g))

(angles as in the interface contract: ``x_l = x_k + l sinφ_x cosφ_y``, ``y_l = y_k + l sinφ_y``,
``z_l = −l cosφ_x cosφ_y``). Rates and accelerations of these follow from the chain and quotient
rules to second order (the order-2 case of the jet arithmetic of tests/jets.py, written out
on floats); they need the load derivatives up to order four, which is why the planner
delivers them. The linearised, constant-rope form is the paper's eq. (24) (with the typo
``ẍ → ÿ`` corrected).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

from .pbc import AxisModel, PbcGains, PbcLaw


class AxisTrajectory(NamedTuple):
    """Desired trajectory of one coordinate: value, rate, acceleration (SI units).

    (Named tuples: immutable and about twice as cheap to build as frozen dataclasses; six
    are built per controller sample.)
    """

    d0: float
    d1: float
    d2: float


class DesiredState(NamedTuple):
    """Desired crane state from the state transformation (all in the contract frame).

    Attributes:
        x_k: trolley x position (m, m/s, m/s²).
        y_k: trolley y position (m, m/s, m/s²).
        l: rope length (m, m/s, m/s²).
        phi_x: rope angle φ_x (rad, rad/s, rad/s²).
        phi_y: rope angle φ_y (rad, rad/s, rad/s²).
        a_load: desired load acceleration (ẍ_l, ÿ_l, z̈_l) in m/s².
    """

    x_k: AxisTrajectory
    y_k: AxisTrajectory
    l: AxisTrajectory
    phi_x: AxisTrajectory
    phi_y: AxisTrajectory
    a_load: tuple[float, float, float]


# Order-2 derivative rules on triples ``(f, f', f'')`` of floats (value, rate, acceleration).
# Plain float arithmetic: about ten times cheaper than Jet objects (profiled), and this runs
# at every controller sample. ``tests/test_fast_paths.py`` checks them against tests/jets.py.
_D2 = tuple[float, float, float]


def _mul(a: _D2, b: _D2) -> _D2:
    """Leibniz rule: ``(ab)' = a'b + ab'``, ``(ab)'' = a''b + 2a'b' + ab''``."""
    return (a[0] * b[0], a[1] * b[0] + a[0] * b[1],
            a[2] * b[0] + 2.0 * a[1] * b[1] + a[0] * b[2])


def _div(a: _D2, b: _D2) -> _D2:
    """``q = a/b`` from ``a = q b``: ``q' = (a' − q b')/b``, ``q'' = (a'' − 2q'b' − q b'')/b``."""
    q0 = a[0] / b[0]
    q1 = (a[1] - q0 * b[1]) / b[0]
    return (q0, q1, (a[2] - 2.0 * q1 * b[1] - q0 * b[2]) / b[0])


def _sqrt(a: _D2) -> _D2:
    """``s = √a`` from ``a = s²``: ``s' = a'/(2s)``, ``s'' = (a'' − 2s'²)/(2s)``; needs a > 0."""
    s0 = math.sqrt(a[0])
    s1 = a[1] / (2.0 * s0)
    return (s0, s1, (a[2] - 2.0 * s1 * s1) / (2.0 * s0))


def _asin(u: _D2) -> _D2:
    """``θ = asin u``: ``θ' = u'/w``, ``θ'' = (u'' − θ'w')/w`` with ``w = √(1 − u²)``,
    ``w' = −u u'/w``; needs |u| < 1."""
    if not -1.0 < u[0] < 1.0:
        raise ValueError(f"asin of {u[0]!r} outside (-1, 1)")
    w0 = math.sqrt(1.0 - u[0] * u[0])
    t1 = u[1] / w0
    return (math.asin(u[0]), t1, (u[2] + t1 * u[0] * u[1] / w0) / w0)


def _atan(u: _D2) -> _D2:
    """``θ = atan u``: ``θ' = u'/d``, ``θ'' = (u'' − θ'd')/d`` with ``d = 1 + u²``,
    ``d' = 2u u'``."""
    d0 = 1.0 + u[0] * u[0]
    t1 = u[1] / d0
    return (math.atan(u[0]), t1, (u[2] - t1 * 2.0 * u[0] * u[1]) / d0)


def state_transformation(ref: Mapping[str, float], g: float = 9.81) -> DesiredState:
    """Exact 3-D state transformation (flat output → desired state), see module docstring.

    Args:
        ref: ``x_ref, y_ref, z_ref`` (m) and ``*_ref_d1 … *_ref_d4`` (m/s … m/s⁴), the desired
            load position and its derivatives.
        g: gravitational acceleration, m/s².

    Returns:
        The desired trolley positions, rope length and angles with their first two time
        derivatives (exact: they use the load derivatives up to order four).

    Raises:
        ValueError: the load is not below the trolley (z_ref ≥ 0) or the load accelerates
            downwards at g or more (z̈ + g ≤ 0), where the rope would go slack.
    """
    # Only value, rate and acceleration of the results are used, so order-2 rules suffice:
    # positions enter with their first two derivatives, accelerations with theirs (the
    # load derivatives of order 3 and 4); every result is then exact up to its second
    # derivative (this is where the planner's fourth derivative is needed).
    x = (ref["x_ref"], ref["x_ref_d1"], ref["x_ref_d2"])
    y = (ref["y_ref"], ref["y_ref_d1"], ref["y_ref_d2"])
    if not ref["z_ref"] < 0.0:
        raise ValueError(f"z_ref = {ref['z_ref']!r} m: the load must hang below the trolley "
                         "(z < 0)")
    ax = (ref["x_ref_d2"], ref["x_ref_d3"], ref["x_ref_d4"])
    ay = (ref["y_ref_d2"], ref["y_ref_d3"], ref["y_ref_d4"])
    azg = (ref["z_ref_d2"] + g, ref["z_ref_d3"], ref["z_ref_d4"])
    if not azg[0] > 0.0:
        raise ValueError(f"z_ref_d2 = {ref['z_ref_d2']!r} m/s²: the load would fall faster "
                         f"than g = {g} m/s² and the rope go slack")
    depth = (-ref["z_ref"], -ref["z_ref_d1"], -ref["z_ref_d2"])
    sq = _mul(ax, ax), _mul(ay, ay), _mul(azg, azg)
    norm = _sqrt((sq[0][0] + sq[1][0] + sq[2][0], sq[0][1] + sq[1][1] + sq[2][1],
                  sq[0][2] + sq[1][2] + sq[2][2]))
    lead_x = _div(_mul(depth, ax), azg)  # trolley ahead of the load: (−z) ẍ/(z̈ + g)
    lead_y = _div(_mul(depth, ay), azg)
    rope = _div(_mul(depth, norm), azg)
    phi_y = _asin(_div((-ay[0], -ay[1], -ay[2]), norm))
    phi_x = _atan(_div((-ax[0], -ax[1], -ax[2]), azg))
    return DesiredState(
        AxisTrajectory(x[0] + lead_x[0], x[1] + lead_x[1], x[2] + lead_x[2]),
        AxisTrajectory(y[0] + lead_y[0], y[1] + lead_y[1], y[2] + lead_y[2]),
        AxisTrajectory(*rope), AxisTrajectory(*phi_x), AxisTrajectory(*phi_y),
        (ref["x_ref_d2"], ref["y_ref_d2"], ref["z_ref_d2"]))


def state_transformation_linear(y_l: float, y_l_d1: float, y_l_d2: float, y_l_d3: float,
                                y_l_d4: float, l_s: float, g: float = 9.81
                                ) -> tuple[AxisTrajectory, AxisTrajectory]:
    """Paper eq. (24), linearised, constant rope length (one axis; the same for x and y).

    ``y_k,d = y_l,d + (l_s/g) ÿ_l,d``, ``φ_d = −ÿ_l,d / g`` and their derivatives
    (the paper writes ``ẍ`` in the angle, a typo).

    Args:
        y_l, y_l_d1 … y_l_d4: desired load position (m) and derivatives (m/s … m/s⁴).
        l_s: rope length, m.
        g: gravitational acceleration, m/s².

    Returns:
        (trolley position trajectory, rope angle trajectory).
    """
    k = l_s / g
    trolley = AxisTrajectory(y_l + k * y_l_d2, y_l_d1 + k * y_l_d3, y_l_d2 + k * y_l_d4)
    angle = AxisTrajectory(-y_l_d2 / g, -y_l_d3 / g, -y_l_d4 / g)
    return trolley, angle


def inverse_dynamics_y(m_k: float, m_l: float, y_k_dd: float, y_l_dd: float) -> float:
    """Exact inverse dynamics of the trolley axis without friction (N).

    The rope force is internal to trolley + load, so Newton's law for both gives
    ``F = m_k ÿ_k,d + m_l ÿ_l,d`` (eq. (1) summed over its rows, without approximation).

    Args:
        m_k: trolley mass, kg.  m_l: load mass, kg.
        y_k_dd: desired trolley acceleration, m/s².  y_l_dd: desired load acceleration, m/s².
    """
    return m_k * y_k_dd + m_l * y_l_dd


def inverse_dynamics_x(m_b: float, m_k: float, m_l: float, x_k_dd: float,
                       x_l_dd: float) -> float:
    """Exact inverse dynamics of the bridge axis without friction and skew (N).

    Sum of both bridge drive forces: ``F = (m_b + m_k) ẍ_k,d + m_l ẍ_l,d`` (bridge and trolley
    move together in x when the skew is zero; paper §6 "replace m_k by the bridge mass").

    Args:
        m_b: bridge mass, kg.  m_k: trolley mass, kg.  m_l: load mass, kg.
        x_k_dd: desired trolley x acceleration, m/s².  x_l_dd: desired load x acceleration, m/s².
    """
    return (m_b + m_k) * x_k_dd + m_l * x_l_dd


def inverse_dynamics_linear(m_k: float, m_l: float, l_s: float, y_l_dd: float,
                            y_l_d4: float, g: float = 9.81) -> float:
    """Linearised inverse dynamics from the flat output (from eqs. 1 and 24), N.

    ``F = (m_k + m_l) ÿ_l,d + m_k (l_s/g) y_l,d⁽⁴⁾`` (constant rope, small angles).

    Args:
        m_k: driven mass, kg.  m_l: load mass, kg.  l_s: rope length, m.
        y_l_dd: desired load acceleration, m/s².  y_l_d4: its second derivative, m/s⁴.
        g: gravitational acceleration, m/s².
    """
    return (m_k + m_l) * y_l_dd + m_k * (l_s / g) * y_l_d4


def yaw_torque_feedforward(m_k: float, m_l: float, y_k: float, x_k_dd: float,
                           x_l_dd: float) -> float:
    """Bridge yaw torque that keeps the skew zero with an eccentric trolley (N·m).

    With ``x_c`` the bridge centre, ``x_d = x_bl − x_br`` the skew and ``s = y_k / l_br``, the
    trolley moves in x as ``x_k = x_c + s x_d`` (eq. 26), so the force ``R = m_k ẍ_k + m_l ẍ_l``
    that accelerates trolley and load in x is shared by the drives as ``(1/2 − s) R`` (right)
    and ``(1/2 + s) R`` (left). The skew equation of the uniform bridge is then
    ``m_b ẍ_d / 12 = (F_l − F_r)/2 − s R``; along a skew-free trajectory (``x_d ≡ 0``) the
    torque ``m_φ = (l_br/2)(F_l − F_r)`` of eq. (25) must be ``m_φ = y_k (m_k ẍ_k + m_l ẍ_l)``.

    Args:
        m_k: trolley mass, kg.  m_l: load mass, kg.  y_k: trolley position on the bridge, m.
        x_k_dd: desired trolley x acceleration, m/s².
        x_l_dd: desired load x acceleration, m/s².
    """
    return y_k * (m_k * x_k_dd + m_l * x_l_dd)


__all__ = [
    "AxisTrajectory", "DesiredState", "state_transformation", "state_transformation_linear",
    "inverse_dynamics_y", "inverse_dynamics_x", "inverse_dynamics_linear",
    "yaw_torque_feedforward", "u_ff",
]


def u_ff(model: AxisModel, gains: PbcGains, q1d: AxisTrajectory, q2d: AxisTrajectory,
         law: PbcLaw | None = None) -> float:
    """PBC feedforward u_FF (N): minus the IDA-PBC law (eqs. 22, 23) on the desired trajectory.

    ``u_FF = −u_PBC(q_d, q̇_d; q_d)``, so ``u_PBC + u_FF`` vanishes when the plant follows the
    desired trolley position and rope angle exactly (paper §5): then only
    ``u_ID + u_FFC`` act, and around the trajectory the feedback acts on the errors
    ``q − q_d``, ``q̇ − q̇_d`` (the closed loop of :func:`.pbc.linearised_axis_closed_loop`).

    Args:
        model: operating point (driven mass, load mass in kg, rope length in m).
        gains: IDA-PBC design parameters at that point.
        q1d: desired trolley/bridge position trajectory (m, m/s, m/s²).
        q2d: desired rope angle trajectory (rad, rad/s, rad/s²).
        law: ``PbcLaw(model, gains)`` if the caller has it already (saves its evaluation).
    """
    if law is None:
        law = PbcLaw(model, gains)
    return -law.u(q1d.d0, q2d.d0, q1d.d1, q2d.d1, q1d.d0, q2d.d0)
