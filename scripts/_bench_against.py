"""Run a benchmark script against two versions of cranefmu, interleaved, in one run.

Used by ``bench_plant.py`` and ``bench_controller.py`` (``--against SRC``): ``SRC`` is the
``src`` folder of another version of the package (e.g. ``git archive <rev> src | tar -x -C
/tmp/old``, then ``--against /tmp/old/src``). Each round runs the script once per version in
a subprocess with ``PYTHONPATH`` pointing at that version (the FMUs are then built from it
too); rounds alternate the versions so that a busy machine disturbs both alike, and the
best figure over the rounds is printed for each.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

#: This checkout's package folder (the "new" version).
HERE_SRC = Path(__file__).resolve().parent.parent / "src"


def run_once(script: str, src: Path, args: list[str]) -> dict[str, float]:
    """Figures (the JSON dict the script prints last with ``--json``) with ``src`` on the path."""
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, script, "--json", *args], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def compare(script: str, against: str, args: list[str], rounds: int) -> None:
    """Print ``figure: against -> this checkout`` (best of ``rounds`` each) and the ratio."""
    versions = {"against": Path(against).resolve(), "this": HERE_SRC}
    best: dict[str, dict[str, float]] = {k: {} for k in versions}
    for _ in range(rounds):
        for key, src in versions.items():
            for name, v in run_once(script, src, args).items():
                best[key][name] = min(v, best[key].get(name, float("inf")))
    print(f"best of {rounds} interleaved rounds; against = {versions['against']}, "
          f"this = {versions['this']}")
    print(f"{'figure':>32} {'against':>10} {'this':>10} {'speed-up':>9}")
    for name, old in best["against"].items():
        new = best["this"].get(name, float("nan"))
        print(f"{name:>32} {old:>10.1f} {new:>10.1f} {old / new:>8.2f}x")
