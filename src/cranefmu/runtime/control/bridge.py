"""Bridge kinematics, synchronisation and force split (paper §6, eqs. 25 and 26).

Coordinates: bridge drive positions ``x_br`` (right, at ``y = −l_br/2``) and ``x_bl`` (left,
at ``y = +l_br/2``); bridge centre ``x_c = (x_br + x_bl)/2``, skew ``x_d = x_bl − x_br``,
skew angle ``φ_xb = x_d / l_br`` (small), trolley eccentricity ``s = y_k / l_br``.
"""

from __future__ import annotations


def trolley_x(x_br: float, x_bl: float, y_k: float, l_br: float) -> float:
    """Trolley x position, eq. (26): ``x_k = x_br + (x_bl − x_br)(1/2 + y_k/l_br)`` (m).

    Args:
        x_br, x_bl: right / left bridge drive positions, m.  y_k: trolley position, m.
        l_br: bridge span, m.
    """
    return x_br + (x_bl - x_br) * (0.5 + y_k / l_br)


def trolley_x_rate(x_br: float, x_bl: float, v_br: float, v_bl: float, y_k: float,
                   v_k: float, l_br: float) -> float:
    """Time derivative of eq. (26) (m/s).

    ``ẋ_k = v_br + (v_bl − v_br)(1/2 + s) + (x_bl − x_br) ẏ_k/l_br``.

    Args:
        x_br, x_bl: drive positions, m.  v_br, v_bl: drive velocities, m/s.
        y_k: trolley position, m.  v_k: trolley velocity, m/s.  l_br: span, m.
    """
    return v_br + (v_bl - v_br) * (0.5 + y_k / l_br) + (x_bl - x_br) * v_k / l_br


def bridge_momenta(m_b: float, m_k: float, v_br: float, v_bl: float, y_k: float,
                   l_br: float) -> tuple[float, float]:
    """Generalised momenta ``(p_c, p_d)`` of bridge + trolley for ``x_c`` and ``x_d``.

    Kinetic energy ``T = m_b/2 (ẋ_c² + ẋ_d²/12) + m_k/2 ẋ_k²`` (uniform rod plus the trolley at
    ``x_k = x_c + s x_d``, eq. 26, ``ẋ_k = ẋ_c + s ẋ_d + ṡ x_d``) gives ``p_c = m_b ẋ_c + m_k ẋ_k``
    and ``p_d = m_b ẋ_d/12 + m_k s ẋ_k``. Lagrange reads ``ṗ_c = Q_c`` and
    ``ṗ_d = Q_d + ∂T/∂x_d`` with ``∂T/∂x_d = m_k ẋ_k ṡ`` (:func:`skew_coupling_force`),
    ``Q_c = F_r + F_l − friction + T_x`` and ``Q_d = (F_l − F_r)/2 − (friction_l − friction_r)/2
    + s T_x`` (``T_x`` the rope force on the trolley in x); the load enters only through the
    measured rope force. The ``ṡ x_d`` term of ẋ_k is left out of the momenta (second order
    in the small skew).

    Args:
        m_b: bridge mass, kg.  m_k: trolley mass, kg.
        v_br, v_bl: drive velocities, m/s.  y_k: trolley position, m.  l_br: span, m.

    Returns:
        (p_c in kg·m/s, p_d in kg·m/s).
    """
    s = y_k / l_br
    v_c = 0.5 * (v_br + v_bl)
    v_d = v_bl - v_br
    v_k = v_c + s * v_d
    return m_b * v_c + m_k * v_k, m_b * v_d / 12.0 + m_k * s * v_k


def skew_coupling_force(m_k: float, v_xk: float, v_k: float, l_br: float) -> float:
    """``∂T/∂x_d = m_k ẋ_k ṡ`` (N), the skew-coordinate force of a trolley moving along the
    bridge (see :func:`bridge_momenta`).

    Args:
        m_k: trolley mass, kg.  v_xk: trolley x velocity, m/s.  v_k: trolley velocity along
        the bridge, m/s.  l_br: span, m.
    """
    return m_k * v_xk * v_k / l_br


def sync_pd(phi_xb: float, dphi_xb: float, K_p: float, K_d: float) -> float:
    """Synchronisation PD law ``m_φ = −K_p,GLR φ_xb − K_d,GLR φ̇_xb`` (N·m), paper §6.

    Args:
        phi_xb: skew angle, rad.  dphi_xb: its rate, rad/s.
        K_p: N·m/rad.  K_d: N·m·s/rad.
    """
    return -K_p * phi_xb - K_d * dphi_xb


def force_split(u: float, m_phi: float, l_br: float) -> tuple[float, float]:
    """Eq. (25): ``u_b,r = u/2 − m_φ/l_br``, ``u_b,l = u/2 + m_φ/l_br`` (N).

    Inverse of ``u = u_b,r + u_b,l``, ``m_φ = (l_br/2)(u_b,l − u_b,r)``.

    Args:
        u: total bridge force, N.  m_phi: yaw torque about the bridge centre, N·m.
        l_br: span, m.
    """
    return 0.5 * u - m_phi / l_br, 0.5 * u + m_phi / l_br


def limit_forces(F_r: float, F_l: float, F_max: float) -> tuple[float, float]:
    """Both drive forces within ``±F_max`` (N), the synchronising difference first.

    Clamping each drive on its own would, once both saturate, lose the force difference
    that holds the skew (the bridge yaws away). Here the half difference
    ``δ = (F_l − F_r)/2`` is kept (itself limited to ``±F_max``) and the common part
    ``c = (F_r + F_l)/2`` is limited to ``±(F_max − |δ|)``; forces within the limit are
    returned unchanged.

    Args:
        F_r, F_l: right / left drive force wanted, N.  F_max: limit of each drive, N (> 0).
    """
    if -F_max <= F_r <= F_max and -F_max <= F_l <= F_max:
        return F_r, F_l
    delta = max(-F_max, min(F_max, 0.5 * (F_l - F_r)))
    room = F_max - abs(delta)
    c = max(-room, min(room, 0.5 * (F_r + F_l)))
    return c - delta, c + delta
