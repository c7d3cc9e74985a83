"""Sweep throughput for ``cranefmu bench`` (:mod:`cranefmu.tools.bench`): small local
sweeps of a scenario, timed, with 1 and 2 workers and as a Monte Carlo grid."""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..runtime.errors import CraneError

if TYPE_CHECKING:  # the sweep package is imported when a sweep runs, not with the CLI
    from ..sweep.spec import SweepSpec


def _sweep_spec(path: Path, text: str, fmu_dir: Path | None) -> SweepSpec:
    """The sweep file ``text`` written to ``path`` and loaded, its FMUs from ``fmu_dir``
    when given."""
    from ..sweep import load_sweep

    path.write_text(text)
    spec = load_sweep(path)
    if fmu_dir is not None:
        spec = replace(spec, fixed={**spec.fixed, "fmu_dir": str(Path(fmu_dir).resolve())})
    return spec


def _timed_sweep(spec: SweepSpec, out_dir: Path, workers: int,
                 what: str) -> tuple[list[dict[str, Any]], float]:
    """Run ``spec`` locally with ``workers`` processes: its records and its wall time [s].

    Raises:
        CraneError: A variant failed (``what`` names the benchmark in the message).
    """
    from ..sweep import run_sweep

    t0 = time.perf_counter()
    outcome = run_sweep(spec, out_dir, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    recs = list(outcome.records.values())
    bad = [r["error"] for r in recs if r["status"] != "ok"]
    if bad:
        raise CraneError(f"{what} variant failed: {bad[0]}")
    return recs, wall


def _cpu_share(recs: list[dict[str, Any]]) -> float:
    """CPU time of the variants over their wall time (1 = never waited for a CPU)."""
    return sum(r["cpu_s"] for r in recs) / sum(r["wall_s"] for r in recs)


def sweep_throughput(config: Path, stop: float, n_variants: int = 6,
                     fmu_dir: Path | None = None) -> dict[int, dict[str, float]]:
    """A small sweep (load masses) with 1 and 2 local workers.

    Returns:
        workers -> ``{"rate"``: variants per second of wall time, ``"cpu_share"``: CPU time
        of the variants / their wall time (1 = never waited for a CPU)``}``.
    """
    out: dict[int, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix="cranefmu_bench_sweep_") as tmp:
        tmpd = Path(tmp)
        spec = _sweep_spec(
            tmpd / "bench_sweep.toml",
            f'[sweep]\nbase = "{Path(config).resolve().as_posix()}"\nstop = {stop!r}\n'
            f"[grid]\n\"plant.m_load\" = {{linspace = [1000.0, 4000.0, {n_variants}]}}\n",
            fmu_dir)
        for workers in (1, 2):
            recs, wall = _timed_sweep(spec, tmpd / f"w{workers}", workers, "benchmark sweep")
            out[workers] = {"rate": len(recs) / wall, "cpu_share": _cpu_share(recs)}
    return out


def monte_carlo_rate(config: Path, fmu_dir: Path | None = None, workers: int = 2,
                     grid: int = 4) -> dict[str, float]:
    """Variants per minute (wall time) of the whole scenario ``config`` (its own stop time)
    with ``workers`` local worker processes on a ``grid x grid`` grid over the load mass
    (100 ... 5100 kg) and the rope length (0.5 ... 5 m, the sweep's ``rope_length``).

    Returns:
        ``{"variants", "wall", "per_minute", "cpu_share"}`` (cpu_share as in
        :func:`sweep_throughput`).
    """
    with tempfile.TemporaryDirectory(prefix="cranefmu_bench_mc_") as tmp:
        tmpd = Path(tmp)
        spec = _sweep_spec(
            tmpd / "bench_mc.toml",
            f'[sweep]\nbase = "{Path(config).resolve().as_posix()}"\n'
            f'[grid]\n"plant.m_load" = {{linspace = [100.0, 5100.0, {grid}]}}\n'
            f"rope_length = {{linspace = [0.5, 5.0, {grid}]}}\n",
            fmu_dir)
        recs, wall = _timed_sweep(spec, tmpd / "out", workers, "Monte Carlo benchmark")
        return {"variants": len(recs), "wall": wall, "per_minute": 60.0 * len(recs) / wall,
                "cpu_share": _cpu_share(recs)}
