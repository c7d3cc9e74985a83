"""Parameter sweeps of a scenario: grids and seeded Monte Carlo samples (``cranefmu sweep``).

A sweep file (TOML) names a base scenario config and the values to vary::

    [sweep]
    base = "reference_xyz.toml"   # scenario config, relative to this file
    seed = 2026                   # seed of the Monte Carlo samples
    samples = 50                  # number of Monte Carlo samples (0: none)
    combine = "separate"          # or "product" (see below)
    stop = 20.0                   # optional: shorter/longer stop time, s

    [set]                         # optional: fixed for every variant, any config override
    "plant.noise_seed" = 3        # (cranefmu.config.load_config): parameters, simulation
    step_timeout = 5.0            # keys (a doStep slower than 5 s fails its variant only),
    "fmus.drive_t.path" = "../fmus/Drive.fmu"   # added FMUs, connections (paths are
    connections = [{from = "controller.F_trolley", to = "drive_t.F_ref"},   # relative to
                   {from = "drive_t.F", to = "plant.F_trolley"}]            # the base config)

    [grid]                        # every combination of these values
    "plant.m_load" = {linspace = [100.0, 5100.0, 5]}   # start, stop, count
    rope_length = [0.5, 2.0, 5.0]                       # or an explicit list

    [random.friction_scale]       # one table per Monte Carlo variable
    dist = "uniform"              # uniform: low, high
    low = 0.7
    high = 1.3
    [random.drive_lag]
    dist = "normal"               # normal: mean, std, optional low/high (truncated)
    mean = 0.01
    std = 0.004
    low = 0.0
    high = 0.05

    [plots]                       # optional
    heatmap = ["plant.m_load", "rope_length"]
    metric = "max_error_3d"

Variables are either ``"instance.parameter"`` (an FMU parameter of the base scenario) or one
of the derived variables, which keep related parameters of several FMUs consistent:

* ``rope_length`` (m): sets ``l_rope0`` of every CranePlant and shifts the ``z`` of every
  waypoint of every CraneTrajectory path by ``-(rope_length - l_rope0_base)``, so that the
  path starts where the load hangs; shifted ``z`` values are clipped into the trajectory's
  ``[-l_rope_max, -l_rope_min]``. Hoisting moves keep their height difference unless the
  clip removes part of it.
* ``friction_scale`` (1): sets ``friction_scale`` (the factor on every friction force) of
  every CranePlant. The controller's friction model is *not* changed: this is the
  plant/model mismatch a robustness sweep needs.
* ``drive_lag`` (s): sets ``T_drive`` of every Drive FMU.

Variants: with ``combine = "separate"`` the grid points run with every Monte Carlo variable
at its base value (ids ``g0000`` …) and the Monte Carlo samples run with every grid variable
at its base value (ids ``r0000`` …); with ``"product"`` every sample runs at every grid point
(ids ``g0000r0000`` …). Sample ``i`` is drawn from ``numpy.random.default_rng([seed, i])``,
so it does not depend on the number of samples, and a truncated normal is drawn by
rejection.

Every variant is run by :func:`run_variant` (scenario from :func:`cranefmu.config.load_config`
with the variant's overrides, :func:`cranefmu.master.simulate_system`, metrics from
:mod:`cranefmu.metrics`) in a local worker process or on a Dask cluster. Each finished variant
is appended as one JSON line to ``results.jsonl`` in the output folder, so an interrupted
sweep continues with ``--resume``; at the end ``results.csv`` (one row per variant) and the
plots are written.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

import numpy as np

from .runtime.errors import CraneError

DERIVED_VARIABLES: dict[str, str] = {
    "rope_length": "m",
    "friction_scale": "1",
    "drive_lag": "s",
}
#: First parts of [set] keys that are config overrides other than "instance.parameter".
_CONFIG_SECTIONS = ("description", "simulation", "fmus", "connections", "metrics", "fmu_dir")
RESULTS_JSONL = "results.jsonl"
RESULTS_CSV = "results.csv"
#: Exit code of the command line for a bad sweep file (the config checker's code).
EXIT_BAD_INPUT = 2


class SweepFileError(CraneError, ValueError):
    """A sweep file is malformed: the message names the key, its value and what is allowed."""


# -- the sweep file --------------------------------------------------------------------------


@dataclass(frozen=True)
class RandomVar:
    """A Monte Carlo variable: ``uniform(low, high)`` or ``normal(mean, std)`` in [low, high]."""

    name: str
    dist: str
    low: float
    high: float
    mean: float = math.nan
    std: float = math.nan

    def draw(self, rng: np.random.Generator) -> float:
        """One sample; a bounded normal is redrawn until it lies in ``[low, high]``."""
        if self.dist == "uniform":
            return float(rng.uniform(self.low, self.high))
        for _ in range(10000):
            v = float(rng.normal(self.mean, self.std))
            if self.low <= v <= self.high:
                return v
        raise SweepFileError(  # only reachable for bounds far out in the tails
            f"random.{self.name}: normal({self.mean:g}, {self.std:g}) almost never falls in "
            f"[{self.low:g}, {self.high:g}]"
        )


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep file.

    Attributes:
        path: The sweep file.
        base: The base scenario config (absolute).
        seed: Seed of the Monte Carlo samples.
        samples: Number of Monte Carlo samples.
        combine: ``"separate"`` or ``"product"``.
        fixed: Overrides applied to every variant (``[set]`` plus ``stop``).
        grid: Grid variables and their values, in file order.
        random: Monte Carlo variables, in file order.
        heatmap: The two grid variables of the heat map, or None.
        metric: Metric shown in the plots and the summary.
    """

    path: Path
    base: Path
    seed: int = 0
    samples: int = 0
    combine: str = "separate"
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: tuple[tuple[str, tuple[float, ...]], ...] = ()
    random: tuple[RandomVar, ...] = ()
    heatmap: tuple[str, str] | None = None
    metric: str = "max_error_3d"

    @property
    def variables(self) -> list[str]:
        """Every varied variable, grid ones first."""
        return [n for n, _ in self.grid] + [r.name for r in self.random]


