"""Cost of the controller (and the trajectory) per communication step: fmpy vs in-process.

Records the controller inputs of the first ``--sim-time`` seconds of the reference
scenario (in-process plant, trajectory and controller, Gauss-Seidel order as the master),
then replays them

* in-process: ``CraneController.step`` on a fresh controller (what the FMU's ``do_step``
  calls), and ``Trajectory.evaluate``;
* through fmpy: an ``FMU2Slave`` loop of CraneController.fmu (setReal of the 33 inputs,
  doStep, getReal of every output: what a master does) and of CraneTrajectory.fmu
  (doStep, getReal of its 15 outputs).

Each figure is the best of ``--repeat`` runs (the machine is shared; the minimum is the
least disturbed one). Also prints the cost of the pieces of one controller sample.

With ``--against SRC`` (the ``src`` folder of another version, e.g. from ``git archive``)
the same measurements run for both versions in subprocesses, interleaved, and the best of
``--rounds`` is printed side by side (before/after figures in one run).

Run: ``.venv/bin/python scripts/bench_controller.py [--sim-time 2] [--repeat 3] [--against SRC]``
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import timeit
from collections.abc import Callable
from pathlib import Path

import fmpy
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from cranefmu.build import build_fmu
from cranefmu.runtime.control.controller import (
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    CraneController,
)
from cranefmu.runtime.control.feedforward import state_transformation
from cranefmu.runtime.plant import CranePlantModel
from cranefmu.runtime.trajectory import REFERENCE_PATH, TRAJECTORY_OUTPUTS, Trajectory
from cranefmu.tools.closed_loop import ClosedLoop

H = 1e-3
PLANT = {"x_bridge0": 4.0, "y_trolley0": -2.0, "l_rope0": 3.5, "m_load": 2100.0,
         "friction_scale": 1.3, "friction_bridge_left_coulomb": 750.0, "noise_seed": 1.0,
         "noise_std_position": 1e-4, "noise_std_angle": 1e-5, "noise_std_force": 20.0}
IN_NAMES = tuple(v.name for v in CONTROLLER_INPUTS)


def record_inputs(sim_time: float) -> list[dict[str, float]]:
    """Controller inputs at every step of the reference scenario's first ``sim_time`` s."""
    loop = ClosedLoop(CranePlantModel(**PLANT), CraneController(),
                      Trajectory.from_path(REFERENCE_PATH), H)
    rec = [loop.inputs]
    for _ in loop.run(round(sim_time / H)):
        rec.append(loop.inputs)
    return rec


def best(fn: Callable[[], float], repeat: int) -> float:
    """Smallest of ``repeat`` results of ``fn`` (a time per step in s)."""
    return min(fn() for _ in range(repeat))


def bench_controller_inprocess(rec: list[dict[str, float]]) -> float:
    """Wall time per ``CraneController.step`` [s] over the recorded inputs."""
    ctrl = CraneController()
    ctrl.initial_outputs(rec[0])
    t0 = time.perf_counter()
    for i, inp in enumerate(rec[1:]):
        ctrl.step(i * H, H, inp)
    return (time.perf_counter() - t0) / (len(rec) - 1)


def _slave(fmu_path: Path, unzip: str, name: str) -> tuple[FMU2Slave, dict[str, int]]:
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    return fmu, vr


def bench_controller_fmu(fmu_path: Path, unzip: str, rec: list[dict[str, float]]) -> float:
    """Wall time per setReal(inputs) + doStep + getReal(outputs) [s] of the controller FMU."""
    fmu, vr = _slave(fmu_path, unzip, "controller")
    vin = [vr[n] for n in IN_NAMES]
    vout = [vr[v.name] for v in CONTROLLER_OUTPUTS]
    rows = [[inp[n] for n in IN_NAMES] for inp in rec]
    fmu.setReal(vin, rows[0])
    fmu.exitInitializationMode()
    fmu.getReal(vout)
    t0 = time.perf_counter()
    for i, row in enumerate(rows[1:]):
        fmu.setReal(vin, row)
        fmu.doStep(i * H, H)
        fmu.getReal(vout)
    dt = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return dt / (len(rows) - 1)


