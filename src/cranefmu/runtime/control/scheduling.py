"""Gain scheduling of the IDA-PBC parameters over load mass and rope length.

Why: the paper's fixed choice ``a1 = a3 = c/l_max, a2 = m`` with fixed ``K, K_d`` keeps the
design conditions only under extra assumptions and leaves the closed loop nearly undamped over
much of the range (``scripts/pole_grid.py``). Here the parameters are a closed-form function of
the operating point ``(m_l, l_s)`` that places the four poles of the linearised error dynamics
(:func:`.pbc.linearised_axis_closed_loop`) exactly.

Design at each operating point:

1. Target poles: two complex pairs ``omega_i (-zeta_i +- j sqrt(1 - zeta_i^2))`` with
   ``omega_1 = f_1 omega_p`` (sway pair), ``omega_2 = max(f_2 omega_0, omega_min)`` (position
   pair), with the open-loop sway frequency ``omega_p = sqrt(g/l_s (1 + m_l/m_k))`` and the
   load-pendulum frequency ``omega_0 = sqrt(g/l_s)``; the characteristic polynomial is
   ``s^4 + c3 s^3 + c2 s^2 + c1 s + c0``. Scaling the position pair with ``omega_0`` rather
   than ``omega_p`` keeps the position stiffness ``k1 = (f_1 f_2)^2 g (m_k + m_l)/l_s`` (for
   ``omega_min = 0``) moderate for heavy loads on short ropes.
2. Pole placement. The linearised design model (13) in its flat output, the load position
   ``y_l = q1 + l_s q2`` (``q2 = -y_l''/g``, ``q1 = y_l + l_s/g y_l''``), is
   ``m_k l_s/g y_l'''' + (m_l + m_k) y_l'' = F``; with ``F = -(k1 q1 + k2 q2 + k3 q1' + k4 q2')``::

       k1 = c0 m_k l_s/g,   k3 = c1 m_k l_s/g,   k4 = k3 l_s - c3 m_k l_s,
       k2 = (m_l + m_k) g + k1 l_s - c2 m_k l_s.

3. Realisation by IDA-PBC. The law (22)+(23) linearises to
   ``F = -alpha s - beta s' + delta q2`` with ``s = q~2 + gamma q~1`` (see
   :func:`.pbc.design_quantities`), so ``gamma = k3/k4``, ``beta = k4``, ``alpha = k1/gamma``,
   ``delta = alpha - k2``. With the scale fixed by ``a3 = m_l l_s^2`` (M_d then has the units
   of M_lin): ``a2`` from ``gamma`` (eq. 16), ``a1`` from ``delta = r2 P``, ``K`` from
   ``alpha = (r1 gamma + r2) K`` and ``K_d`` from ``beta``. ``gamma > 0`` needs
   ``l_s c1 > g c3``; for equal damping this is ``omega_1 omega_2 > g/l_s``, i.e.
   ``f_1 f_2 sqrt(1 + m_l/m_k) > 1``.

There is no table and no interpolation: :meth:`GainSchedule.gains` evaluates this closed form
(a few dozen float operations, suitable for a 1 kHz controller), so points between the check
grid get exactly the designed poles. :meth:`GainSchedule.check` verifies the paper's design
conditions (:func:`.pbc.check_design_conditions`) and the pole bound on a grid and between its
nodes at construction. With ``omega_min = 0`` every condition depends on ``m_l/m_k`` only
(``a``, ``K``, ``K_d`` scale with powers of ``l_s``), so the grid check covers the range.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import DesignConditionError, InputError, ParameterError
from ..params import ParamSpec, validate
from .pbc import AxisModel, PbcGains, check_design_conditions, linearised_axis_closed_loop

#: Required closed-loop damping ratio of every linearised pole (project requirement).
ZETA_MIN = 0.4
#: Required bound on the real part of every linearised pole [1/s].
REAL_PART_MAX = -0.3

CONTROL_DESIGN_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("pbc_zeta_sway", 0.7, "1",
              "damping ratio of the closed-loop pole pair near the sway frequency", 0.45, 1.0),
    ParamSpec("pbc_f_sway", 1.0, "1",
              "frequency of the sway pole pair / open-loop sway frequency sqrt(g/l (1+m_l/m_k))",
              0.3, 4.0),
    ParamSpec("pbc_zeta_pos", 0.7, "1",
              "damping ratio of the closed-loop position pole pair", 0.45, 1.0),
    ParamSpec("pbc_f_pos", 1.2, "1",
              "frequency of the position pole pair / load pendulum frequency sqrt(g/l)",
              0.3, 4.0),
    ParamSpec("pbc_omega_pos_min", 0.0, "rad/s",
              "lower limit of the position pole pair frequency (0: no limit)", 0.0, 20.0),
)


def paper_fixed_gains(c: float, m: float, K: float, Kd: float, l_max: float) -> PbcGains:
    """The paper's fixed choice (sec. 4): ``a1 = a3 = c/l_max``, ``a2 = m``, constant K, K_d.

    Args:
        c: Constant c of the paper [kg m^2 * m]. m: Constant m [kg m]. K: [N m]. Kd: [N s/m].
        l_max: Maximum rope length [m].
    """
    return PbcGains(a1=c / l_max, a2=m, a3=c / l_max, K=K, Kd=Kd)


class GainSchedule:
    """IDA-PBC parameters of one axis as a function of load mass and rope length.

    Args:
        m_k: Driven mass of the axis [kg] (trolley, or bridge + trolley for x).
        m_load_range: Scheduling range of the load mass ``(min, max)`` [kg].
        l_rope_range: Scheduling range of the rope length ``(min, max)`` [m].
        g: Gravitational acceleration [m/s^2].
        grid_points: Nodes per axis of the construction-time check grid (cell midpoints are
            checked as well).
        **design: Values for :data:`CONTROL_DESIGN_PARAMS`.

    Raises:
        ParameterError: A design parameter outside its range or a bad scheduling range.
        DesignConditionError: A design condition or the pole bound fails somewhere on the
            check grid (message names condition, operating point and values).
    """

    def __init__(self, m_k: float, m_load_range: tuple[float, float] = (100.0, 5100.0),
                 l_rope_range: tuple[float, float] = (0.5, 5.0), g: float = 9.81,
                 grid_points: int = 15, **design: float) -> None:
        p = validate(CONTROL_DESIGN_PARAMS, design, owner="GainSchedule")
        for name, v, unit in (("m_k", m_k, "kg"), ("g", g, "m/s^2")):
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f"GainSchedule '{name}' = {v!r} {unit}; allowed (0, inf)")
        for name, rng, unit in (("m_load_range", m_load_range, "kg"),
                                ("l_rope_range", l_rope_range, "m")):
            lo, hi = (float(x) for x in rng)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                raise ParameterError(
                    f"GainSchedule '{name}' = ({lo:g}, {hi:g}) {unit}; need 0 < min <= max"
                )
        if int(grid_points) < 2:
            raise ParameterError(f"GainSchedule 'grid_points' = {grid_points!r}; need >= 2")
        self.m_k = float(m_k)
        self.g = float(g)
        self.m_load_range = (float(m_load_range[0]), float(m_load_range[1]))
        self.l_rope_range = (float(l_rope_range[0]), float(l_rope_range[1]))
        self.grid_points = int(grid_points)
        self.design = p
        self._z1 = p["pbc_zeta_sway"]
        self._f1 = p["pbc_f_sway"]
        self._z2 = p["pbc_zeta_pos"]
        self._f2 = p["pbc_f_pos"]
        self._w2min = p["pbc_omega_pos_min"]
        self.check()

    # -- run time ------------------------------------------------------------------------

    def _clamp(self, m_l: float, l_s: float) -> tuple[float, float]:
        # Scheduling variables are estimates/measurements: outside the range the design is
        # not certified, so the nearest certified point is used instead.
        if not (math.isfinite(m_l) and math.isfinite(l_s)):
            raise InputError(
                f"scheduling variables m_l = {m_l!r} kg, l_s = {l_s!r} m must be finite; "
                f"range m_l in [{self.m_load_range[0]:g}, {self.m_load_range[1]:g}] kg, "
                f"l_s in [{self.l_rope_range[0]:g}, {self.l_rope_range[1]:g}] m"
            )
        m_l = min(max(m_l, self.m_load_range[0]), self.m_load_range[1])
        l_s = min(max(l_s, self.l_rope_range[0]), self.l_rope_range[1])
        return m_l, l_s

    def _omegas(self, m_l: float, l_s: float) -> tuple[float, float]:
        w0 = math.sqrt(self.g / l_s)
        return self._f1 * w0 * math.sqrt(1.0 + m_l / self.m_k), max(self._f2 * w0, self._w2min)

    def model(self, m_l: float, l_s: float) -> AxisModel:
        """Design model at ``(m_l [kg], l_s [m])``, clamped to the scheduling range."""
        m_l, l_s = self._clamp(m_l, l_s)
        return AxisModel(self.m_k, m_l, l_s, self.g)

    def target_poles(self, m_l: float, l_s: float) -> np.ndarray:
        """The four designed closed-loop poles [1/s] at ``(m_l [kg], l_s [m])`` (clamped)."""
        m_l, l_s = self._clamp(m_l, l_s)
        out = []
        for w, z in zip(self._omegas(m_l, l_s), (self._z1, self._z2), strict=True):
            wd = w * math.sqrt(max(0.0, 1.0 - z * z))
            out += [complex(-z * w, wd), complex(-z * w, -wd)]
        return np.array(out)

    def gains(self, m_l: float, l_s: float) -> PbcGains:
        """IDA-PBC parameters at load mass ``m_l`` [kg] and rope length ``l_s`` [m].

        Closed form of the module docstring (steps 1-3); the arguments are clamped to the
        scheduling range. Cheap enough for every controller sample.

        Raises:
            InputError: ``m_l`` or ``l_s`` not finite.
            DesignConditionError: ``gamma > 0`` cannot be met at this point (only possible
                where :meth:`check` did not look, e.g. a changed range).
        """
        m_l, l_s = self._clamp(m_l, l_s)
        m_k, g = self.m_k, self.g
        m0 = m_l + m_k
        w1, w2 = self._omegas(m_l, l_s)
        z1, z2 = self._z1, self._z2
        # Characteristic polynomial (s^2 + 2 z1 w1 s + w1^2)(s^2 + 2 z2 w2 s + w2^2).
        c3 = 2.0 * (z1 * w1 + z2 * w2)
        c2 = w1 * w1 + w2 * w2 + 4.0 * z1 * z2 * w1 * w2
        c1 = 2.0 * w1 * w2 * (z1 * w2 + z2 * w1)
        c0 = w1 * w1 * w2 * w2
        mkl = m_k * l_s
        k1 = c0 * mkl / g
        k3 = c1 * mkl / g
        k4 = k3 * l_s - c3 * mkl
        k2 = m0 * g + k1 * l_s - c2 * mkl
        if not k4 > 0.0:
            raise DesignConditionError(
                f"IDA-PBC design condition gamma > 0 cannot be met at m_k = {m_k:g} kg, "
                f"m_l = {m_l:g} kg, l_s = {l_s:g} m: needs l_s c1 > g c3 "
                f"({l_s * c1:.6g} <= {g * c3:.6g}); raise pbc_f_sway * pbc_f_pos"
            )
        gamma = k3 / k4
        alpha = k1 / gamma
        delta = alpha - k2
        a3 = m_l * l_s * l_s
        a2 = a3 * (m0 - gamma * l_s * m_l) / (m_l * l_s * (1.0 - gamma * l_s))
        P = m_l * m_l * g * l_s**3 * m_k / (a2 * m_l * l_s - a3 * m0)
        r2 = delta / P
        a1 = l_s * (a2 * m0 / (m_l * l_s * l_s) - m_k * r2)
        r1 = (a1 - a2 / l_s) / m_k
        K = alpha / (r1 * gamma + r2)
        Kd = k4 * (a1 * a3 - a2 * a2) / (m_l * l_s * (a3 - a2 * l_s))
        return PbcGains(a1=a1, a2=a2, a3=a3, K=K, Kd=Kd)

    # -- construction-time checks ----------------------------------------------------------

    def grid(self, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``n`` equally spaced load masses [kg] and rope lengths [m], corners included."""
        n = self.grid_points if n is None else int(n)
        return (np.linspace(*self.m_load_range, n), np.linspace(*self.l_rope_range, n))

    def check(self, n: int | None = None) -> None:
        """Design conditions and pole bound at every node of an ``n x n`` grid, at every cell
        midpoint (``(2n-1)^2`` points) and along a dense load-mass sweep at the shortest and
        longest rope (with ``omega_min = 0`` the conditions depend on ``m_l/m_k`` only).

        Pole bound: every designed pole has damping ratio >= :data:`ZETA_MIN` and real part
        <= :data:`REAL_PART_MAX` 1/s.

        Raises:
            DesignConditionError: The first failing condition with operating point and values.
        """
        m_vals, l_vals = self.grid(2 * (self.grid_points if n is None else int(n)) - 1)
        points = [(float(m), float(ls)) for m in m_vals for ls in l_vals]
        dense_m = np.linspace(*self.m_load_range, 257)
        points += [(float(m), ls) for m in dense_m for ls in self.l_rope_range]
        for m_l, l_s in points:
            self._check_point(m_l, l_s)

    def _check_point(self, m_l: float, l_s: float) -> None:
        gains = self.gains(m_l, l_s)
        check_design_conditions(AxisModel(self.m_k, m_l, l_s, self.g), gains,
                                where="gain schedule")
        for w, z in zip(self._omegas(m_l, l_s), (self._z1, self._z2), strict=True):
            if not (z >= ZETA_MIN and -z * w <= REAL_PART_MAX):
                raise DesignConditionError(
                    f"closed-loop pole bound (damping >= {ZETA_MIN:g}, real part <= "
                    f"{REAL_PART_MAX:g} 1/s) violated at m_k = {self.m_k:g} kg, "
                    f"m_l = {m_l:g} kg, l_s = {l_s:g} m: pole pair omega = "
                    f"{w:.6g} rad/s, zeta = {z:.6g}, real part {-z * w:.6g} 1/s; "
                    f"raise pbc_f_sway/pbc_f_pos, pbc_omega_pos_min or the damping"
                )


