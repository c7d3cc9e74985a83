"""Scenario configs: TOML files -> a :class:`~cranefmu.cosim.scenario.Scenario` (a master
:class:`~cranefmu.cosim.system.System` plus metric settings).

Schema (every key is checked; unknown keys at any level are refused)::

    description = "free text"                      # optional

    [simulation]                                   # optional table; defaults shown
    step = 0.001            # communication step, s, (0, 10]
    start = 0.0             # s
    stop = 10.0             # s, > start
    algorithm = "gauss-seidel"   # or "jacobi"
    order = ["trajectory", "plant", "controller"]  # optional explicit Gauss-Seidel order
    record = ["plant.x_load", ...]                 # optional; default: every output
    decimation = 1          # record every n-th communication point, >= 1
    step_timeout = 5.0      # optional wall-time limit of one doStep, s, > 0
    auto_connect = true     # connect outputs to inputs of equal name
    init_passes = 3         # passes of the initial output exchange, 1..100

    [fmus.plant]                                   # one table per instance (name: [A-Za-z_]\\w*)
    path = "../fmus/CranePlant.fmu"                # relative to this file
    step = 0.004            # optional: this FMU's own step, an integer multiple of
                            # simulation.step (inputs sampled, outputs held in between)
    [fmus.plant.parameters]                        # optional: parameters and start values
    m_load = 2100.0

    [[connections]]                                # optional explicit connections
    from = "controller.F_trolley"
    to = "drive_t.F_ref"

    [metrics]                                      # optional
    settle_time = 3.0       # s after the end of the reference motion, >= 0
    [metrics.limits]        # optional acceptance bounds shown by `cranefmu run`
    max_error_3d = 0.02     # m (any metric name of cranefmu.analysis.metrics)

Parameters are checked against each FMU's modelDescription.xml (the name exists and may be
set before initialisation, the TOML type fits the FMI type) and, for cranefmu's own FMUs
(author "cranefmu", model name known to :mod:`cranefmu.build`), against the model's
:class:`~cranefmu.runtime.params.ParamSpec` range and by building the plain-Python model once, so
cross-checks and the IDA-PBC design conditions are refused before anything runs.

Overrides (:func:`load_config`): a mapping applied to the parsed file before checking:
``"inst.param": value`` sets ``[fmus.inst.parameters] param``; a bare simulation key
(``"stop": 2.0``) or ``"simulation.key"`` / ``"metrics.key"`` sets that key;
``"fmus.inst.path"`` (any dotted path starting with a section name) sets that entry; a
nested dict is merged. ``fmu_dir`` replaces the folder of every FMU path whose folder is
named ``fmus`` (``../fmus/CranePlant.fmu`` -> ``<fmu_dir>/CranePlant.fmu``), and of the
FMI 3.0 FMUs in its ``fmi3`` folder (``../fmus/fmi3/CranePlant.fmu`` ->
``<fmu_dir>/fmi3/CranePlant.fmu``). A path may name an FMI 2.0 or an FMI 3.0 FMU.
"""

from __future__ import annotations

import copy
import math
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..runtime.errors import CraneError, ParameterError
from ..runtime.fmus import FMU_MODULES, fmu_class
from . import ssp_read
from .checks import check_system, read_model_description
from .scenario import METRIC_NAMES, MetricSettings, Scenario
from .system import FmuSpec, System, SystemDefinitionError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
SIMULATION_KEYS = ("step", "start", "stop", "algorithm", "order", "record", "decimation",
                   "step_timeout", "auto_connect", "init_passes")
_TOP_KEYS = ("description", "simulation", "fmus", "connections", "metrics")


class ConfigError(CraneError, ValueError):
    """A scenario config is malformed; the message names the file, the key and what was
    expected.

    Attributes:
        file: The config file.
        key: Dotted key (``"fmus.plant.parameters.m_load"``), "" for the whole file.
    """

    def __init__(self, file: Path | str, key: str, message: str) -> None:
        self.file = str(file)
        self.key = key
        where = (f"{self.file}: " if self.file else "") + (f"{key}: " if key else "")
        super().__init__(where + message)


# -- small typed readers ----------------------------------------------------------------------


def _type_name(v: Any) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)


