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
8. Force limits per drive (``F_trolley_max``, ``F_bridge_max``; set them to the drives'
   own limits); the bridge keeps its synchronising force difference when the limit bites
   (:func:`.bridge.limit_forces`). Anti-windup: the observers are fed the limited forces
   (what the drives deliver), so a limit that bites is not mistaken for a disturbance,
   and they clamp their estimates; the hoist integral stops while its command saturates.
   The IDA-PBC law itself has no integrating part.

Real-crane extensions (each off by default):

* Measurement latency ``measurement_delay`` = τ (:mod:`.prediction`): the observers and
  the mass estimate work on the delayed measurements with the mean forces that acted over
  the same delayed interval; the control law (steps 3–7) runs on the state predicted over
  τ with the design model and the commands sent since.
* Force on the load (``observer_pole_load`` > 0): a reduced-order observer on the load's
  horizontal momentum, ``m̂_l v̇_l = −T e_h + F_e`` (``v_l`` from the measured trolley
  velocity, rope length, angles and rates, ``T`` the measured rope force;
  :class:`.load_force.LoadForceObserver`, d = −F_e). The mass estimate is held over each
  step: it ripples with the rope's bounce, and differencing ``m̂_l v_l`` would read that
  ripple times the load's speed as a force (fed back, a loop at the bounce). The
  estimate F̂_e enters the flat output as an acceleration offset,
  ``ẍ_l,d → ẍ_l,d − F̂_e,x/m̂_l`` (likewise y): the state transformation then tilts
  the desired rope so that its horizontal pull balances F̂_e, and the inverse dynamics
  ``m_l ẍ_l,d`` lose the part the force supplies. A constant force on the load then
  leaves no steady-state error.
  Its measurements are made consistent with a lagging angle sensor
  (``model_angle_sensor_lag``), and the friction feedforward runs at the planned speed
  without the lean against F̂ (whose rate would flip it at rest).
* Coulomb form of the friction observers (``axis_observer_coulomb``,
  ``skew_observer_coulomb``, :class:`.observer.CoulombForm`): the estimate flips with
  the direction of motion, as the friction it stands for does.
* Elastic rope (``model_rope_EA`` > 0): the load distance is taken as
  ``l_rope (1 + F_rope/EA)`` (static stretch), so the hoist lowers the load to the
  desired height and not the unstretched rope. With ``rope_EA_adapt`` the EA of the
  stretch is estimated from the bounce in the measured rope force (:mod:`.rope`).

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

from ..drive import DriveModel
from ..errors import DesignConditionError, InputError, ParameterError, TrajectoryError
from ..friction import friction_force
from ..params import validate
from . import bridge
from .controller_params import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, CONTROLLER_PARAMS
from .feedforward import (
    DesiredState,
    inverse_dynamics_x,
    inverse_dynamics_y,
    state_transformation,
    u_ff,
    yaw_torque_feedforward,
)
from .hoist import HoistController
from .load_force import LoadForceObserver
from .observer import CoulombForm, DisturbanceObserver, LoadMassEstimator
from .pbc import AxisModel, PbcLaw, check_design_conditions, design_conditions_hold
from .prediction import CommandHistory, predict
from .rope import rope_estimator
from .scheduling import CONTROL_DESIGN_PARAMS, GainSchedule

