"""The crane plant: bridge with two drives (skew), trolley, hoist and a 3-D rope pendulum.

The equations of motion (coordinates, mass matrix, hoist and rope force, the elastic
rope's radial equation) are :mod:`.plant_dynamics`; this module wraps them into the model
the FMU steps: parameter checks, substepping, workspace limits, sensors, outputs, state.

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
from .load_forces import LoadForce
from .params import validate
from .plant_dynamics import PlantDynamics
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


class CranePlantModel(PlantDynamics):
    """Overhead crane plant (equations: :mod:`.plant_dynamics`).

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
        super().__init__(p)
        self.v_hoist_max = p["v_hoist_max"]
        self.y_stop = 0.5 * self.L - p["y_stop_margin"]
        self.l_min = p["l_rope_min"]
        self.l_max = p["l_rope_max"]
        self.skew_max = p["skew_max"]
        self.x_min = p["x_min"]
        self.x_max = p["x_max"]
        self.t_change = p["load_change_time"]
        self.m_load_after = p["m_load_after"]
        self.load_changed = False
        #: Internal RK4 step bound [s]: max_substep, tightened by the friction's stiffness
        #: and the rope's bounce mode.
        self.h_stable = self._stable_step(self.y_stop, self.l_min, self.l_max,
                                          (self.m_l, self.m_load_after))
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

    def mass_matrix(self) -> np.ndarray:
        """M(q, l) [kg, kg·m, kg·m²] at the current state, order [x_br, x_bl, y, φx, φy]."""
        x = self.x
        return self._mass_matrix(x[_Y], x[_XL] - x[_XR], x[_PX], x[_PY], x[_L], self.m_l)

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
