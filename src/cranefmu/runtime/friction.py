"""Drive friction: Coulomb + Stribeck + viscous, smoothed through v = 0.

The model (the same function serves the plant and the controller's friction feedforward)::

    F(v) = s · [ (F_c + F_s · exp(-(|v|/v_s)²)) · tanh(v/v_eps) + c_v · v ]

with ``F_c`` the Coulomb force [N], ``F_s`` the extra breakaway (Stribeck) force [N],
``v_s`` the Stribeck velocity [m/s], ``c_v`` the viscous coefficient [N/(m/s)],
``v_eps`` the smoothing velocity [m/s] that replaces ``sign(v)`` by ``tanh(v/v_eps)`` and
``s`` a scale factor (Monte-Carlo sweeps). ``F`` has the sign of ``v``: it is the force
the drive must add to overcome friction; the force friction exerts on the body is ``-F``.

The smoothing turns sticking into a very stiff viscous law near rest, with slope
``dF/dv|_0 = s (F_c + F_s)/v_eps + s c_v`` (:func:`friction_slope_max`); an explicit
integrator must resolve the time constant ``m_apparent / slope`` (the plant picks its
internal step accordingly).
"""

from __future__ import annotations

import math

from .params import ParamSpec

#: Drives that carry friction parameters in the plant, in this order.
FRICTION_DRIVES: tuple[str, ...] = ("trolley", "bridge_right", "bridge_left")


def friction_force(v: float, coulomb: float, viscous: float, stribeck: float = 0.0,
                   v_stribeck: float = 0.02, v_smooth: float = 1e-3,
                   scale: float = 1.0) -> float:
    """Friction force of one drive at velocity ``v``.

    ``F(v) = scale·[(coulomb + stribeck·exp(-(v/v_stribeck)²))·tanh(v/v_smooth) + viscous·v]``

    Args:
        v: Drive velocity [m/s].
        coulomb: Coulomb (sliding) force F_c [N], >= 0.
        viscous: Viscous coefficient c_v [N/(m/s)], >= 0.
        stribeck: Extra breakaway force F_s on top of F_c at rest [N], >= 0.
        v_stribeck: Stribeck velocity v_s [m/s], > 0.
        v_smooth: Smoothing velocity v_eps of the sign function [m/s], > 0.
        scale: Factor on the whole force [-].

    Returns:
        The friction force [N] with the sign of ``v`` (it acts on the body as ``-F``).
    """
    r = v / v_stribeck
    return scale * ((coulomb + stribeck * math.exp(-r * r)) * math.tanh(v / v_smooth)
                    + viscous * v)


def friction_slope_max(coulomb: float, viscous: float, stribeck: float = 0.0,
                       v_smooth: float = 1e-3, scale: float = 1.0) -> float:
    """Largest slope ``dF/dv`` of :func:`friction_force` [N/(m/s)], reached at ``v = 0``.

    ``dF/dv|_0 = scale·((coulomb + stribeck)/v_smooth + viscous)``; elsewhere the tanh
    slope falls off and the Stribeck term only lowers it.
    """
    return scale * ((coulomb + stribeck) / v_smooth + viscous)


def friction_param_specs(drive: str, coulomb: float, viscous: float, stribeck: float,
                         v_stribeck: float, prefix: str = "friction") -> tuple[ParamSpec, ...]:
    """ParamSpecs of one drive's friction: ``<prefix>_<drive>_{coulomb,viscous,...}``.

    Args:
        drive: Drive name, e.g. ``"trolley"`` or ``"bridge_right"``.
        coulomb: Default Coulomb force [N].
        viscous: Default viscous coefficient [N/(m/s)].
        stribeck: Default extra breakaway force [N].
        v_stribeck: Default Stribeck velocity [m/s].
        prefix: Name prefix (the controller's own model uses e.g. ``"model_friction"``).
    """
    what = drive.replace("_", " ")
    p = f"{prefix}_{drive}"
    return (
        ParamSpec(f"{p}_coulomb", coulomb, "N",
                  f"Coulomb friction force of the {what} drive", 0.0, 1e5),
        ParamSpec(f"{p}_viscous", viscous, "N/(m/s)",
                  f"viscous friction coefficient of the {what} drive", 0.0, 1e6),
        ParamSpec(f"{p}_stribeck", stribeck, "N",
                  f"extra breakaway (Stribeck) force of the {what} drive at rest", 0.0, 1e5),
        ParamSpec(f"{p}_v_stribeck", v_stribeck, "m/s",
                  f"Stribeck velocity of the {what} drive", 1e-5, 10.0),
    )
