"""FMI 3.0 model descriptions in the master's terms.

The master exchanges values under FMI 2.0's type names (Real, Integer, Boolean). An FMI 3.0
model description is read once (:func:`normalise_types`) so that its Float64 variables are
Real and Int32 Integer (Boolean and String keep their names); every other FMI 3.0 type
keeps its own name and is refused where the master needs an exchange type, with that name.
With that, connections, parameters, recording and the value vector treat FMI 2.0 and FMI 3.0
FMUs alike, and a system may mix them.
"""

from __future__ import annotations

from typing import Any

#: FMI 3.0 type -> the master's exchange type name (FMI 2.0's).
FMI3_TYPE_NAMES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean",
                   "String": "String"}
#: The master's type name -> FMI 3.0 function suffix (fmi3Get<suffix>, fmi3Set<suffix>).
FMI3_SUFFIX = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean",
               "String": "String", "Enumeration": "Int64"}


def is_fmi3(md: Any) -> bool:
    """True for an FMI 3.0 model description."""
    return str(md.fmiVersion).startswith("3.")


def normalise_types(md: Any) -> Any:
    """Rename the variable types of an FMI 3.0 model description to the master's (in place;
    the master caches model descriptions, so this runs once per FMU file)."""
    for v in md.modelVariables:
        v.type = FMI3_TYPE_NAMES.get(v.type, v.type)
    return md


def call_name(md: Any, setter: bool, typ: str) -> str:
    """Name of the FMI get/set function of master type ``typ`` (for messages)."""
    if is_fmi3(md):
        return ("fmi3Set" if setter else "fmi3Get") + FMI3_SUFFIX.get(typ, typ)
    return ("fmi2Set" if setter else "fmi2Get") + typ


def instantiation_token(md: Any) -> str:
    """The GUID (FMI 2.0) or instantiation token (FMI 3.0) of a model description."""
    return (md.instantiationToken if is_fmi3(md) else md.guid) or ""
