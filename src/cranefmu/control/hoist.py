"""Hoist: rope-length control along the exact desired rope length.

The hoist drive is speed controlled (positive speed pays rope out). The command follows
the rope length ``l_d`` of the exact state transformation (see :mod:`.feedforward`) with
rope-speed feedforward, a lag-compensating acceleration term for a first-order drive
``T_h l̈ + l̇ = v_ref`` and proportional feedback on the measured rope length:

    v_hoist_ref = l̇_d + T_h,model l̈_d + k_hoist (l_d − l_rope),   |v_hoist_ref| ≤ v_max.

With a perfect drive model the rope-length error then obeys ``T_h ë + ė + k e = 0``.
"""

from __future__ import annotations


def hoist_speed_command(l_d: float, l_d_dot: float, l_d_ddot: float, l_rope: float,
                        k_hoist: float, T_hoist: float, v_max: float) -> float:
    """Rope-speed command (m/s), see the module docstring.

    Args:
        l_d: desired rope length, m.  l_d_dot: its rate, m/s.  l_d_ddot: its acceleration, m/s².
        l_rope: measured rope length, m.  k_hoist: feedback gain, 1/s.
        T_hoist: the controller's model of the hoist drive time constant, s (0: none).
        v_max: speed limit of the command, m/s.
    """
    v = l_d_dot + T_hoist * l_d_ddot + k_hoist * (l_d - l_rope)
    return max(-v_max, min(v_max, v))
