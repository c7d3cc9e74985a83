"""Cost of the crane plant per communication step: through fmpy vs in-process.

Builds CranePlant.fmu into a temporary folder, then for communication steps of 1 ms and
10 ms times an fmpy ``FMU2Slave`` loop (setReal inputs, doStep, getReal outputs: what a
master does) and the same number of ``CranePlantModel.step`` + ``outputs()`` calls
in-process, and prints the cost per step and the ratio. Also prints the cost of one
derivative evaluation (the RK4 runs four per substep).

With ``--against SRC`` (the ``src`` folder of another version, e.g. from ``git archive``)
the same measurements run for both versions in subprocesses, interleaved, and the best of
``--rounds`` is printed side by side (before/after figures in one run).

Run: ``.venv/bin/python scripts/bench_plant.py [--sim-time 5] [--against SRC]``
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
import timeit
from pathlib import Path

import fmpy
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from cranefmu.build import build_fmu
from cranefmu.runtime.plant import PLANT_INPUTS, PLANT_OUTPUTS, CranePlantModel

START = {"phi_x0": 0.05, "phi_y0": 0.05, "y_trolley0": -1.0, "skew_max": 1.0}


def inputs(t: float) -> list[float]:
    """Slowly varying drive commands that keep the crane inside its workspace."""
    s = math.sin(0.6 * t)
    return [3000.0 * math.sin(0.8 * t), 3000.0 * s, 3000.0 * s, 0.1 * math.sin(t)]


def bench_fmu(fmu_path: Path, unzip: str, h: float, sim_time: float) -> float:
    """Wall time per doStep [s] of an fmpy FMU2Slave loop."""
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr[k] for k in START], list(START.values()))
    fmu.exitInitializationMode()
    vin = [vr[v.name] for v in PLANT_INPUTS]
    vout = [vr[v.name] for v in PLANT_OUTPUTS]
    n = round(sim_time / h)
    t = 0.0
    t0 = time.perf_counter()
    for _ in range(n):
        fmu.setReal(vin, inputs(t))
        fmu.doStep(t, h)
        fmu.getReal(vout)
        t += h
    dt = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return dt / n


def bench_inprocess(h: float, sim_time: float) -> float:
    """Wall time per CranePlantModel.step + outputs() [s]."""
    model = CranePlantModel(**START)
    n = round(sim_time / h)
    t = 0.0
    t0 = time.perf_counter()
    for _ in range(n):
        model.step(t, h, *inputs(t))
        model.outputs()
        t += h
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-time", type=float, default=5.0, help="simulated time per case [s]")
    ap.add_argument("--against", help="src folder of another cranefmu version to compare")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (--against)")
    ap.add_argument("--json", action="store_true", help="end with a JSON line of figures (us)")
    args = ap.parse_args()
    if args.against:
        from _bench_against import compare
        compare(__file__, args.against, ["--sim-time", str(args.sim_time)], args.rounds)
        return
    figures = {}

    model = CranePlantModel(**START)
    n = 20000
    t_deriv = timeit.timeit(lambda: model._deriv(model.x, 2000.0, 2000.0, 1500.0, -0.1),
                            number=n) / n
    t_in = timeit.timeit(lambda: inputs(1.0), number=n) / n
    figures["plant derivative (us)"] = t_deriv * 1e6
    print(f"derivative evaluation: {t_deriv * 1e6:.1f} us (RK4: 4 per internal substep of "
          f"{model.max_substep * 1e3:g} ms); input generation {t_in * 1e6:.1f} us per step")
    with tempfile.TemporaryDirectory() as tmp:
        fmu_path = build_fmu("CranePlant", tmp)
        unzip = fmpy.extract(str(fmu_path), str(Path(tmp) / "unzipped"))
        print(f"{'comm. step':>10} {'fmpy/doStep':>12} {'in-process':>11} {'ratio':>6} "
              f"{'real-time factor (fmpy)':>24}")
        for h in (1e-3, 1e-2):
            bench_inprocess(h, 0.2)  # warm up
            t_fmu = bench_fmu(fmu_path, unzip, h, args.sim_time)
            t_py = bench_inprocess(h, args.sim_time)
            print(f"{h * 1e3:>8g} ms {t_fmu * 1e6:>9.1f} us {t_py * 1e6:>8.1f} us "
                  f"{t_fmu / t_py:>6.2f} {h / t_fmu:>23.1f}x")
            figures[f"plant {h * 1e3:g} ms fmpy (us)"] = t_fmu * 1e6
            figures[f"plant {h * 1e3:g} ms in-process (us)"] = t_py * 1e6
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
