"""CraneController: the complete control structure of the paper's Fig. 2 for x, y and hoist.

Per sample (period ``Ts``; inputs are the measurement and reference valid at the sample
instant, the outputs are held until the next sample):

1. Load-mass estimate m̂_l from the rope force (:class:`.observer.LoadMassEstimator`).
2. Disturbance observers (:class:`.observer.DisturbanceObserver`) for the trolley, the
   bridge centre and the bridge skew, driven by the forces commanded over the last step.
3. State transformation ST, exact 3-D form (:func:`.feedforward.state_transformation`):
   desired trolley positions, rope angles, rope length and their rates.
4. Gain scheduling over (m̂_l, measured rope length) of the IDA-PBC gains
   (:class:`.scheduling.GainSchedule`), of the feedforward masses and of the design model.
5. y-axis (trolley, q = [y_k, φ_y]): ``F_trolley = u_PBC + u_FF + u_ID + u_FFC + u_DC``.
6. x-axis (bridge, q = [x_k, φ_x], m_k → m_bridge + m_trolley, x_k from eq. 26):
   ``u = u_PBC + u_FF + u_ID``, yaw torque ``m_φ = −K_p φ_xb − K_d φ̇_xb + m_φ,FF`` (sync PD of
   §6 plus the yaw feedforward of the eccentric trolley and load,
   :func:`.feedforward.yaw_torque_feedforward`), split by eq. (25); per drive add its own
   friction feedforward and its share of the observed disturbance (centre and skew
   observers), so unequal drive friction is compensated per drive and does not show up as
   skew.
7. Hoist: ``v_hoist_ref = l̇_d + T_h l̈_d + k_hoist e + k_hoist_i ∫e`` with
   ``e = l_d − l_rope`` (:mod:`.hoist`).
8. Force limits per drive; the observers see the limited forces (anti-windup) and clamp
   their estimates.

Bridge synchronisation (skew ≤ 5 mm with unequal drive friction and an eccentric trolley).
The paper's sync PD alone leaves a static skew ``x_d = l_br² Δ/(2 K_p)`` for a constant
difference Δ of the drive friction forces, and a transient skew whenever the trolley sits
off-centre while the bridge accelerates (the trolley and load push on the bridge at
``y_k``). Three additions remove both causes instead of raising K_p:

* per-drive friction feedforward: each drive gets its own friction model at the desired
  speed (``model_friction_bridge_right_*``, ``model_friction_bridge_left_*``);
* yaw feedforward ``m_φ,FF = y_k (m_k ẍ_k,d + m_l ẍ_l,d)``, the torque that keeps an
  eccentric trolley and load from yawing the bridge (derived from the bridge's skew
  equation, :func:`.feedforward.yaw_torque_feedforward`);
* a disturbance observer on the skew coordinate (momentum ``p_d`` of
  :func:`.bridge.bridge_momenta`) that estimates half the friction difference the model
  missed; it is added with opposite signs to the two drives. It acts like an integrator
  on the skew torque, with anti-windup by the observer clamp.

The sync PD (``sync_K_p``, ``sync_K_d``) then only handles what is left (noise, drive lag).
In the reference scenario the true skew stays below 0.1 mm (``scripts/closed_loop_inprocess.py``);
with the skew observer switched off it is ~10 mm with 2.5x friction on one drive
(``tests/test_controller.py``).

Sign conventions and frames are those of the FMU interface contract (every variable with
its unit: docs/interface.md; the frame: docs/using-the-fmus.md).
Timing: in :meth:`CraneController.step` the inputs are those valid at ``t + h``; the
result is applied from ``t + h`` on, without any internal delay.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..errors import DesignConditionError, InputError, ParameterError, TrajectoryError
from ..friction import friction_force, friction_param_specs
from ..params import ParamSpec, VarSpec, validate
from . import bridge
from .feedforward import (
    DesiredState,
    inverse_dynamics_x,
    inverse_dynamics_y,
    state_transformation,
    u_ff,
    yaw_torque_feedforward,
)
from .hoist import HoistController
from .observer import DisturbanceObserver, LoadMassEstimator
from .pbc import AxisModel, PbcLaw, check_design_conditions, design_conditions_hold
from .scheduling import CONTROL_DESIGN_PARAMS, GainSchedule

_MODEL_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("m_trolley", 1200.0, "kg", "controller model: trolley mass with hoist",
              1.0, 1e6, min_open=True),
    ParamSpec("m_bridge", 5000.0, "kg", "controller model: bridge mass with end carriages",
              1.0, 1e6, min_open=True),
    ParamSpec("l_bridge", 8.7, "m", "controller model: bridge span (drive distance)",
              0.5, 100.0),
    ParamSpec("g", 9.81, "m/s2", "controller model: gravitational acceleration", 9.0, 10.5),
    *friction_param_specs("trolley", 400.0, 300.0, 150.0, 0.02, prefix="model_friction"),
    *friction_param_specs("bridge_right", 600.0, 500.0, 200.0, 0.02, prefix="model_friction"),
    *friction_param_specs("bridge_left", 600.0, 500.0, 200.0, 0.02, prefix="model_friction"),
    ParamSpec("model_friction_v_smooth", 1e-3, "m/s",
              "controller model: smoothing velocity of the friction sign function",
              1e-6, 1.0, min_open=True),
    ParamSpec("model_T_hoist", 0.05, "s",
              "controller model: time constant of the speed-controlled hoist drive", 0.0, 10.0),
)

_SCHEDULING_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("m_load_min", 100.0, "kg", "scheduling range: smallest load mass", 1.0, 1e5),
    ParamSpec("m_load_max", 5100.0, "kg", "scheduling range: largest load mass", 1.0, 1e5),
    ParamSpec("l_rope_min", 0.5, "m", "scheduling range: shortest rope", 0.05, 100.0),
    ParamSpec("l_rope_max", 5.0, "m", "scheduling range: longest rope", 0.05, 100.0),
    ParamSpec("m_load_tau", 0.3, "s", "time constant of the load-mass estimate's filter",
              1e-3, 100.0),
)

_LOOP_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("observer_pole_y", 100.0, "1/s",
              "pole of the trolley disturbance observer (error decays as exp(-L t))",
              0.0, 1e4, min_open=True),
    ParamSpec("observer_pole_x", 100.0, "1/s",
              "pole of the bridge (centre) disturbance observer", 0.0, 1e4, min_open=True),
    ParamSpec("observer_pole_skew", 100.0, "1/s",
              "pole of the bridge skew disturbance observer", 0.0, 1e4, min_open=True),
    ParamSpec("observer_limit_y", 5000.0, "N", "clamp of the trolley disturbance estimate",
              0.0, 1e7),
    ParamSpec("observer_limit_x", 10000.0, "N", "clamp of the bridge disturbance estimate",
              0.0, 1e7),
    ParamSpec("observer_limit_skew", 5000.0, "N",
              "clamp of the skew disturbance estimate (half the drive force difference)",
              0.0, 1e7),
    ParamSpec("sync_K_p", 6.0e6, "N*m/rad",
              "synchronisation PD: proportional gain K_p,GLR on the skew angle", 0.0, 1e10),
    ParamSpec("sync_K_d", 6.0e5, "N*m*s/rad",
              "synchronisation PD: derivative gain K_d,GLR on the skew rate", 0.0, 1e9),
    ParamSpec("k_hoist", 8.0, "1/s", "hoist rope-length feedback gain", 0.0, 1e3),
    ParamSpec("k_hoist_i", 16.0, "1/s2", "hoist rope-length integral gain", 0.0, 1e5),
    ParamSpec("hoist_integral_limit", 0.05, "m/s",
              "clamp of the hoist integral term (anti-windup)", 0.0, 10.0),
    ParamSpec("v_hoist_max", 0.5, "m/s", "limit of the hoist speed command", 0.0, 10.0,
              min_open=True),
    ParamSpec("F_trolley_max", 2.0e4, "N", "force limit of the trolley drive", 0.0, 1e7,
              min_open=True),
    ParamSpec("F_bridge_max", 4.0e4, "N", "force limit of each bridge drive", 0.0, 1e7,
              min_open=True),
    ParamSpec("Ts", 1e-3, "s", "controller sample time (outputs are held between samples)",
              1e-5, 1.0),
    ParamSpec("workspace_x_min", 0.0, "m", "runway start: smallest desired trolley x",
              -1e4, 1e4),
    ParamSpec("workspace_x_max", 30.0, "m", "runway end: largest desired trolley x",
              -1e4, 1e4),
    ParamSpec("workspace_y_margin", 0.05, "m",
              "desired trolley y must stay within ±(l_bridge/2 − margin)", 0.0, 10.0),
    ParamSpec("workspace_l_rope_min", 0.3, "m", "shortest desired rope length accepted",
              0.0, 100.0),
    ParamSpec("workspace_l_rope_max", 5.5, "m", "longest desired rope length accepted",
              0.0, 100.0),
)

#: Every parameter of the controller (FMU parameters, config checking, docs).
CONTROLLER_PARAMS: tuple[ParamSpec, ...] = (
    _MODEL_PARAMS + _SCHEDULING_PARAMS + tuple(CONTROL_DESIGN_PARAMS) + _LOOP_PARAMS
)

# Plausible ranges (VarSpec.min/max): generous bounds no crane of the parameter ranges can
# leave; a value beyond them is a broken sensor or a wrong connection, and commanding full
# force on it would be worse than stopping (the FMU refuses it with an error).
_POS, _SPEED, _RATE = 2.0e4, 50.0, 50.0
_MEASUREMENTS: tuple[VarSpec, ...] = (
    VarSpec("y_trolley", "m", "measured trolley position on the bridge", 0.0, -100.0, 100.0),
    VarSpec("v_trolley", "m/s", "measured trolley velocity", 0.0, -_SPEED, _SPEED),
    VarSpec("x_bridge_right", "m", "measured position of the right bridge drive", 0.0,
            -_POS, _POS),
    VarSpec("x_bridge_left", "m", "measured position of the left bridge drive", 0.0,
            -_POS, _POS),
    VarSpec("v_bridge_right", "m/s", "measured velocity of the right bridge drive", 0.0,
            -_SPEED, _SPEED),
    VarSpec("v_bridge_left", "m/s", "measured velocity of the left bridge drive", 0.0,
            -_SPEED, _SPEED),
    VarSpec("l_rope", "m", "measured rope length", 2.0, 0.0, 200.0),
    VarSpec("v_rope", "m/s", "measured rope speed", 0.0, -_SPEED, _SPEED),
    VarSpec("phi_x", "rad", "measured rope angle phi_x", 0.0, -0.5 * math.pi, 0.5 * math.pi),
    VarSpec("phi_y", "rad", "measured rope angle phi_y", 0.0, -0.5 * math.pi, 0.5 * math.pi),
    VarSpec("omega_x", "rad/s", "measured rate of phi_x", 0.0, -_RATE, _RATE),
    VarSpec("omega_y", "rad/s", "measured rate of phi_y", 0.0, -_RATE, _RATE),
    VarSpec("F_rope", "N", "measured rope force (load cell)", 2100.0 * 9.81, -1.0e5, 1.0e7),
)
_DERIV_UNITS = ("m", "m/s", "m/s2", "m/s3", "m/s4")
#: Plausible bound of the reference and its derivatives 0..4 (the workspace check of the
#: desired state refuses positions long before; these catch broken signals).
_REF_BOUNDS = (_POS, 100.0, 1.0e3, 1.0e4, 1.0e6)
_REFERENCES: tuple[VarSpec, ...] = tuple(
    VarSpec(f"{a}_ref{'' if k == 0 else f'_d{k}'}", _DERIV_UNITS[k],
            f"desired load {a} position" + ("" if k == 0 else f", derivative {k}"),
            -2.0 if (a == "z" and k == 0) else 0.0, -_REF_BOUNDS[k], _REF_BOUNDS[k])
    for a in ("x", "y", "z") for k in range(5)
)
CONTROLLER_INPUTS: tuple[VarSpec, ...] = _MEASUREMENTS + _REFERENCES

_AXIS_DIAG = (
    ("u_pbc", "IDA-PBC feedback force (eqs. 22, 23)"),
    ("u_id", "inverse-dynamics feedforward force"),
    ("u_ffc", "friction feedforward force"),
    ("u_ff", "PBC feedforward force (cancels u_pbc on the trajectory)"),
    ("u_dc", "disturbance compensation force (observer)"),
    ("F_dist_hat", "estimated total friction/disturbance force (model + observer)"),
)
CONTROLLER_OUTPUTS: tuple[VarSpec, ...] = (
    VarSpec("F_trolley", "N", "trolley drive force command"),
    VarSpec("F_bridge_right", "N", "right bridge drive force command"),
    VarSpec("F_bridge_left", "N", "left bridge drive force command"),
    VarSpec("v_hoist_ref", "m/s", "hoist rope-speed command (positive pays rope out)"),
    *(VarSpec(f"{n}_{a}", "N", f"{a}-axis {d}") for a in ("x", "y") for n, d in _AXIS_DIAG),
    VarSpec("m_load_hat", "kg", "estimated load mass (scheduling variable)"),
    VarSpec("skew", "m", "bridge skew x_bridge_left - x_bridge_right"),
    VarSpec("m_phi", "N*m", "bridge yaw torque command (sync PD + yaw feedforward)"),
    VarSpec("F_dist_hat_skew", "N", "observed skew disturbance (half drive force difference)"),
    VarSpec("x_trolley_d", "m", "desired trolley x position (state transformation)"),
    VarSpec("y_trolley_d", "m", "desired trolley y position (state transformation)"),
    VarSpec("l_rope_d", "m", "desired rope length (state transformation)"),
    VarSpec("phi_x_d", "rad", "desired rope angle phi_x"),
    VarSpec("phi_y_d", "rad", "desired rope angle phi_y"),
)

_FORCE_OUTPUTS = ("F_trolley", "F_bridge_right", "F_bridge_left")


def _clamp(v: float, lim: float) -> float:
    return max(-lim, min(lim, v))


class CraneController:
    """Gain-scheduled IDA-PBC trajectory controller of the crane (module docstring).

    Args:
        **params: Values for :data:`CONTROLLER_PARAMS` (SI units); others keep defaults.

    Raises:
        ParameterError: a parameter outside its range or inconsistent ranges.
        DesignConditionError: the design parameters break an IDA-PBC design condition at
            some scheduled operating point of either axis.
    """

    def __init__(self, **params: float) -> None:
        p = validate(CONTROLLER_PARAMS, params, owner="CraneController")
        self.p = p
        for lo, hi, unit in (("m_load_min", "m_load_max", "kg"),
                             ("l_rope_min", "l_rope_max", "m"),
                             ("workspace_x_min", "workspace_x_max", "m"),
                             ("workspace_l_rope_min", "workspace_l_rope_max", "m")):
            if not p[lo] < p[hi]:
                raise ParameterError(
                    f"parameter '{lo}' = {p[lo]:g} {unit} must be smaller than '{hi}' = "
                    f"{p[hi]:g} {unit}")
        if not p["workspace_y_margin"] < 0.5 * p["l_bridge"]:
            raise ParameterError(
                f"parameter 'workspace_y_margin' = {p['workspace_y_margin']:g} m must be below "
                f"l_bridge/2 = {0.5 * p['l_bridge']:g} m")
        self.g = p["g"]
        self.m_k = p["m_trolley"]
        self.m_b = p["m_bridge"]
        self.l_b = p["l_bridge"]
        design = {s.name: p[s.name] for s in CONTROL_DESIGN_PARAMS}
        ranges = {"m_load_range": (p["m_load_min"], p["m_load_max"]),
                  "l_rope_range": (p["l_rope_min"], p["l_rope_max"]), "g": self.g}
        # GainSchedule checks the design conditions on its grid at construction.
        used = "; design parameters in use: " + ", ".join(
            f"{s.name} = {p[s.name]:g} (allowed {s.range_text()})" for s in CONTROL_DESIGN_PARAMS)
        try:
            self.sched_y = GainSchedule(self.m_k, **ranges, **design)
        except DesignConditionError as exc:
            raise DesignConditionError(
                f"CraneController y-axis (trolley): {exc}{used}") from None
        try:
            self.sched_x = GainSchedule(self.m_b + self.m_k, **ranges, **design)
        except DesignConditionError as exc:
            raise DesignConditionError(
                f"CraneController x-axis (bridge + trolley): {exc}{used}") from None
        self._fric = {d: self._friction_params(p, d)
                      for d in ("trolley", "bridge_right", "bridge_left")}
        # Positional argument tuples of friction_force per drive (the per-sample calls).
        self._fric_args = {d: tuple(f.values()) for d, f in self._fric.items()}
        self.obs_y = DisturbanceObserver(p["observer_pole_y"], p["observer_limit_y"])
        self.obs_c = DisturbanceObserver(p["observer_pole_x"], p["observer_limit_x"])
        self.obs_d = DisturbanceObserver(p["observer_pole_skew"], p["observer_limit_skew"])
        self.mass = LoadMassEstimator(p["m_load_tau"], p["m_load_min"], p["m_load_max"], self.g)
        self.hoist = HoistController(p["k_hoist"], p["k_hoist_i"], p["model_T_hoist"],
                                     p["v_hoist_max"], p["hoist_integral_limit"])
        self._held: dict[str, float] = {}
        self._since = 0.0
        # What acted over the last step (for the observers): limited forces, their friction
        # feedforward parts and the rope-force terms at the last sample.
        self._last = {"F_y": 0.0, "F_r": 0.0, "F_l": 0.0, "ffc_y": 0.0, "ffc_r": 0.0,
                      "ffc_l": 0.0, "T_y": 0.0, "T_x": 0.0, "Q_d": 0.0}

    @staticmethod
    def _friction_params(p: Mapping[str, float], drive: str) -> dict[str, float]:
        pre = f"model_friction_{drive}"
        return {"coulomb": p[f"{pre}_coulomb"], "viscous": p[f"{pre}_viscous"],
                "stribeck": p[f"{pre}_stribeck"], "v_stribeck": p[f"{pre}_v_stribeck"],
                "v_smooth": p["model_friction_v_smooth"]}

    def friction_model(self, drive: str, v: float) -> float:
        """The controller's friction model of ``drive`` at velocity ``v`` (m/s), in N."""
        return friction_force(v, *self._fric_args[drive])

    # -- public API ---------------------------------------------------------------------

    def initial_outputs(self, inputs: Mapping[str, float], t0: float = 0.0) -> dict[str, float]:
        """Outputs at the start time ``t0`` (s, for messages); (re)initialises observers, the
        mass estimate and the hoist integral from ``inputs``."""
        ds = self._desired(t0, inputs)
        self.mass.reset(inputs["F_rope"], ds.a_load)
        p_c, p_d = self._momenta(inputs)
        self.obs_y.reset(self.m_k * inputs["v_trolley"])
        self.obs_c.reset(p_c)
        self.obs_d.reset(p_d)
        self._since = 0.0
        self.hoist.v_int = 0.0
        self._held = self._sample(t0, 0.0, inputs, ds, self._rope_terms(inputs))
        return dict(self._held)

    def step(self, t: float, h: float, inputs: Mapping[str, float]) -> dict[str, float]:
        """One communication step: ``inputs`` are valid at ``t + h`` (s); the returned
        commands act from ``t + h`` until the next call. A new sample is computed once
        ``Ts`` has elapsed since the last one; otherwise the held outputs are returned."""
        if not self._held:
            return self.initial_outputs(inputs, t + h)
        self._since += h
        if self._since < self.p["Ts"] * (1.0 - 1e-9):
            return dict(self._held)
        dt, self._since = self._since, 0.0
        tau = t + h
        ds = self._desired(tau, inputs)
        self.mass.update(dt, inputs["F_rope"], ds.a_load)
        rope = self._rope_terms(inputs)
        self._update_observers(dt, inputs, rope)
        self._held = self._sample(tau, dt, inputs, ds, rope)
        return dict(self._held)

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state (observers, mass filter, held outputs, step bookkeeping)."""
        return {"obs_y": self.obs_y.get_state(), "obs_c": self.obs_c.get_state(),
                "obs_d": self.obs_d.get_state(), "mass": self.mass.get_state(),
                "hoist": self.hoist.get_state(),
                "held": dict(self._held), "since": self._since, "last": dict(self._last)}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        self.obs_y.set_state(state["obs_y"])
        self.obs_c.set_state(state["obs_c"])
        self.obs_d.set_state(state["obs_d"])
        self.mass.set_state(state["mass"])
        self.hoist.set_state(state["hoist"])
        self._held = {k: float(v) for k, v in state["held"].items()}
        self._since = float(state["since"])
        self._last = {k: float(v) for k, v in state["last"].items()}

    # -- internals ----------------------------------------------------------------------

    def _momenta(self, m: Mapping[str, float]) -> tuple[float, float]:
        return bridge.bridge_momenta(self.m_b, self.m_k, m["v_bridge_right"],
                                     m["v_bridge_left"], m["y_trolley"], self.l_b)

    def _rope_terms(self, m: Mapping[str, float]) -> tuple[float, float, float]:
        """Known forces on trolley/bridge besides the drives, N: rope force on the trolley in
        y and x (interface angle definitions) and the skew-coordinate force
        ``s T_x + ∂T/∂x_d`` (:func:`.bridge.bridge_momenta`)."""
        F, px, py = m["F_rope"], m["phi_x"], m["phi_y"]
        y, v_y = m["y_trolley"], m["v_trolley"]
        t_x = F * math.sin(px) * math.cos(py)
        v_xk = bridge.trolley_x_rate(m["x_bridge_right"], m["x_bridge_left"],
                                     m["v_bridge_right"], m["v_bridge_left"], y, v_y, self.l_b)
        q_d = t_x * y / self.l_b + bridge.skew_coupling_force(self.m_k, v_xk, v_y, self.l_b)
        return F * math.sin(py), t_x, q_d

    def _update_observers(self, dt: float, m: Mapping[str, float],
                          rope: tuple[float, float, float]) -> None:
        t_y, t_x, q_d = rope  # _rope_terms(m)
        last = self._last
        # Mean generalised forces over the step: forces held, rope terms trapezoidal.
        u_y = last["F_y"] - last["ffc_y"] + 0.5 * (last["T_y"] + t_y)
        u_c = (last["F_r"] + last["F_l"] - last["ffc_r"] - last["ffc_l"]
               + 0.5 * (last["T_x"] + t_x))
        u_d = (0.5 * (last["F_l"] - last["F_r"]) - 0.5 * (last["ffc_l"] - last["ffc_r"])
               + 0.5 * (last["Q_d"] + q_d))
        p_c, p_d = self._momenta(m)
        self.obs_y.update(dt, self.m_k * m["v_trolley"], u_y)
        self.obs_c.update(dt, p_c, u_c)
        self.obs_d.update(dt, p_d, u_d)

    def _check_measurements(self, t: float, m: Mapping[str, float]) -> None:
        """Refuse measurements the design model cannot describe (InputError with the time)."""
        half_pi = 0.5 * math.pi
        if (0.0 < m["l_rope"] < 1e3 and -1e7 < m["F_rope"] < 1e7
                and -half_pi < m["phi_x"] < half_pi and -half_pi < m["phi_y"] < half_pi):
            return  # fast accept (every sample); the loop names the culprit
        for name, lo, hi, unit in (("l_rope", 0.0, 1e3, "m"), ("F_rope", -1e7, 1e7, "N"),
                                   ("phi_x", -0.5 * math.pi, 0.5 * math.pi, "rad"),
                                   ("phi_y", -0.5 * math.pi, 0.5 * math.pi, "rad")):
            v = m[name]
            if not lo < v < hi:  # also refuses NaN
                raise InputError(f"input '{name}' = {v!r} {unit} at t = {t:.6g} s is outside "
                                 f"({lo:g}, {hi:g}) {unit}")

    def _desired(self, t: float, m: Mapping[str, float]) -> DesiredState:
        self._check_measurements(t, m)
        try:
            ds = state_transformation(m, self.g)
        except ValueError as exc:
            raise TrajectoryError(f"reference at t = {t:.6g} s refused: {exc}") from None
        p = self.p
        y_lim = 0.5 * self.l_b - p["workspace_y_margin"]
        if (p["workspace_x_min"] <= ds.x_k.d0 <= p["workspace_x_max"]
                and -y_lim <= ds.y_k.d0 <= y_lim
                and p["workspace_l_rope_min"] <= ds.l.d0 <= p["workspace_l_rope_max"]):
            return ds  # fast accept (every sample); the loop names the culprit
        for name, v, lo, hi in (
            ("desired trolley x (from x_ref)", ds.x_k.d0, p["workspace_x_min"],
             p["workspace_x_max"]),
            ("desired trolley y (from y_ref)", ds.y_k.d0, -y_lim, y_lim),
            ("desired rope length (from z_ref)", ds.l.d0, p["workspace_l_rope_min"],
             p["workspace_l_rope_max"]),
        ):
            if not lo <= v <= hi:
                raise TrajectoryError(
                    f"reference at t = {t:.6g} s leaves the workspace: {name} = {v:.6g} m, "
                    f"allowed [{lo:g}, {hi:g}] m")
        return ds

    def _sample(self, t: float, dt: float, m: Mapping[str, float], ds: DesiredState,
                rope: tuple[float, float, float]) -> dict[str, float]:
        p = self.p
        m_l = self.mass.m_hat
        l_s = min(p["l_rope_max"], max(p["l_rope_min"], m["l_rope"]))
        g_y = self.sched_y.gains(m_l, l_s)
        g_x = self.sched_x.gains(m_l, l_s)
        mod_y = AxisModel(self.m_k, m_l, l_s, self.g)
        mod_x = AxisModel(self.m_b + self.m_k, m_l, l_s, self.g)
        # The message is only formatted when a condition fails (this runs every sample).
        for axis, mod, gains in (("y", mod_y, g_y), ("x", mod_x, g_x)):
            if not design_conditions_hold(mod, gains):
                check_design_conditions(
                    mod, gains, where=f"{axis}-axis, operating point in use at t = {t:.6g} s")
        law_y = PbcLaw(mod_y, g_y)
        law_x = PbcLaw(mod_x, g_x)

        # y-axis (trolley).
        y, v_y = m["y_trolley"], m["v_trolley"]
        upbc_y = law_y.u(y, m["phi_y"], v_y, m["omega_y"], ds.y_k.d0, ds.phi_y.d0)
        uff_y = u_ff(mod_y, g_y, ds.y_k, ds.phi_y, law=law_y)
        uid_y = inverse_dynamics_y(self.m_k, m_l, ds.y_k.d2, ds.a_load[1])
        uffc_y = self.friction_model("trolley", ds.y_k.d1)
        udc_y = self.obs_y.d_hat
        F_y = _clamp(upbc_y + uff_y + uid_y + uffc_y + udc_y, p["F_trolley_max"])

        # x-axis (bridge + trolley), x_k from eq. (26).
        xr, xl = m["x_bridge_right"], m["x_bridge_left"]
        vr, vl = m["v_bridge_right"], m["v_bridge_left"]
        x_k = bridge.trolley_x(xr, xl, y, self.l_b)
        v_xk = bridge.trolley_x_rate(xr, xl, vr, vl, y, v_y, self.l_b)
        upbc_x = law_x.u(x_k, m["phi_x"], v_xk, m["omega_x"], ds.x_k.d0, ds.phi_x.d0)
        uff_x = u_ff(mod_x, g_x, ds.x_k, ds.phi_x, law=law_x)
        uid_x = inverse_dynamics_x(self.m_b, self.m_k, m_l, ds.x_k.d2, ds.a_load[0])
        ffc_r = self.friction_model("bridge_right", ds.x_k.d1)
        ffc_l = self.friction_model("bridge_left", ds.x_k.d1)
        skew = xl - xr
        m_phi = (bridge.sync_pd(skew / self.l_b, (vl - vr) / self.l_b, p["sync_K_p"],
                                p["sync_K_d"])
                 + yaw_torque_feedforward(self.m_k, m_l, y, ds.x_k.d2, ds.a_load[0]))
        u_r, u_l = bridge.force_split(upbc_x + uff_x + uid_x, m_phi, self.l_b)
        # Observed disturbances of centre (sum) and skew (half difference) -> per drive.
        d_c, d_d = self.obs_c.d_hat, self.obs_d.d_hat
        F_r = _clamp(u_r + ffc_r + 0.5 * d_c - d_d, p["F_bridge_max"])
        F_l = _clamp(u_l + ffc_l + 0.5 * d_c + d_d, p["F_bridge_max"])

        # Hoist along the exact desired rope length.
        v_h = self.hoist.command(dt, ds.l.d0, ds.l.d1, ds.l.d2, m["l_rope"])

        t_y, t_x, q_d = rope
        self._last = {"F_y": F_y, "F_r": F_r, "F_l": F_l, "ffc_y": uffc_y, "ffc_r": ffc_r,
                      "ffc_l": ffc_l, "T_y": t_y, "T_x": t_x, "Q_d": q_d}
        out = {
            "F_trolley": F_y, "F_bridge_right": F_r, "F_bridge_left": F_l, "v_hoist_ref": v_h,
            "u_pbc_x": upbc_x, "u_id_x": uid_x, "u_ffc_x": ffc_r + ffc_l, "u_ff_x": uff_x,
            "u_dc_x": d_c, "F_dist_hat_x": ffc_r + ffc_l + d_c,
            "u_pbc_y": upbc_y, "u_id_y": uid_y, "u_ffc_y": uffc_y, "u_ff_y": uff_y,
            "u_dc_y": udc_y, "F_dist_hat_y": uffc_y + udc_y,
            "m_load_hat": m_l, "skew": skew, "m_phi": m_phi, "F_dist_hat_skew": d_d,
            "x_trolley_d": ds.x_k.d0, "y_trolley_d": ds.y_k.d0, "l_rope_d": ds.l.d0,
            "phi_x_d": ds.phi_x.d0, "phi_y_d": ds.phi_y.d0,
        }
        # One finite sum means every term is finite (NaN/inf propagate); the loop only
        # runs to name the culprit.
        if math.isfinite(sum(out.values())):
            return out
        for name, v in out.items():
            if not math.isfinite(v):
                raise InputError(f"controller output '{name}' = {v!r} at t = {t:.6g} s is not "
                                 "finite (check the inputs)")
        return out