@dataclass(frozen=True)
class PoleReport:
    """Worst linearised closed-loop poles over a grid.

    Attributes:
        min_damping: Smallest damping ratio ``-Re(s)/|s|``; ``min_damping_pole`` [1/s] and
            ``min_damping_at`` ``(m_l [kg], l_s [m])`` say which and where.
        max_real: Largest real part [1/s]; ``max_real_pole``, ``max_real_at`` as above.
    """

    min_damping: float
    min_damping_pole: complex
    min_damping_at: tuple[float, float]
    max_real: float
    max_real_pole: complex
    max_real_at: tuple[float, float]

    def meets(self, zeta_min: float = ZETA_MIN, real_max: float = REAL_PART_MAX) -> bool:
        """True if every pole has damping >= ``zeta_min`` and real part <= ``real_max``."""
        return self.min_damping >= zeta_min and self.max_real <= real_max


def closed_loop_poles(model: AxisModel, gains: PbcGains, *, plant: AxisModel | None = None,
                      drive_lag: float = 0.0) -> np.ndarray:
    """Eigenvalues [1/s] of :func:`.pbc.linearised_axis_closed_loop` (same arguments)."""
    return np.linalg.eigvals(linearised_axis_closed_loop(model, gains, plant=plant,
                                                         drive_lag=drive_lag))