@dataclass(frozen=True)
class Variant:
    """One run of a sweep: its id, kind (``grid``/``random``/``product``) and varied values."""

    id: str
    kind: str
    values: dict[str, float]


def _fail(key: str, value: Any, allowed: str) -> SweepFileError:
    return SweepFileError(f"sweep file key '{key}' = {value!r}: {allowed}")


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(key, value, "expected a finite number")
    return float(value)


def _check_keys(table: Mapping[str, Any], prefix: str, allowed: Iterable[str]) -> None:
    allowed = list(allowed)
    for k in table:
        if k not in allowed:
            raise _fail(f"{prefix}{k}", table[k], f"unknown key; allowed: {', '.join(allowed)}")


def _is_config_key(key: str) -> bool:
    """A [set] key that :func:`cranefmu.config.load_config` takes as it is (not a parameter):
    a simulation key, ``fmu_dir`` or a dotted path into a config section."""
    from .cosim.config import SIMULATION_KEYS

    return key in SIMULATION_KEYS or key.split(".")[0] in _CONFIG_SECTIONS


def _check_variable_name(key: str, name: str) -> None:
    if name in DERIVED_VARIABLES:
        return
    inst, dot, par = name.partition(".")
    if not dot or not inst or not par:
        raise _fail(key, name, "a variable is 'instance.parameter' or one of "
                    + ", ".join(DERIVED_VARIABLES))


def _grid_values(key: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, list):
        if not value:
            raise _fail(key, value, "a grid needs at least one value")
        return tuple(_number(f"{key}[{i}]", v) for i, v in enumerate(value))
    if isinstance(value, dict):
        _check_keys(value, f"{key}.", ["linspace"])
        spec = value.get("linspace")
        if (not isinstance(spec, list) or len(spec) != 3 or isinstance(spec[2], bool)
                or not isinstance(spec[2], int) or spec[2] < 1):
            raise _fail(f"{key}.linspace", spec, "expected [start, stop, count] with count >= 1")
        a, b = _number(f"{key}.linspace[0]", spec[0]), _number(f"{key}.linspace[1]", spec[1])
        return tuple(float(v) for v in np.linspace(a, b, spec[2]))
    raise _fail(key, value, "expected a list of numbers or {linspace = [start, stop, count]}")


