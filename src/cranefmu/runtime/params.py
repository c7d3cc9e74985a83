"""Parameter specifications: one table per model, with unit, meaning and physical range.

The same :class:`ParamSpec` table drives validation in the plain-Python models, the
FMU variable declarations (unit, description, start value) and config checking in the
master, so a range is written down exactly once.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from .errors import ParameterError


@dataclass(frozen=True)
class ParamSpec:
    """A real-valued parameter.

    Attributes:
        name: Variable name as it appears in the FMU and in configs.
        default: Default value, in ``unit``.
        unit: SI unit symbol ("kg", "m", "N/(m/s)", "1" for dimensionless, ...).
        description: One-line meaning, shown in modelDescription.xml.
        min: Lower bound of the physical range (inclusive unless ``min_open``).
        max: Upper bound of the physical range (inclusive unless ``max_open``).
        min_open: The lower bound itself is not allowed (e.g. a mass must be > 0).
        max_open: The upper bound itself is not allowed.
        tunable: May change after initialisation (FMI variability "tunable").
    """

    name: str
    default: float
    unit: str
    description: str
    min: float = -math.inf
    max: float = math.inf
    min_open: bool = False
    max_open: bool = False
    tunable: bool = False

    def range_text(self) -> str:
        """The allowed range as text, e.g. ``(0, 5100] kg``."""
        lo = "(" if self.min_open or math.isinf(self.min) else "["
        hi = ")" if self.max_open or math.isinf(self.max) else "]"
        return f"{lo}{self.min:g}, {self.max:g}{hi} {self.unit}"

    def check(self, value: object) -> float:
        """Return ``value`` as float, or raise :class:`ParameterError` naming the range."""
        try:
            v = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ParameterError(
                f"parameter '{self.name}' = {value!r} is not a number; allowed range "
                f"{self.range_text()}"
            ) from None
        ok = math.isfinite(v)
        ok = ok and (v > self.min if self.min_open else v >= self.min)
        ok = ok and (v < self.max if self.max_open else v <= self.max)
        if not ok:
            raise ParameterError(
                f"parameter '{self.name}' = {v:g} {self.unit} is outside the allowed range "
                f"{self.range_text()} ({self.description})"
            )
        return v


def spec_table(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    """Index a spec table by name (names must be unique)."""
    table: dict[str, ParamSpec] = {}
    for s in specs:
        if s.name in table:
            raise ValueError(f"duplicate parameter spec {s.name!r}")
        table[s.name] = s
    return table


def defaults(specs: Iterable[ParamSpec]) -> dict[str, float]:
    """Default value of every parameter in ``specs``."""
    return {s.name: s.default for s in specs}


def validate(
    specs: Iterable[ParamSpec], values: Mapping[str, object], *, owner: str = ""
) -> dict[str, float]:
    """Check ``values`` against ``specs`` and fill in defaults.

    Args:
        specs: The model's parameter table.
        values: Parameter values to check; names not in ``specs`` are refused.
        owner: Model name used in messages ("CranePlant", ...).

    Returns:
        Every parameter of ``specs`` with its checked value.

    Raises:
        ParameterError: An unknown name, a non-number or a value out of range.
    """
    table = spec_table(specs)
    unknown = sorted(set(values) - set(table))
    if unknown:
        where = f" of {owner}" if owner else ""
        raise ParameterError(
            f"unknown parameter(s){where}: {', '.join(unknown)}; known: {', '.join(table)}"
        )
    out = defaults(table.values())
    for name, value in values.items():
        out[name] = table[name].check(value)
    return out


@dataclass(frozen=True)
class VarSpec:
    """A real-valued input or output of a model.

    Attributes:
        name: Variable name (the interface contract's name for contract variables).
        unit: SI unit symbol.
        description: One-line meaning.
        start: Value before the first computation (inputs) or a placeholder (outputs).
        min: Lower end of the plausible range of an input (inclusive). A value outside
            ``[min, max]`` is a broken signal, not an operating point: the FMU binding
            refuses it with :class:`~cranefmu.runtime.errors.InputError` (and the builder writes
            the finite bounds into modelDescription.xml).
        max: Upper end of the plausible range (inclusive).
    """

    name: str
    unit: str
    description: str
    start: float = 0.0
    min: float = -math.inf
    max: float = math.inf
