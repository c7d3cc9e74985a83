"""Hoist: rope-length control along the exact desired rope length.

The hoist drive is speed controlled (positive speed pays rope out). The command follows
the rope length ``l_d`` of the exact state transformation (see :mod:`.feedforward`) with
rope-speed feedforward, a lag-compensating acceleration term for a first-order drive
``T_h l̈ + l̇ = v_ref``, proportional feedback and integral action on the measured rope
length (the integral removes the speed droop of the drive's own speed loop, e.g. from hoist
friction, which otherwise leaves a rope-length error of droop/k_hoist while hoisting):

    e = l_d − l_rope,   v_hoist_ref = l̇_d + T_h,model l̈_d + k_hoist e + k_hoist_i ∫e dt,
    |v_hoist_ref| ≤ v_max.

With a perfect drive model the error obeys ``T_h e⃛ + ë + k ė + k_i e = 0``. Anti-windup: the
integral term is clamped to ``±i_max`` (m/s) and is not integrated further while the
command is saturated in the direction of the error.
"""

from __future__ import annotations

from typing import Any


def hoist_speed_command(l_d: float, l_d_dot: float, l_d_ddot: float, l_rope: float,
                        k_hoist: float, T_hoist: float, v_max: float,
                        v_integral: float = 0.0) -> float:
    """Rope-speed command (m/s), see the module docstring.

    Args:
        l_d: desired rope length, m.  l_d_dot: its rate, m/s.  l_d_ddot: its acceleration, m/s².
        l_rope: measured rope length, m.  k_hoist: feedback gain, 1/s.
        T_hoist: the controller's model of the hoist drive time constant, s (0: none).
        v_max: speed limit of the command, m/s.
        v_integral: the integral term ``k_hoist_i ∫e dt``, m/s.
    """
    v = l_d_dot + T_hoist * l_d_ddot + k_hoist * (l_d - l_rope) + v_integral
    return max(-v_max, min(v_max, v))


class HoistController:
    """Rope-length controller with integral action and anti-windup (module docstring).

    Args:
        k_hoist: proportional gain, 1/s.  k_hoist_i: integral gain, 1/s².
        T_hoist: model of the hoist drive time constant, s.  v_max: command limit, m/s.
        i_max: clamp of the integral term, m/s.
    """

    def __init__(self, k_hoist: float, k_hoist_i: float, T_hoist: float, v_max: float,
                 i_max: float) -> None:
        self.k = float(k_hoist)
        self.k_i = float(k_hoist_i)
        self.T = float(T_hoist)
        self.v_max = float(v_max)
        self.i_max = float(i_max)
        self.v_int = 0.0

    def command(self, h: float, l_d: float, l_d_dot: float, l_d_ddot: float,
                l_rope: float) -> float:
        """Integrate the error over the last ``h`` s (0 at the start) and return the speed
        command in m/s (lengths in m, rates in m/s, m/s²)."""
        e = l_d - l_rope
        v = hoist_speed_command(l_d, l_d_dot, l_d_ddot, l_rope, self.k, self.T, self.v_max,
                                self.v_int)
        saturated_same_way = abs(v) >= self.v_max and v * e > 0.0
        if h > 0.0 and not saturated_same_way:
            self.v_int = max(-self.i_max, min(self.i_max, self.v_int + self.k_i * e * h))
            v = hoist_speed_command(l_d, l_d_dot, l_d_ddot, l_rope, self.k, self.T,
                                    self.v_max, self.v_int)
        return v

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state."""
        return {"v_int": self.v_int}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`."""
        self.v_int = float(state["v_int"])
