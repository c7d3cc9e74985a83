"""Parameter, input and output tables of the crane plant (:mod:`.plant`).

Names and units are the interface contract's (``shared/interface.md``); outputs are in
contract order.
"""

from __future__ import annotations

from .friction import FRICTION_DRIVES, friction_param_specs
from .load_forces import LOAD_FORCE_PARAMS
from .params import ParamSpec, VarSpec
from .sensors import SENSOR_PARAMS

_FRICTION_DEFAULTS: dict[str, tuple[float, float, float, float]] = {
    # drive: (Coulomb N, viscous N/(m/s), Stribeck extra N, Stribeck velocity m/s)
    "trolley": (400.0, 300.0, 150.0, 0.02),
    "bridge_right": (600.0, 500.0, 200.0, 0.02),
    "bridge_left": (600.0, 500.0, 200.0, 0.02),
}

PLANT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("m_trolley", 1200.0, "kg", "trolley mass including the hoist", 10.0, 1e5),
    ParamSpec("m_bridge", 5000.0, "kg", "bridge mass including the end carriages", 10.0, 1e6),
    ParamSpec("m_load", 2100.0, "kg", "load mass: hook block plus payload", 100.0, 5100.0),
    ParamSpec("l_bridge", 8.7, "m", "bridge span between the two drives", 1.0, 100.0),
    ParamSpec("l_rope0", 2.0, "m", "initial rope length", 0.5, 5.0),
    ParamSpec("y_trolley0", 0.0, "m", "initial trolley position on the bridge (0 = mid-span)",
              -50.0, 50.0),
    ParamSpec("x_bridge0", 4.0, "m", "initial bridge position along the runway (both drives)",
              -1e4, 1e4),
    ParamSpec("phi_x0", 0.0, "rad", "initial rope angle phi_x", -1.0, 1.0),
    ParamSpec("phi_y0", 0.0, "rad", "initial rope angle phi_y", -1.0, 1.0),
    ParamSpec("g", 9.81, "m/s^2", "gravitational acceleration", 1.0, 30.0),
    ParamSpec("T_hoist", 0.05, "s", "time constant of the hoist's speed loop", 1e-3, 10.0),
    ParamSpec("v_hoist_max", 0.5, "m/s", "hoist rope-speed limit (command saturation)",
              0.0, 5.0, min_open=True),
    *(s for drive in FRICTION_DRIVES
      for s in friction_param_specs(drive, *_FRICTION_DEFAULTS[drive])),
    ParamSpec("friction_hoist_coulomb", 300.0, "N",
              "Coulomb friction of the hoist, acting against its speed loop", 0.0, 1e5),
    ParamSpec("friction_hoist_viscous", 1000.0, "N/(m/s)",
              "viscous friction of the hoist, acting against its speed loop", 0.0, 1e6),
    ParamSpec("hoist_speed_stiffness", 2.0e5, "N/(m/s)",
              "hoist speed-loop stiffness: drive force per unit rope-speed error "
              "(friction / stiffness = speed droop)", 1e2, 1e9),
    ParamSpec("friction_v_smooth", 1e-3, "m/s",
              "smoothing velocity of the friction sign function (tanh(v/v_smooth))",
              1e-5, 1.0),
    ParamSpec("friction_scale", 1.0, "1", "factor on every friction force (Monte-Carlo sweeps)",
              0.0, 10.0),
    ParamSpec("noise_seed", 0.0, "1", "seed of the sensor-noise generator (integer)",
              0.0, 4294967295.0),
    ParamSpec("noise_std_position", 0.0, "m", "std of the noise on measured positions "
              "(y_trolley, x_bridge_right/left, l_rope)", 0.0, 0.1),
    ParamSpec("noise_std_velocity", 0.0, "m/s", "std of the noise on measured velocities "
              "(v_trolley, v_bridge_right/left, v_rope)", 0.0, 1.0),
    ParamSpec("noise_std_angle", 0.0, "rad", "std of the noise on measured rope angles",
              0.0, 0.1),
    ParamSpec("noise_std_rate", 0.0, "rad/s", "std of the noise on measured rope-angle rates",
              0.0, 1.0),
    ParamSpec("noise_std_force", 0.0, "N", "std of the noise on the measured rope force",
              0.0, 1e4),
    ParamSpec("quantisation_position", 0.0, "m",
              "quantisation step of measured positions (0 = none)", 0.0, 0.1),
    ParamSpec("quantisation_angle", 0.0, "rad",
              "quantisation step of measured rope angles (0 = none)", 0.0, 0.1),
    ParamSpec("load_change_time", 1e9, "s",
              "time at which the load mass jumps to m_load_after (default: never)", 0.0, 1e12),
    ParamSpec("m_load_after", 2100.0, "kg", "load mass after load_change_time", 100.0, 5100.0),
    ParamSpec("y_stop_margin", 0.05, "m", "end stops of the trolley at ±(l_bridge/2 − margin)",
              0.0, 10.0),
    ParamSpec("l_rope_min", 0.3, "m", "shortest rope length (hook at the upper limit)",
              0.05, 100.0),
    ParamSpec("l_rope_max", 5.5, "m", "longest rope length (hook at the lower limit)",
              0.05, 100.0),
    ParamSpec("skew_max", 0.05, "m", "largest allowed bridge skew |x_bridge_left − "
              "x_bridge_right|", 0.0, 10.0, min_open=True),
    ParamSpec("x_min", 0.0, "m", "runway start (end buffer) for both bridge drives",
              -1e4, 1e4),
    ParamSpec("x_max", 30.0, "m", "runway end (end buffer) for both bridge drives",
              -1e4, 1e4),
    ParamSpec("max_substep", 1e-3, "s", "largest internal RK4 step", 0.0, 0.1, min_open=True),
    *SENSOR_PARAMS,
    ParamSpec("rope_elastic", 0.0, "1", "1: elastic rope (axial stiffness rope_EA, damping "
              "rope_damping_ratio, vertical bounce mode); 0: inextensible rope", 0.0, 1.0),
    ParamSpec("rope_EA", 4.6e6, "N", "axial stiffness EA of the whole reeving (all falls "
              "together), spring constant k = EA/l_rope; used when rope_elastic = 1",
              0.0, 1e10, min_open=True),
    ParamSpec("rope_damping_ratio", 0.02, "1", "damping ratio of the rope's bounce mode, "
              "c = 2 ratio sqrt(k m_load); used when rope_elastic = 1", 0.0, 2.0),
    *LOAD_FORCE_PARAMS,
)