__all__ = ["CONTROLLER_INPUTS", "CONTROLLER_OUTPUTS", "CONTROLLER_PARAMS", "CraneController"]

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
        #: Observers whose estimate is used in Coulomb form (trolley "y", centre "c",
        #: skew "d").
        keys = ("y", "c") * (p["axis_observer_coulomb"] != 0.0) + ("d",) * (
            p["skew_observer_coulomb"] != 0.0)
        self.coulomb = {k: CoulombForm(p["model_friction_v_smooth"]) for k in keys}
        self.mass = LoadMassEstimator(p["m_load_tau"], p["m_load_min"], p["m_load_max"], self.g)
        self.hoist = HoistController(p["k_hoist"], p["k_hoist_i"], p["model_T_hoist"],
                                     p["v_hoist_max"], p["hoist_integral_limit"])
        self._held: dict[str, float] = {}
        self._since = 0.0
        # What acted over the last step (for the observers): limited forces, their friction
        # feedforward parts and the rope-force terms at the last sample.
        self._last = {"F_y": 0.0, "F_r": 0.0, "F_l": 0.0, "ffc_y": 0.0, "ffc_r": 0.0,
                      "ffc_l": 0.0, "T_y": 0.0, "T_x": 0.0, "Q_d": 0.0}
        self.tau = p["measurement_delay"]
        #: Commands with the times they act from (latency compensation only).
        self.history = CommandHistory(self.tau + 2.0 * p["Ts"] + 1.0)
        self.load_obs = p["observer_pole_load"] > 0.0
        #: Observer of the force on the load (built when off too: its state is part of
        #: the controller's state either way).
        self.load = LoadForceObserver(p["observer_pole_load"] if self.load_obs else 1.0,
                                      p["observer_limit_load"], p["load_force_filter_pole"],
                                      p["model_angle_sensor_lag"], self.l_b)
        #: EA of the stretch model [N]: model_rope_EA or its online estimate.
        self.rope_EA = p["model_rope_EA"]
        self.rope_est = rope_estimator(p)
        #: Trolley speed (x, y) of the desired state's lean against F̂ [m/s].
        self._lean_rate = (0.0, 0.0)
        #: Tension the rope stretch is computed from (desired tension of the last sample) [N].
        self._T_rope = 0.0
        self.drives: dict[str, DriveModel] = {}
        if p["model_T_drive"] > 0.0 or p["model_T_dead"] > 0.0:
            self.drives = {k: DriveModel(T_drive=p["model_T_drive"], T_dead=p["model_T_dead"],
                                         F_max=lim, dF_max=1e9)
                           for k, lim in (("F_y", p["F_trolley_max"]),
                                          ("F_r", p["F_bridge_max"]),
                                          ("F_l", p["F_bridge_max"]))}
        self._dt_last = p["Ts"]

    @staticmethod
    def _friction_params(p: Mapping[str, float], drive: str) -> dict[str, float]:
        pre = f"model_friction_{drive}"
        return {"coulomb": p[f"{pre}_coulomb"], "viscous": p[f"{pre}_viscous"],
                "stribeck": p[f"{pre}_stribeck"], "v_stribeck": p[f"{pre}_v_stribeck"],
                "v_smooth": p["model_friction_v_smooth"]}

    def _observed(self, key: str, obs: DisturbanceObserver, v: float) -> float:
        """Disturbance [N] to compensate at the speed ``v`` (m/s): the estimate of ``obs``
        or, in Coulomb form, :meth:`.observer.CoulombForm.value`."""
        return self.coulomb[key].value(v) if key in self.coulomb else obs.d_hat

    def friction_model(self, drive: str, v: float) -> float:
        """The controller's friction model of ``drive`` at velocity ``v`` (m/s), in N."""
        return friction_force(v, *self._fric_args[drive])

    # -- public API ---------------------------------------------------------------------

    def initial_outputs(self, inputs: Mapping[str, float], t0: float = 0.0) -> dict[str, float]:
        """Outputs at the start time ``t0`` (s, for messages); (re)initialises observers, the
        mass estimate and the hoist integral from ``inputs``."""
        self._T_rope = inputs["F_rope"]
        inputs = self._effective_rope(inputs, 0.0)
        ds = self._desired(t0, inputs)
        self.mass.reset(inputs["F_rope"], ds.a_load)
        p_c, p_d = self._momenta(inputs)
        self.obs_y.reset(self.m_k * inputs["v_trolley"])
        self.obs_c.reset(p_c)
        self.obs_d.reset(p_d)
        for c in self.coulomb.values():
            c.c = 0.0
        if self.load_obs:
            self.load.reset(inputs)
        self._since = 0.0
        self.hoist.v_int = 0.0
        self.history.entries = []
        for d in self.drives.values():
            d.set_state({"F": 0.0, "line": [[None, 0.0]]})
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
        self._dt_last = dt
        tau = t + h
        m = self._effective_rope(inputs, dt)
        ds = self._desired(tau, m)
        if self.tau > 0.0:
            # Measurements of tau - delay: the desired acceleration and the forces of then.
            past = self.history.mean(tau - self.tau - dt, tau - self.tau)
            self.mass.update(dt, m["F_rope"], (past["a_x"], past["a_y"], past["a_z"]))
        else:
            past = None
            self.mass.update(dt, m["F_rope"], ds.a_load)
        rope = self._rope_terms(m)
        self._update_observers(dt, m, rope, past)
        if self.tau > 0.0:
            m = predict(m, self.history.segments(tau - self.tau, tau), m_k=self.m_k,
                        m_b=self.m_b, l_b=self.l_b, m_l=self.mass.m_hat, g=self.g,
                        T_h=self.p["model_T_hoist"], d_y=self.obs_y.d_hat,
                        d_c=self.obs_c.d_hat, F_load=self.load_force_hat())
        self._held = self._sample(tau, dt, m, ds, rope)
        return dict(self._held)

    def load_force_hat(self) -> tuple[float, float]:
        """Estimated horizontal force on the load (x, y) in N (0 without its observer)."""
        if not self.load_obs:
            return 0.0, 0.0
        return self.load.force()

    def get_state(self) -> dict[str, Any]:
        """JSON-able hidden state (observers, mass filter, held outputs, step bookkeeping)."""
        return {"obs_y": self.obs_y.get_state(), "obs_c": self.obs_c.get_state(),
                "obs_d": self.obs_d.get_state(), "mass": self.mass.get_state(),
                "coulomb": {k: c.c for k, c in self.coulomb.items()},
                "hoist": self.hoist.get_state(),
                "held": dict(self._held), "since": self._since, "last": dict(self._last),
                **self.load.get_state(), "history": self.history.get_state(),
                "T_rope": self._T_rope, "dt_last": self._dt_last,
                "drives": {k: d.get_state() for k, d in self.drives.items()},
                "rope_est": None if self.rope_est is None else self.rope_est.get_state()}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        self.obs_y.set_state(state["obs_y"])
        self.obs_c.set_state(state["obs_c"])
        self.obs_d.set_state(state["obs_d"])
        for k, c in self.coulomb.items():
            c.c = float(state["coulomb"][k])
        self.mass.set_state(state["mass"])
        self.hoist.set_state(state["hoist"])
        self._held = {k: float(v) for k, v in state["held"].items()}
        self._since = float(state["since"])
        self._last = {k: float(v) for k, v in state["last"].items()}
        self.load.set_state(state)
        self.history.set_state(state["history"])
        self._T_rope = float(state["T_rope"])
        self._dt_last = float(state["dt_last"])
        for k, d in self.drives.items():
            d.set_state(state["drives"][k])
        if self.rope_est is not None:
            self.rope_est.set_state(state["rope_est"])
            self.rope_EA = self.rope_est.EA_hat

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

    def _drive_mean(self, key: str, t: float, F_cmd: float) -> float:
        """Mean force [N] the modelled drive ``key`` delivers over the next sample period
        (the last one, s) for the command ``F_cmd`` [N] (trapezoid of its ends)."""
        d = self.drives[key]
        F0 = d.F
        return 0.5 * (F0 + d.step(t, self._dt_last if self._dt_last > 0.0 else self.p["Ts"],
                                  F_cmd))

    def _effective_rope(self, m: Mapping[str, float], dt: float) -> Mapping[str, float]:
        """With a rope model (``model_rope_EA`` > 0): the load distance ``l_rope (1 + T/EA)``
        in place of the measured (unstretched) rope length, with ``T`` the desired rope
        tension ``m̂_l |a_l,d − g_vec|`` of the last sample (smooth: the measured force
        carries the bounce, which would shake the hoist and the gain schedule). With
        ``rope_EA_adapt``, EA and T are the estimator's (:mod:`.rope`), first updated from
        the sample ``m`` taken ``dt`` s after the last (0: reset to the model)."""
        if self.rope_EA <= 0.0:
            return m
        T = self._T_rope
        if self.rope_est is not None:
            if dt > 0.0:
                self.rope_est.update(dt, m["F_rope"], T, m["l_rope"], self.mass.m_hat)
            else:
                self.rope_est.reset(T)
            self.rope_EA, T = self.rope_est.EA_hat, self.rope_est.T_smooth
        out = dict(m)
        out["l_rope"] = m["l_rope"] * (1.0 + max(T, 0.0) / self.rope_EA)
        return out

    def _update_observers(self, dt: float, m: Mapping[str, float],
                          rope: tuple[float, float, float],
                          past: Mapping[str, float] | None = None) -> None:
        """Observer updates over the last ``dt`` s; ``past``: the mean forces over the
        delayed interval the measurements ``m`` close (latency compensation)."""
        t_y, t_x, q_d = rope  # _rope_terms(m)
        last = self._last
        if past is not None:
            last = {**last, **{k: past[k] for k in ("F_y", "F_r", "F_l", "ffc_y", "ffc_r",
                                                    "ffc_l")}}
        if self.load_obs:
            self.load.update(dt, m, self.mass.m_hat)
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
        v_c = 0.5 * (m["v_bridge_right"] + m["v_bridge_left"])
        for k, obs, v in (("y", self.obs_y, m["v_trolley"]), ("c", self.obs_c, v_c),
                          ("d", self.obs_d, v_c)):
            if k in self.coulomb:
                self.coulomb[k].update(dt, obs, v)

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
            if self.load_obs:
                k = 1.0 / self.mass.m_hat
                fx, fy = self.load.filtered
                # Trolley speed of the lean, −z (dF̂/dt/m̂_l)/(z̈ + g) per axis (m/s; see
                # the friction feedforward in _sample).
                c = -m["z_ref"] * k / (m["z_ref_d2"] + self.g)
                self._lean_rate = (c * fx[1], c * fy[1])
                # Value and rate: the filtered acceleration would carry the estimate's
                # noise times the filter pole squared into the drive forces.
                ds = state_transformation(m, self.g, ((k * fx[0], k * fx[1], 0.0),
                                                      (k * fy[0], k * fy[1], 0.0)))
            else:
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
        # Friction feedforward at the planned speed: without the lean against the estimated
        # load force, whose rate (its estimate's noise) would flip the Coulomb term at
        # standstill (ẏ_k,d holds −l/(m̂_l g) dF̂/dt, eq. 24 with the offset).
        v_fx, v_fy = ds.x_k.d1, ds.y_k.d1
        if self.load_obs:
            v_fx += self._lean_rate[0]
            v_fy += self._lean_rate[1]
        uffc_y = self.friction_model("trolley", v_fy)
        udc_y = self._observed("y", self.obs_y, m["v_trolley"])
        F_y = _clamp(upbc_y + uff_y + uid_y + uffc_y + udc_y, p["F_trolley_max"])

        # x-axis (bridge + trolley), x_k from eq. (26).
        xr, xl = m["x_bridge_right"], m["x_bridge_left"]
        vr, vl = m["v_bridge_right"], m["v_bridge_left"]
        x_k = bridge.trolley_x(xr, xl, y, self.l_b)
        v_xk = bridge.trolley_x_rate(xr, xl, vr, vl, y, v_y, self.l_b)
        upbc_x = law_x.u(x_k, m["phi_x"], v_xk, m["omega_x"], ds.x_k.d0, ds.phi_x.d0)
        uff_x = u_ff(mod_x, g_x, ds.x_k, ds.phi_x, law=law_x)
        uid_x = inverse_dynamics_x(self.m_b, self.m_k, m_l, ds.x_k.d2, ds.a_load[0])
        ffc_r = self.friction_model("bridge_right", v_fx)
        ffc_l = self.friction_model("bridge_left", v_fx)
        skew = xl - xr
        m_phi = (bridge.sync_pd(skew / self.l_b, (vl - vr) / self.l_b, p["sync_K_p"],
                                p["sync_K_d"])
                 + yaw_torque_feedforward(self.m_k, m_l, y, ds.x_k.d2, ds.a_load[0]))
        u_r, u_l = bridge.force_split(upbc_x + uff_x + uid_x, m_phi, self.l_b)
        # Observed disturbances of centre (sum) and skew (half difference) -> per drive.
        d_c = self._observed("c", self.obs_c, 0.5 * (vr + vl))
        d_d = self._observed("d", self.obs_d, 0.5 * (vr + vl))
        F_r, F_l = bridge.limit_forces(u_r + ffc_r + 0.5 * d_c - d_d,
                                       u_l + ffc_l + 0.5 * d_c + d_d, p["F_bridge_max"])

        # Hoist along the exact desired rope length.
        v_h = self.hoist.command(dt, ds.l.d0, ds.l.d1, ds.l.d2, m["l_rope"])

        t_y, t_x, q_d = rope
        # The forces that act until the next sample: the commands, or what the modelled
        # drives deliver of them (mean over the expected sample period).
        Fa_y, Fa_r, Fa_l = F_y, F_r, F_l
        if self.drives:
            Fa_y, Fa_r, Fa_l = (self._drive_mean(k, t, F) for k, F in
                                (("F_y", F_y), ("F_r", F_r), ("F_l", F_l)))
        if self.rope_EA > 0.0:
            ax, ay, az = ds.a_load
            self._T_rope = m_l * math.sqrt(ax * ax + ay * ay + (az + self.g) ** 2)
        self._last = {"F_y": Fa_y, "F_r": Fa_r, "F_l": Fa_l, "ffc_y": uffc_y, "ffc_r": ffc_r,
                      "ffc_l": ffc_l, "T_y": t_y, "T_x": t_x, "Q_d": q_d}
        if self.tau > 0.0:
            a_x, a_y, a_z = ds.a_load
            self.history.push(t, {"F_y": Fa_y, "F_r": Fa_r, "F_l": Fa_l, "ffc_y": uffc_y,
                                  "ffc_r": ffc_r, "ffc_l": ffc_l, "v_h": v_h, "a_x": a_x,
                                  "a_y": a_y, "a_z": a_z})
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
