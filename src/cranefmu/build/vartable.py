"""The variable table the native wrapper checks FMI calls against.

``native/fmi2_guard.c`` refuses unknown value references, the wrong type and sets that
FMI 2.0 forbids (outputs, fixed parameters after initialisation, ...) before any call
reaches Python; it reads this table from ``binaries/linux64/<modelIdentifier>.variables``
next to itself once per process. Written from the final modelDescription.xml, so the two
never disagree. Format (text, one record a line)::

    cranefmu-variables 1
    guid <GUID>
    category <log category>
    var <valueReference> <R|I|B|S> <causality> <variability> <initial or -> <name>
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

#: FMI 2.0 defaults (modelDescription schema) when an attribute is absent.
_DEFAULT_CAUSALITY = "local"
_DEFAULT_VARIABILITY = "continuous"
_TYPES = {"Real": "R", "Integer": "I", "Enumeration": "I", "Boolean": "B", "String": "S"}


def _initial(causality: str, variability: str, given: str | None) -> str:
    """``initial`` of a variable, with FMI 2.0's default (table in section 2.2.7)."""
    if given:
        return given
    if causality in ("parameter",) or variability == "constant":
        return "exact"
    if causality in ("calculatedParameter", "output", "local"):
        return "calculated"
    return "-"  # inputs and the independent variable have no initial


def _header(root: ET.Element, token: str | None) -> list[str]:
    """The table's first lines: format, GUID (FMI 3.0: instantiation token), categories."""
    return (["cranefmu-variables 1", f"guid {token}"]
            + [f"category {c.get('name')}" for c in root.iter("Category")])


def _name(var: ET.Element) -> str:
    """The variable's name, which the space-separated table must be able to hold."""
    name = var.get("name", "")
    if not name or any(ch.isspace() for ch in name):
        raise ValueError(f"variable name {name!r} is empty or contains white space")
    return name


def _record(var: ET.Element, name: str, kind: str) -> str:
    """The ``var`` line of a variable element of type letter ``kind``."""
    causality = var.get("causality", _DEFAULT_CAUSALITY)
    variability = var.get("variability", _DEFAULT_VARIABILITY)
    initial = _initial(causality, variability, var.get("initial"))
    return (f"var {var.get('valueReference')} {kind} {causality} {variability} "
            f"{initial} {name}")


def variable_table(model_description: bytes) -> str:
    """The table (see the module docstring) of a modelDescription.xml.

    Raises:
        ValueError: A variable name with white space (the table is space-separated) or
            a variable without a type element.
    """
    root = ET.fromstring(model_description)
    lines = _header(root, root.get("guid"))
    for sv in root.iter("ScalarVariable"):
        name = _name(sv)
        kind = next((_TYPES[e.tag] for e in sv if e.tag in _TYPES), None)
        if kind is None:
            raise ValueError(f"variable {name!r} has no Real/Integer/Boolean/String element")
        lines.append(_record(sv, name, kind))
    return "\n".join(lines) + "\n"


#: FMI 3.0 variable elements the table can describe (the FMUs have Float64 and String).
_TYPES3 = {"Float64": "R", "Int32": "I", "Boolean": "B", "String": "S"}


def variable_table3(model_description: bytes) -> str:
    """The table of an FMI 3.0 modelDescription.xml (``native/fmi3_wrapper.c`` reads it
    from ``binaries/x86_64-linux/<modelIdentifier>.variables``); its ``guid`` line holds
    the instantiationToken. FMI 3.0 has the same causality/variability defaults and
    ``initial`` rules as FMI 2.0 for these variables.

    Raises:
        ValueError: A variable name with white space, or of a type the table has no letter
            for (Float32, Int8 ... Binary, Clock).
    """
    root = ET.fromstring(model_description)
    lines = _header(root, root.get("instantiationToken"))
    mv = root.find("ModelVariables")
    for var in [] if mv is None else list(mv):
        name = _name(var)
        if var.tag not in _TYPES3:
            raise ValueError(f"variable {name!r} is a {var.tag}; the wrapper checks "
                             f"{', '.join(_TYPES3)} only")
        lines.append(_record(var, name, _TYPES3[var.tag]))
    return "\n".join(lines) + "\n"