def bench_trajectory_fmu(fmu_path: Path, unzip: str, n: int) -> float:
    """Wall time per doStep + getReal(outputs) [s] of the trajectory FMU."""
    fmu, vr = _slave(fmu_path, unzip, "trajectory")
    fmu.exitInitializationMode()
    vout = [vr[v.name] for v in TRAJECTORY_OUTPUTS]
    t0 = time.perf_counter()
    for i in range(n):
        fmu.doStep(i * H, H)
        fmu.getReal(vout)
    dt = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return dt / n


def bench_trajectory_inprocess(n: int) -> float:
    """Wall time per ``Trajectory.evaluate`` [s] (moving segment of the reference path)."""
    traj = Trajectory.from_path(REFERENCE_PATH)
    t0 = time.perf_counter()
    for i in range(n):
        traj.evaluate(1.0 + i * H)
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-time", type=float, default=2.0, help="simulated time replayed [s]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure (best is printed)")
    ap.add_argument("--against", help="src folder of another cranefmu version to compare")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (--against)")
    ap.add_argument("--json", action="store_true", help="end with a JSON line of figures (us)")
    args = ap.parse_args()
    if args.against:
        from _bench_against import compare
        compare(__file__, args.against, ["--sim-time", str(args.sim_time), "--repeat",
                                         str(args.repeat)], args.rounds)
        return

    rec = record_inputs(args.sim_time)
    n = len(rec) - 1
    # Pieces of one sample, at a moving instant of the path.
    inp = rec[len(rec) // 2]
    ctrl = CraneController()
    ctrl.initial_outputs(rec[0])
    k = 5000
    t_st = timeit.timeit(lambda: state_transformation(inp, 9.81), number=k) / k
    t_gain = timeit.timeit(lambda: ctrl.sched_y.gains(2100.0, 3.0), number=k) / k
    print(f"controller pieces: state transformation {t_st * 1e6:.1f} us, "
          f"one axis's gain schedule {t_gain * 1e6:.1f} us")

    with tempfile.TemporaryDirectory() as tmp:
        paths = {m: build_fmu(m, tmp) for m in ("CraneController", "CraneTrajectory")}
        unzips = {m: fmpy.extract(str(p), str(Path(tmp) / m)) for m, p in paths.items()}
        bench_controller_inprocess(rec[: min(len(rec), 201)])  # warm up
        c_py = best(lambda: bench_controller_inprocess(rec), args.repeat)
        c_fmu = best(lambda: bench_controller_fmu(paths["CraneController"],
                                                  unzips["CraneController"], rec), args.repeat)
        t_py = best(lambda: bench_trajectory_inprocess(n), args.repeat)
        t_fmu = best(lambda: bench_trajectory_fmu(paths["CraneTrajectory"],
                                                  unzips["CraneTrajectory"], n), args.repeat)
    print(f"{'per 1 ms step':>14} {'fmpy':>10} {'in-process':>11} {'FMI overhead':>13}")
    for name, f, p in (("controller", c_fmu, c_py), ("trajectory", t_fmu, t_py)):
        print(f"{name:>14} {f * 1e6:>7.1f} us {p * 1e6:>8.1f} us {(f - p) * 1e6:>10.1f} us")
    if args.json:
        print(json.dumps({"controller fmpy (us)": c_fmu * 1e6,
                          "controller in-process (us)": c_py * 1e6,
                          "state transformation (us)": t_st * 1e6,
                          "gain schedule, one axis (us)": t_gain * 1e6,
                          "trajectory fmpy (us)": t_fmu * 1e6,
                          "trajectory in-process (us)": t_py * 1e6}))


if __name__ == "__main__":
    main()