PLANT_INPUTS: tuple[VarSpec, ...] = (
    VarSpec("F_trolley", "N", "trolley drive force"),
    VarSpec("F_bridge_right", "N", "bridge drive force at the right drive (y = -l_bridge/2)"),
    VarSpec("F_bridge_left", "N", "bridge drive force at the left drive (y = +l_bridge/2)"),
    VarSpec("v_hoist_ref", "m/s", "hoist rope-speed command (positive pays rope out)"),
    VarSpec("F_wind_x", "N", "external force on the load along x, added to the generated "
            "load force (0 when unconnected)"),
    VarSpec("F_wind_y", "N", "external force on the load along y, added to the generated "
            "load force (0 when unconnected)"),
)

PLANT_OUTPUTS: tuple[VarSpec, ...] = (
    VarSpec("y_trolley", "m", "trolley position on the bridge (measured)"),
    VarSpec("v_trolley", "m/s", "trolley velocity (measured)"),
    VarSpec("x_bridge_right", "m", "bridge position at the right drive (measured)"),
    VarSpec("x_bridge_left", "m", "bridge position at the left drive (measured)"),
    VarSpec("v_bridge_right", "m/s", "bridge velocity at the right drive (measured)"),
    VarSpec("v_bridge_left", "m/s", "bridge velocity at the left drive (measured)"),
    VarSpec("l_rope", "m", "rope length (measured)"),
    VarSpec("v_rope", "m/s", "rope length rate (measured)"),
    VarSpec("phi_x", "rad", "rope angle phi_x (measured)"),
    VarSpec("phi_y", "rad", "rope angle phi_y (measured)"),
    VarSpec("omega_x", "rad/s", "rate of phi_x (measured)"),
    VarSpec("omega_y", "rad/s", "rate of phi_y (measured)"),
    VarSpec("F_rope", "N", "rope force at the load cell (measured)"),
    VarSpec("x_trolley", "m", "trolley x position, eq. (26) of the measured positions"),
    VarSpec("x_load", "m", "true load position x (for evaluation, not for feedback)"),
    VarSpec("y_load", "m", "true load position y (for evaluation, not for feedback)"),
    VarSpec("z_load", "m", "true load position z (for evaluation, not for feedback)"),
    VarSpec("skew_true", "m",
            "true bridge skew x_bridge_left - x_bridge_right (for evaluation, not for feedback)"),
)
