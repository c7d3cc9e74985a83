"""Parameter, input and output tables of the crane controller (:mod:`.controller`).

Names and units of the inputs and the force outputs are the interface contract's
(``shared/interface.md``).
"""

from __future__ import annotations

import math

from ..friction import friction_param_specs
from ..params import ParamSpec, VarSpec
from .scheduling import CONTROL_DESIGN_PARAMS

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
    ParamSpec("skew_observer_coulomb", 0.0, "1",
              "1: the skew observer's estimate (half the drives' friction difference) is "
              "kept as a Coulomb coefficient times the smoothed sign of the bridge speed, so "
              "that it flips when the bridge reverses; 0: a force held constant", 0.0, 1.0),
    ParamSpec("axis_observer_coulomb", 0.0, "1",
              "1: the trolley and bridge-centre observers' estimates are kept as Coulomb "
              "coefficients times the smoothed sign of their speed (they flip when the "
              "drive reverses; no compensation at rest); 0: forces held constant",
              0.0, 1.0),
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
    ParamSpec("measurement_delay", 0.0, "s",
              "latency of the measurements (all of them); compensated by predicting the "
              "state over it with the controller's model and the commands sent; 0 = none",
              0.0, 0.5),
    ParamSpec("observer_pole_load", 0.0, "1/s",
              "pole of the observer of the horizontal force on the load (wind, a worker "
              "guiding it); 0 = no such observer", 0.0, 1e3),
    ParamSpec("observer_limit_load", 2000.0, "N", "clamp of the estimated force on the load",
              0.0, 1e6),
    ParamSpec("load_force_filter_pole", 20.0, "1/s",
              "double pole of the filter that gives the estimated load force its rate and "
              "acceleration (for the state transformation)", 0.1, 1e3),
    ParamSpec("model_T_drive", 0.0, "s",
              "controller model: time constant of the force drives (first-order lag); the "
              "observers and the latency prediction use the force the modelled drive "
              "delivers instead of the command; 0 (with model_T_dead 0) = ideal drives",
              0.0, 10.0),
    ParamSpec("model_T_dead", 0.0, "s", "controller model: dead time of the force drives",
              0.0, 1.0),
    ParamSpec("model_angle_sensor_lag", 0.0, "s",
              "controller model: time constant of the rope-angle sensor's first-order lag; "
              "the load-force observer passes the trolley velocities and the rope force "
              "through the same lag, so that its momentum balance stays consistent; "
              "0 = no lag", 0.0, 1.0),
    ParamSpec("model_rope_EA", 0.0, "N",
              "controller model: axial stiffness EA of the reeving (load distance taken as "
              "l_rope (1 + F_rope/EA)); 0 = rigid rope", 0.0, 1e10),
    ParamSpec("rope_EA_adapt", 0.0, "1",
              "1: estimate the rope stiffness online from the bounce frequency in the measured "
              "rope force, EA = omega_b^2 l m_load (needs model_rope_EA > 0, the start value); "
              "used by the stretch model; 0: model_rope_EA", 0.0, 1.0),
    ParamSpec("rope_EA_adapt_tau", 0.5, "s",
              "time constant of the online rope-stiffness estimate while the bounce is clearly "
              "excited (slower when weakly excited; held when not)", 1e-3, 1e3),
    ParamSpec("rope_EA_adapt_range", 3.0, "1",
              "the online rope-stiffness estimate stays within model_rope_EA divided and "
              "multiplied by this factor", 1.0, 100.0, min_open=True),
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
