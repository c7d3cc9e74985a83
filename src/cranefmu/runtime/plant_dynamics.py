"""The crane plant's equations of motion: mass matrix, state derivative, RK4 step.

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

Elastic rope
------------
With ``rope_elastic = 1`` the load hangs at the distance ``ρ`` from the suspension point, a
sixth generalised coordinate, while the hoist pays out the unstretched length ``l``. The
pendulum's radius is then ``ρ``; the rope force ``T = max(0, k (ρ − l) + c (ρ̇ − l̇))`` with
``k = EA/l`` and ``c = 2 ζ √(k m_l)`` gives ``ρ̈`` from the radial equation (Schur
complement of the 6x6 mass matrix of q and ρ).

Step bound
----------
RK4 stays stable for the smoothed friction's stiff near-rest modes below ``2/λ_max`` with
``λ_max`` the largest eigenvalue of ``M⁻¹ · diag(dF_f/dv|_0)``, and resolves the elastic
rope's bounce ``ω = √(k/m_l)`` below ``0.1/ω`` (:meth:`PlantDynamics._stable_step`).
:class:`~.plant.CranePlantModel` builds on this class: parameter checks, substepping,
workspace limits, sensors, outputs and state.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .friction import FRICTION_DRIVES, friction_force, friction_slope_max

__all__ = ["PlantDynamics"]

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


class PlantDynamics:
    """The mechanics of the crane (see the module docstring for the equations).

    Args:
        p: Validated plant parameters (:data:`~.plant_params.PLANT_PARAMS`, SI units).

    Attributes:
        m_t, m_b, m_l: Trolley, bridge and current load mass [kg].
        L: Bridge span [m]. g: Gravity [m/s²].
        T_h: Hoist speed-loop time constant [s]. k_h: Its stiffness [N·s/m].
        elastic: Whether the rope is elastic (14 states instead of 12).
        EA: Rope stiffness of the whole reeving [N]. zeta_rope: Its damping ratio.
    """

    def __init__(self, p: dict[str, Any]) -> None:
        self.m_t = p["m_trolley"]
        self.m_b = p["m_bridge"]
        self.m_l = p["m_load"]
        self.L = p["l_bridge"]
        self.g = p["g"]
        self.T_h = p["T_hoist"]
        self.k_h = p["hoist_speed_stiffness"]
        s = p["friction_scale"]
        ve = p["friction_v_smooth"]
        # (Coulomb, viscous, Stribeck, v_Stribeck, v_smooth, scale) per drive
        self._fr = tuple(
            (p[f"friction_{d}_coulomb"], p[f"friction_{d}_viscous"], p[f"friction_{d}_stribeck"],
             p[f"friction_{d}_v_stribeck"], ve, s)
            for d in FRICTION_DRIVES)
        self._fh = (p["friction_hoist_coulomb"], p["friction_hoist_viscous"], 0.0, 1.0, ve, s)
        self.elastic = p["rope_elastic"] != 0.0
        self.EA = p["rope_EA"]
        self.zeta_rope = p["rope_damping_ratio"]

    def _stable_step(self, y_stop: float, l_min: float, l_max: float,
                     m_loads: tuple[float, float]) -> float:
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
            for m_l in m_loads:
                for y in (-y_stop, 0.0, y_stop):
                    for ln in (l_min, l_max):
                        M = self._mass_matrix(y, 0.0, 0.0, 0.0, ln, m_l)
                        lam = max(lam, float(np.max(np.linalg.eigvals(
                            np.linalg.solve(M, C)).real)))
        c, v, st, _, ve, s = self._fh
        lam = max(lam, (1.0 + friction_slope_max(c, v, st, ve, s) / self.k_h) / self.T_h)
        h = 2.0 / lam
        if self.elastic:
            m_min = min(m_loads)
            omega = math.sqrt(self.EA / (l_min * m_min))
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
