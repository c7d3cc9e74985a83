"""Completing pythonfmu's modelDescription.xml from the FMU class's own tables.

pythonfmu writes no units, no ``InitialUnknowns`` and no output dependencies, so
``fmpy validate`` fails. :func:`patch_model_description` rewrites it from the FMU class's
ParamSpec/VarSpec tables: a unit (and the finite range) on every Real, ``UnitDefinitions``
with SI base-unit exponents (:func:`~cranefmu.build.units.parse_unit`), a complete
``ModelStructure`` (outputs are computed in ``do_step``, so they depend on no input
directly: ``dependencies=""``), a ``DefaultExperiment``, and only capabilities that work
(FMU state get/set and serialisation are tested in tests/test_fmu_state.py).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

from .. import __version__
from ..runtime.fmus.base import PYTHONFMU_VERSION, CraneSlave
from .units import Dimension, parse_unit


def _fmt(value: float) -> str:
    return repr(float(value))


def set_unit_and_range(el: ET.Element, cls: type, name: str,
                       units: dict[str, Dimension]) -> None:
    """Put the unit and the finite range of variable ``name`` from ``cls``'s tables on the
    element ``el`` (FMI 2.0's ``<Real>``, FMI 3.0's ``<Float64>``); collect the unit.

    Raises:
        ValueError: The tables give the variable no unit, or the unit does not parse.
    """
    spec = cls.variable_specs().get(name)
    if spec is None or not getattr(spec, "unit", ""):
        raise ValueError(f"{cls.__name__}: Real variable '{name}' has no unit in the "
                         "class's PARAMS/INPUTS/OUTPUTS tables (variable_specs)")
    try:
        units[spec.unit] = parse_unit(spec.unit)
    except ValueError as exc:
        raise ValueError(f"{cls.__name__}: variable '{name}': {exc}") from None
    el.set("unit", spec.unit)
    lo, hi = getattr(spec, "min", -math.inf), getattr(spec, "max", math.inf)
    if math.isfinite(lo):
        el.set("min", _fmt(lo))
    if math.isfinite(hi):
        el.set("max", _fmt(hi))


def place_units_and_experiment(root: ET.Element, units: dict[str, Dimension],
                               cls: type) -> None:
    """Replace ``UnitDefinitions`` (after ``CoSimulation``) and ``DefaultExperiment``
    (before ``ModelVariables``) in schema order (the same in FMI 2.0 and 3.0)."""
    for old in root.findall("UnitDefinitions") + root.findall("DefaultExperiment"):
        root.remove(old)
    ud = ET.Element("UnitDefinitions")
    for uname in sorted(units):
        u = ET.SubElement(ud, "Unit", {"name": uname})
        ET.SubElement(u, "BaseUnit", units[uname].base_unit_attrib())
    root.insert(list(root).index(root.find("CoSimulation")) + 1, ud)
    de = ET.Element("DefaultExperiment", {"startTime": "0.0",
                                          "stopTime": _fmt(cls.DEFAULT_STOP),
                                          "stepSize": _fmt(cls.DEFAULT_STEP)})
    root.insert(list(root).index(root.find("ModelVariables")), de)


def stamp(root: ET.Element, tag: str, library: str, native: bool) -> None:
    """Name cranefmu, the bundle ``tag``, the FMI ``library`` (name and version) and the
    native wrapper, when there is one, as the ``generationTool``."""
    root.set("generationTool", f"cranefmu {__version__} (bundle {tag}, {library}"
                               f"{', native wrapper' if native else ''})")


def child(root: ET.Element, name: str, cls: type, library: str) -> ET.Element:
    """The element ``name`` the FMI ``library`` wrote under ``root``.

    Raises:
        ValueError: It wrote none.
    """
    el = root.find(name)
    if el is None:
        raise ValueError(f"{cls.__name__}: {library} wrote no {name} element")
    return el


def set_capabilities(root: ET.Element, cls: type, library: str,
                     flags: dict[str, str]) -> None:
    """Set the ``CoSimulation`` element's capability attributes ``flags``."""
    cs = child(root, "CoSimulation", cls, library)
    for key, value in flags.items():
        cs.set(key, value)


def new_model_structure(root: ET.Element) -> ET.Element:
    """An empty ``ModelStructure`` at the end of ``root`` in place of the library's."""
    old_ms = root.find("ModelStructure")
    if old_ms is not None:
        root.remove(old_ms)
    return ET.SubElement(root, "ModelStructure")


def serialise(root: ET.Element) -> bytes:
    """The modelDescription.xml of ``root``, indented, UTF-8 with its declaration."""
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def patch_model_description(xml: bytes, cls: type[CraneSlave], tag: str, native: bool
                            ) -> bytes:
    """Complete pythonfmu's modelDescription.xml (see the module docstring).

    Args:
        xml: modelDescription.xml as pythonfmu wrote it.
        cls: The FMU class (a :class:`cranefmu.runtime.fmus.base.CraneSlave` subclass).
        tag: Name of the bundled package.
        native: Whether the Linux binary is the native wrapper (noted in the description).

    Returns:
        The new modelDescription.xml.

    Raises:
        ValueError: A Real variable without a unit in the class's tables, or a bad unit.
    """
    root = ET.fromstring(xml)
    stamp(root, tag, f"PythonFMU {PYTHONFMU_VERSION}", native)
    desc = re.sub(r" \[cranefmu [^\]]*\]$", "", root.get("description") or cls.__name__)
    root.set("description", f"{desc} [cranefmu {__version__}, {tag}]")

    set_capabilities(root, cls, "pythonfmu", {
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })

    mv = child(root, "ModelVariables", cls, "pythonfmu")
    units: dict[str, Dimension] = {}
    outputs: list[int] = []
    for index, sv in enumerate(mv.findall("ScalarVariable"), start=1):
        name = sv.get("name", "")
        if sv.get("causality") == "output":
            outputs.append(index)
        real = sv.find("Real")
        if real is None:
            continue
        set_unit_and_range(real, cls, name, units)
        if sv.get("causality") == "output":
            sv.set("initial", "calculated")
            real.attrib.pop("start", None)

    place_units_and_experiment(root, units, cls)

    ms = new_model_structure(root)
    if outputs:
        out_el = ET.SubElement(ms, "Outputs")
        for index in outputs:
            # Outputs change only in doStep: no direct feed-through from any input.
            ET.SubElement(out_el, "Unknown", {"index": str(index), "dependencies": ""})
        init_el = ET.SubElement(ms, "InitialUnknowns")
        for index in outputs:
            # No dependencies attribute: in initialisation mode an output may depend on
            # every parameter and input (the controller's initial command does).
            ET.SubElement(init_el, "Unknown", {"index": str(index)})
    return serialise(root)