class Checker:
    """Typed readers of a parsed TOML tree: each returns the value or raises ``error`` naming
    the file, the dotted key, the value and what is allowed (the sweep file reuses them)."""

    def __init__(self, file: Path | str, error: type[ConfigError] | None = None) -> None:
        self.file = file
        self.error = error or ConfigError

    def fail(self, key: str, msg: str) -> ConfigError:
        return self.error(self.file, key, msg)

    def table(self, key: str, v: Any) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise self.fail(key, f"expected a table, got {_type_name(v)} {v!r}")
        return v

    def keys(self, key: str, tbl: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
        unknown = [k for k in tbl if k not in allowed]
        if unknown:
            k = unknown[0]
            raise self.fail(f"{key}.{k}" if key else k,
                            f"unknown key; allowed here: {', '.join(allowed)}")

    def number(self, key: str, v: Any, lo: float = -math.inf, hi: float = math.inf, *,
               lo_open: bool = False, unit: str = "") -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(key, f"expected a number, got {_type_name(v)} {v!r}")
        x = float(v)
        ok = math.isfinite(x) and (x > lo if lo_open else x >= lo) and x <= hi
        if not ok:
            left = "(" if lo_open or math.isinf(lo) else "["
            right = ")" if math.isinf(hi) else "]"
            raise self.fail(key, f"{x:g} {unit}".rstrip() + " is outside the allowed range "
                            f"{left}{lo:g}, {hi:g}{right}" + (f" {unit}" if unit else ""))
        return x

    def integer(self, key: str, v: Any, lo: int, hi: int) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"expected an integer, got {_type_name(v)} {v!r}")
        if not lo <= v <= hi:
            raise self.fail(key, f"{v} is outside the allowed range [{lo}, {hi}]")
        return v

    def string(self, key: str, v: Any, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(v, str):
            raise self.fail(key, f"expected a string, got {_type_name(v)} {v!r}")
        if choices is not None and v not in choices:
            raise self.fail(key, f"{v!r} is not one of {', '.join(map(repr, choices))}")
        return v

    def boolean(self, key: str, v: Any) -> bool:
        if not isinstance(v, bool):
            raise self.fail(key, f"expected true or false, got {_type_name(v)} {v!r}")
        return v

    def strings(self, key: str, v: Any) -> list[str]:
        if not isinstance(v, list):
            raise self.fail(key, f"expected an array of strings, got {_type_name(v)} {v!r}")
        return [self.string(f"{key}[{i}]", x) for i, x in enumerate(v)]


# -- overrides --------------------------------------------------------------------------------


def _set_path(tree: dict[str, Any], parts: list[str], value: Any) -> None:
    node = tree
    for p in parts[:-1]:
        nxt = node.get(p)
        if not isinstance(nxt, dict):
            nxt = node[p] = {}
        node = nxt
    last = parts[-1]
    if isinstance(value, Mapping) and isinstance(node.get(last), dict):
        for k, v in value.items():
            _set_path(node[last], [k], v)
    else:
        node[last] = copy.deepcopy(value)


def apply_overrides(tree: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Return a copy of the parsed config ``tree`` with ``overrides`` applied (module doc)."""
    out = copy.deepcopy(tree)
    for key, value in overrides.items():
        if not isinstance(key, str) or not key:
            raise ValueError(f"override key {key!r} must be a non-empty string")
        parts = key.split(".")
        if is_parameter_override(key):
            _set_path(out, ["fmus", parts[0], "parameters", parts[1]], value)
        elif parts[0] in _TOP_KEYS:
            _set_path(out, parts, value)
        elif key in SIMULATION_KEYS:
            _set_path(out, ["simulation", key], value)
        else:  # fmu_dir: not part of the tree
            raise ValueError(f"override {key!r}: pass it as load_config's fmu_dir")
    return out


# -- cranefmu's own parameter tables ----------------------------------------------------------


def _own_fmu_class(md: Any) -> Any | None:
    """The FMU class of this checkout for a cranefmu-built FMU, else None."""
    if getattr(md, "author", None) != "cranefmu" or md.modelName not in FMU_MODULES:
        return None
    return fmu_class(md.modelName)


def _check_own_parameters(chk: Checker, inst: str, md: Any,
                          params: Mapping[str, Any]) -> None:
    cls = _own_fmu_class(md)
    if cls is None:
        return
    specs = {p.name: p for p in getattr(cls, "PARAMS", ())}
    for name, value in params.items():
        if name in specs and not isinstance(value, bool):
            try:
                specs[name].check(value)
            except ParameterError as exc:
                raise chk.fail(f"fmus.{inst}.parameters.{name}", str(exc)) from None
    # Build the model once so cross-checks and design conditions fail here, not mid-run.
    values = {n: float(params.get(n, specs[n].default)) for n in specs}
    strings = {s.name: str(params.get(s.name, s.default))
               for s in getattr(cls, "STRING_PARAMS", ())}
    try:
        cls._create_model(object.__new__(cls), values, strings)
    except CraneError as exc:
        raise chk.fail(f"fmus.{inst}.parameters", f"{md.modelName} refuses these "
                       f"parameters: {exc}") from None
    except Exception:  # noqa: BLE001 - a hook needing a live FMU: left to initialisation
        pass


# -- loading ----------------------------------------------------------------------------------


def _check_platform(chk: Checker, key: str, path: Path) -> None:
    """Refuse an FMU without a binary for this machine (it could not be instantiated)."""
    import fmpy

    try:
        platforms = fmpy.supported_platforms(str(path))
    except Exception:  # noqa: BLE001 - unreadable archives are reported by the reader
        return
    if platforms and fmpy.platform not in platforms:
        raise chk.fail(key, f"{path.name} has binaries for {', '.join(platforms)} only; this "
                       f"machine needs {fmpy.platform}")


def _resolve_fmu_path(raw: str, base: Path, fmu_dir: Path | None) -> Path:
    p = Path(raw)
    if fmu_dir is not None and p.parent.name == "fmus":
        return (Path(fmu_dir) / p.name).resolve()
    if fmu_dir is not None and p.parent.name == "fmi3" and p.parent.parent.name == "fmus":
        return (Path(fmu_dir) / "fmi3" / p.name).resolve()
    return (p if p.is_absolute() else base / p).resolve()


def parse_config(tree: Mapping[str, Any], file: Path | str, *,
                 fmu_dir: Path | str | None = None) -> Scenario:
    """Check a parsed config (see the module docstring) and build the scenario.

    Args:
        tree: The parsed TOML (with overrides applied).
        file: The config file (names it in messages; relative FMU paths start there).
        fmu_dir: Folder replacing ``.../fmus/`` in FMU paths.

    Raises:
        ConfigError: Anything wrong; the message names the file and the key.
    """
    chk = Checker(file)
    base = Path(file).resolve().parent
    fdir = Path(fmu_dir).resolve() if fmu_dir is not None else None
    chk.table("", tree)
    chk.keys("", tree, _TOP_KEYS)
    description = chk.string("description", tree.get("description", ""))

    sim = chk.table("simulation", tree.get("simulation", {}))
    chk.keys("simulation", sim, SIMULATION_KEYS)
    step = chk.number("simulation.step", sim.get("step", 1e-3), 0.0, 10.0, lo_open=True,
                      unit="s")
    start = chk.number("simulation.start", sim.get("start", 0.0), -1e9, 1e9, unit="s")
    stop = chk.number("simulation.stop", sim.get("stop", 10.0), start, 1e9, lo_open=True,
                      unit="s")
    n = (stop - start) / step
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise chk.fail("simulation.stop", f"stop - start = {stop - start:g} s is not a whole "
                       f"number of steps of {step:g} s")
    if round(n) > 1e9:
        raise chk.fail("simulation.stop", f"{round(n)} steps is more than 1e9")
    algorithm = chk.string("simulation.algorithm", sim.get("algorithm", "gauss-seidel"),
                           ("gauss-seidel", "jacobi"))
    order = chk.strings("simulation.order", sim["order"]) if "order" in sim else None
    record = chk.strings("simulation.record", sim["record"]) if "record" in sim else None
    decimation = chk.integer("simulation.decimation", sim.get("decimation", 1), 1, 10**9)
    step_timeout = (chk.number("simulation.step_timeout", sim["step_timeout"], 0.0, 1e6,
                               lo_open=True, unit="s") if "step_timeout" in sim else None)
    auto_connect = chk.boolean("simulation.auto_connect", sim.get("auto_connect", True))
    init_passes = chk.integer("simulation.init_passes", sim.get("init_passes", 3), 1, 100)

    fmus_tbl = chk.table("fmus", tree.get("fmus", {}))
    if not fmus_tbl:
        raise chk.fail("fmus", "expected at least one [fmus.<instance>] table")
    specs: list[FmuSpec] = []
    models: dict[str, str] = {}
    for inst, entry in fmus_tbl.items():
        key = f"fmus.{inst}"
        if not _NAME.match(inst):
            raise chk.fail(key, "instance names are identifiers ([A-Za-z_][A-Za-z0-9_]*)")
        entry = chk.table(key, entry)
        chk.keys(key, entry, ("path", "parameters", "step"))
        own_step = (chk.number(f"{key}.step", entry["step"], 0.0, 10.0, lo_open=True, unit="s")
                    if "step" in entry else None)
        if "path" not in entry:
            raise chk.fail(f"{key}.path", "missing: the .fmu file of this instance")
        raw = chk.string(f"{key}.path", entry["path"])
        path = _resolve_fmu_path(raw, base, fdir)
        if not path.is_file():
            hint = " (build the FMUs with `cranefmu build` or pass --fmu-dir)" \
                if Path(raw).parent.name == "fmus" else ""
            raise chk.fail(f"{key}.path", f"FMU file {str(path)!r} does not exist{hint}")
        try:
            md = read_model_description(path)
        except SystemDefinitionError as exc:
            raise chk.fail(f"{key}.path", str(exc)) from None
        _check_platform(chk, f"{key}.path", path)
        params = chk.table(f"{key}.parameters", entry.get("parameters", {}))
        variables = {v.name: v for v in md.modelVariables}
        clean: dict[str, float | int | bool | str] = {}
        for pname, value in params.items():
            pkey = f"{key}.parameters.{pname}"
            v = variables.get(pname)
            if v is None or v.causality not in ("parameter", "input"):
                settable = sorted(x.name for x in md.modelVariables
                                  if x.causality in ("parameter", "input"))
                what = "no such variable" if v is None else f"causality is {v.causality}"
                raise chk.fail(pkey, f"{md.modelName} cannot take it ({what}); its parameters "
                               f"and inputs: {', '.join(settable)}")
            if v.variability == "constant":
                raise chk.fail(pkey, f"{md.modelName}.{pname} is a constant")
            if v.type == "Real":
                clean[pname] = chk.number(pkey, value, unit=v.unit or "")
            elif v.type in ("Integer", "Enumeration"):
                clean[pname] = chk.integer(pkey, value, -2**31, 2**31 - 1)
            elif v.type == "Boolean":
                clean[pname] = chk.boolean(pkey, value)
            else:
                clean[pname] = chk.string(pkey, value)
        # Our own FMUs first: their ParamSpec messages carry unit and meaning.
        _check_own_parameters(chk, inst, md, clean)
        for pname, value in clean.items():
            v = variables[pname]
            if v.type in ("Real", "Integer"):
                lo = float(v.min) if v.min is not None else -math.inf
                hi = float(v.max) if v.max is not None else math.inf
                if not lo <= float(value) <= hi:
                    unit = f" {v.unit}" if v.unit else ""
                    raise chk.fail(f"{key}.parameters.{pname}",
                                   f"{value!r}{unit} is outside [{lo:g}, {hi:g}]{unit} "
                                   "(min/max of the FMU's modelDescription.xml)")
        specs.append(FmuSpec(inst, path, clean, own_step))
        models[inst] = md.modelName

    conns_raw = tree.get("connections", [])
    if not isinstance(conns_raw, list):
        raise chk.fail("connections", f"expected an array of tables ([[connections]]), got "
                       f"{_type_name(conns_raw)}")
    connections: list[tuple[str, str]] = []
    for i, c in enumerate(conns_raw):
        key = f"connections[{i}]"
        c = chk.table(key, c)
        chk.keys(key, c, ("from", "to"))
        for end in ("from", "to"):
            if end not in c:
                raise chk.fail(f"{key}.{end}", "missing ('instance.variable')")
            s = chk.string(f"{key}.{end}", c[end])
            inst, _, var = s.partition(".")
            if not var or inst not in fmus_tbl:
                raise chk.fail(f"{key}.{end}", f"{s!r} must be 'instance.variable' with an "
                               f"instance of [fmus]: {', '.join(fmus_tbl)}")
        connections.append((c["from"], c["to"]))

    met = chk.table("metrics", tree.get("metrics", {}))
    chk.keys("metrics", met, ("settle_time", "limits"))
    settle = chk.number("metrics.settle_time", met.get("settle_time", 3.0), 0.0, 1e6, unit="s")
    limits_tbl = chk.table("metrics.limits", met.get("limits", {}))
    limits: dict[str, float] = {}
    for name, value in limits_tbl.items():
        if name not in METRIC_NAMES:
            raise chk.fail(f"metrics.limits.{name}",
                           f"unknown metric; known: {', '.join(METRIC_NAMES)}")
        limits[name] = chk.number(f"metrics.limits.{name}", value, 0.0)

    system = System(fmus=specs, connections=connections, auto_connect=auto_connect, step=step,
                    start=start, stop=stop, algorithm=algorithm, order=order, record=record,
                    decimation=decimation, step_timeout=step_timeout, init_passes=init_passes)
    try:
        check_system(system)
    except SystemDefinitionError as exc:
        key = (str(exc).split(" ", 1)[0] if str(exc).startswith("fmus.")
               else "connections" if "connection" in str(exc) or "input" in str(exc)
               else "simulation.order" if str(exc).startswith("order")
               else "simulation.record" if str(exc).startswith("record") else "fmus")
        raise chk.fail(key, str(exc)) from None
    return Scenario(path=Path(file), system=system,
                    metrics=MetricSettings(settle_time=settle, limits=limits),
                    description=description, models=models)


def read_toml(path: Path, error: type[ConfigError] = ConfigError) -> dict[str, Any]:
    """The parsed TOML file ``path``.

    Raises:
        ConfigError: (or ``error``) The file cannot be read or is not valid TOML.
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise error(path, "", f"cannot read the file: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(path, "", f"not valid TOML: {exc}") from None


def is_parameter_override(key: str) -> bool:
    """True when the override ``key`` sets an FMU parameter (``"inst.param"``), False when it
    sets another config value (a simulation key, ``fmu_dir`` or a dotted path into a
    section; see :func:`apply_overrides`).

    Raises:
        ValueError: ``key`` is none of these.
    """
    parts = key.split(".") if isinstance(key, str) else []
    if key == "fmu_dir" or (parts and parts[0] in _TOP_KEYS) or key in SIMULATION_KEYS:
        return False
    if len(parts) == 2 and all(parts):
        return True
    raise ValueError(
        f"override {key!r}: expected 'instance.parameter', a simulation key "
        f"({', '.join(SIMULATION_KEYS)}), fmu_dir or a dotted path starting with one of "
        f"{', '.join(_TOP_KEYS)}")


def load_config(path: Path | str, overrides: Mapping[str, Any] | None = None, *,
                fmu_dir: Path | str | None = None) -> Scenario:
    """Read, override and check a TOML scenario config.

    Args:
        path: The ``.toml`` file.
        overrides: Values replacing the file's (module docstring); a key ``"fmu_dir"`` is
            taken as the ``fmu_dir`` argument.
        fmu_dir: Folder replacing ``.../fmus/`` in FMU paths.

    Raises:
        ConfigError: Unreadable file, bad TOML, or any check failing.
    """
    path = Path(path)
    tree = read_toml(path)
    if overrides:
        ov = dict(overrides)
        if "fmu_dir" in ov:
            fmu_dir = ov.pop("fmu_dir")
        try:
            tree = apply_overrides(tree, ov)
        except ValueError as exc:
            raise ConfigError(path, "", str(exc)) from None
    return parse_config(tree, path, fmu_dir=fmu_dir)


def load_scenario(path: Path | str, overrides: Mapping[str, Any] | None = None, *,
                  fmu_dir: Path | str | None = None) -> Scenario:
    """A scenario from a ``.toml`` config or an ``.ssp`` archive (dispatch on the suffix).

    SSP archives are read by :func:`cranefmu.cosim.ssp_read.load_ssp_scenario`. For them,
    overrides may set simulation keys (``"stop"``, ``"simulation.algorithm"``, ...) and
    ``"inst.param"`` values; ``fmu_dir`` does not apply (the archive carries its FMUs).
    """
    path = Path(path)
    if path.suffix.lower() != ".ssp":
        return load_config(path, overrides, fmu_dir=fmu_dir)
    if fmu_dir is not None:
        raise ConfigError(path, "--fmu-dir", "an SSP archive carries its own FMUs")
    if not path.is_file():
        raise ConfigError(path, "", "the file does not exist")
    try:
        scenario = ssp_read.load_ssp_scenario(path)
    except CraneError as exc:
        raise ConfigError(path, "", str(exc)) from None
    system = scenario.system
    specs = {f.name: f for f in system.fmus}
    for key, value in (overrides or {}).items():
        parts = key.split(".")
        if parts[0] == "simulation" and len(parts) == 2:
            parts = parts[1:]
        if len(parts) == 1 and parts[0] in SIMULATION_KEYS:
            setattr(system, parts[0], value)
        elif len(parts) == 2 and parts[0] in specs:
            specs[parts[0]].parameters[parts[1]] = value
        else:
            raise ConfigError(path, key, "overrides of an SSP archive are simulation keys "
                              f"({', '.join(SIMULATION_KEYS)}) or 'instance.parameter' with "
                              f"an instance of {', '.join(specs)}")
    try:
        check_system(system)
    except SystemDefinitionError as exc:
        raise ConfigError(path, "", str(exc)) from None
    return scenario
