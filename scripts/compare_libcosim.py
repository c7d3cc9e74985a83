"""Development tool: a scenario in libcosim against the cranefmu master (the table of
docs/using-the-fmus.md, "libcosimpy").

Exports the config as SSP, runs the archive in libcosim (Jacobi) and in the master
(Jacobi and Gauss-Seidel), and prints the largest difference of the 3-D load position
between them and libcosim's largest 3-D tracking error, all in m, and the wall time of
each run (loading included).

    .venv/bin/python scripts/compare_libcosim.py [sim_configs/reference_xyz.toml] [--stop S]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from cranefmu.cosim.config import load_config
from cranefmu.cosim.master import simulate_system
from cranefmu.cosim.osp import simulate_ssp_libcosim
from cranefmu.cosim.ssp import export_ssp
from cranefmu.cosim.ssp_read import load_ssp

LOAD = [f"plant.{a}_load" for a in "xyz"]
REF = [f"trajectory.{a}_ref" for a in "xyz"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default="sim_configs/reference_xyz.toml")
    ap.add_argument("--stop", type=float, default=None, help="stop time, s")
    a = ap.parse_args()
    scenario = load_config(Path(a.config), {"stop": a.stop} if a.stop else None)
    with tempfile.TemporaryDirectory(prefix="cranefmu_compare_") as tmp:
        ssp = export_ssp(scenario.system, Path(tmp) / "scenario.ssp")
        t0 = time.perf_counter()
        osp = simulate_ssp_libcosim(ssp, record=LOAD + REF)
        print(f"libcosim: {time.perf_counter() - t0:.1f} s wall time")
        system = load_ssp(ssp, extract_to=Path(tmp) / "x")
        system.record = LOAD + REF
        for algorithm in ("jacobi", "gauss-seidel"):
            system.algorithm = algorithm
            t0 = time.perf_counter()
            res = simulate_system(system)  # row 0 is the start; libcosim's rows begin at h
            wall = time.perf_counter() - t0
            d = np.sqrt(sum((osp[c] - res[c][1:]) ** 2 for c in LOAD))
            print(f"libcosim vs cranefmu master, {algorithm}: max difference {d.max():.2g} m "
                  f"(master {wall:.1f} s wall time)")
        track = np.sqrt(sum((osp[lo] - osp[r]) ** 2 for lo, r in zip(LOAD, REF, strict=True)))
        print(f"tracking error in libcosim: max {track.max():.3g} m")


if __name__ == "__main__":
    main()
