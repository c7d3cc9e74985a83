"""The crane plant: bridge with two drives (skew), trolley, hoist and a 3-D rope pendulum.

Coordinates and kinematics
--------------------------
Generalised coordinates ``q = [x_br, x_bl, y, φx, φy]`` (bridge position at the right and
left drive [m], trolley position on the bridge [m], rope angles [rad]); the rope length
``l(t)`` is a driven (rheonomic) coordinate delivered by the hoist. With ``L = l_bridge``,
``a = 1/2 − y/L``, ``b = 1/2 + y/L`` and ``d = x_bl − x_br`` (the skew):

* bridge: uniform rigid rod whose points move as ``x(s) = x_br + d (1/2 + s/L)``; kinetic
  energy ``m_b/2 (ẋ_c² + ẋ_d²/12)`` with ``x_c = (x_br + x_bl)/2``, ``x_d = d``, i.e. the
  constant mass matrix ``m_b [[1/3, 1/6], [1/6, 1/3]]`` in ``(x_br, x_bl)``;
* trolley (point mass ``m_t``): ``x_t = a x_br + b x_bl`` (paper eq. 26), ``y_t = y``, ``z_t = 0``;
* load (point mass ``m_l``): ``r_l = r_t + l e`` with the rope direction
  ``e = (sin φx cos φy, sin φy, −cos φx cos φy)`` (interface contract).

Equations of motion
-------------------
Lagrange's equations of this system are written in the equivalent d'Alembert form
``Σ_i m_i J_iᵀ (J_i q̈ + β_i) = Q + Σ_i J_iᵀ F_i``, i.e. ::

    M(q, l) q̈ = Q − m_t J_tᵀ β_t − m_l J_lᵀ (β_l − g⃗),   M = M_b + m_t J_tᵀJ_t + m_l J_lᵀJ_l

where ``J_i = ∂r_i/∂q`` and ``β_i`` collects the velocity-product and rope-length terms of
the acceleration of body i (``β_l`` includes ``2 l̇ ė + l̈ e``). The generalised forces are
the drive forces minus friction, ``Q = [F_r − F_f,r, F_l − F_f,l, F_t − F_f,t, 0, 0]`` (their
virtual work is ``F_r δx_br + F_l δx_bl + F_t δy``). In pure y motion this reduces exactly to
the paper's eq. (1) with ``q2 = φy``. ``scripts/derive_plant.py`` and the tests check the
hand-written terms against a sympy Lagrange derivation.

Hoist and rope force
--------------------
The hoist is speed controlled: ``T_h l̈ = v_cmd − l̇ − F_f,h(l̇)/k_h`` with
``v_cmd = sat(v_hoist_ref, ±v_hoist_max)``; positive speed pays rope out. Its friction
``F_f,h`` acts against the speed loop, whose stiffness ``k_h`` (force per unit speed error)
turns it into a small speed droop; the static rope load is assumed compensated by the
drive (torque feedforward), so only friction enters. The rope force (load cell) follows
from the load's Newton equation ``m_l a_l = m_l g⃗ − T e``: ``T = m_l (g⃗ − a_l)·e``,
including swinging and hoisting dynamics.

Integration, noise, load change
-------------------------------
``step`` integrates with fixed-step RK4, substeps ≤ ``max_substep`` and ≤ the stability
limit of the smoothed friction (``2/λ_max`` with ``λ_max`` the largest eigenvalue of
``M⁻¹ · diag(dF_f/dv|_0)``). Measured outputs get seeded Gaussian noise and quantisation
(off by default), drawn once per step; the true load position is never noisy. At
``load_change_time`` the load mass jumps to ``m_load_after``; the generalised velocities
(hence the hook's velocity) stay continuous, as if the mass that joins or leaves moved
with the hook at that instant.

Real-crane effects (each off by default)
----------------------------------------
* Sensors (:mod:`.sensors`): rope-angle sensor lag, noise, quantisation and an exact
  transport delay ``sensor_delay`` of every measured output.
* Elastic rope (``rope_elastic = 1``): the load hangs at the distance ``ρ`` from the
  suspension point, a sixth generalised coordinate; the hoist still pays out the
  unstretched length ``l``. The rope force is ``T = max(0, k (ρ − l) + c (ρ̇ − l̇))`` with
  ``k = EA/l`` (``rope_EA`` is the stiffness of the whole reeving, so ``k`` grows as the
  rope shortens) and ``c = 2 ζ √(k m_l)``; the load gets its vertical bounce mode
  ``ω = √(k/m_l)``. It starts at rest at the static stretch with the load at ``l_rope0``
  (the hoist's rope is then ``l_rope0 / (1 + m_l g/EA)``). ``F_rope`` is this ``T``;
  ``l_rope`` stays the hoist's (encoder) length, unstretched.
* Force on the load (:mod:`.load_forces` plus the inputs ``F_wind_x``, ``F_wind_y``):
  ``m_l a_l = m_l g⃗ − T e + F``, held over each communication step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import InputError, ParameterError, WorkspaceLimitError
from .friction import FRICTION_DRIVES, friction_force, friction_slope_max
from .load_forces import LoadForce
from .params import validate
from .plant_params import PLANT_INPUTS, PLANT_OUTPUTS, PLANT_PARAMS
from .sensors import MEASURED_NAMES, Sensors

__all__ = ["PLANT_INPUTS", "PLANT_OUTPUTS", "PLANT_PARAMS", "CranePlantModel"]

#: A drive force beyond this is a broken signal, not a command [N].
F_ABS_LIMIT = 1e7
#: A hoist speed command beyond this is a broken signal [m/s] (v_hoist_max saturates below).
V_HOIST_REF_ABS_LIMIT = 10.0
#: Rope angles beyond this are outside what the model and the crane can represent [rad].
ANGLE_LIMIT = 1.3

# Index of each state in the integrator's state list.
_XR, _XL, _Y, _PX, _PY, _VR, _VL, _VY, _WX, _WY, _L, _LD = range(12)
#: Elastic rope: load distance from the suspension point and its rate (after the hoist's).
_RHO, _RHOD = 12, 13
#: Largest ω_bounce·h of an RK4 substep with an elastic rope (energy error ~(ωh)⁶/144 per step).
_BOUNCE_OMEGA_H = 0.1


def _ldl_solve5(m11: float, m12: float, m13: float, m14: float, m15: float,
                m22: float, m23: float, m24: float, m25: float,
                m33: float, m34: float, m35: float, m44: float, m55: float,
                b1: float, b2: float, b3: float, b4: float, b5: float,
                ) -> tuple[float, float, float, float, float]:
    """Solve ``M x = b`` for the symmetric positive definite 5x5 plant mass matrix.

    ``M45 = 0`` for this plant. Written out as an LDLᵀ factorisation on floats because it
    is about 5x cheaper than building an array for ``numpy.linalg.solve`` (profiled), and
    this runs four times per RK4 substep.
    """
    d1 = m11
    l21 = m12 / d1
    l31 = m13 / d1
    l41 = m14 / d1
    l51 = m15 / d1
    d2 = m22 - l21 * m12
    l32 = (m23 - l31 * m12) / d2
    l42 = (m24 - l41 * m12) / d2
    l52 = (m25 - l51 * m12) / d2
    d3 = m33 - l31 * m13 - l32 * l32 * d2
    l43 = (m34 - l41 * m13 - l42 * l32 * d2) / d3
    l53 = (m35 - l51 * m13 - l52 * l32 * d2) / d3
    d4 = m44 - l41 * m14 - l42 * l42 * d2 - l43 * l43 * d3
    l54 = (-l51 * m14 - l52 * l42 * d2 - l53 * l43 * d3) / d4
    d5 = m55 - l51 * m15 - l52 * l52 * d2 - l53 * l53 * d3 - l54 * l54 * d4
    z2 = b2 - l21 * b1
    z3 = b3 - l31 * b1 - l32 * z2
    z4 = b4 - l41 * b1 - l42 * z2 - l43 * z3
    z5 = b5 - l51 * b1 - l52 * z2 - l53 * z3 - l54 * z4
    x5 = z5 / d5
    x4 = z4 / d4 - l54 * x5
    x3 = z3 / d3 - l43 * x4 - l53 * x5
    x2 = z2 / d2 - l32 * x3 - l42 * x4 - l52 * x5
    x1 = b1 / d1 - l21 * x2 - l31 * x3 - l41 * x4 - l51 * x5
    return x1, x2, x3, x4, x5


class CranePlantModel:
    """Overhead crane plant (see the module docstring for the equations).

    Args:
        **params: Values for :data:`PLANT_PARAMS` (SI units); others keep their defaults.

    Attributes:
        x: True state (no noise), a list in this fixed order: ``[x_br, x_bl, y, φx, φy,
            ẋ_br, ẋ_bl, ẏ, φ̇x, φ̇y, l, l̇]`` (m, rad, m/s, rad/s); read it, do not write it.
        t: Time at the end of the last step [s].
        m_l: Current load mass [kg] (changes at ``load_change_time``).
        max_substep: Internal RK4 step bound in use [s].

    Raises:
        ParameterError: A value out of its range, or an inconsistent combination (initial
            trolley position beyond the end stops, rope length outside the hook limits,
            bridge outside the runway, ...).
    """

    def __init__(self, **params: float) -> None:
        p = validate(PLANT_PARAMS, params, owner="CranePlant")
        self.params = p
        self._check_consistency(p)
        self.m_t = p["m_trolley"]
        self.m_b = p["m_bridge"]
        self.m_l = p["m_load"]
        self.L = p["l_bridge"]
        self.g = p["g"]
        self.T_h = p["T_hoist"]
        self.v_hoist_max = p["v_hoist_max"]
        self.k_h = p["hoist_speed_stiffness"]
        s = p["friction_scale"]
        ve = p["friction_v_smooth"]
        # (Coulomb, viscous, Stribeck, v_Stribeck, v_smooth, scale) per drive
        self._fr = tuple(
            (p[f"friction_{d}_coulomb"], p[f"friction_{d}_viscous"], p[f"friction_{d}_stribeck"],
             p[f"friction_{d}_v_stribeck"], ve, s)
            for d in FRICTION_DRIVES)
        self._fh = (p["friction_hoist_coulomb"], p["friction_hoist_viscous"], 0.0, 1.0, ve, s)
        self.y_stop = 0.5 * self.L - p["y_stop_margin"]
        self.l_min = p["l_rope_min"]
        self.l_max = p["l_rope_max"]
        self.skew_max = p["skew_max"]
        self.x_min = p["x_min"]
        self.x_max = p["x_max"]
        self.t_change = p["load_change_time"]
        self.m_load_after = p["m_load_after"]
        self.load_changed = False
        self.elastic = p["rope_elastic"] != 0.0
        self.EA = p["rope_EA"]
        self.zeta_rope = p["rope_damping_ratio"]
        #: Internal RK4 step bound [s]: max_substep, tightened by the friction's stiffness
        #: and the rope's bounce mode.
        self.h_stable = self._stable_step()
        self.max_substep = min(p["max_substep"], self.h_stable)

        x0 = p["x_bridge0"]
        self.x = [x0, x0, p["y_trolley0"], p["phi_x0"], p["phi_y0"],
                  0.0, 0.0, 0.0, 0.0, 0.0, p["l_rope0"], 0.0]
        if self.elastic:
            # l_rope0 is where the load hangs; the hoist's unstretched rope is shorter by
            # the static stretch (no bounce at t = 0): EA (ρ0 − l)/l = T0.
            T0 = self.m_l * self.g * math.cos(p["phi_x0"]) * math.cos(p["phi_y0"])
            self.x[_L] = p["l_rope0"] / (1.0 + T0 / self.EA)
            self.x += [p["l_rope0"], 0.0]
        self.load_force = LoadForce(p)
        self.t = 0.0
        self._inputs = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._out: dict[str, float] = {}
        self.sensors = Sensors(p, self.t, self._true_measured())
        self._update_outputs(0.0)

    # -- construction helpers -----------------------------------------------------------

    @staticmethod
    def _check_consistency(p: dict[str, float]) -> None:
        half = 0.5 * p["l_bridge"]
        if p["y_stop_margin"] >= half:
            raise ParameterError(
                f"parameter 'y_stop_margin' = {p['y_stop_margin']:g} m must be below half the "
                f"bridge span l_bridge/2 = {half:g} m; allowed range [0, {half:g}) m")
        y_stop = half - p["y_stop_margin"]
        if abs(p["y_trolley0"]) > y_stop:
            raise ParameterError(
                f"parameter 'y_trolley0' = {p['y_trolley0']:g} m puts the trolley beyond its end "
                f"stops; allowed range [{-y_stop:g}, {y_stop:g}] m (±(l_bridge/2 − "
                f"y_stop_margin))")
        if not p["l_rope_min"] < p["l_rope_max"]:
            raise ParameterError(
                f"parameter 'l_rope_max' = {p['l_rope_max']:g} m must exceed l_rope_min = "
                f"{p['l_rope_min']:g} m; allowed range ({p['l_rope_min']:g}, 100] m")
        if not p["l_rope_min"] <= p["l_rope0"] <= p["l_rope_max"]:
            raise ParameterError(
                f"parameter 'l_rope0' = {p['l_rope0']:g} m is outside the hook limits; allowed "
                f"range [{p['l_rope_min']:g}, {p['l_rope_max']:g}] m (l_rope_min, l_rope_max)")
        if not p["x_min"] < p["x_max"]:
            raise ParameterError(
                f"parameter 'x_max' = {p['x_max']:g} m must exceed x_min = {p['x_min']:g} m; "
                f"allowed range ({p['x_min']:g}, 1e4] m")
        if not p["x_min"] <= p["x_bridge0"] <= p["x_max"]:
            raise ParameterError(
                f"parameter 'x_bridge0' = {p['x_bridge0']:g} m is outside the runway; allowed "
                f"range [{p['x_min']:g}, {p['x_max']:g}] m (x_min, x_max)")
        if p["noise_seed"] != math.floor(p["noise_seed"]):
            raise ParameterError(
                f"parameter 'noise_seed' = {p['noise_seed']!r} must be an integer; allowed "
                f"range [0, 4294967295]")

    def _stable_step(self) -> float:
        """RK4 step [s] that keeps the stiff near-rest friction modes stable.

        The smoothed friction acts near ``v = 0`` like a damper ``C = diag(dF/dv|_0)`` on
        (x_br, x_bl, y); the fastest mode decays at ``λ = max eig(M⁻¹ C)``. RK4 is stable for
        real ``−λh`` down to −2.78; ``2/λ`` keeps a margin. The hoist's speed loop adds
        ``λ_h = (1 + dF_h/dv|_0 / k_h)/T_h``. Evaluated over the trolley range, both load
        masses and the rope-length range (the apparent masses barely depend on them).
        """
        slopes = [friction_slope_max(c, v, st, ve, s) for c, v, st, _, ve, s in self._fr]
        if max(slopes) <= 0.0:
            lam = 0.0
        else:
            C = np.diag(slopes + [0.0, 0.0])
            lam = 0.0
            for m_l in (self.m_l, self.params["m_load_after"]):
                for y in (-self.y_stop, 0.0, self.y_stop):
                    for ln in (self.l_min, self.l_max):
                        M = self._mass_matrix(y, 0.0, 0.0, 0.0, ln, m_l)
                        lam = max(lam, float(np.max(np.linalg.eigvals(
                            np.linalg.solve(M, C)).real)))
        c, v, st, _, ve, s = self._fh
        lam = max(lam, (1.0 + friction_slope_max(c, v, st, ve, s) / self.k_h) / self.T_h)
        h = 2.0 / lam
        if self.elastic:
            m_min = min(self.m_l, self.params["m_load_after"])
            omega = math.sqrt(self.EA / (self.l_min * m_min))
            h = min(h, _BOUNCE_OMEGA_H / omega)
        return h

    def _mass_matrix(self, y: float, d: float, px: float, py: float, ln: float,
                     m_l: float) -> np.ndarray:
        """Mass matrix M(q, l) as an array (for analysis; the integrator inlines it)."""
        a = 0.5 - y / self.L
        b = 0.5 + y / self.L
        dL = d / self.L
        sx, cx, sy, cy = math.sin(px), math.cos(px), math.sin(py), math.cos(py)
        mT = self.m_t + m_l
        mb = self.m_b
        M = np.array([
            [mb / 3 + mT * a * a, mb / 6 + mT * a * b, mT * a * dL, m_l * a * ln * cx * cy,
             -m_l * a * ln * sx * sy],
            [0.0, mb / 3 + mT * b * b, mT * b * dL, m_l * b * ln * cx * cy,
             -m_l * b * ln * sx * sy],
            [0.0, 0.0, mT * (dL * dL + 1.0), m_l * dL * ln * cx * cy,
             m_l * ln * (cy - dL * sx * sy)],
            [0.0, 0.0, 0.0, m_l * ln * ln * cy * cy, 0.0],
            [0.0, 0.0, 0.0, 0.0, m_l * ln * ln],
        ])
        return np.triu(M) + np.triu(M, 1).T

    def mass_matrix(self) -> np.ndarray:
        """M(q, l) [kg, kg·m, kg·m²] at the current state, order [x_br, x_bl, y, φx, φy]."""
        x = self.x
        return self._mass_matrix(x[_Y], x[_XL] - x[_XR], x[_PX], x[_PY], x[_L], self.m_l)

    # -- dynamics -----------------------------------------------------------------------

    def _deriv(self, x: list[float], Fr: float, Fl: float, Ft: float, v_cmd: float,
               fex: float = 0.0, fey: float = 0.0, want_tension: bool = False) -> list[float]:
        """State derivative; with ``want_tension`` also the rope force [N] (appended).

        ``fex``, ``fey``: external force on the load [N]; it enters as ``r − F/m_l`` (the
        load's Newton equation ``m_l a_l = m_l g⃗ − T e + F``). Elastic rope (14 states): the
        pendulum's radius is the load distance ``ρ`` instead of the hoist's rope length,
        and ``ρ̈`` follows from the radial equation with ``T = k (ρ − l) + c (ρ̇ − l̇)``,
        ``k = EA/l`` (Schur complement of the 6x6 mass matrix of q and ρ).
        """
        # The float annotations make C doubles of these (and of every local computed from
        # them) in the compiled build (src/cranefmu/build/compile.py); interpreted they
        # change nothing.
        xr: float
        xl: float
        y: float
        px: float
        py: float
        vr: float
        vl: float
        vy: float
        wx: float
        wy: float
        lh: float
        lh_d: float
        ln: float
        ld: float
        if len(x) == 12:
            xr, xl, y, px, py, vr, vl, vy, wx, wy, ln, ld = x
            lh_d = ld
        else:  # elastic: hoist rope (lh, lh_d), load distance and rate (ln, ld) = (ρ, ρ̇)
            xr, xl, y, px, py, vr, vl, vy, wx, wy, lh, lh_d, ln, ld = x
        m_t: float = self.m_t
        m_l: float = self.m_l
        iL: float = 1.0 / self.L
        a = 0.5 - y * iL
        b = 0.5 + y * iL
        dL = (xl - xr) * iL
        sx: float = math.sin(px)
        cx: float = math.cos(px)
        sy: float = math.sin(py)
        cy: float = math.cos(py)
        cxcy = cx * cy
        sxcy = sx * cy
        sxsy = sx * sy
        cxsy = cx * sy

        fr_t, fr_r, fr_l = self._fr
        fh = self._fh
        ldd: float = (v_cmd - lh_d - friction_force(lh_d, *fh) / self.k_h) / self.T_h
        elastic = len(x) != 12
        if elastic:
            ldd_h, ldd = ldd, 0.0  # ρ̈ is solved for below

        # Acceleration terms that do not multiply q̈ (β), gravity moved into r_z.
        bTx = 2.0 * vy * (vl - vr) * iL
        w2 = wx * wx + wy * wy
        wxy2 = 2.0 * wx * wy
        rx = (bTx - ln * (sxcy * w2 + cxsy * wxy2) + 2.0 * ld * (cxcy * wx - sxsy * wy)
              + ldd * sxcy)
        ry = -ln * sy * wy * wy + 2.0 * ld * cy * wy + ldd * sy
        rz: float = (ln * (cxcy * w2 - sxsy * wxy2) + 2.0 * ld * (sxcy * wx + cxsy * wy)
                     - ldd * cxcy + self.g)
        rx -= fex / m_l
        ry -= fey / m_l
        hx = m_t * bTx + m_l * rx
        f1: float = Fr - friction_force(vr, *fr_r) - a * hx
        f2: float = Fl - friction_force(vl, *fr_l) - b * hx
        f3: float = Ft - friction_force(vy, *fr_t) - dL * hx - m_l * ry
        mll = m_l * ln
        f4 = -mll * cy * (cx * rx + sx * rz)
        f5 = -mll * (-sxsy * rx + cy * ry + cxsy * rz)

        mT = m_t + m_l
        mb3: float = self.m_b / 3.0
        mT_a = mT * a
        mT_b = mT * b
        mlc = mll * cxcy
        mls = -mll * sxsy
        mat = (mb3 + mT_a * a, 0.5 * mb3 + mT_a * b, mT_a * dL, a * mlc, a * mls,
               mb3 + mT_b * b, mT_b * dL, b * mlc, b * mls,
               mT * (dL * dL + 1.0), dL * mlc, dL * mls + mll * cy,
               mll * ln * cy * cy, mll * ln)
        q1: float
        q2: float
        q3: float
        q4: float
        q5: float
        q1, q2, q3, q4, q5 = _ldl_solve5(*mat, f1, f2, f3, f4, f5)
        if elastic:
            # j = J_lᵀ e (the rope direction in the coordinates; its angle entries are 0):
            # M q̈ = f − m_l ρ̈ j and T = −m_l (j·q̈ + r·e + ρ̈) with r at ρ̈ = 0.
            jx = a * sxcy
            z1, z2, z3, z4, z5 = _ldl_solve5(*mat, jx, b * sxcy, dL * sxcy + sy, 0.0, 0.0)
            k = self.EA / lh
            T = k * (ln - lh) + 2.0 * self.zeta_rope * math.sqrt(k * m_l) * (ld - lh_d)
            T = max(T, 0.0)  # a slack rope does not push
            jq = (a * q1 + b * q2 + dL * q3) * sxcy + q3 * sy
            jz = (a * z1 + b * z2 + dL * z3) * sxcy + z3 * sy
            rdd = (-T / m_l - jq - (rx * sxcy + ry * sy - rz * cxcy)) / (1.0 - m_l * jz)
            c = rdd * m_l
            dx = [vr, vl, vy, wx, wy, q1 - c * z1, q2 - c * z2, q3 - c * z3, q4 - c * z4,
                  q5 - c * z5, lh_d, ldd_h, ld, rdd]
            if want_tension:
                dx.append(T)
            return dx
        dx = [vr, vl, vy, wx, wy, q1, q2, q3, q4, q5, ld, ldd]
        if want_tension:
            # T = -m_l (J_l q̈ + r)·e; the angle columns of J_l are orthogonal to e.
            axe = (a * q1 + b * q2 + dL * q3) * sxcy + q3 * sy
            dx.append(-m_l * (axe + rx * sxcy + ry * sy - rz * cxcy))
        return dx

    def _rk4(self, x: list[float], h: float, Fr: float, Fl: float, Ft: float,
             v_cmd: float, fex: float, fey: float) -> list[float]:
        f = self._deriv
        k1 = f(x, Fr, Fl, Ft, v_cmd, fex, fey)
        hh = 0.5 * h
        k2 = f([xi + hh * ki for xi, ki in zip(x, k1, strict=True)], Fr, Fl, Ft, v_cmd, fex, fey)
        k3 = f([xi + hh * ki for xi, ki in zip(x, k2, strict=True)], Fr, Fl, Ft, v_cmd, fex, fey)
        k4 = f([xi + h * ki for xi, ki in zip(x, k3, strict=True)], Fr, Fl, Ft, v_cmd, fex, fey)
        h6 = h / 6.0
        return [xi + h6 * (a + 2.0 * (b + c) + d)
                for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)]

    def _check_workspace(self, x: list[float], t: float) -> None:
        skew = x[_XL] - x[_XR]
        # Fast accept (runs every substep); NaN fails every comparison and falls through.
        if (abs(x[_Y]) <= self.y_stop and self.l_min <= x[_L] <= self.l_max
                and abs(skew) <= self.skew_max and self.x_min <= x[_XR] <= self.x_max
                and self.x_min <= x[_XL] <= self.x_max and abs(x[_PX]) <= ANGLE_LIMIT
                and abs(x[_PY]) <= ANGLE_LIMIT):
            return
        y = x[_Y]
        if abs(y) > self.y_stop:
            raise WorkspaceLimitError(
                f"trolley hit its end stop: y_trolley = {y:.6g} m outside "
                f"[{-self.y_stop:g}, {self.y_stop:g}] m at t = {t:.6g} s")
        ln = x[_L]
        if not self.l_min <= ln <= self.l_max:
            raise WorkspaceLimitError(
                f"rope length l_rope = {ln:.6g} m outside the hook limits "
                f"[{self.l_min:g}, {self.l_max:g}] m at t = {t:.6g} s")
        if abs(skew) > self.skew_max:
            raise WorkspaceLimitError(
                f"bridge skew x_bridge_left - x_bridge_right = {skew:.6g} m beyond skew_max "
                f"±{self.skew_max:g} m at t = {t:.6g} s")
        for name, xv in (("x_bridge_right", x[_XR]), ("x_bridge_left", x[_XL])):
            if not self.x_min <= xv <= self.x_max:
                raise WorkspaceLimitError(
                    f"bridge left the runway: {name} = {xv:.6g} m outside "
                    f"[{self.x_min:g}, {self.x_max:g}] m at t = {t:.6g} s")
        for name, ang in (("phi_x", x[_PX]), ("phi_y", x[_PY])):
            if not abs(ang) <= ANGLE_LIMIT:  # also catches NaN from a diverged state
                raise WorkspaceLimitError(
                    f"rope angle {name} = {ang:.6g} rad beyond ±{ANGLE_LIMIT:g} rad at "
                    f"t = {t:.6g} s")

    def _integrate(self, t: float, h: float, Fr: float, Fl: float, Ft: float,
                   v_cmd: float, fex: float, fey: float) -> None:
        n = max(1, math.ceil(h / self.max_substep - 1e-9))
        hs = h / n
        x = self.x
        for i in range(n):
            x = self._rk4(x, hs, Fr, Fl, Ft, v_cmd, fex, fey)
            self._check_workspace(x, t + (i + 1) * hs)
            self.x = x

    def step(self, t: float, h: float, F_trolley: float, F_bridge_right: float,
             F_bridge_left: float, v_hoist_ref: float, F_wind_x: float = 0.0,
             F_wind_y: float = 0.0) -> None:
        """Integrate from ``t`` to ``t + h`` [s] with the inputs held constant.

        Args:
            t: Start time of the step [s].
            h: Step size [s], > 0.
            F_trolley: Trolley drive force [N].
            F_bridge_right: Right bridge drive force [N].
            F_bridge_left: Left bridge drive force [N].
            v_hoist_ref: Hoist rope-speed command [m/s], positive pays out; saturated at
                ``±v_hoist_max``.
            F_wind_x, F_wind_y: External force on the load [N], added to the generated
                load force (:mod:`.load_forces`).

        Raises:
            InputError: A non-finite input, ``|F| > 1e7 N`` or ``|v_hoist_ref| > 10 m/s``,
                or a bad step size.
            WorkspaceLimitError: End stop, rope length, skew, runway or rope angle limit hit
                (the message names the time of the substep where it happened).
        """
        if not (abs(F_trolley) <= F_ABS_LIMIT and abs(F_bridge_right) <= F_ABS_LIMIT
                and abs(F_bridge_left) <= F_ABS_LIMIT
                and abs(v_hoist_ref) <= V_HOIST_REF_ABS_LIMIT
                and abs(F_wind_x) <= F_ABS_LIMIT and abs(F_wind_y) <= F_ABS_LIMIT):  # NaN too
            for name, val, lim, unit in (("F_trolley", F_trolley, F_ABS_LIMIT, "N"),
                                         ("F_wind_x", F_wind_x, F_ABS_LIMIT, "N"),
                                         ("F_wind_y", F_wind_y, F_ABS_LIMIT, "N"),
                                         ("F_bridge_right", F_bridge_right, F_ABS_LIMIT, "N"),
                                         ("F_bridge_left", F_bridge_left, F_ABS_LIMIT, "N"),
                                         ("v_hoist_ref", v_hoist_ref, V_HOIST_REF_ABS_LIMIT,
                                          "m/s")):
                if not (math.isfinite(val) and abs(val) <= lim):
                    raise InputError(f"input '{name}' = {val:.6g} {unit} at t = {t:.6g} s is "
                                     f"outside [-{lim:g}, {lim:g}] {unit}")
        if not (math.isfinite(h) and h > 0.0):
            raise InputError(f"step size h = {h!r} s at t = {t:.6g} s must be finite and > 0")
        Fr, Fl, Ft = float(F_bridge_right), float(F_bridge_left), float(F_trolley)
        v_cmd = max(-self.v_hoist_max, min(self.v_hoist_max, float(v_hoist_ref)))
        fex, fey = float(F_wind_x), float(F_wind_y)
        lf = self.load_force
        if lf.active:
            gx, gy = lf.force()
            fex += gx
            fey += gy
        h_step = h
        t_end = t + h
        if not self.load_changed and self.t_change < t_end:
            if self.t_change > t:
                self._integrate(t, self.t_change - t, Fr, Fl, Ft, v_cmd, fex, fey)
                t, h = self.t_change, t_end - self.t_change
            # Generalised velocities stay as they are: the hook keeps its velocity.
            self.m_l = self.m_load_after
            self.load_changed = True
        self._integrate(t, h, Fr, Fl, Ft, v_cmd, fex, fey)
        self.t = t_end
        self._inputs = (Fr, Fl, Ft, v_cmd, fex, fey)
        if lf.active:
            lf.advance(h_step)
        self._update_outputs(h_step)

    # -- outputs ------------------------------------------------------------------------

    def rope_force(self) -> float:
        """Rope force T [N] at the current state with the last inputs: ``m_l (g⃗ − a_l)·e + F·e``
        (inextensible rope), ``k (ρ − l) + c (ρ̇ − l̇)`` (elastic rope)."""
        return self._deriv(self.x, *self._inputs, want_tension=True)[-1]

    def _true_measured(self) -> list[float]:
        """True values of the measured outputs (sensors.MEASURED order, SI units)."""
        xr, xl, y, px, py, vr, vl, vy, wx, wy, ln, ld = self.x[:12]
        return [y, vy, xr, xl, vr, vl, ln, ld, px, py, wx, wy, self.rope_force()]

    def _update_outputs(self, h: float) -> None:
        """Outputs after a step of ``h`` s (0 at the start)."""
        meas = self.sensors.measure(self.t, h, self._true_measured())
        out = dict(zip(MEASURED_NAMES, map(float, meas), strict=True))
        xr, xl, y, px, py = self.x[:5]
        ln = self.x[_RHO] if self.elastic else self.x[_L]
        ym, xrm, xlm = out["y_trolley"], out["x_bridge_right"], out["x_bridge_left"]
        out["x_trolley"] = xrm + (xlm - xrm) * (0.5 + ym / self.L)
        sx, cx, sy, cy = math.sin(px), math.cos(px), math.sin(py), math.cos(py)
        out["x_load"] = xr + (xl - xr) * (0.5 + y / self.L) + ln * sx * cy
        out["y_load"] = y + ln * sy
        out["z_load"] = -ln * cx * cy
        out["skew_true"] = xl - xr
        self._out = out

    def outputs(self) -> dict[str, float]:
        """Every output of :data:`PLANT_OUTPUTS` after the last step (units as declared)."""
        return dict(self._out)

    def energy(self) -> float:
        """Total mechanical energy [J]: kinetic energy plus ``m_l g z_load`` (z = 0 at the
        suspension point; bridge and trolley move horizontally), plus the elastic rope's
        spring energy ``k/2 max(ρ − l, 0)²`` with ``k = EA/l`` (its value at the current
        rope length)."""
        xr, xl, y, px, py, vr, vl, vy, wx, wy, ln, ld = self.x[:12]
        spring = 0.0
        if self.elastic:
            lh = ln
            ln, ld = self.x[_RHO], self.x[_RHOD]
            spring = 0.5 * self.EA / lh * max(ln - lh, 0.0) ** 2
        a = 0.5 - y / self.L
        b = 0.5 + y / self.L
        dL = (xl - xr) / self.L
        sx, cx, sy, cy = math.sin(px), math.cos(px), math.sin(py), math.cos(py)
        vc = 0.5 * (vr + vl)
        vd = vl - vr
        vtx = a * vr + b * vl + dL * vy
        vlx = vtx + ln * (cx * cy * wx - sx * sy * wy) + ld * sx * cy
        vly = vy + ln * cy * wy + ld * sy
        vlz = ln * (sx * cy * wx + cx * sy * wy) - ld * cx * cy
        ke = (0.5 * self.m_b * (vc * vc + vd * vd / 12.0) + 0.5 * self.m_t * (vtx * vtx + vy * vy)
              + 0.5 * self.m_l * (vlx * vlx + vly * vly + vlz * vlz))
        return ke - self.m_l * self.g * ln * cx * cy + spring

    # -- state --------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """Hidden state as plain JSON-able values (including the noise RNG)."""
        return {
            "t": self.t,
            "x": list(self.x),
            "m_load": self.m_l,
            "load_changed": self.load_changed,
            "inputs": list(self._inputs),
            "outputs": dict(self._out),
            "sensors": self.sensors.get_state(),
            "load_force": self.load_force.get_state(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (bit-exact)."""
        self.t = float(state["t"])
        self.x = [float(v) for v in state["x"]]
        self.m_l = float(state["m_load"])
        self.load_changed = bool(state["load_changed"])
        Fr, Fl, Ft, v, fex, fey = (float(v) for v in state["inputs"])
        self._inputs = (Fr, Fl, Ft, v, fex, fey)
        self._out = {k: float(v) for k, v in state["outputs"].items()}
        self.sensors.set_state(state["sensors"])
        self.load_force.set_state(state["load_force"])
