"""FMU bindings: thin wrappers mapping FMU variables onto the models.

``*_fmu.py`` hold the FMI-independent model bindings (tables and hooks over
:class:`.common.CraneFmu`); :mod:`.base` binds them to FMI 2.0 (pythonfmu) and :mod:`.fmi3`
to FMI 3.0 (pythonfmu3). Only the binding asked for is imported, so an FMI 3.0 FMU never
needs pythonfmu and an FMI 2.0 FMU never needs pythonfmu3.
"""

#: model name -> module in this package holding the model binding of that name.
FMU_MODULES: dict[str, str] = {
    "CranePlant": "plant_fmu",
    "CraneController": "controller_fmu",
    "CraneTrajectory": "trajectory_fmu",
    "Drive": "drive_fmu",
}

#: FMI versions the FMUs are built for (major version -> binding module).
FMI_BINDINGS: dict[int, str] = {2: "base", 3: "fmi3"}


def binding_class(name: str) -> type:
    """The FMI-independent model binding of model ``name`` (a key of :data:`FMU_MODULES`):
    its tables (``PARAMS``, ``INPUTS``, ...) and hooks, without an FMI library."""
    import importlib

    module = importlib.import_module(f".{FMU_MODULES[name]}", __name__)
    return getattr(module, name)


def fmu_class(name: str, fmi_version: int = 2) -> type:
    """The FMU class of model ``name`` for FMI ``fmi_version`` (2 or 3).

    Imported on demand, so loading one binding does not load the others' models.
    """
    import importlib

    if fmi_version not in FMI_BINDINGS:
        raise ValueError(f"FMI version {fmi_version!r} is not built; known: "
                         f"{', '.join(map(str, FMI_BINDINGS))}")
    module = importlib.import_module(f".{FMI_BINDINGS[fmi_version]}", __name__)
    return getattr(module, f"fmi{fmi_version}_class")(binding_class(name))
