"""Development tool: step plant, trajectory and controller in-process (no FMI) for tuning.

The loop is :class:`cranefmu.tools.closed_loop.ClosedLoop` (the master's Gauss-Seidel
order). Not the project's master; use ``cranefmu`` configs for real runs.

    .venv/bin/python scripts/closed_loop_inprocess.py
        [--scenario reference|corner_light|corner_heavy] [--h 0.001]
        [--set name=value ...] [--plant name=value ...] [--plot out.png]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Mapping
from typing import Any

from cranefmu.runtime.control.controller import CraneController
from cranefmu.runtime.drive import DriveModel
from cranefmu.runtime.plant import CranePlantModel
from cranefmu.runtime.trajectory import REFERENCE_PATH, Trajectory
from cranefmu.tools.closed_loop import COMMANDS, ClosedLoop

#: Realistic mismatch and sensor noise of the shared reference scenario.
MISMATCH_PLANT: dict[str, float] = {
    "friction_scale": 1.3,
    "friction_bridge_left_coulomb": 750.0,  # 25 % above the right drive's 600 N
    "noise_seed": 7.0,
    "noise_std_position": 1e-4,
    "noise_std_velocity": 1e-4,
    "noise_std_angle": 1e-5,
    "noise_std_rate": 1e-5,
    "noise_std_force": 20.0,
}

SCENARIOS: dict[str, dict[str, Any]] = {
    "reference": {
        "path": json.loads(REFERENCE_PATH), "stop": 32.0, "t_last": 27.0,
        "plant": {"x_bridge0": 4.0, "y_trolley0": -2.0, "l_rope0": 3.5, "m_load": 2100.0},
    },
    # Corners of the scheduling range, with paths suited to the rope length.
    "corner_light": {
        "path": [{"t": 0, "x": 4.0, "y": -1.0, "z": -0.5}, {"t": 0.5, "x": 4.0, "y": -1.0,
                                                             "z": -0.5},
                 {"t": 8.5, "x": 7.0, "y": 1.0, "z": -0.5}],
        "stop": 12.0, "t_last": 8.5,
        "plant": {"x_bridge0": 4.0, "y_trolley0": -1.0, "l_rope0": 0.5, "m_load": 100.0},
    },
    "corner_heavy": {
        "path": [{"t": 0, "x": 4.0, "y": -1.0, "z": -5.0}, {"t": 0.5, "x": 4.0, "y": -1.0,
                                                             "z": -5.0},
                 {"t": 8.5, "x": 7.0, "y": 1.0, "z": -5.0}],
        "stop": 12.0, "t_last": 8.5,
        "plant": {"x_bridge0": 4.0, "y_trolley0": -1.0, "l_rope0": 5.0, "m_load": 5100.0},
    },
}


def run(scenario: str = "reference", h: float = 1e-3, controller: Mapping[str, float] | None = None,
        plant: Mapping[str, float] | None = None, mismatch: bool = True,
        record: bool = False, drive: Mapping[str, float] | None = None,
        delay: bool = False) -> dict[str, Any]:
    """Run one scenario in-process; return metrics (and the time series if ``record``).

    ``drive``: parameters of a DriveModel placed between each controller force output and
    the plant (None: no drive). ``delay``: one extra step of delay (what Jacobi does).
    """
    sc = SCENARIOS[scenario]
    traj = Trajectory.from_path(json.dumps(sc["path"]))
    pp = dict(sc["plant"])
    if mismatch:
        pp.update(MISMATCH_PLANT)
    pp.update(plant or {})
    pl = CranePlantModel(**pp)
    ctrl = CraneController(**(controller or {}))
    drives = ({k: DriveModel(**drive) for k in COMMANDS[:3]} if drive is not None else {})
    loop = ClosedLoop(pl, ctrl, traj, h, drives=drives, delay=delay)
    n = int(round(sc["stop"] / h))
    err_max = sway_res = skew_max = 0.0
    err_ss = 0.0
    t_settle = sc["t_last"] + 3.0
    series: dict[str, list[float]] = {k: [] for k in ("t", "err", "ex", "ey", "ez", "skew",
                                                      "F_r", "F_l", "F_t", "v_h", "phi_x",
                                                      "phi_y", "m_hat", "dist_x", "dist_y")}
    t_wall = time.perf_counter()
    for t in loop.run(n):
        inp, cmd = loop.inputs, loop.commands
        out = pl.outputs()
        ex = out["x_load"] - inp["x_ref"]
        ey = out["y_load"] - inp["y_ref"]
        ez = out["z_load"] - inp["z_ref"]
        e = math.sqrt(ex * ex + ey * ey + ez * ez)
        err_max = max(err_max, e)
        skew = pl.x[1] - pl.x[0]
        skew_max = max(skew_max, abs(skew))
        if t + h >= t_settle:
            err_ss = max(err_ss, e)
            sway_res = max(sway_res, abs(pl.x[3]), abs(pl.x[4]))
        if record:
            for k, v in (("t", t + h), ("err", e), ("ex", ex), ("ey", ey), ("ez", ez),
                         ("skew", skew), ("F_r", cmd["F_bridge_right"]),
                         ("F_l", cmd["F_bridge_left"]), ("F_t", cmd["F_trolley"]),
                         ("v_h", cmd["v_hoist_ref"]), ("phi_x", out["phi_x"]),
                         ("phi_y", out["phi_y"]), ("m_hat", cmd["m_load_hat"]),
                         ("dist_x", cmd["F_dist_hat_x"]), ("dist_y", cmd["F_dist_hat_y"])):
                series[k].append(v)
    res: dict[str, Any] = {
        "scenario": scenario, "h": h, "max_error_m": err_max,
        "steady_state_error_m": err_ss, "residual_sway_deg": math.degrees(sway_res),
        "max_skew_m": skew_max, "wall_s": time.perf_counter() - t_wall,
    }
    if record:
        res["series"] = series
    return res


def _kv(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        k, v = it.split("=", 1)
        out[k] = float(v)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="reference", choices=sorted(SCENARIOS))
    ap.add_argument("--h", type=float, default=1e-3)
    ap.add_argument("--set", nargs="*", default=[], help="controller parameter name=value")
    ap.add_argument("--plant", nargs="*", default=[], help="plant parameter name=value")
    ap.add_argument("--no-mismatch", action="store_true")
    ap.add_argument("--drive", nargs="*", default=None,
                    help="insert a DriveModel per force (name=value parameters, e.g. T_drive=0.01)")
    ap.add_argument("--delay", action="store_true", help="one step of delay (Jacobi)")
    ap.add_argument("--plot", default="")
    a = ap.parse_args()
    res = run(a.scenario, a.h, _kv(a.set), _kv(a.plant), not a.no_mismatch, bool(a.plot),
              None if a.drive is None else _kv(a.drive), a.delay)
    series = res.pop("series", None)
    print(json.dumps(res, indent=1))
    if a.plot and series:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
        t = series["t"]
        for k in ("ex", "ey", "ez"):
            ax[0].plot(t, [1000 * v for v in series[k]], label=k)
        ax[0].set_ylabel("load error / mm")
        ax[0].legend()
        ax[1].plot(t, [1000 * v for v in series["skew"]], label="skew mm")
        ax[1].plot(t, [math.degrees(v) for v in series["phi_x"]], label="phi_x deg")
        ax[1].plot(t, [math.degrees(v) for v in series["phi_y"]], label="phi_y deg")
        ax[1].legend()
        for k in ("F_r", "F_l", "F_t", "dist_x", "dist_y"):
            ax[2].plot(t, series[k], label=k)
        ax[2].legend()
        ax[2].set_ylabel("N")
        ax[3].plot(t, series["m_hat"])
        ax[3].set_ylabel("m_hat / kg")
        fig.savefig(a.plot, dpi=90)


if __name__ == "__main__":
    main()