def _random_var(key: str, name: str, table: Any) -> RandomVar:
    if not isinstance(table, dict):
        raise _fail(key, table, "expected a table with dist and its parameters")
    dist = table.get("dist")
    if dist == "uniform":
        _check_keys(table, f"{key}.", ["dist", "low", "high"])
        for k in ("low", "high"):
            if k not in table:
                raise _fail(f"{key}.{k}", None, "required for dist = 'uniform'")
        low, high = _number(f"{key}.low", table["low"]), _number(f"{key}.high", table["high"])
        if not low < high:
            raise _fail(f"{key}.high", high, f"must be > low = {low:g}")
        return RandomVar(name, dist, low, high)
    if dist == "normal":
        _check_keys(table, f"{key}.", ["dist", "mean", "std", "low", "high"])
        for k in ("mean", "std"):
            if k not in table:
                raise _fail(f"{key}.{k}", None, "required for dist = 'normal'")
        mean, std = _number(f"{key}.mean", table["mean"]), _number(f"{key}.std", table["std"])
        if not std > 0:
            raise _fail(f"{key}.std", std, "must be > 0")
        low = _number(f"{key}.low", table["low"]) if "low" in table else -math.inf
        high = _number(f"{key}.high", table["high"]) if "high" in table else math.inf
        if not low < high:
            raise _fail(f"{key}.high", high, f"must be > low = {low:g}")
        if not low <= mean <= high:
            raise _fail(f"{key}.mean", mean, f"must lie in [low, high] = [{low:g}, {high:g}]")
        return RandomVar(name, dist, low, high, mean, std)
    raise _fail(f"{key}.dist", dist, "allowed: 'uniform', 'normal'")


