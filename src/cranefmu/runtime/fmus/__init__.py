"""FMI 2.0 co-simulation bindings: thin wrappers mapping FMU variables onto the models."""

#: model name -> module in this package holding the FMU class of that name.
FMU_MODULES: dict[str, str] = {
    "CranePlant": "plant_fmu",
    "CraneController": "controller_fmu",
    "CraneTrajectory": "trajectory_fmu",
    "Drive": "drive_fmu",
}


def fmu_class(name: str) -> type:
    """The FMU class of model ``name`` (a key of :data:`FMU_MODULES`).

    Imported on demand, so loading one binding does not load the others' models.
    """
    import importlib

    module = importlib.import_module(f".{FMU_MODULES[name]}", __name__)
    return getattr(module, name)
