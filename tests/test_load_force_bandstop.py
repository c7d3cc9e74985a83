"""The load-force path of ``sim_configs/realistic_xyz.toml`` made fast (observer 40 1/s,
rate filter 60 1/s) with a rope stiffer or softer than the controller's model, in closed
loop in-process (:class:`cranefmu.tools.closed_loop.ClosedLoop`, plant at 1 ms, controller
at its 4 ms; latency and drive lag as in the config).

The rope's bounce (4 Hz at 3.5 m as modelled) moves to 2.9 Hz with half the stiffness
and to 4.9 Hz with 1.5 times. One notch at the modelled bounce (ζ 0.5) does not cover
that band: the loop through the load-force estimate runs away and the bridge loses its
synchronisation (measured: at 5.5 s soft, 6.0 s stiff). Two notches at the modelled
bounce divided and multiplied by 1.25 (``load_force_notch_spread``) keep both stable
(measured: max skew 3.0 mm soft,
2.9 mm stiff over the whole path).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from cranefmu.cosim.config import read_toml
from cranefmu.runtime.control.controller import CraneController
from cranefmu.runtime.drive import DriveModel
from cranefmu.runtime.errors import WorkspaceLimitError
from cranefmu.runtime.plant import CranePlantModel
from cranefmu.runtime.trajectory import Trajectory
from cranefmu.tools.closed_loop import ClosedLoop

CONFIG = Path(__file__).resolve().parents[1] / "sim_configs" / "realistic_xyz.toml"
DRIVES = (("F_trolley", "drive_trolley"), ("F_bridge_right", "drive_bridge_right"),
          ("F_bridge_left", "drive_bridge_left"))
#: The notches stay at the modelled bounce (the config's online rope-stiffness estimate
#: off; with it one notch follows the rope, tests/test_rope_stiffness.py).
FAST = {"observer_pole_load": 40.0, "load_force_filter_pole": 60.0,
        "load_force_notch_zeta": 0.5, "rope_EA_adapt": 0.0}

pytestmark = pytest.mark.slow


def max_skew(controller: dict[str, Any], rope_EA: float) -> float:
    """Largest true skew |x_bl − x_br| (m) over the realistic path with the controller's
    parameters updated with ``controller`` and the plant's rope stiffness ``rope_EA`` (N);
    inf when the plant stops at its skew limit (synchronisation lost)."""
    cfg = read_toml(CONFIG)
    fmus = cfg["fmus"]
    pl = CranePlantModel(**{**fmus["plant"]["parameters"], "rope_EA": rope_EA})
    ctrl = CraneController(**{**fmus["controller"]["parameters"], **controller})
    drives = {k: DriveModel(**fmus[n]["parameters"]) for k, n in DRIVES}
    traj = Trajectory.from_path(fmus["trajectory"]["parameters"]["path"])
    h = cfg["simulation"]["step"]
    loop = ClosedLoop(pl, ctrl, traj, h, drives=drives)
    skew = 0.0
    try:
        for _ in loop.run(int(round(cfg["simulation"]["stop"] / h))):
            skew = max(skew, abs(pl.x[1] - pl.x[0]))
    except WorkspaceLimitError as exc:
        assert "skew" in str(exc)
        return math.inf
    return skew


@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_one_notch_loses_a_fast_load_force_path_with_the_rope_off_its_model(
        factor: float) -> None:
    assert max_skew(FAST, factor * 4.6e6) == math.inf


@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_two_notches_keep_it_stable_from_half_to_one_and_a_half_the_stiffness(
        factor: float) -> None:
    assert max_skew({**FAST, "load_force_notch_spread": 1.25}, factor * 4.6e6) <= 0.005
