"""What the master runs: FMU instances, connections, settings, and the checked form of them.

A :class:`System` lists FMU instances (:class:`FmuSpec`), explicit connections and the
master settings. :func:`cranefmu.cosim.checks.check_system` turns it into a
:class:`CheckedSystem` (model descriptions, resolved :class:`Connection` list, stepping
order, recorded variables) without instantiating anything; the run
(:mod:`cranefmu.cosim.master`) starts from that.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..runtime.errors import CraneError

#: FMI types the master exchanges between FMUs and records (as float64).
EXCHANGE_TYPES = ("Real", "Integer", "Boolean")


@dataclass
class FmuSpec:
    """One FMU instance.

    Attributes:
        name: Instance name (unique in the system; used in ``"inst.var"`` names).
        path: The ``.fmu`` file (any FMI 2.0 co-simulation FMU).
        parameters: Values set before initialisation (parameters and start values), by
            variable name; Real takes int/float, Integer int, Boolean bool, String str.
    """

    name: str
    path: Path
    parameters: dict[str, float | int | bool | str] = field(default_factory=dict)


@dataclass
class System:
    """FMU instances, their connections and the master settings.

    Attributes:
        fmus: The instances.
        connections: Explicit ``("inst.var", "inst.var")`` output -> input pairs; they
            override automatic connections of the same input.
        auto_connect: Connect outputs to inputs of equal name across instances.
        step: Communication step in s (> 0).
        start: Start time in s.
        stop: Stop time in s (> start).
        algorithm: ``"gauss-seidel"`` or ``"jacobi"``.
        order: Explicit Gauss-Seidel order (every instance name exactly once).
        record: ``"inst.var"`` names to record; None = every output of every FMU.
        decimation: Record every ``decimation``-th communication point (the first is
            always recorded, the last whenever the run completes).
        step_timeout: Wall-time limit in s of one ``doStep`` call; None = no limit.
        init_passes: Passes of the initial output exchange (>= 1; loops need several).
    """

    fmus: list[FmuSpec]
    connections: list[tuple[str, str]] = field(default_factory=list)
    auto_connect: bool = True
    step: float = 1e-3
    start: float = 0.0
    stop: float = 10.0
    algorithm: str = "gauss-seidel"
    order: list[str] | None = None
    record: list[str] | None = None
    decimation: int = 1
    step_timeout: float | None = None
    init_passes: int = 3


class SystemDefinitionError(CraneError, ValueError):
    """The system is inconsistent: unknown instance or variable, wrong causality/type, ..."""


@dataclass(frozen=True)
class Connection:
    """A resolved connection ``src_inst.src_var -> dst_inst.dst_var`` (``explicit`` if given)."""

    src_inst: str
    src_var: str
    dst_inst: str
    dst_var: str
    explicit: bool

    def __str__(self) -> str:
        return f"{self.src_inst}.{self.src_var} -> {self.dst_inst}.{self.dst_var}"


@dataclass(frozen=True)
class CheckedSystem:
    """A system that passed :func:`~cranefmu.cosim.checks.check_system`.

    Attributes:
        system: The system as given.
        mds: Instance name -> fmpy model description.
        connections: Every resolved connection, sorted by destination.
        unconnected: Inputs ``"inst.var"`` that keep their start values.
        order: Stepping order (every instance once).
        record: Recorded ``"inst.var"`` names, in column order.
    """

    system: System
    mds: dict[str, Any]
    connections: list[Connection]
    unconnected: list[str]
    order: list[str]
    record: list[str]
