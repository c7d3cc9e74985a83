"""Where the time of a step goes, compiled and interpreted, in-process (no FMI).

Copies this checkout's ``cranefmu`` package into a temporary folder, compiles its runtime
there as ``cranefmu build`` does (``cranefmu.build.compile``: the same modules, flags and
cache), then times the plant's step and its parts and the controller's step with
``timeit`` (best of 5) in one process per variant: the sources and the compiled copy.

Run: ``.venv/bin/python scripts/bench_compiled_parts.py``
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from cranefmu.build.compile import _compile_one, compile_support, compiled_sources

SRC = Path(__file__).resolve().parents[1] / "src"

TIMED = r"""
import json, sys, timeit
sys.path.insert(0, sys.argv[1])
from closed_loop_inprocess import MISMATCH_PLANT, SCENARIOS
import cranefmu.runtime.plant as P
from cranefmu.runtime.control.controller import CraneController
from cranefmu.runtime.friction import friction_force
from cranefmu.runtime.plant import CranePlantModel
from cranefmu.runtime.trajectory import Trajectory
from cranefmu.tools.closed_loop import ClosedLoop

sc = SCENARIOS["reference"]
pp = {**sc["plant"], **MISMATCH_PLANT}
loop = ClosedLoop(CranePlantModel(**pp), CraneController(),
                  Trajectory.from_path(json.dumps(sc["path"])), 1e-3)
for _ in loop.run(1500):  # the load moving (starts at 1 s)
    pass
pl, ctrl, inputs = loop.plant, loop.controller, loop.inputs
x, tm = list(pl.x), pl._true_measured()
u = (100.0, 100.0, 50.0, 0.0, 0.0, 0.0)
rows = {
    "plant step": "pl.step(1.5, 1e-3, 100.0, 100.0, 50.0, 0.0)",
    "  RK4 substep": "pl._rk4(x, 1e-3, *u)",
    "    one state derivative": "pl._deriv(x, *u)",
    "      one friction_force call": "friction_force(0.1, *pl._fr[0])",
    "  outputs": "pl._update_outputs(1e-3)",
    "    rope force": "pl.rope_force()",
    "    sensors": "pl.sensors.measure(1.5, 1e-3, tm)",
    "controller step": "ctrl.step(1.5, 1e-3, inputs)",
}
print("compiled" if P.__file__.endswith(".so") else "interpreted")
for name, stmt in rows.items():
    t = min(timeit.repeat(stmt, globals=globals(), number=5000, repeat=5)) / 5000
    print(f"{name}\t{t * 1e6:.2f}")
"""


def main() -> None:
    support = compile_support()
    if not support.enabled:
        sys.exit("cannot compile: " + "; ".join(support.notes))
    with tempfile.TemporaryDirectory(prefix="cranefmu_parts_") as tmp:
        pkg = Path(tmp) / "cranefmu"
        shutil.copytree(SRC / "cranefmu", pkg, ignore=shutil.ignore_patterns("__pycache__"))
        with ThreadPoolExecutor(2) as pool:
            list(pool.map(lambda s: _compile_one(pkg, s, support),
                          compiled_sources(pkg / "runtime")))
        scripts = str(Path(__file__).resolve().parent)
        cols = []
        for path in (str(SRC), tmp):
            res = subprocess.run([sys.executable, "-c", TIMED, scripts], check=True,
                                 capture_output=True, text=True, env={"PYTHONPATH": path})
            cols.append(res.stdout.strip().splitlines())
    print(f"{'µs per call':<32}{cols[1][0]:>12}{cols[0][0]:>13}")
    for a, b in zip(cols[1][1:], cols[0][1:], strict=True):
        name, tc = a.split("\t")
        print(f"{name:<32}{float(tc):>12.2f}{float(b.split(chr(9))[1]):>13.2f}")


if __name__ == "__main__":
    main()