def load_sweep(path: Path | str) -> SweepSpec:
    """Read and strictly check a sweep file (format: module docstring).

    Args:
        path: The sweep TOML file.

    Returns:
        The checked :class:`SweepSpec`. Whether the named instances and parameters exist in
        the base scenario is checked by :func:`inspect_base`.

    Raises:
        SweepFileError: The file is missing, not TOML, or a key or value is not allowed.
    """
    path = Path(path).resolve()
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepFileError(f"sweep file '{path}' does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepFileError(f"sweep file '{path}' is not valid TOML: {exc}") from None
    _check_keys(doc, "", ["sweep", "set", "grid", "random", "plots"])
    head = doc.get("sweep")
    if not isinstance(head, dict):
        raise _fail("sweep", head, "a [sweep] table with at least 'base' is required")
    _check_keys(head, "sweep.", ["base", "seed", "samples", "combine", "stop"])
    if not isinstance(head.get("base"), str):
        raise _fail("sweep.base", head.get("base"), "path of the base scenario config required")
    base = (path.parent / head["base"]).resolve()
    if not base.is_file():
        raise _fail("sweep.base", head["base"], f"file {base} does not exist")
    seed = head.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail("sweep.seed", seed, "expected an integer >= 0")
    samples = head.get("samples", 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise _fail("sweep.samples", samples, "expected an integer >= 0")
    combine = head.get("combine", "separate")
    if combine not in ("separate", "product"):
        raise _fail("sweep.combine", combine, "allowed: 'separate', 'product'")

    fixed = doc.get("set", {})
    if not isinstance(fixed, dict):
        raise _fail("set", fixed, "expected a table of 'instance.parameter' = value")
    for k, v in fixed.items():
        if _is_config_key(k):
            continue  # checked by load_config with the base scenario
        _check_variable_name(f"set.{k}", k)
        if not isinstance(v, (int, float, str)) or isinstance(v, bool):
            raise _fail(f"set.{k}", v, "expected a number or a string")
    fixed = dict(fixed)
    if "stop" in head:
        stop = _number("sweep.stop", head["stop"])
        if not stop > 0:
            raise _fail("sweep.stop", stop, "must be > 0 s")
        fixed["stop"] = stop

    grid_doc = doc.get("grid", {})
    if not isinstance(grid_doc, dict):
        raise _fail("grid", grid_doc, "expected a table of variable = values")
    grid = []
    for name, value in grid_doc.items():
        _check_variable_name(f"grid.{name}", name)
        grid.append((name, _grid_values(f"grid.{name}", value)))

    rand_doc = doc.get("random", {})
    if not isinstance(rand_doc, dict):
        raise _fail("random", rand_doc, "expected one table per Monte Carlo variable")
    random = []
    for name, table in rand_doc.items():
        _check_variable_name(f"random.{name}", name)
        if name in grid_doc:
            raise _fail(f"random.{name}", name, "is a grid variable already")
        random.append(_random_var(f"random.{name}", name, table))
    if random and samples == 0:
        raise _fail("sweep.samples", samples, "must be >= 1 when [random] variables are given")
    if samples and not random:
        raise _fail("sweep.samples", samples, "needs at least one [random.<variable>] table")
    if not grid and not random:
        raise _fail("grid", {}, "a sweep needs a [grid] or [random] variable")

    plots = doc.get("plots", {})
    if not isinstance(plots, dict):
        raise _fail("plots", plots, "expected a table")
    _check_keys(plots, "plots.", ["heatmap", "metric"])
    heatmap = plots.get("heatmap")
    if heatmap is not None:
        if (not isinstance(heatmap, list) or len(heatmap) != 2
                or any(h not in grid_doc for h in heatmap)):
            raise _fail("plots.heatmap", heatmap, "expected two grid variables, e.g. "
                        f"{list(grid_doc)[:2]}")
        heatmap = (heatmap[0], heatmap[1])
    metric = plots.get("metric", "max_error_3d")
    if not isinstance(metric, str):
        raise _fail("plots.metric", metric, "expected a metric name")
    return SweepSpec(path=path, base=base, seed=seed, samples=samples, combine=combine,
                     fixed=fixed, grid=tuple(grid), random=tuple(random), heatmap=heatmap,
                     metric=metric)


def expand_variants(spec: SweepSpec, base_values: Mapping[str, float]) -> list[Variant]:
    """Every variant of ``spec`` (see the module docstring for ids and combinations).

    Args:
        spec: The sweep.
        base_values: Base value of every varied variable (from :func:`inspect_base`), used
            for the variables a variant does not vary.
    """
    grid_names = [n for n, _ in spec.grid]
    grid_points = [dict(zip(grid_names, vals, strict=True))
                   for vals in product(*(v for _, v in spec.grid))] if spec.grid else []
    samples = []
    for i in range(spec.samples):
        rng = np.random.default_rng([spec.seed, i])
        samples.append({r.name: r.draw(rng) for r in spec.random})
    nominal_grid = {n: float(base_values[n]) for n in grid_names}
    nominal_rand = {r.name: float(base_values[r.name]) for r in spec.random}
    out: list[Variant] = []
    if spec.combine == "product" and grid_points and samples:
        for gi, gp in enumerate(grid_points):
            for ri, rs in enumerate(samples):
                out.append(Variant(f"g{gi:04d}r{ri:04d}", "product", {**gp, **rs}))
        return out
    for gi, gp in enumerate(grid_points):
        out.append(Variant(f"g{gi:04d}", "grid", {**gp, **nominal_rand}))
    for ri, rs in enumerate(samples):
        out.append(Variant(f"r{ri:04d}", "random", {**nominal_grid, **rs}))
    return out


# -- mapping variables onto FMU parameters ---------------------------------------------------


@dataclass
class BaseInfo:
    """What a sweep needs to know about its base scenario.

    Attributes:
        models: instance name -> model name (``CranePlant``, ``Drive``, ...).
        params: instance name -> {parameter: base value} (FMU defaults overlaid with the
            config's values).
        units: instance name -> {parameter: unit}.
    """

    models: dict[str, str]
    params: dict[str, dict[str, Any]]
    units: dict[str, dict[str, str]]

    def instances(self, model: str) -> list[str]:
        """Instances of one model, in config order."""
        return [i for i, m in self.models.items() if m == model]


def _scenario_fmus(scenario: Any) -> list[Any]:
    return list(scenario.system.fmus)


def inspect_base(spec: SweepSpec) -> BaseInfo:
    """Load the base scenario and read its FMUs' parameters; check the sweep's names.

    Raises:
        SweepFileError: A variable names an unknown instance or parameter, or a derived
            variable has no FMU to act on.
    """
    from .cosim.config import load_config
    from .cosim.master import read_model_description

    scenario = load_config(spec.base, _config_overrides(spec.fixed) or None)
    models: dict[str, str] = {}
    params: dict[str, dict[str, Any]] = {}
    units: dict[str, dict[str, str]] = {}
    for f in _scenario_fmus(scenario):
        md = read_model_description(f.path)
        models[f.name] = md.modelName
        ps: dict[str, Any] = {}
        us: dict[str, str] = {}
        for v in md.modelVariables:
            if v.causality != "parameter":
                continue
            start = v.start
            if v.type == "Real" and start is not None:
                start = float(start)
            ps[v.name] = start
            us[v.name] = (v.unit or (v.declaredType.unit if v.declaredType else "") or "")
        ps.update(dict(f.parameters or {}))
        params[f.name], units[f.name] = ps, us
    info = BaseInfo(models, params, units)
    for section, names in (("set", list(spec.fixed)), ("grid", [n for n, _ in spec.grid]),
                           ("random", [r.name for r in spec.random])):
        for name in names:
            if section == "set" and _is_config_key(name):
                continue
            _check_target(info, f"{section}.{name}", name)
    # Two variables setting the same FMU parameter would silently overwrite each other
    # ([set] values are the base the variables vary from, so they may be overridden).
    owner: dict[str, str] = {}
    for name in spec.variables:
        for target in variant_parameters(info, {name: base_value(info, name)}):
            if target in owner and owner[target] != name:
                raise _fail(name, name, f"sets {target}, which '{owner[target]}' sets too")
            owner[target] = name
    return info


def _check_target(info: BaseInfo, key: str, name: str) -> None:
    need = {"rope_length": "CranePlant", "friction_scale": "CranePlant", "drive_lag": "Drive"}
    if name in need:
        if not info.instances(need[name]):
            raise _fail(key, name, f"derived variable needs a {need[name]} FMU in the base "
                        f"scenario; it has {info.models}")
        return
    inst, _, par = name.partition(".")
    if inst not in info.models:
        raise _fail(key, name, f"unknown instance '{inst}'; known: {', '.join(info.models)}")
    if par not in info.params[inst]:
        raise _fail(key, name, f"{info.models[inst]} instance '{inst}' has no parameter "
                    f"'{par}'; known: {', '.join(info.params[inst])}")


def base_value(info: BaseInfo, name: str) -> float:
    """Base value of a variable in the base scenario (derived ones from their FMU parameters)."""
    if name == "rope_length":
        return float(info.params[info.instances("CranePlant")[0]]["l_rope0"])
    if name == "friction_scale":
        return float(info.params[info.instances("CranePlant")[0]]["friction_scale"])
    if name == "drive_lag":
        return float(info.params[info.instances("Drive")[0]]["T_drive"])
    inst, _, par = name.partition(".")
    return float(info.params[inst][par])


def _shift_path(path_json: str, dz: float, z_lo: float, z_hi: float) -> str:
    """Waypoint list (JSON) with every ``z`` moved by ``dz`` m and clipped into [z_lo, z_hi]."""
    waypoints = json.loads(path_json)
    for wp in waypoints:
        wp["z"] = min(z_hi, max(z_lo, float(wp["z"]) + dz))
    return json.dumps(waypoints)


def variant_parameters(info: BaseInfo, values: Mapping[str, float]) -> dict[str, Any]:
    """The ``"instance.parameter" -> value`` overrides that realise one variant.

    Args:
        info: The base scenario (:func:`inspect_base`).
        values: Variable -> value, in the variable's unit (derived variables: module
            docstring).
    """
    out: dict[str, Any] = {}
    for name, value in values.items():
        if name == "rope_length":
            l_base = base_value(info, "rope_length")
            for inst in info.instances("CranePlant"):
                out[f"{inst}.l_rope0"] = value
            for inst in info.instances("CraneTrajectory"):
                p = info.params[inst]
                if not p.get("path"):
                    continue
                out[f"{inst}.path"] = _shift_path(
                    str(p["path"]), -(value - l_base),
                    -float(p.get("l_rope_max", math.inf)), -float(p.get("l_rope_min", 0.0)))
        elif name == "friction_scale":
            for inst in info.instances("CranePlant"):
                out[f"{inst}.friction_scale"] = value
        elif name == "drive_lag":
            for inst in info.instances("Drive"):
                out[f"{inst}.T_drive"] = value
        else:
            out[name] = value
    return out


def _config_overrides(params: Mapping[str, Any]) -> dict[str, Any]:
    """Translate sweep overrides into :func:`cranefmu.config.load_config` overrides."""
    return dict(params)


# -- running ---------------------------------------------------------------------------------


def _run_scenario(base: str, overrides: Mapping[str, Any]) -> dict[str, float]:
    """Load, simulate and evaluate one scenario; return its metrics."""
    from .analysis.metrics import compute_metrics
    from .cosim.config import load_config
    from .cosim.master import simulate_system

    scenario = load_config(Path(base), _config_overrides(overrides) or None)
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
        if getattr(exc, "interrupted", False):  # the master stopped on Ctrl-C
            rec["status"] = "interrupted"
        else:
            rec["status"] = "failed"
        rec["error"] = f"{type(exc).__name__}: {exc}".strip()
        if not isinstance(exc, CraneError) and type(exc).__name__ != "CoSimulationError":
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


def _quiet() -> bool:
    return not sys.stderr.isatty() or bool(os.environ.get("CI"))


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


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes:
        out_dir: The output folder.
        records: id -> record of every variant of the sweep (finished before or now).
        ran: Ids run by this call.
        skipped: Ids skipped because ``--resume`` found them finished.
        csv: Path of the table.
        plots: Paths of the plots written.
    """

    out_dir: Path
    records: dict[str, dict[str, Any]]
    ran: list[str]
    skipped: list[str]
    csv: Path
    plots: list[Path]


def run_sweep(spec: SweepSpec, out_dir: Path | str, *, workers: int | None = None,
              scheduler: str | None = None, resume: bool = False,
              progress: bool | None = None) -> SweepOutcome:
    """Run every variant of ``spec``; write ``results.jsonl``, ``results.csv`` and plots.

    Args:
        spec: The sweep (:func:`load_sweep`).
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
        raise SweepFileError(f"output folder '{out_dir}' already holds {len(done)} results; "
                             "pass --resume to continue that sweep or choose another --out")
    by_id = {v.id: v for v in variants}
    for vid, rec in done.items():
        if vid not in by_id or not _same_values(rec.get("values", {}), by_id[vid].values):
            raise SweepFileError(f"results in '{out_dir}' are not from this sweep: variant "
                                 f"'{vid}' has values {rec.get('values')}, this sweep "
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
                   disable=_quiet() if progress is None else not progress)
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
    return SweepOutcome(out_dir, records, ran, skipped, csv_path, plots)


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as fh:
        fh.seek(-1, os.SEEK_END)
        return fh.read(1) == b"\n"


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON-serialisable: {o!r}")


# -- outputs ---------------------------------------------------------------------------------


def write_table(records: Iterable[Mapping[str, Any]], variables: Sequence[str],
                path: Path) -> Path:
    """CSV with one row per variant: id, kind, varied values, metrics, status, error, wall
    and CPU time (s)."""
    records = list(records)
    metric_names: list[str] = []
    for r in records:
        for m in r.get("metrics", {}):
            if m not in metric_names:
                metric_names.append(m)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["variant", "kind", *variables, *metric_names, "status", "error", "wall_s",
                    "cpu_s"])
        for r in records:
            vals, mets = r.get("values", {}), r.get("metrics", {})
            w.writerow([r["id"], r.get("kind", ""),
                        *(_fmt(vals.get(v)) for v in variables),
                        *(_fmt(mets.get(m)) for m in metric_names),
                        r["status"], r.get("error", ""), _fmt(r.get("wall_s")),
                        _fmt(r.get("cpu_s"))])
    return path


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _metric_values(records: Iterable[Mapping[str, Any]], metric: str,
                   kinds: Iterable[str]) -> np.ndarray:
    kinds = set(kinds)
    return np.array([float(r["metrics"][metric]) for r in records
                     if r.get("kind") in kinds and r["status"] == "ok"
                     and metric in r.get("metrics", {})])


def write_plots(spec: SweepSpec, records: Sequence[Mapping[str, Any]], out_dir: Path,
                units: Mapping[str, str] | None = None) -> list[Path]:
    """Heat map of the metric over the two heat-map grid variables (worst case over all other
    variables; failed variants marked) and a histogram over the Monte Carlo samples.

    Args:
        spec: The sweep.
        records: Result records (:func:`run_variant`).
        out_dir: Folder of the PNG files.
        units: Variable -> unit for the axis labels.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out: list[Path] = []
    metric = spec.metric
    if spec.heatmap:
        a, b = spec.heatmap
        va = dict(spec.grid)[a]
        vb = dict(spec.grid)[b]
        z = np.full((len(vb), len(va)), np.nan)
        for r in records:
            if r.get("kind") not in ("grid", "product") or r["status"] != "ok":
                continue
            m = r.get("metrics", {}).get(metric)
            if m is None:
                continue
            i = int(np.argmin(np.abs(np.asarray(vb) - r["values"][b])))
            j = int(np.argmin(np.abs(np.asarray(va) - r["values"][a])))
            z[i, j] = m if np.isnan(z[i, j]) else max(z[i, j], m)
        fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(va)), [f"{v:g}" for v in va])
        ax.set_yticks(range(len(vb)), [f"{v:g}" for v in vb])
        ax.set_xlabel(_label(a, units))
        ax.set_ylabel(_label(b, units))
        for i in range(len(vb)):
            for j in range(len(va)):
                ax.text(j, i, "failed" if np.isnan(z[i, j]) else f"{z[i, j]:.3g}",
                        ha="center", va="center", color="w", fontsize=7)
        fig.colorbar(im, ax=ax, label=_metric_label(metric))
        ax.set_title(f"{metric} over {a} × {b}")
        p = out_dir / f"heatmap_{metric}.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        out.append(p)
    vals = _metric_values(records, metric, ("random", "product"))
    if vals.size:
        fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
        ax.hist(vals, bins=max(5, min(30, vals.size // 2)), color="C0", alpha=0.8)
        p95 = float(np.percentile(vals, 95))
        ax.axvline(p95, color="C3", ls="--", label=f"95th percentile {p95:.3g}")
        ax.set_xlabel(_metric_label(metric))
        ax.set_ylabel("samples")
        n_fail = sum(1 for r in records
                     if r.get("kind") in ("random", "product") and r["status"] != "ok")
        ax.set_title(f"{metric}: {vals.size} Monte Carlo samples ({n_fail} failed)")
        ax.legend()
        p = out_dir / f"histogram_{metric}.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        out.append(p)
    return out


def _label(name: str, units: Mapping[str, str] | None = None) -> str:
    unit = DERIVED_VARIABLES.get(name) or (units or {}).get(name)
    return f"{name} [{unit}]" if unit else name


def _metric_label(metric: str) -> str:
    """Metric name with its unit (cranefmu.metrics: errors and skew in m, forces in N)."""
    unit = ("deg" if metric.endswith("_deg") else "N" if metric.startswith("peak_force")
            else "m" if "error" in metric or "skew" in metric else "")
    return f"{metric} [{unit}]" if unit else metric


def variable_units(info: BaseInfo, names: Iterable[str]) -> dict[str, str]:
    """Unit of every variable (derived ones: :data:`DERIVED_VARIABLES`)."""
    out = {}
    for n in names:
        inst, _, par = n.partition(".")
        out[n] = DERIVED_VARIABLES.get(n) or info.units.get(inst, {}).get(par, "")
    return out


def summary(spec: SweepSpec, outcome: SweepOutcome) -> str:
    """A few lines: counts, and percentiles of the sweep's metric."""
    recs = list(outcome.records.values())
    n_ok = sum(1 for r in recs if r["status"] == "ok")
    lines = [f"{len(recs)} variants ({n_ok} ok, {len(recs) - n_ok} failed); ran "
             f"{len(outcome.ran)}, skipped {len(outcome.skipped)} finished"]
    for label, kinds in (("grid", ("grid",)), ("Monte Carlo", ("random", "product")),
                         ("all", ("grid", "random", "product"))):
        v = _metric_values(recs, spec.metric, kinds)
        if v.size:
            lines.append(f"{spec.metric} over {label} ({v.size} ok): median "
                         f"{np.median(v):.4g}, 95th percentile {np.percentile(v, 95):.4g}, "
                         f"max {v.max():.4g}")
    lines.append(f"table: {outcome.csv}")
    lines += [f"plot: {p}" for p in outcome.plots]
    return "\n".join(lines)


# -- command line ----------------------------------------------------------------------------


def _cmd_sweep(args: argparse.Namespace) -> int:
    out: Path | None = None
    try:
        spec = load_sweep(args.sweep)
        extra: dict[str, Any] = {}
        if args.stop is not None:
            if not args.stop > 0:
                raise _fail("--stop", args.stop, "must be > 0 s")
            extra["stop"] = args.stop
        if args.fmu_dir is not None:
            extra["fmu_dir"] = str(Path(args.fmu_dir).resolve())
        if extra:
            spec = SweepSpec(**{**spec.__dict__, "fixed": {**spec.fixed, **extra}})
        out = Path(args.out) if args.out else Path("results") / "sweeps" / spec.path.stem
        outcome = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                            resume=args.resume)
    except KeyboardInterrupt:
        print(f"cranefmu sweep: interrupted; finished variants are kept in {out}; continue "
              "with --resume", file=sys.stderr)
        return 130
    except CraneError as exc:
        print(f"cranefmu sweep: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(summary(spec, outcome))
    return 0


def add_sweep_commands(subparsers: Any) -> None:
    """Add ``cranefmu sweep`` to the CLI's sub-command parsers."""
    p = subparsers.add_parser("sweep", help="run a parameter sweep (grid and Monte Carlo)",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", help="sweep file (TOML)")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: number of CPUs)")
    p.add_argument("--scheduler", default=None,
                   help="address of a Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--out", default=None,
                   help="output folder (default: results/sweeps/<sweep file stem>)")
    p.add_argument("--resume", action="store_true",
                   help="continue a sweep in --out, skipping finished variants")
    p.add_argument("--stop", type=float, default=None,
                   help="stop time of every variant, s (overrides the sweep file)")
    p.add_argument("--fmu-dir", default=None,
                   help="folder replacing .../fmus/ in the base config's FMU paths")
    p.set_defaults(func=_cmd_sweep)


def main(argv: list[str] | None = None) -> int:
    """``python -m cranefmu.sweep`` (same as ``cranefmu sweep``)."""
    parser = argparse.ArgumentParser(prog="cranefmu")
    add_sweep_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["sweep", *(argv if argv is not None else sys.argv[1:])])
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
