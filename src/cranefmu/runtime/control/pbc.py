"""IDA-PBC law of one crane axis (Aschemann, eqs. 13-23), its design conditions and linearisation.

Design model of one axis (paper eq. 1 with the mass matrix linearised, eq. 13), coordinates
``q1`` = trolley (or bridge) position [m], ``q2`` = rope angle [rad] with the load at
``y_l = q1 + l_s sin q2``, input ``G u = [1, 0]^T F``::

    M_lin q'' + [0, m_l g l_s sin q2]^T = [1, 0]^T F,
    M_lin = [[m_l + m_k, m_l l_s], [m_l l_s, m_l l_s^2]]                        (13)

Closed-loop energy (eqs. 4, 14, 16, 19), tracking errors ``q~ = q - q_d``::

    H_d = 1/2 p^T M_d^-1 p + V_d,   M_d = [[a1, a2], [a2, a3]]                 (14)
    V_d = P cos q2 + K/2 (q~2 + gamma q~1)^2                                    (16), (19)
    P     = m_l^2 g l_s^3 m_k / (a2 m_l l_s - a3 (m_l + m_k))
    gamma = (a3 (m_k + m_l) - a2 m_l l_s) / (l_s m_l (a3 - a2 l_s))

Control ``u_pbc = u_ev + u_di`` with ``u_ev = G^+ (grad V - M_d M_lin^-1 grad V_d)`` (eq. 22,
the sine of the *actual* angle as printed) and ``u_di = -K_d G^T M_d^-1 p``, ``p = M_lin q'``
(eq. 23). Conditions: ``a1 > 0``, ``a1 a3 > a2^2`` (M_d > 0), ``P < 0`` i.e.
``a3 (m_l + m_k) > a2 m_l l_s`` and ``gamma > 0`` i.e. (given P < 0) ``a3 > a2 l_s`` (Hessian
(21) positive definite), ``K > 0``, ``K_d > 0``. Eq. (20), second row, has a typo: it is
``K (q~2 + gamma q~1)``, not ``K (q~2 + q~1)`` (``tests/test_pbc_symbolic.py`` shows both).

Scaling invariance: ``M_d -> lam M_d, K -> K/lam, K_d -> lam K_d`` leaves ``u`` unchanged, so
the five parameters act as four state-feedback gains (see :func:`design_quantities`).

Only the standard library and numpy are used: this module is bundled into the controller FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DesignConditionError, ParameterError


@dataclass(frozen=True)
class AxisModel:
    """Design model of one axis, paper eqs. (1)/(13).

    Attributes:
        m_k: Driven mass [kg]: the trolley (y-axis) or bridge + trolley (x-axis; paper sec. 6
            "replace m_k by m_b").
        m_l: Load mass [kg] (hook block plus payload).
        l_s: Rope length [m].
        g: Gravitational acceleration [m/s^2].
    """

    m_k: float
    m_l: float
    l_s: float
    g: float = 9.81

    def __post_init__(self) -> None:
        # Fast accept for positive finite floats (built twice per controller sample); the
        # loop below only runs to refuse, with the message.
        if (type(self.m_k) is float and type(self.m_l) is float and type(self.l_s) is float
                and type(self.g) is float and 0.0 < self.m_k < math.inf
                and 0.0 < self.m_l < math.inf and 0.0 < self.l_s < math.inf
                and 0.0 < self.g < math.inf):
            return
        for name, unit in (("m_k", "kg"), ("m_l", "kg"), ("l_s", "m"), ("g", "m/s^2")):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ParameterError(
                    f"AxisModel field '{name}' = {v!r} {unit} is not allowed; allowed range "
                    f"(0, inf) {unit}"
                )

    @property
    def mass_matrix(self) -> np.ndarray:
        """Linearised mass matrix ``M_lin`` of eq. (13) (entries in kg, kg m, kg m^2)."""
        m0 = self.m_l + self.m_k
        ml_l = self.m_l * self.l_s
        return np.array([[m0, ml_l], [ml_l, ml_l * self.l_s]])

    @property
    def pendulum_frequency(self) -> float:
        """Open-loop sway frequency with the drive force held at zero [rad/s]:
        ``sqrt(g / l_s (1 + m_l / m_k))`` (eigenvalue of eq. 13 with ``F = 0``)."""
        return math.sqrt(self.g / self.l_s * (1.0 + self.m_l / self.m_k))


@dataclass(frozen=True)
class PbcGains:
    """Free parameters of the IDA-PBC law.

    Attributes:
        a1: ``M_d[0, 0]`` of eq. (14) [kg].
        a2: ``M_d[0, 1]`` of eq. (14) [kg m].
        a3: ``M_d[1, 1]`` of eq. (14) [kg m^2].
        K: Gain of ``Gamma`` in eq. (19) [N m per rad^2; V_d is an energy].
        Kd: Damping-injection gain of eq. (6)/(23) [N/(m/s) when M_d has the units above].

    The units are those of the normalisation used by :mod:`.scheduling`; only ratios matter
    (scaling invariance, module docstring).
    """

    a1: float
    a2: float
    a3: float
    K: float
    Kd: float


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def design_quantities(model: AxisModel, gains: PbcGains) -> dict[str, float]:
    """Derived quantities of the design, in SI units.

    Keys:
        ``det_Md``: ``a1 a3 - a2^2`` (eq. 14 positive-definiteness),
        ``P_den``: ``a2 m_l l_s - a3 (m_l + m_k)`` (denominator of P, must be < 0),
        ``P``: coefficient of ``cos q2`` in V_d, eq. (16) [J],
        ``gamma_den``: ``a3 - a2 l_s`` (must be > 0), ``gamma``: eq. (16) [1/m],
        ``r1``, ``r2``: first row of ``M_d M_lin^-1`` (coefficients in eq. 22) [1, 1/m],
        ``k_q1``, ``k_q2``, ``k_dq1``, ``k_dq2``: the law linearised about ``q~ = 0``,
        ``q2 = 0`` written as ``u = -(k_q1 q~1 + k_q2 q~2 + k_dq1 q~1' + k_dq2 q~2')``
        [N/m, N/rad, N/(m/s), N/(rad/s)]. With ``s = q~2 + gamma q~1``:
        ``u_ev ~ -(r1 gamma + r2) K s + r2 P q2`` and ``u_di = -beta (gamma q1' + q2')``,
        ``beta = K_d m_l l_s (a3 - a2 l_s) / det_Md``.

    Raises:
        DesignConditionError: A denominator vanishes (``det_Md``, ``P_den`` or ``gamma_den``
            equal to zero), naming it and the values.
    """
    # float annotations: C doubles in the compiled build (src/cranefmu/build/compile.py).
    m_k: float = model.m_k
    m_l: float = model.m_l
    l_s: float = model.l_s
    g: float = model.g
    a1: float = gains.a1
    a2: float = gains.a2
    a3: float = gains.a3
    K: float = gains.K
    Kd: float = gains.Kd
    m0 = m_l + m_k
    det_md = a1 * a3 - a2 * a2
    p_den = a2 * m_l * l_s - a3 * m0
    gamma_den = a3 - a2 * l_s
    for name, v in (("a1 a3 - a2^2", det_md), ("a2 m_l l_s - a3 (m_l + m_k)", p_den),
                    ("a3 - a2 l_s", gamma_den)):
        if v == 0.0:
            raise DesignConditionError(
                f"IDA-PBC design: {name} = 0 (a1 = {_fmt(a1)}, a2 = {_fmt(a2)}, a3 = "
                f"{_fmt(a3)}, m_k = {_fmt(m_k)} kg, m_l = {_fmt(m_l)} kg, l_s = {_fmt(l_s)} m)"
            )
    P = m_l * m_l * g * l_s**3 * m_k / p_den
    gamma = (a3 * m0 - a2 * m_l * l_s) / (l_s * m_l * gamma_den)
    r1 = (a1 - a2 / l_s) / m_k
    r2 = (a2 * m0 / (m_l * l_s * l_s) - a1 / l_s) / m_k
    alpha = (r1 * gamma + r2) * K
    beta = Kd * m_l * l_s * gamma_den / det_md
    return {
        "det_Md": det_md,
        "P_den": p_den,
        "P": P,
        "gamma_den": gamma_den,
        "gamma": gamma,
        "r1": r1,
        "r2": r2,
        "k_q1": alpha * gamma,
        "k_q2": alpha - r2 * P,
        "k_dq1": beta * gamma,
        "k_dq2": beta,
    }


def design_conditions_hold(model: AxisModel, gains: PbcGains) -> bool:
    """True if every condition of :func:`check_design_conditions` holds (same tests, no
    message: the controller checks its operating point at every sample)."""
    a1, a2, a3, K, Kd = gains.a1, gains.a2, gains.a3, gains.K, gains.Kd
    m_l, l_s = model.m_l, model.l_s
    # A sum of finite numbers can only overflow to inf, never turn a NaN or inf finite.
    return (math.isfinite(a1 + a2 + a3 + K + Kd) and K > 0.0 and Kd > 0.0 and a1 > 0.0
            and a1 * a3 > a2 * a2 and a3 * (m_l + model.m_k) > a2 * m_l * l_s
            and a3 > a2 * l_s)


def check_design_conditions(model: AxisModel, gains: PbcGains, where: str = "") -> None:
    """Raise unless every IDA-PBC design condition of the paper (sec. 4) holds.

    Conditions, in this order: ``K > 0``, ``Kd > 0``, ``a1 > 0``, ``a1 a3 > a2^2`` (M_d > 0,
    eq. 14), ``P < 0`` i.e. ``a3 (m_l + m_k) > a2 m_l l_s`` (Hessian (21) positive definite),
    ``gamma > 0`` i.e. ``a3 > a2 l_s`` (eq. 16/21).

    Args:
        model: Operating point (masses in kg, rope length in m).
        gains: Design parameters.
        where: Extra context for the message (e.g. "y-axis schedule").

    Raises:
        DesignConditionError: Names the condition, both sides' values and the operating point.
    """
    if design_conditions_hold(model, gains):
        return
    a1, a2, a3, K, Kd = gains.a1, gains.a2, gains.a3, gains.K, gains.Kd
    m_k, m_l, l_s = model.m_k, model.m_l, model.l_s
    point = (f"at m_k = {_fmt(m_k)} kg, m_l = {_fmt(m_l)} kg, l_s = {_fmt(l_s)} m"
             + (f" ({where})" if where else ""))
    values = (f"a1 = {_fmt(a1)}, a2 = {_fmt(a2)}, a3 = {_fmt(a3)}, K = {_fmt(K)}, "
              f"Kd = {_fmt(Kd)}")
    for name, v in (("a1", a1), ("a2", a2), ("a3", a3), ("K", K), ("Kd", Kd)):
        if not math.isfinite(v):
            raise DesignConditionError(
                f"IDA-PBC design parameter {name} = {v!r} is not finite {point}"
            )
    checks = (
        ("K > 0", K, 0.0),
        ("Kd > 0", Kd, 0.0),
        ("a1 > 0", a1, 0.0),
        ("a1 a3 > a2^2 (M_d positive definite)", a1 * a3, a2 * a2),
        ("P < 0, i.e. a3 (m_l + m_k) > a2 m_l l_s", a3 * (m_l + m_k), a2 * m_l * l_s),
        ("gamma > 0, i.e. a3 > a2 l_s", a3, a2 * l_s),
    )
    for name, lhs, rhs in checks:
        if not lhs > rhs:
            raise DesignConditionError(
                f"IDA-PBC design condition {name} violated {point}: left side {_fmt(lhs)}, "
                f"right side {_fmt(rhs)}; {values}"
            )


class PbcLaw:
    """The IDA-PBC law (eqs. 22, 23) at one operating point, with the quantities of
    :func:`design_quantities` evaluated once (the controller evaluates the law twice per
    sample and axis: feedback and feedforward ``u_FF``).

    Args:
        model: Operating point.
        gains: Design parameters.

    Raises:
        DesignConditionError: As :func:`design_quantities`.
    """

    __slots__ = ("K", "Kd", "a2", "a3", "det_md", "gamma", "r1", "r2", "P", "m0", "ml_l",
                 "ml_l2")

    def __init__(self, model: AxisModel, gains: PbcGains) -> None:
        d = design_quantities(model, gains)
        self.K, self.Kd, self.a2, self.a3 = gains.K, gains.Kd, gains.a2, gains.a3
        self.det_md, self.gamma, self.r1, self.r2, self.P = (
            d["det_Md"], d["gamma"], d["r1"], d["r2"], d["P"])
        self.m0 = model.m_l + model.m_k
        self.ml_l = model.m_l * model.l_s
        self.ml_l2 = self.ml_l * model.l_s

    def u_ev(self, q1: float, q2: float, q1d: float, q2d: float) -> float:
        """Energy-shaping force [N], eq. (22); see :func:`u_ev`."""
        s = (q2 - q2d) + self.gamma * (q1 - q1d)
        return -self.K * self.gamma * s * self.r1 - self.r2 * (self.K * s
                                                              - self.P * math.sin(q2))

    def u_di(self, dq1: float, dq2: float) -> float:
        """Damping-injection force [N], eq. (23); see :func:`u_di`."""
        p1 = self.m0 * dq1 + self.ml_l * dq2
        p2 = self.ml_l * dq1 + self.ml_l2 * dq2
        return -self.Kd * (p1 * self.a3 - p2 * self.a2) / self.det_md

    def u(self, q1: float, q2: float, dq1: float, dq2: float, q1d: float,
          q2d: float) -> float:
        """IDA-PBC force ``u_ev + u_di`` [N]; arguments as :func:`u_pbc`."""
        return self.u_ev(q1, q2, q1d, q2d) + self.u_di(dq1, dq2)


def u_ev(model: AxisModel, gains: PbcGains, q1: float, q2: float, q1d: float,
         q2d: float) -> float:
    """Energy-shaping force, eq. (22) as printed [N].

    ``u_ev = K gamma s (a2/(l_s m_k) - a1/m_k)
    + (a1/(l_s m_k) - a2 (m_l + m_k)/(m_l l_s^2 m_k)) (K s - P sin q2)``, ``s = q~2 + gamma q~1``.

    Args:
        model: Operating point.
        gains: Design parameters.
        q1: Trolley/bridge position [m]. q2: Rope angle [rad] (its sine enters, not the error's).
        q1d: Desired trolley/bridge position [m]. q2d: Desired rope angle [rad].
    """
    return PbcLaw(model, gains).u_ev(q1, q2, q1d, q2d)


def u_di(model: AxisModel, gains: PbcGains, dq1: float, dq2: float) -> float:
    """Damping-injection force, eq. (23) [N].

    ``u_di = -K_d ([(m_l + m_k) dq1 + m_l l_s dq2] a3 - [m_l l_s dq1 + m_l l_s^2 dq2] a2)
    / (a1 a3 - a2^2)``, i.e. ``-K_d G^T M_d^-1 M_lin q'``.

    Args:
        model: Operating point.
        gains: Design parameters.
        dq1: Trolley/bridge velocity [m/s]; dq2: rope angular rate [rad/s] (actual rates, or
            their errors when the caller adds the feedforward itself).
    """
    m_l, l_s = model.m_l, model.l_s
    p1 = (m_l + model.m_k) * dq1 + m_l * l_s * dq2
    p2 = m_l * l_s * dq1 + m_l * l_s * l_s * dq2
    det_md = gains.a1 * gains.a3 - gains.a2 * gains.a2
    if det_md == 0.0:
        raise DesignConditionError(
            f"IDA-PBC design: a1 a3 - a2^2 = 0 (a1 = {_fmt(gains.a1)}, a2 = {_fmt(gains.a2)}, "
            f"a3 = {_fmt(gains.a3)})"
        )
    return -gains.Kd * (p1 * gains.a3 - p2 * gains.a2) / det_md


def u_pbc(model: AxisModel, gains: PbcGains, q1: float, q2: float, dq1: float, dq2: float,
          q1d: float, q2d: float) -> float:
    """IDA-PBC force ``u_ev + u_di`` [N] (eqs. 22, 23); arguments as there (m, rad, m/s, rad/s)."""
    return PbcLaw(model, gains).u(q1, q2, dq1, dq2, q1d, q2d)


def linear_gains(model: AxisModel, gains: PbcGains) -> np.ndarray:
    """``[k_q1, k_q2, k_dq1, k_dq2]`` of :func:`design_quantities` (``u = -k . x~``)."""
    d = design_quantities(model, gains)
    return np.array([d["k_q1"], d["k_q2"], d["k_dq1"], d["k_dq2"]])


def linearised_axis_closed_loop(model: AxisModel, gains: PbcGains, *,
                                plant: AxisModel | None = None,
                                drive_lag: float = 0.0) -> np.ndarray:
    """System matrix ``A`` of the tracking-error dynamics ``x~' = A x~``,
    ``x~ = [q~1, q~2, q~1', q~2']`` [m, rad, m/s, rad/s] (4x4).

    Design model (13) about ``q2 = 0`` with ``F = u_id + u_ff + u_pbc``, where the inverse
    dynamics ``u_id`` drives the model along the trajectory and ``u_ff`` cancels ``u_pbc`` on it,
    so that only the linearised feedback acts on the error::

        M_lin q~'' + diag(0, m_l g l_s) q~ = -[1, 0]^T k . x~

    Args:
        model: Operating point the control law is evaluated with (scheduling variables).
        gains: Design parameters.
        plant: Operating point of the axis itself, if it differs from ``model`` (robustness
            to a wrong load-mass estimate or rope length); default ``model``.
        drive_lag: Time constant [s] of a first-order drive between the law and the axis,
            ``T F' = u - F``. If > 0 the force error is a fifth state ``F~`` [N] (5x5 matrix).
    """
    ax = model if plant is None else plant
    minv = np.linalg.inv(ax.mass_matrix)
    k = linear_gains(model, gains)
    stiff = np.array([[0.0, 0.0], [0.0, ax.m_l * ax.g * ax.l_s]])
    b = minv @ np.array([1.0, 0.0])
    n = 5 if drive_lag > 0.0 else 4
    a = np.zeros((n, n))
    a[0:2, 2:4] = np.eye(2)
    a[2:4, 0:2] = -minv @ stiff
    if drive_lag > 0.0:
        a[2:4, 4] = b
        a[4, 0:4] = -k / drive_lag
        a[4, 4] = -1.0 / drive_lag
    else:
        a[2:4, 0:4] -= np.outer(b, k)
    return a
