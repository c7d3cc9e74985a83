"""Mapping sweep variables onto the FMU parameters of the base scenario.

Derived variables (:data:`~cranefmu.sweep.spec.DERIVED_VARIABLES`, meaning in
:mod:`cranefmu.sweep.spec`) set related parameters of several FMUs together; a variable
``"instance.parameter"`` sets that parameter.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..cosim.checks import read_model_description
from ..cosim.config import is_parameter_override, load_config
from .spec import SweepSpec, sweep_error


@dataclass
class BaseInfo:
    """What a sweep needs to know about its base scenario.

    Attributes:
        models: instance name -> model name (``CranePlant``, ``Drive``, ...).
        params: instance name -> {parameter: base value} (FMU defaults overlaid with the
            config's values).
        units: instance name -> {parameter: unit}.
        limits: The base scenario's metric limits (``[metrics.limits]``).
    """

    models: dict[str, str]
    params: dict[str, dict[str, Any]]
    units: dict[str, dict[str, str]]
    limits: dict[str, float] = field(default_factory=dict)

    def instances(self, model: str) -> list[str]:
        """Instances of one model, in config order."""
        return [i for i, m in self.models.items() if m == model]


def inspect_base(spec: SweepSpec) -> BaseInfo:
    """Load the base scenario and read its FMUs' parameters; check the sweep's names.

    Raises:
        SweepFileError: A variable names an unknown instance or parameter, or a derived
            variable has no FMU to act on.
    """
    scenario = load_config(spec.base, spec.fixed or None)
    models: dict[str, str] = {}
    params: dict[str, dict[str, Any]] = {}
    units: dict[str, dict[str, str]] = {}
    for f in scenario.system.fmus:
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
    info = BaseInfo(models, params, units, dict(scenario.metrics.limits))
    for section, names in (("set", list(spec.fixed)), ("grid", [n for n, _ in spec.grid]),
                           ("random", [r.name for r in spec.random])):
        for name in names:
            if section == "set" and not is_parameter_override(name):
                continue
            _check_target(info, f"{section}.{name}", name)
    # Two variables setting the same FMU parameter would silently overwrite each other
    # ([set] values are the base the variables vary from, so they may be overridden).
    owner: dict[str, str] = {}
    for name in spec.variables:
        for target in variant_parameters(info, {name: base_value(info, name)}):
            if target in owner and owner[target] != name:
                raise sweep_error(name, name, f"sets {target}, which '{owner[target]}' sets too")
            owner[target] = name
    return info


def _check_target(info: BaseInfo, key: str, name: str) -> None:
    need = {"rope_length": "CranePlant", "friction_scale": "CranePlant", "drive_lag": "Drive"}
    if name in need:
        if not info.instances(need[name]):
            raise sweep_error(key, name, f"derived variable needs a {need[name]} FMU in the base "
                        f"scenario; it has {info.models}")
        return
    inst, _, par = name.partition(".")
    if inst not in info.models:
        raise sweep_error(key, name, f"unknown instance '{inst}'; known: {', '.join(info.models)}")
    if par not in info.params[inst]:
        raise sweep_error(key, name, f"{info.models[inst]} instance '{inst}' has no parameter "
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
