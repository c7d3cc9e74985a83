"""Build the FMI 3.0 co-simulation FMUs (``cranefmu build`` writes them into ``fmus/fmi3/``).

The same model bindings, tables and bundled runtime as the FMI 2.0 FMUs (see
:mod:`cranefmu.build`), bound by :mod:`cranefmu.runtime.fmus.fmi3` and packaged with
pythonfmu3 0.3.4 (:data:`PYTHONFMU3_VERSION`). The FMUs have the FMI 2.0 FMUs' model
names, variable names, units and ranges; value references are pythonfmu3's (0, 1, ... in
declaration order, as in FMI 2.0).

modelDescription.xml
    pythonfmu3 writes no unit definitions, no ranges, no default experiment, start values
    with 16 significant digits (not always the float), ``needsExecutionTool="true"``, no
    FMU-state capabilities, and ``canHandleVariableCommunicationStepSize`` copied from the
    wrong option. :func:`patch_model_description3` rewrites it from the class's tables:
    ``UnitDefinitions`` with SI exponents (:func:`cranefmu.build.units.parse_unit`), unit and finite
    range on every Float64, exact (``repr``) start values, ``DefaultExperiment``, outputs
    computed in doStep (``dependencies=""``: no direct feed-through), every output an
    initial unknown, and only capabilities that work (FMU state get/set/serialise is
    tested in tests/test_fmi3.py).

Native wrapper (Linux)
    pythonfmu3's ``x86_64-linux`` binary does not link libpython either, drops the start
    time, leaves doStep's ``eventHandlingNeeded``/``earlyReturn`` unset, aborts the host
    (a C++ exception through C) in its not-implemented functions, and reports refusals as
    fmi3Discard/fmi3Fatal. ``native/fmi3_wrapper.c`` handles all of that, as the FMI 2.0
    wrapper does for pythonfmu; the build ships pythonfmu3's binary as
    ``<id>.pythonfmu3.so`` next to it. The C++ sources pythonfmu3 puts into ``sources/``
    are left out: they are not the sources of the FMU's binary.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from .. import __version__
from . import embedded_python
from .bundle import (
    USE_OWN_COPY,
    Bundle,
    available_fmus,
    build_raw,
    fmu_class_lines,
    member_changes,
    prepare_build,
    rewrite_fmu,
    stage_bundle,
)
from .model_description import (
    _fmt,
    child,
    new_model_structure,
    place_units_and_experiment,
    serialise,
    set_capabilities,
    set_unit_and_range,
    stamp,
)
from .native import NATIVE_COMMON, NativeSupport, wrapper_bytes
from .units import Dimension, parse_unit
from .vartable import variable_table3

#: The pythonfmu3 release whose C binary and Python package the FMI 3.0 FMUs are built with.
PYTHONFMU3_VERSION = "0.3.4"
NATIVE_SOURCE3 = Path(__file__).resolve().parent / "native" / "fmi3_wrapper.c"
#: Included by NATIVE_SOURCE3: variable access, FMU state, the functions not offered.
NATIVE_GUARD3 = NATIVE_SOURCE3.parent / "fmi3_guard.c"
#: Platform folder of the Linux binary (FMI 3.0 platform tuple).
PLATFORM = "x86_64-linux"
#: Sub-folder of the FMI 2.0 output folder that receives the FMI 3.0 FMUs.
SUBDIR = "fmi3"


def pythonfmu3_binary() -> Path:
    """pythonfmu3's Linux binary that the wrapper forwards to."""
    import pythonfmu3

    return (Path(pythonfmu3.__file__).parent / "resources" / "binaries" / PLATFORM
            / "libpythonfmu-export.so")


def fmi3_headers() -> Path:
    """Folder of the FMI 3.0 headers (fmi3Functions.h, ...) that pythonfmu3 ships."""
    import pythonfmu3

    return Path(pythonfmu3.__file__).parent / "pythonfmu-export" / "src" / "fmi"


def _check_pythonfmu3() -> None:
    import pythonfmu3

    if pythonfmu3.__version__ != PYTHONFMU3_VERSION:
        raise RuntimeError(
            f"pythonfmu3 {pythonfmu3.__version__} is installed; cranefmu FMI 3.0 FMUs are "
            f"built with pythonfmu3 {PYTHONFMU3_VERSION} (all pythonfmu3 FMUs in one process "
            "share one pythonfmu3 package, and the C binary and the package must match)"
        )


# -- modelDescription.xml -----------------------------------------------------------------

