"""Running a sweep: every variant in local worker processes or on a Dask cluster, with resume.

Every variant is run by :func:`run_variant` (scenario from
:func:`cranefmu.cosim.config.load_config` with the variant's overrides,
:func:`cranefmu.cosim.master.simulate_system`, metrics from :mod:`cranefmu.analysis.metrics`)
in a local worker process or on a Dask cluster. Each finished variant is appended as one JSON
line to ``results.jsonl`` in the output folder, so an interrupted sweep continues with
``--resume``; at the end ``results.csv`` (one row per variant) and the plots are written
(:mod:`cranefmu.sweep.report`).
"""

from __future__ import annotations

import json
import math
import os
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import compute_metrics
from ..analysis.report import write_sweep_report
from ..cosim.config import load_config
from ..cosim.failure import CoSimulationError
from ..cosim.master import simulate_system
from ..cosim.observers import interactive
from ..runtime.errors import CraneError
from .mapping import BaseInfo, base_value, inspect_base, variant_parameters
from .report import SweepOutcome, summary, variable_units, write_plots, write_table
from .spec import SweepFileError, SweepSpec, Variant, expand_variants

RESULTS_JSONL = "results.jsonl"
RESULTS_CSV = "results.csv"


def _run_scenario(base: str, overrides: Mapping[str, Any]) -> dict[str, float]:
    """Load, simulate and evaluate one scenario; return its metrics."""
    scenario = load_config(Path(base), dict(overrides) or None)
    results = simulate_system(scenario.system)
    metrics = compute_metrics(results, scenario)
    return {k: float(v) for k, v in dict(metrics).items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)}


