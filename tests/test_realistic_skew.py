"""Bridge synchronisation of ``sim_configs/realistic_xyz.toml`` when the plant's latency and
drive lag exceed what the controller assumes (10 ms, 20 ms), in closed loop in-process
(:class:`cranefmu.tools.closed_loop.ClosedLoop`, plant at 1 ms, controller at its 4 ms).

The worst corner of ``sweep_realistic_mc.toml`` is 20 ms latency with 40 ms drive lag
(twice the modelled values). There the config's design keeps the bridge synchronised
(measured: skew 7.1 mm, 3-D error 14 mm). The former design (:data:`FORMER` with the
load-force observer of :class:`MomentumDifference`) lost it at about 10 s; with the
observer as it is now the former gains keep it too (5.6 mm), so what lost it was the
observer, not the sync gains. The linear delay margins of the skew loop behind the
gains are in ``tests/test_realistic_design.py``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from cranefmu.cosim.config import read_toml
from cranefmu.runtime.control.controller import CraneController
from cranefmu.runtime.control.observer import DisturbanceObserver
from cranefmu.runtime.drive import DriveModel
from cranefmu.runtime.errors import WorkspaceLimitError
from cranefmu.runtime.plant import CranePlantModel
from cranefmu.runtime.trajectory import Trajectory
from cranefmu.tools.closed_loop import ClosedLoop

CONFIG = Path(__file__).resolve().parents[1] / "sim_configs" / "realistic_xyz.toml"
DRIVES = (("F_trolley", "drive_trolley"), ("F_bridge_right", "drive_bridge_right"),
          ("F_bridge_left", "drive_bridge_left"))
#: The controller design realistic_xyz.toml had before (default PBC poles, a load-force
#: observer without the angle-lag model, friction observers holding a constant force,
#: stiffer sync gains).
FORMER = {"sync_K_p": 3.0e6, "sync_K_d": 4.5e5, "axis_observer_coulomb": 0.0,
          "skew_observer_coulomb": 0.0, "pbc_f_pos": 1.2, "pbc_f_sway": 1.0,
          "observer_pole_load": 20.0, "load_force_filter_pole": 20.0,
          "model_angle_sensor_lag": 0.0}


class MomentumDifference(DisturbanceObserver):
    """The load-force observer as it was: it differenced the momentum ``m̂ v`` with the
    mass estimate of each sample, so the estimate's change entered as a force."""

    m_prev: float | None = None

    def update(self, h: float, p: float, u: float, m: float = 1.0) -> float:
        if self.p_prev is None or self.m_prev is None:
            self.p_prev, self.m_prev = float(p), m
            return self.d_hat
        d_meas = u - (m * p - self.m_prev * self.p_prev) / h
        self.d_hat += (1.0 - math.exp(-self.pole * h)) * (d_meas - self.d_hat)
        self.p_prev, self.m_prev = float(p), m
        return self.d_hat

pytestmark = pytest.mark.slow


def run(controller: dict[str, Any], latency: float, drive_lag: float,
        plant: dict[str, Any] | None = None, momentum_difference: bool = False
        ) -> dict[str, float]:
    """The realistic scenario in-process with the plant's latency and drive lag replaced,
    the plant's and the controller's parameters updated with ``plant``, ``controller``.

    Returns ``skew``, the largest true skew |x_bl − x_br| (m; inf when the plant stops at
    its skew limit: synchronisation lost), and ``force_error``, the rms error (N) of the
    load-force estimate along y at rest after the last waypoint (t ≥ 28 s).
    ``momentum_difference``: the load-force observer of :class:`MomentumDifference`."""
    cfg = read_toml(CONFIG)
    fmus = cfg["fmus"]
    pl = CranePlantModel(**{**fmus["plant"]["parameters"], "sensor_delay": latency,
                            **(plant or {})})
    ctrl = CraneController(**{**fmus["controller"]["parameters"], **controller})
    if momentum_difference:
        ctrl.load.obs_x, ctrl.load.obs_y = (MomentumDifference(o.pole, o.d_max)
                                            for o in (ctrl.load.obs_x, ctrl.load.obs_y))
    drives = {k: DriveModel(**{**fmus[n]["parameters"], "T_drive": drive_lag})
              for k, n in DRIVES}
    traj = Trajectory.from_path(fmus["trajectory"]["parameters"]["path"])
    h = cfg["simulation"]["step"]
    loop = ClosedLoop(pl, ctrl, traj, h, drives=drives)
    skew, err = 0.0, []
    try:
        for t in loop.run(int(round(cfg["simulation"]["stop"] / h))):
            skew = max(skew, abs(pl.x[1] - pl.x[0]))
            if t >= 28.0:
                err.append(ctrl.load_force_hat()[1] - pl.load_force.force()[1])
    except WorkspaceLimitError as exc:
        assert "skew" in str(exc)
        return {"skew": math.inf, "force_error": math.inf}
    return {"skew": skew, "force_error": math.sqrt(sum(e * e for e in err) / len(err))}


def test_design_keeps_the_bridge_synchronised_at_twice_the_modelled_latency_and_lag() -> None:
    # Measured 7.1 mm (6.0 mm without the rope-stiffness estimate). At this corner the skew
    # scatters with any small change of the run: without the estimate, m_load_tau 0.29 /
    # 0.31 s instead of 0.3 s give 6.8 / 7.7 mm.
    assert run({}, 0.02, 0.04)["skew"] <= 0.008


def test_former_design_lost_the_synchronisation_there_through_its_observer() -> None:
    assert run(FORMER, 0.02, 0.04, momentum_difference=True)["skew"] == math.inf
    assert run(FORMER, 0.02, 0.04)["skew"] <= 0.007  # measured 5.6 mm


def test_holding_the_mass_estimate_keeps_the_load_force_path_stable() -> None:
    # The rope's bounce ripples the mass estimate; differenced as momentum m̂ v, the ripple
    # times the load's speed is read as a force, and the 40 1/s load-force path closes a
    # loop at the bounce that takes the bridge with it. Held over the step, it does not,
    # also with a rope half as stiff as modelled and 40 ms of drive lag.
    assert run({}, 0.01, 0.02, momentum_difference=True)["skew"] == math.inf
    soft = {"rope_EA": 2.3e6, "gust_std": 0.0}
    assert run({}, 0.005, 0.04, soft)["skew"] <= 0.005  # 3.8 mm (1.7 without rope_EA_adapt)


def test_angle_lag_model_keeps_the_nominal_loop_stable() -> None:
    # Without the 5 ms angle-sensor lag in its model the load-force observer reads the
    # sensor's phase as a force, and the loop through the drives, fast now with the stiffer
    # PBC poles, oscillates until the bridge loses its synchronisation.
    nominal = run({}, 0.01, 0.02)
    assert nominal["skew"] <= 0.005 and nominal["force_error"] < 8.0  # 2.0 mm, 5.4 N
    assert run({"model_angle_sensor_lag": 0.0}, 0.01, 0.02)["skew"] == math.inf