def patch_model_description3(xml: bytes, cls: Any, tag: str, native: bool) -> bytes:
    """Complete pythonfmu3's modelDescription.xml (see the module docstring).

    Args:
        xml: modelDescription.xml as pythonfmu3 wrote it.
        cls: The FMI 3.0 FMU class (:func:`cranefmu.runtime.fmus.fmu_class` with version 3).
        tag: Name of the bundled package.
        native: Whether the Linux binary is the native wrapper (noted in generationTool).

    Returns:
        The new modelDescription.xml.

    Raises:
        ValueError: A Float64 variable without a unit in the class's tables, or a bad unit.
    """
    root = ET.fromstring(xml)
    specs = cls.variable_specs()
    stamp(root, tag, f"PythonFMU3 {PYTHONFMU3_VERSION}", native)
    root.set("variableNamingConvention", "flat")
    desc = getattr(cls, "description", None) or cls.__name__
    root.set("description", f"{desc} [cranefmu {__version__}, {tag}]")

    set_capabilities(root, cls, "pythonfmu3", {
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false",
        "hasEventMode": "false",
    })

    mv = child(root, "ModelVariables", cls, "pythonfmu3")
    units: dict[str, Dimension] = {}
    outputs: list[str] = []
    for var in mv:
        name = var.get("name", "")
        if var.get("causality") == "output":
            outputs.append(var.get("valueReference", ""))
        if var.tag != "Float64":
            continue
        if var.get("causality") == "independent":
            var.set("unit", "s")
            units["s"] = parse_unit("s")
            var.attrib.pop("start", None)
            continue
        set_unit_and_range(var, cls, name, units)
        if var.get("causality") == "output":
            var.set("initial", "calculated")
            var.attrib.pop("start", None)
        else:
            # The start the binding declares, exactly (pythonfmu3 writes %.16g).
            spec = specs[name]
            var.set("start", _fmt(getattr(spec, "default", getattr(spec, "start", 0.0))))

    place_units_and_experiment(root, units, cls)

    ms = new_model_structure(root)
    for vr in outputs:
        # Outputs change only in doStep: no direct feed-through from any input.
        ET.SubElement(ms, "Output", {"valueReference": vr, "dependencies": ""})
    for vr in outputs:
        # No dependencies attribute: in initialisation mode an output may depend on every
        # parameter and input (the controller's initial command does).
        ET.SubElement(ms, "InitialUnknown", {"valueReference": vr})
    return serialise(root)


# -- native wrapper -----------------------------------------------------------------------

def wrapper3_bytes(support: NativeSupport) -> bytes:
    """The compiled FMI 3.0 wrapper (once per process and configuration)."""
    return wrapper_bytes(support.compiler or "", support.libpython, support.soname,
                         embedded_python.cache_key(NATIVE_SOURCE3) + NATIVE_COMMON.read_bytes()
                         + NATIVE_GUARD3.read_bytes(),
                         NATIVE_SOURCE3,
                         (f"-I{fmi3_headers()}",))


# -- building -----------------------------------------------------------------------------

def _entry_script3(name: str, tag: str, script: str, compiled: bool) -> str:
    # pythonfmu3 finds the class by a regular expression over this file: a class statement
    # naming Fmi3Slave among its bases.
    return f'''"""FMU entry module: {name} (FMI 3.0) from {tag}."""
{USE_OWN_COPY}

_use_own_copy("{tag}", "{script}")
from pythonfmu3 import Fmi3Slave  # noqa: E402
{fmu_class_lines(tag, compiled, name, 3, "_" + name)}

class {name}(_{name}, Fmi3Slave):
    pass
'''


def build_fmu3(name: str, out_dir: Path | str, native: bool | None = None,
               compiled: bool | None = None, bundle: Bundle | None = None) -> Path:
    """Build one FMI 3.0 FMU.

    Args:
        name: Model name, a key of :data:`FMU_MODULES`.
        out_dir: Folder that receives ``<name>.fmu``.
        native: Use the native Linux wrapper; None (default) uses it when a compiler exists.
        compiled, bundle: As :func:`cranefmu.build.build_fmu` (the compiled runtime).

    Returns:
        Path of the FMU written.
    """
    from pythonfmu3.builder import FmuBuilder

    _check_pythonfmu3()
    with tempfile.TemporaryDirectory(prefix="cranefmu_build3_") as tmp:
        tmpd = Path(tmp)
        b = prepare_build(name, out_dir, native, 3,
                          bundle or stage_bundle(tmpd / "bundle", compiled))
        tag, cls, support, use_native = b.tag, b.cls, b.support, b.use_native
        # Not the FMI 2.0 entry module's name: both run in one process (a mixed system), and
        # the libraries import the entry module by name.
        script = f"{name}_fmi3_{tag.split('_')[-1]}.py"
        raw = build_raw(lambda entry, files: FmuBuilder.build_FMU(
            entry, dest=tmpd / "raw", project_files=files),
            tmpd, b.bundle, script, _entry_script3(name, tag, script, b.bundle.compiled))
        wrapper = wrapper3_bytes(support) if use_native else None
        change = member_changes(
            name, PLATFORM, lambda md: patch_model_description3(md, cls, tag, use_native),
            wrapper, "pythonfmu3", lambda md: variable_table3(md).encode(), drop=("sources/",))
        return rewrite_fmu(raw, b.out_dir / f"{name}.fmu", change)


def build_all3(out_dir: Path | str, names: list[str] | None = None,
               native: bool | None = None, compiled: bool | None = None,
               bundle: Bundle | None = None) -> list[Path]:
    """Build every FMI 3.0 FMU (or those in ``names``) into ``out_dir``; return their paths
    (one bundle for all, staged here unless given: ``compiled`` as in
    :func:`cranefmu.build.build_fmu`)."""
    names = names or available_fmus()
    if bundle is not None:
        return [build_fmu3(n, out_dir, native, bundle=bundle) for n in names]
    with tempfile.TemporaryDirectory(prefix="cranefmu_bundle3_") as tmp:
        staged = stage_bundle(Path(tmp), compiled)
        return [build_fmu3(n, out_dir, native, bundle=staged) for n in names]