def worst_pole(gains_of: Callable[[float, float], PbcGains], m_k: float,
               m_loads: Iterable[float], l_ropes: Iterable[float], g: float = 9.81, *,
               plant_scale: tuple[float, float] = (1.0, 1.0),
               drive_lag: float = 0.0) -> PoleReport:
    """Worst damping and slowest pole of the linearised loop over ``m_loads x l_ropes``.

    Args:
        gains_of: ``(m_l [kg], l_s [m]) -> PbcGains``: a schedule's ``gains`` or fixed gains.
        m_k: Driven mass [kg]. m_loads: Load masses [kg]. l_ropes: Rope lengths [m] (the
            scheduling variables the law is evaluated with).
        g: Gravitational acceleration [m/s^2].
        plant_scale: (true load mass / scheduled one, true rope length / scheduled one), to
            study a wrong load-mass estimate or rope measurement.
        drive_lag: First-order drive time constant [s] between law and axis (0: none).
    """
    ls = [float(x) for x in l_ropes]
    zmin = (math.inf, 0j, (math.nan, math.nan))
    rmax = (-math.inf, 0j, (math.nan, math.nan))
    for m_l in m_loads:
        for l_s in ls:
            model = AxisModel(m_k, float(m_l), l_s, g)
            plant = None
            if plant_scale != (1.0, 1.0):
                plant = AxisModel(m_k, float(m_l) * plant_scale[0], l_s * plant_scale[1], g)
            poles = closed_loop_poles(model, gains_of(m_l, l_s), plant=plant,
                                      drive_lag=drive_lag)
            for s in poles:
                mag = abs(s)
                zeta = -s.real / mag if mag > 0.0 else -math.copysign(1.0, s.real)
                if zeta < zmin[0]:
                    zmin = (zeta, complex(s), (float(m_l), l_s))
                if s.real > rmax[0]:
                    rmax = (float(s.real), complex(s), (float(m_l), l_s))
    return PoleReport(zmin[0], zmin[1], zmin[2], rmax[0], rmax[1], rmax[2])