def run_variant(task: Mapping[str, Any]) -> dict[str, Any]:
    """Run one variant (in a worker process); never raises for a failing simulation.

    Args:
        task: ``{"id", "kind", "values", "base", "overrides"}`` as built by
            :func:`make_tasks`.

    Returns:
        The result record: the task's id, kind and values, ``status`` (``"ok"``,
        ``"failed"``, or ``"interrupted"`` by Ctrl-C, which is not recorded as finished),
        ``error`` (message, empty when ok), ``metrics`` (name -> value),
        ``wall_s`` and ``cpu_s`` (s, of this variant in its worker), ``pid``, ``finished``
        (UNIX time).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    rec: dict[str, Any] = {"id": task["id"], "kind": task["kind"], "values": task["values"],
                           "status": "ok", "error": "", "metrics": {}}
    try:
        rec["metrics"] = _run_scenario(task["base"], task["overrides"])
    except KeyboardInterrupt:
        rec["status"] = "interrupted"
        rec["error"] = "interrupted (Ctrl-C)"
    except Exception as exc:  # a failing variant is a result, not the end of the sweep
        if isinstance(exc, CoSimulationError) and exc.interrupted:  # stopped by Ctrl-C
            rec["status"] = "interrupted"
        else:
            rec["status"] = "failed"
        rec["error"] = f"{type(exc).__name__}: {exc}".strip()
        if not isinstance(exc, CraneError):
            rec["error"] += "\n" + traceback.format_exc(limit=-3)
    rec["wall_s"] = time.perf_counter() - t0
    rec["cpu_s"] = time.process_time() - c0
    rec["pid"] = os.getpid()
    rec["finished"] = time.time()
    return rec


def make_tasks(spec: SweepSpec, info: BaseInfo, variants: Sequence[Variant]) -> list[dict]:
    """One picklable task per variant for :func:`run_variant`."""
    tasks = []
    for v in variants:
        overrides = {**spec.fixed, **variant_parameters(info, v.values)}
        tasks.append({"id": v.id, "kind": v.kind, "values": v.values, "base": str(spec.base),
                      "overrides": overrides})
    return tasks


def read_records(out_dir: Path) -> dict[str, dict[str, Any]]:
    """Finished variants in ``out_dir/results.jsonl`` (id -> record; the last one wins).

    A truncated last line (an interrupted write) is ignored.
    """
    path = Path(out_dir) / RESULTS_JSONL
    recs: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return recs
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and "id" in rec:
            recs[rec["id"]] = rec
    return recs


def _same_values(a: Mapping[str, float], b: Mapping[str, float]) -> bool:
    return set(a) == set(b) and all(math.isclose(a[k], b[k], rel_tol=1e-12, abs_tol=1e-15)
                                    for k in a)


def _iter_local(tasks: Sequence[dict], workers: int) -> Iterable[dict]:
    """Run tasks in ``workers`` spawned processes; yield records as they finish.

    ``workers <= 1`` runs them one after another in this process (for debugging and
    profiling; a crash inside an FMU then ends the sweep, whose finished variants are kept).
    A worker process that dies (e.g. a crash inside an FMU's native code) breaks the whole
    pool and it is unknown which variant caused it: the unfinished variants run again in a
    new pool, and those hit by a second break each run alone, so only a variant that kills
    its own worker is recorded as failed.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    if workers <= 1:
        for t in tasks:
            yield run_variant(t)
        return
    # One BLAS thread per worker: the machine's cores are the workers.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    ctx = mp.get_context("spawn")

    def batch(batch_tasks: Sequence[dict], n: int, broken: list[dict]) -> Iterable[dict]:
        with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as ex:
            futs = {ex.submit(run_variant, t): t for t in batch_tasks}
            for fut in as_completed(futs):
                try:
                    yield fut.result()
                except BrokenProcessPool:
                    broken.append(futs[fut])
                except Exception as exc:  # e.g. an unpicklable result
                    yield _crashed(futs[fut], f"{type(exc).__name__}: {exc}")

    first: list[dict] = []
    yield from batch(tasks, workers, first)
    second: list[dict] = []
    if first:
        yield from batch(first, min(workers, len(first)), second)
    for task in second:
        alone: list[dict] = []
        yield from batch([task], 1, alone)
        if alone:
            yield _crashed(task, "the worker process died while running this variant (e.g. a "
                           "crash inside an FMU's native code)")


def _crashed(task: Mapping[str, Any], message: str) -> dict[str, Any]:
    return {"id": task["id"], "kind": task["kind"], "values": task["values"],
            "status": "failed", "error": message, "metrics": {}, "wall_s": math.nan,
            "pid": None, "finished": time.time()}


def _iter_dask(tasks: Sequence[dict], address: str) -> Iterable[dict]:
    """Run tasks on an existing Dask cluster; yield records as they finish."""
    from distributed import Client, as_completed

    with Client(address) as client:
        futs = {client.submit(run_variant, t, pure=False, key=f"cranefmu-sweep-{t['id']}-"
                              f"{os.getpid()}-{time.time_ns()}"): t for t in tasks}
        for fut in as_completed(list(futs)):
            try:
                yield fut.result()
            except Exception as exc:  # e.g. KilledWorker
                yield _crashed(futs[fut], f"{type(exc).__name__}: {exc}")


def run_sweep(spec: SweepSpec, out_dir: Path | str, *, workers: int | None = None,
              scheduler: str | None = None, resume: bool = False,
              progress: bool | None = None) -> SweepOutcome:
    """Run every variant of ``spec``; write ``results.jsonl``, ``results.csv``, the plots and
    ``report.html``.

    Args:
        spec: The sweep (:func:`~cranefmu.sweep.spec.load_sweep`).
        out_dir: Output folder (created).
        workers: Local worker processes (default: CPU count, at most the number of variants).
        scheduler: Address of a Dask scheduler; when given, variants run there instead.
        resume: Skip variants already in ``results.jsonl``; without it an existing
            ``results.jsonl`` is refused.
        progress: Show a progress bar (default: only on a terminal and not under CI).

    Raises:
        SweepFileError: Bad names in the sweep, or ``out_dir`` holds results of another
            sweep (or any results, without ``resume``).
    """
    from tqdm import tqdm

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    info = inspect_base(spec)
    variants = expand_variants(spec, {n: base_value(info, n) for n in spec.variables})
    done = read_records(out_dir)
    if done and not resume:
        raise SweepFileError("", "", f"output folder '{out_dir}' already holds {len(done)} "
                             "results; pass --resume to continue that sweep or choose "
                             "another --out")
    by_id = {v.id: v for v in variants}
    for vid, rec in done.items():
        if vid not in by_id or not _same_values(rec.get("values", {}), by_id[vid].values):
            raise SweepFileError("", "", f"results in '{out_dir}' are not from this sweep: "
                                 f"variant '{vid}' has values {rec.get('values')}, this sweep "
                                 f"{by_id[vid].values if vid in by_id else 'has no such id'}")
    todo = [v for v in variants if v.id not in done]
    skipped = [v.id for v in variants if v.id in done]
    tasks = make_tasks(spec, info, todo)
    (out_dir / "sweep.json").write_text(json.dumps({
        "sweep": str(spec.path), "base": str(spec.base), "seed": spec.seed,
        "variables": spec.variables, "fixed": spec.fixed,
        "variants": [{"id": v.id, "kind": v.kind, "values": v.values} for v in variants],
    }, indent=1))
    ran: list[str] = []
    if tasks:
        n_workers = max(1, min(workers or os.cpu_count() or 1, len(tasks)))
        stream = _iter_dask(tasks, scheduler) if scheduler else _iter_local(tasks, n_workers)
        bar = tqdm(total=len(tasks), unit="variant", desc="sweep", dynamic_ncols=True,
                   disable=not interactive() if progress is None else not progress)
        jsonl = out_dir / RESULTS_JSONL
        with open(jsonl, "a") as fh:
            if jsonl.stat().st_size and not _ends_with_newline(jsonl):
                fh.write("\n")  # after a write cut short: never extend the broken line
            for rec in stream:
                if rec["status"] == "interrupted":
                    continue  # not finished: --resume runs it again
                # One line per variant as soon as it finishes: a crash loses nothing else.
                fh.write(json.dumps(rec, default=_json_default) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
                done[rec["id"]] = rec
                ran.append(rec["id"])
                n_failed = sum(1 for r in done.values() if r["status"] != "ok")
                bar.set_postfix(failed=n_failed, refresh=False)
                bar.update()
        bar.close()
    records = {v.id: done[v.id] for v in variants if v.id in done}
    csv_path = write_table(records.values(), spec.variables, out_dir / RESULTS_CSV)
    plots = write_plots(spec, list(records.values()), out_dir,
                        variable_units(info, spec.variables))
    outcome = SweepOutcome(out_dir, records, ran, skipped, csv_path, plots)
    outcome.report = write_sweep_report(
        out_dir, list(records.values()), variables=spec.variables, metric=spec.metric,
        plots=plots, limits=info.limits, sweep=spec.path, base=spec.base,
        summary=summary(spec, outcome), table=csv_path.name)
    return outcome


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as fh:
        fh.seek(-1, os.SEEK_END)
        return fh.read(1) == b"\n"


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON-serialisable: {o!r}")
