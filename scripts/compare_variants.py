"""Compiled against interpreted FMUs: every shipped config, whole length, results.csv compared.

Builds the FMUs twice into a temporary folder (``cranefmu build`` and ``cranefmu build
--interpreted``) unless ``--compiled DIR`` and ``--interpreted DIR`` name built folders,
runs every scenario of ``sim_configs/`` (not the sweep files) with each through the master
(``cranefmu run --no-plots``) and prints, per config, the number of rows, how many values
differ and the largest relative difference (``tests/test_compiled.py`` checks the first
seconds of each config in the test suite; this is the whole-length check).

Run: ``.venv/bin/python scripts/compare_variants.py [--stop S] [--compiled DIR --interpreted DIR]``
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
from pathlib import Path

import numpy as np

from cranefmu.build import build_all
from cranefmu.cli import main
from cranefmu.cosim.results import Results

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted(p for p in (REPO / "sim_configs").glob("*.toml")
                   if not p.name.startswith("sweep"))


def run(config: Path, fmu_dir: Path, out: Path, stop: float | None) -> Results:
    """results.csv of one ``cranefmu run`` (its summary table is swallowed)."""
    args = ["run", str(config), "--fmu-dir", str(fmu_dir), "--out", str(out), "--no-plots"]
    if stop is not None:
        args += ["--stop", repr(stop)]
    with contextlib.redirect_stdout(io.StringIO()):
        main(args)
    return Results.from_csv(out / "results.csv")


def main_() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--compiled", type=Path, help="folder of a default (compiled) build")
    p.add_argument("--interpreted", type=Path, help="folder of a --interpreted build")
    p.add_argument("--stop", type=float, default=None, help="stop time (default: the config's)")
    a = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="cranefmu_variants_") as tmp:
        tmpd = Path(tmp)
        dirs = {"compiled": a.compiled, "interpreted": a.interpreted}
        for variant, folder in dirs.items():
            if folder is None:
                dirs[variant] = tmpd / variant
                build_all(dirs[variant], compiled=variant == "compiled")
        print(f"{'config':<20}{'rows':>8}{'values':>10}{'differ':>8}{'max rel. diff':>15}")
        for config in SCENARIOS:
            r = {v: run(config, d, tmpd / f"{config.stem}_{v}", a.stop) for v, d in dirs.items()}
            x, y = r["compiled"].data, r["interpreted"].data
            if x.shape != y.shape or r["compiled"].columns != r["interpreted"].columns:
                print(f"{config.stem:<20} shapes/columns differ: {x.shape} / {y.shape}")
                continue
            differ = x != y
            rel = np.abs(x - y)[differ] / np.maximum(np.abs(y[differ]), 1e-300)
            print(f"{config.stem:<20}{x.shape[0]:>8}{x.size:>10}{int(differ.sum()):>8}"
                  f"{(rel.max() if rel.size else 0.0):>15.3g}")


if __name__ == "__main__":
    main_()
