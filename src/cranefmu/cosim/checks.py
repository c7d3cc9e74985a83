"""Checks of a :class:`~cranefmu.cosim.system.System` without instantiating anything.

Connections
    Automatic: an output feeds every input of the same name in *other* instances (an input
    fed by two outputs of that name is an error naming both). Explicit ``"a.x" -> "b.y"``
    entries override the automatic ones for the same input. Every connection is checked for
    existence, causality (output -> input) and type. Unconnected inputs keep their start
    values.

Parameters
    Every value of :attr:`FmuSpec.parameters` must name a variable that may be set before
    initialisation, with a Python type that fits its FMI type.

:func:`check_system` runs every check and returns a :class:`CheckedSystem`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .fmi3types import is_fmi3, normalise_types
from .ordering import stepping_order
from .system import (
    EXCHANGE_TYPES,
    CheckedSystem,
    Connection,
    FmuSpec,
    System,
    SystemDefinitionError,
)

_MD_CACHE: dict[tuple[str, float, int], Any] = {}


def read_model_description(path: Path | str) -> Any:
    """fmpy's model description of ``path`` (cached by path, mtime and size).

    Raises:
        SystemDefinitionError: Missing file, not an FMU, or not FMI 2.0/3.0 co-simulation.
    """
    from fmpy import read_model_description as _read

    p = Path(path).resolve()
    if not p.is_file():
        raise SystemDefinitionError(f"FMU file {str(p)!r} does not exist")
    st = p.stat()
    key = (str(p), st.st_mtime, st.st_size)
    if key not in _MD_CACHE:
        try:
            md = _read(str(p), validate=False)
        except Exception as exc:  # fmpy raises plain exceptions for broken archives
            raise SystemDefinitionError(f"{str(p)!r} is not a readable FMU: {exc}") from None
        if not (md.fmiVersion == "2.0" or is_fmi3(md)) or md.coSimulation is None:
            raise SystemDefinitionError(
                f"{str(p)!r} is FMI {md.fmiVersion} "
                f"{'with' if md.coSimulation else 'without'} co-simulation; "
                "the master needs FMI 2.0 or 3.0 co-simulation")
        # FMI 3.0 types in the master's (FMI 2.0) names: cranefmu.cosim.fmi3types.
        _MD_CACHE[key] = normalise_types(md) if is_fmi3(md) else md
    return _MD_CACHE[key]


def model_variables(md: Any) -> dict[str, Any]:
    """Variable name -> fmpy ScalarVariable of a model description."""
    return {v.name: v for v in md.modelVariables}


def _split(ref: str, what: str) -> tuple[str, str]:
    if not isinstance(ref, str) or "." not in ref:
        raise SystemDefinitionError(f"{what} {ref!r} must be 'instance.variable'")
    inst, var = ref.split(".", 1)
    return inst, var


def check_parameters(spec: FmuSpec, md: Any) -> None:
    """Check that every entry of ``spec.parameters`` may be set before initialisation.

    A settable variable has causality parameter or input, or initial exact/approx, is not
    constant, and the value's Python type fits the variable's FMI type.

    Raises:
        SystemDefinitionError: naming the instance, the variable and what was expected.
    """
    variables = model_variables(md)
    for name, value in spec.parameters.items():
        v = variables.get(name)
        if v is None:
            settable = sorted(n for n, x in variables.items()
                              if x.causality in ("parameter", "input"))
            raise SystemDefinitionError(
                f"{spec.name}: {md.modelName} has no variable {name!r}; settable: "
                f"{', '.join(settable)}")
        if v.variability == "constant" or not (
                v.causality in ("parameter", "input") or v.initial in ("exact", "approx")):
            raise SystemDefinitionError(
                f"{spec.name}.{name} (causality {v.causality}, variability {v.variability}) "
                "cannot be set before initialisation")
        ok = {
            "Real": isinstance(value, int | float) and not isinstance(value, bool),
            "Integer": isinstance(value, int) and not isinstance(value, bool),
            "Enumeration": isinstance(value, int) and not isinstance(value, bool),
            "Boolean": isinstance(value, bool),
            "String": isinstance(value, str),
        }.get(v.type, False)
        if not ok:
            raise SystemDefinitionError(
                f"{spec.name}.{name} is {v.type}; got {type(value).__name__} {value!r}")
        if v.type == "Real" and not math.isfinite(float(value)):
            raise SystemDefinitionError(f"{spec.name}.{name} = {value!r} is not finite")


def resolve_connections(system: System, mds: dict[str, Any]) -> tuple[list[Connection],
                                                                       list[str]]:
    """Resolve automatic and explicit connections and check them.

    Args:
        system: The system.
        mds: Instance name -> model description.

    Returns:
        The connections (sorted by destination) and the unconnected inputs ``"inst.var"``.

    Raises:
        SystemDefinitionError: Unknown instance/variable, wrong causality or type, or an
            input fed by two automatic sources.
    """
    vars_of = {n: model_variables(md) for n, md in mds.items()}

    def lookup(ref: str, causality: str, what: str) -> tuple[str, str, Any]:
        inst, var = _split(ref, what)
        if inst not in vars_of:
            raise SystemDefinitionError(
                f"{what} {ref!r}: no instance {inst!r}; instances: {', '.join(vars_of)}")
        v = vars_of[inst].get(var)
        if v is None:
            names = sorted(n for n, x in vars_of[inst].items() if x.causality == causality)
            raise SystemDefinitionError(
                f"{what} {ref!r}: {inst} has no variable {var!r}; its {causality}s: "
                f"{', '.join(names)}")
        if v.causality != causality:
            raise SystemDefinitionError(
                f"{what} {ref!r} has causality {v.causality}; a connection needs "
                f"{'an output' if causality == 'output' else 'an input'} here")
        if v.type not in EXCHANGE_TYPES:
            raise SystemDefinitionError(f"{what} {ref!r} is {v.type}; the master exchanges "
                                        f"{', '.join(EXCHANGE_TYPES)} only")
        return inst, var, v

    explicit: dict[tuple[str, str], Connection] = {}
    for pair in system.connections:
        if not (isinstance(pair, tuple | list) and len(pair) == 2):
            raise SystemDefinitionError(f"connection {pair!r} must be a (from, to) pair")
        si, sv, svar = lookup(pair[0], "output", "connection source")
        di, dv, dvar = lookup(pair[1], "input", "connection target")
        if si == di:
            raise SystemDefinitionError(f"connection {pair[0]} -> {pair[1]} loops back "
                                        "into the same instance")
        if svar.type != dvar.type:
            raise SystemDefinitionError(
                f"connection {pair[0]} ({svar.type}) -> {pair[1]} ({dvar.type}): types differ")
        if (di, dv) in explicit:
            raise SystemDefinitionError(
                f"input {pair[1]} is the target of two connections: from "
                f"{explicit[(di, dv)].src_inst}.{explicit[(di, dv)].src_var} and {pair[0]}")
        explicit[(di, dv)] = Connection(si, sv, di, dv, True)

    conns = dict(explicit)
    unconnected: list[str] = []
    outputs_by_name: dict[str, list[tuple[str, Any]]] = {}
    for inst, vs in vars_of.items():
        for v in vs.values():
            if v.causality == "output" and v.type in EXCHANGE_TYPES:
                outputs_by_name.setdefault(v.name, []).append((inst, v))
    for inst, vs in vars_of.items():
        for v in vs.values():
            if v.causality != "input" or (inst, v.name) in explicit:
                continue
            srcs = [(si, sv) for si, sv in outputs_by_name.get(v.name, []) if si != inst]
            if system.auto_connect and len(srcs) > 1:
                raise SystemDefinitionError(
                    f"input {inst}.{v.name} would be fed by "
                    f"{' and '.join(f'{si}.{v.name}' for si, _ in srcs)}; "
                    "give an explicit connection for it")
            if system.auto_connect and srcs:
                si, sv = srcs[0]
                if sv.type != v.type:
                    raise SystemDefinitionError(
                        f"automatic connection {si}.{v.name} ({sv.type}) -> {inst}.{v.name} "
                        f"({v.type}): types differ")
                conns[(inst, v.name)] = Connection(si, v.name, inst, v.name, False)
            else:
                unconnected.append(f"{inst}.{v.name}")
    return sorted(conns.values(), key=lambda c: (c.dst_inst, c.dst_var)), unconnected


def check_system(system: System) -> CheckedSystem:
    """Check a system without instantiating anything.

    Returns:
        The model descriptions, resolved connections, unconnected inputs, stepping order
        and recorded variables.

    Raises:
        SystemDefinitionError: Anything inconsistent (names the field and the value).
    """
    if not system.fmus:
        raise SystemDefinitionError("the system has no FMUs")
    names = [f.name for f in system.fmus]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SystemDefinitionError(f"instance names must be unique; repeated: {', '.join(dup)}")
    for n in names:
        if not n or "." in n:
            raise SystemDefinitionError(f"instance name {n!r} must be non-empty without '.'")
    if not (isinstance(system.step, int | float) and math.isfinite(system.step)
            and system.step > 0):
        raise SystemDefinitionError(f"step = {system.step!r} s must be finite and > 0")
    if not (math.isfinite(system.start) and math.isfinite(system.stop)
            and system.stop > system.start):
        raise SystemDefinitionError(
            f"stop = {system.stop!r} s must be finite and > start = {system.start!r} s")
    if system.algorithm not in ("gauss-seidel", "jacobi"):
        raise SystemDefinitionError(
            f"algorithm = {system.algorithm!r}; allowed: 'gauss-seidel', 'jacobi'")
    if not (isinstance(system.decimation, int) and system.decimation >= 1):
        raise SystemDefinitionError(f"decimation = {system.decimation!r} must be an int >= 1")
    if system.step_timeout is not None and not (system.step_timeout > 0):
        raise SystemDefinitionError(f"step_timeout = {system.step_timeout!r} s must be > 0")
    if not (isinstance(system.init_passes, int) and system.init_passes >= 1):
        raise SystemDefinitionError(f"init_passes = {system.init_passes!r} must be an int >= 1")
    mds: dict[str, Any] = {}
    for spec in system.fmus:
        try:
            mds[spec.name] = read_model_description(spec.path)
        except SystemDefinitionError as exc:
            raise SystemDefinitionError(f"{spec.name}: {exc}") from None
        check_parameters(spec, mds[spec.name])
    conns, unconnected = resolve_connections(system, mds)
    if system.order is not None:
        if sorted(system.order) != sorted(names):
            raise SystemDefinitionError(
                f"order = {system.order!r} must name every instance exactly once: "
                f"{', '.join(sorted(names))}")
        order = list(system.order)
    else:
        order = stepping_order(names, conns)
    if system.record is None:
        record = [f"{f.name}.{v.name}" for f in system.fmus
                  for v in mds[f.name].modelVariables
                  if v.causality == "output" and v.type in EXCHANGE_TYPES]
    else:
        record = list(system.record)
        for ref in record:
            inst, var = _split(ref, "record entry")
            if inst not in mds:
                raise SystemDefinitionError(
                    f"record entry {ref!r}: no instance {inst!r}; instances: {', '.join(names)}")
            v = model_variables(mds[inst]).get(var)
            if v is None or v.type not in EXCHANGE_TYPES:
                raise SystemDefinitionError(
                    f"record entry {ref!r}: {inst} has no Real/Integer/Boolean variable {var!r}")
        dup = sorted({r for r in record if record.count(r) > 1})
        if dup:
            raise SystemDefinitionError(f"record lists {', '.join(dup)} more than once")
    return CheckedSystem(system=system, mds=mds, connections=conns, unconnected=unconnected,
                         order=order, record=record)

