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
``z_l = −l cosφ_x cosφ_y``). Rates and accelerations of these follow from jet arithmetic
(:mod:`.jets`); they need the load derivatives up to order four, which is why the planner
delivers them. The linearised, constant-rope form is the paper's eq. (24) (with the typo
``ẍ → ÿ`` corrected, paper-notes).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from . import jets
from .jets import Jet
from .pbc import AxisModel, PbcGains, u_pbc


@dataclass(frozen=True)
class AxisTrajectory:
    """Desired trajectory of one coordinate: value, rate, acceleration (SI units)."""

    d0: float
    d1: float
    d2: float


@dataclass(frozen=True)
class DesiredState:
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


def _axis(j: Jet) -> AxisTrajectory:
    d = j.derivatives(2)
    return AxisTrajectory(d[0], d[1], d[2])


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
    # Only value, rate and acceleration of the results are used, so jets of order 2 suffice:
    # positions enter with their first two derivatives, accelerations with theirs (the
    # load derivatives of order 3 and 4); every result is then exact up to its second
    # derivative (this is where the planner's fourth derivative is needed).
    x = Jet.from_derivatives([ref["x_ref"], ref["x_ref_d1"], ref["x_ref_d2"]], order=2)
    y = Jet.from_derivatives([ref["y_ref"], ref["y_ref_d1"], ref["y_ref_d2"]], order=2)
    z = Jet.from_derivatives([ref["z_ref"], ref["z_ref_d1"], ref["z_ref_d2"]], order=2)
    if not z.c[0] < 0.0:
        raise ValueError(f"z_ref = {z.c[0]!r} m: the load must hang below the trolley (z < 0)")
    ax = Jet.from_derivatives([ref["x_ref_d2"], ref["x_ref_d3"], ref["x_ref_d4"]], order=2)
    ay = Jet.from_derivatives([ref["y_ref_d2"], ref["y_ref_d3"], ref["y_ref_d4"]], order=2)
    azg = Jet.from_derivatives([ref["z_ref_d2"] + g, ref["z_ref_d3"], ref["z_ref_d4"]],
                               order=2)
    if not azg.c[0] > 0.0:
        raise ValueError(f"z_ref_d2 = {ref['z_ref_d2']!r} m/s²: the load would fall faster "
                         f"than g = {g} m/s² and the rope go slack")
    depth = -z
    norm = jets.sqrt(ax * ax + ay * ay + azg * azg)
    x_k = x + depth * ax / azg
    y_k = y + depth * ay / azg
    rope = depth * norm / azg
    phi_y = jets.asin(-ay / norm)
    phi_x = jets.atan(-ax / azg)
    return DesiredState(_axis(x_k), _axis(y_k), _axis(rope), _axis(phi_x), _axis(phi_y),
                        (ref["x_ref_d2"], ref["y_ref_d2"], ref["z_ref_d2"]))


def state_transformation_linear(y_l: float, y_l_d1: float, y_l_d2: float, y_l_d3: float,
                                y_l_d4: float, l_s: float, g: float = 9.81
                                ) -> tuple[AxisTrajectory, AxisTrajectory]:
    """Paper eq. (24), linearised, constant rope length (one axis; the same for x and y).

    ``y_k,d = y_l,d + (l_s/g) ÿ_l,d``, ``φ_d = −ÿ_l,d / g`` and their derivatives
    (the paper writes ``ẍ`` in the angle: a typo, paper-notes).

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
    """Linearised inverse dynamics from the flat output (paper-notes, from eqs. 1 and 24), N.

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


def u_ff(model: AxisModel, gains: PbcGains, q1d: AxisTrajectory, q2d: AxisTrajectory) -> float:
    """PBC feedforward u_FF (N): minus the IDA-PBC law (eqs. 22, 23) on the desired trajectory.

    ``u_FF = −u_PBC(q_d, q̇_d; q_d)``, so ``u_PBC + u_FF`` vanishes when the plant follows the
    desired trolley position and rope angle exactly (paper §5, paper-notes): then only
    ``u_ID + u_FFC`` act, and around the trajectory the feedback acts on the errors
    ``q − q_d``, ``q̇ − q̇_d`` (the closed loop of :func:`.pbc.linearised_axis_closed_loop`).

    Args:
        model: operating point (driven mass, load mass in kg, rope length in m).
        gains: IDA-PBC design parameters at that point.
        q1d: desired trolley/bridge position trajectory (m, m/s, m/s²).
        q2d: desired rope angle trajectory (rad, rad/s, rad/s²).
    """
    return -u_pbc(model, gains, q1d.d0, q2d.d0, q1d.d1, q2d.d1, q1d.d0, q2d.d0)
