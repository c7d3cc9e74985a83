"""The vendor-drive swap (sim_configs/drive_swap.toml): three Drive FMUs in the force path.

Checks that the config is the reference scenario plus drives, that the drives sit between
each controller force output and the plant input of the same name, that each drive
delivers the first-order lag of the command it receives (exact discretisation, drive.py),
and (slow) that closed-loop tracking still meets the 2 cm target.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cranefmu.analysis.metrics import compute_metrics
from cranefmu.cosim.config import load_config
from cranefmu.cosim.master import check_system, simulate_system

REPO = Path(__file__).resolve().parents[1]
SWAP = REPO / "sim_configs" / "drive_swap.toml"
REFERENCE = REPO / "sim_configs" / "reference_xyz.toml"
FORCES = ("F_trolley", "F_bridge_right", "F_bridge_left")
DRIVE_OF = {"F_trolley": "drive_trolley", "F_bridge_right": "drive_bridge_right",
            "F_bridge_left": "drive_bridge_left"}
T_DRIVE = 0.01


def test_swap_is_the_reference_scenario_plus_drives(fmu_dir: Path) -> None:
    swap = load_config(SWAP, fmu_dir=fmu_dir)
    ref = load_config(REFERENCE, fmu_dir=fmu_dir)
    by_name = {f.name: f for f in swap.system.fmus}
    for spec in ref.system.fmus:
        assert by_name[spec.name].path == spec.path
        assert by_name[spec.name].parameters == spec.parameters, spec.name
    assert set(by_name) - {f.name for f in ref.system.fmus} == set(DRIVE_OF.values())
    for drive in DRIVE_OF.values():
        assert by_name[drive].path.name == "Drive.fmu"
        assert by_name[drive].parameters["T_drive"] == T_DRIVE
    for key in ("step", "start", "stop", "algorithm"):
        assert getattr(swap.system, key) == getattr(ref.system, key)
    assert swap.metrics.limits == ref.metrics.limits


def test_drives_sit_between_controller_and_plant(fmu_dir: Path) -> None:
    swap = load_config(SWAP, fmu_dir=fmu_dir)
    conns = {(c.dst_inst, c.dst_var): (c.src_inst, c.src_var)
             for c in check_system(swap.system).connections}
    for force, drive in DRIVE_OF.items():
        assert conns[("plant", force)] == (drive, "F")
        assert conns[(drive, "F_ref")] == ("controller", force)
    # Everything else still connects by name, e.g. the hoist command and the measurements.
    assert conns[("plant", "v_hoist_ref")] == ("controller", "v_hoist_ref")
    assert conns[("controller", "l_rope")] == ("plant", "l_rope")
    assert conns[("controller", "x_ref")] == ("trajectory", "x_ref")


def test_each_drive_delivers_the_lag_of_its_command(fmu_dir: Path) -> None:
    """2 s of the swap (motion from 1 s): F[k+1] = a F[k] + (1 - a) u[k], a = exp(-h/T).

    The drives step before the controller (fewest inputs inside the loop), so over
    ``[t_k, t_k + h]`` each drive sees the command the controller produced at ``t_k``.
    """
    swap = load_config(SWAP, {"stop": 2.0}, fmu_dir=fmu_dir)
    res = simulate_system(swap.system)
    order = res.meta["order"]
    assert order.index("controller") > max(order.index(d) for d in DRIVE_OF.values())
    a = math.exp(-swap.system.step / T_DRIVE)
    for force, drive in DRIVE_OF.items():
        u = res[f"controller.{force}"]
        f = res[f"{drive}.F"]
        assert np.max(np.abs(u)) > 100.0  # the crane is accelerating
        # Rate limit 200 kN/s * 1 ms = 200 N per step is never reached here.
        assert np.max(np.abs(np.diff(f))) < 200.0
        np.testing.assert_allclose(f[1:], a * f[:-1] + (1 - a) * u[:-1], rtol=1e-12,
                                   atol=1e-9)


@pytest.mark.slow
def test_tracking_with_drives_meets_the_target(fmu_dir: Path) -> None:
    """The full 32 s reference path with the drives: max 3-D error <= 2 cm (paper target)."""
    swap = load_config(SWAP, fmu_dir=fmu_dir)
    swap.system.record = [f"plant.{v}" for v in ("x_load", "y_load", "z_load", "phi_x",
                                                 "phi_y", "x_bridge_right",
                                                 "x_bridge_left")] + \
        [f"trajectory.{a}_ref{d}" for a in "xyz" for d in ("", "_d1", "_d2", "_d3", "_d4")]
    metrics = compute_metrics(simulate_system(swap.system), swap)
    print({k: metrics[k] for k in ("max_error_3d", "rms_error_3d", "steady_state_error",
                                   "residual_sway_deg", "max_skew")})
    assert metrics["max_error_3d"] <= 0.02
