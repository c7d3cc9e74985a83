"""The sweep file (TOML) and the variants it describes.

A sweep file (TOML) names a base scenario config and the values to vary::

    [sweep]
    base = "reference_xyz.toml"   # scenario config, relative to this file
    seed = 2026                   # seed of the Monte Carlo samples
    samples = 50                  # number of Monte Carlo samples (0: none)
    combine = "separate"          # or "product" (see below)
    stop = 20.0                   # optional: shorter/longer stop time, s

    [set]                         # optional: fixed for every variant, any config override
    "plant.noise_seed" = 3        # (cranefmu.cosim.config.load_config): parameters, simulation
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

The file is checked with the scenario config's typed readers
(:class:`cranefmu.cosim.config.Checker`); every error names the key, its value and what is
allowed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from ..cosim.config import Checker, ConfigError, is_parameter_override, read_toml

DERIVED_VARIABLES: dict[str, str] = {
    "rope_length": "m",
    "friction_scale": "1",
    "drive_lag": "s",
}


class SweepFileError(ConfigError):
    """A sweep file is malformed or names what its base scenario does not have: the message
    names the key, its value and what is allowed."""


def sweep_error(key: str, value: Any, allowed: str) -> SweepFileError:
    """The error for sweep-file key ``key`` holding ``value``; ``allowed`` says what may."""
    return SweepFileError("", key, f"{value!r}: {allowed}")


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
            "", f"random.{self.name}",
            f"normal({self.mean:g}, {self.std:g}) almost never falls in "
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


def _variable_name(chk: Checker, key: str, name: str) -> str:
    if name in DERIVED_VARIABLES:
        return name
    inst, dot, par = name.partition(".")
    if not dot or not inst or not par:
        raise chk.fail(key, f"{name!r}: a variable is 'instance.parameter' or one of "
                       + ", ".join(DERIVED_VARIABLES))
    return name


def _grid_values(chk: Checker, key: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, list):
        if not value:
            raise chk.fail(key, "a grid needs at least one value")
        return tuple(chk.number(f"{key}[{i}]", v) for i, v in enumerate(value))
    if isinstance(value, dict):
        chk.keys(key, value, ("linspace",))
        spec = value.get("linspace")
        if (not isinstance(spec, list) or len(spec) != 3 or isinstance(spec[2], bool)
                or not isinstance(spec[2], int) or spec[2] < 1):
            raise chk.fail(f"{key}.linspace", f"{spec!r}: expected [start, stop, count] with "
                           "count >= 1")
        a = chk.number(f"{key}.linspace[0]", spec[0])
        b = chk.number(f"{key}.linspace[1]", spec[1])
        return tuple(float(v) for v in np.linspace(a, b, spec[2]))
    raise chk.fail(key, f"{value!r}: expected a list of numbers or "
                   "{linspace = [start, stop, count]}")


def _random_var(chk: Checker, key: str, name: str, table: Any) -> RandomVar:
    table = chk.table(key, table)
    dist = table.get("dist")
    if dist == "uniform":
        chk.keys(key, table, ("dist", "low", "high"))
        for k in ("low", "high"):
            if k not in table:
                raise chk.fail(f"{key}.{k}", "required for dist = 'uniform'")
        low, high = chk.number(f"{key}.low", table["low"]), chk.number(f"{key}.high",
                                                                        table["high"])
        if not low < high:
            raise chk.fail(f"{key}.high", f"{high:g} must be > low = {low:g}")
        return RandomVar(name, dist, low, high)
    if dist == "normal":
        chk.keys(key, table, ("dist", "mean", "std", "low", "high"))
        for k in ("mean", "std"):
            if k not in table:
                raise chk.fail(f"{key}.{k}", "required for dist = 'normal'")
        mean = chk.number(f"{key}.mean", table["mean"])
        std = chk.number(f"{key}.std", table["std"], 0.0, lo_open=True)
        low = chk.number(f"{key}.low", table["low"]) if "low" in table else -math.inf
        high = chk.number(f"{key}.high", table["high"]) if "high" in table else math.inf
        if not low < high:
            raise chk.fail(f"{key}.high", f"{high:g} must be > low = {low:g}")
        if not low <= mean <= high:
            raise chk.fail(f"{key}.mean", f"{mean:g} must lie in [low, high] = "
                           f"[{low:g}, {high:g}]")
        return RandomVar(name, dist, low, high, mean, std)
    raise chk.fail(f"{key}.dist", f"{dist!r}; allowed: 'uniform', 'normal'")


def load_sweep(path: Path | str) -> SweepSpec:
    """Read and strictly check a sweep file (format: module docstring).

    Args:
        path: The sweep TOML file.

    Returns:
        The checked :class:`SweepSpec`. Whether the named instances and parameters exist in
        the base scenario is checked by :func:`cranefmu.sweep.mapping.inspect_base`.

    Raises:
        SweepFileError: The file is missing, not TOML, or a key or value is not allowed.
    """
    path = Path(path).resolve()
    doc = read_toml(path, SweepFileError)
    chk = Checker(path, SweepFileError)
    chk.keys("", doc, ("sweep", "set", "grid", "random", "plots"))
    if not isinstance(doc.get("sweep"), dict):
        raise chk.fail("sweep", "a [sweep] table with at least 'base' is required")
    head = doc["sweep"]
    chk.keys("sweep", head, ("base", "seed", "samples", "combine", "stop"))
    if "base" not in head:
        raise chk.fail("sweep.base", "path of the base scenario config required")
    base = (path.parent / chk.string("sweep.base", head["base"])).resolve()
    if not base.is_file():
        raise chk.fail("sweep.base", f"{head['base']!r}: file {base} does not exist")
    seed = chk.integer("sweep.seed", head.get("seed", 0), 0, 2**63 - 1)
    samples = chk.integer("sweep.samples", head.get("samples", 0), 0, 10**9)
    combine = chk.string("sweep.combine", head.get("combine", "separate"),
                         ("separate", "product"))

    fixed = dict(chk.table("set", doc.get("set", {})))
    for k, v in fixed.items():
        try:
            parameter = is_parameter_override(k)
        except ValueError as exc:
            raise chk.fail(f"set.{k}", str(exc)) from None
        if parameter and (not isinstance(v, int | float | str) or isinstance(v, bool)):
            raise chk.fail(f"set.{k}", f"{v!r}: expected a number or a string")
        # Everything else is checked by load_config with the base scenario.
    if "stop" in head:
        fixed["stop"] = chk.number("sweep.stop", head["stop"], 0.0, lo_open=True, unit="s")

    grid_doc = chk.table("grid", doc.get("grid", {}))
    grid = [(_variable_name(chk, f"grid.{name}", name),
             _grid_values(chk, f"grid.{name}", value)) for name, value in grid_doc.items()]

    rand_doc = chk.table("random", doc.get("random", {}))
    random = []
    for name, table in rand_doc.items():
        _variable_name(chk, f"random.{name}", name)
        if name in grid_doc:
            raise chk.fail(f"random.{name}", "is a grid variable already")
        random.append(_random_var(chk, f"random.{name}", name, table))
    if random and samples == 0:
        raise chk.fail("sweep.samples", "must be >= 1 when [random] variables are given")
    if samples and not random:
        raise chk.fail("sweep.samples", "needs at least one [random.<variable>] table")
    if not grid and not random:
        raise chk.fail("grid", "a sweep needs a [grid] or [random] variable")

    plots = chk.table("plots", doc.get("plots", {}))
    chk.keys("plots", plots, ("heatmap", "metric"))
    heatmap = plots.get("heatmap")
    if heatmap is not None:
        if (not isinstance(heatmap, list) or len(heatmap) != 2
                or any(h not in grid_doc for h in heatmap)):
            raise chk.fail("plots.heatmap", f"{heatmap!r}: expected two grid variables, e.g. "
                           f"{list(grid_doc)[:2]}")
        heatmap = (heatmap[0], heatmap[1])
    metric = chk.string("plots.metric", plots.get("metric", "max_error_3d"))
    return SweepSpec(path=path, base=base, seed=seed, samples=samples, combine=combine,
                     fixed=fixed, grid=tuple(grid), random=tuple(random), heatmap=heatmap,
                     metric=metric)


def expand_variants(spec: SweepSpec, base_values: Mapping[str, float]) -> list[Variant]:
    """Every variant of ``spec`` (see the module docstring for ids and combinations).

    Args:
        spec: The sweep.
        base_values: Base value of every varied variable (from
            :func:`~cranefmu.sweep.mapping.inspect_base`), used for the variables a variant
            does not vary.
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
