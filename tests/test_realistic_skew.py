"""Bridge synchronisation of ``sim_configs/realistic_xyz.toml`` when the plant's latency and
drive lag exceed what the controller assumes (10 ms, 20 ms), in closed loop in-process
(:class:`cranefmu.tools.closed_loop.ClosedLoop`, plant at 1 ms, controller at its 4 ms).

The skew loop ``m_b/12 ẍ_d = −(K_p x_d + K_d ẋ_d)/l_br²`` behind ~19 ms of delay and a 20 ms
drive lag has about 4° phase margin with the former gains (6e6 N·m/rad, 3e5 N·m·s/rad) and
about 23° with the config's (3e6, 4.5e5); at 16 ms latency and 33 ms lag the former let the
skew exceed the 5 mm target, the config's keep it within.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cranefmu.cosim.config import read_toml
from cranefmu.runtime.control.controller import CraneController
from cranefmu.runtime.drive import DriveModel
from cranefmu.runtime.plant import CranePlantModel
from cranefmu.runtime.trajectory import Trajectory
from cranefmu.tools.closed_loop import ClosedLoop

CONFIG = Path(__file__).resolve().parents[1] / "sim_configs" / "realistic_xyz.toml"
DRIVES = (("F_trolley", "drive_trolley"), ("F_bridge_right", "drive_bridge_right"),
          ("F_bridge_left", "drive_bridge_left"))

pytestmark = pytest.mark.slow


def max_skew(controller: dict[str, Any], latency: float, drive_lag: float) -> float:
    """Largest true skew |x_bl − x_br| (m) of the realistic scenario, plant latency and drive
    lag replaced, the controller's parameters updated with ``controller``."""
    cfg = read_toml(CONFIG)
    fmus = cfg["fmus"]
    plant = CranePlantModel(**{**fmus["plant"]["parameters"], "sensor_delay": latency})
    ctrl = CraneController(**{**fmus["controller"]["parameters"], **controller})
    drives = {k: DriveModel(**{**fmus[n]["parameters"], "T_drive": drive_lag})
              for k, n in DRIVES}
    traj = Trajectory.from_path(fmus["trajectory"]["parameters"]["path"])
    loop = ClosedLoop(plant, ctrl, traj, cfg["simulation"]["step"], drives=drives)
    skew = 0.0
    for _ in loop.run(int(round(cfg["simulation"]["stop"] / cfg["simulation"]["step"]))):
        skew = max(skew, abs(plant.x[1] - plant.x[0]))
    return skew


def test_sync_gains_keep_the_skew_with_latency_and_drive_lag_above_the_model() -> None:
    assert max_skew({}, 0.016, 0.033) <= 0.005  # measured 3.0 mm


def test_former_sync_gains_lose_the_skew_target_there() -> None:
    assert max_skew({"sync_K_p": 6.0e6, "sync_K_d": 3.0e5}, 0.016, 0.033) > 0.005
