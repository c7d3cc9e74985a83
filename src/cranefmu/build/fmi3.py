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

import functools
import math
import os
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

from .. import __version__
from ..runtime.fmus import FMU_MODULES, fmu_class
from .bundle import RUNTIME_DIR, USE_OWN_COPY, available_fmus, bundled_files, package_tag
from .model_description import _fmt
from .native import NativeSupport, native_support
from .units import Dimension, parse_unit

#: The pythonfmu3 release whose C binary and Python package the FMI 3.0 FMUs are built with.
PYTHONFMU3_VERSION = "0.3.4"
NATIVE_SOURCE3 = Path(__file__).resolve().parent / "native" / "fmi3_wrapper.c"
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
    root.set("generationTool", f"cranefmu {__version__} (bundle {tag}, PythonFMU3 "
                               f"{PYTHONFMU3_VERSION}{', native wrapper' if native else ''})")
    root.set("variableNamingConvention", "flat")
    desc = getattr(cls, "description", None) or cls.__name__
    root.set("description", f"{desc} [cranefmu {__version__}, {tag}]")

    cs = root.find("CoSimulation")
    if cs is None:
        raise ValueError(f"{cls.__name__}: pythonfmu3 wrote no CoSimulation element")
    for key, value in {
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false",
        "hasEventMode": "false",
    }.items():
        cs.set(key, value)

    mv = root.find("ModelVariables")
    if mv is None:
        raise ValueError(f"{cls.__name__}: pythonfmu3 wrote no ModelVariables")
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
        spec = specs.get(name)
        if spec is None or not getattr(spec, "unit", ""):
            raise ValueError(f"{cls.__name__}: Float64 variable '{name}' has no unit in the "
                             "class's PARAMS/INPUTS/OUTPUTS tables (variable_specs)")
        try:
            units[spec.unit] = parse_unit(spec.unit)
        except ValueError as exc:
            raise ValueError(f"{cls.__name__}: variable '{name}': {exc}") from None
        var.set("unit", spec.unit)
        lo, hi = getattr(spec, "min", -math.inf), getattr(spec, "max", math.inf)
        if math.isfinite(lo):
            var.set("min", _fmt(lo))
        if math.isfinite(hi):
            var.set("max", _fmt(hi))
        if var.get("causality") == "output":
            var.set("initial", "calculated")
            var.attrib.pop("start", None)
        else:
            # The start the binding declares, exactly (pythonfmu3 writes %.16g).
            var.set("start", _fmt(getattr(spec, "default", getattr(spec, "start", 0.0))))

    # Schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories,
    # DefaultExperiment, ModelVariables, ModelStructure.
    for old in root.findall("UnitDefinitions") + root.findall("DefaultExperiment"):
        root.remove(old)
    ud = ET.Element("UnitDefinitions")
    for uname in sorted(units):
        u = ET.SubElement(ud, "Unit", {"name": uname})
        ET.SubElement(u, "BaseUnit", units[uname].base_unit_attrib())
    root.insert(list(root).index(cs) + 1, ud)
    de = ET.Element("DefaultExperiment", {"startTime": "0.0",
                                          "stopTime": _fmt(cls.DEFAULT_STOP),
                                          "stepSize": _fmt(cls.DEFAULT_STEP)})
    root.insert(list(root).index(mv), de)

    old_ms = root.find("ModelStructure")
    if old_ms is not None:
        root.remove(old_ms)
    ms = ET.SubElement(root, "ModelStructure")
    for vr in outputs:
        # Outputs change only in doStep: no direct feed-through from any input.
        ET.SubElement(ms, "Output", {"valueReference": vr, "dependencies": ""})
    for vr in outputs:
        # No dependencies attribute: in initialisation mode an output may depend on every
        # parameter and input (the controller's initial command does).
        ET.SubElement(ms, "InitialUnknown", {"valueReference": vr})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


# -- native wrapper -----------------------------------------------------------------------

def compile_wrapper3(dest: Path, support: NativeSupport | None = None) -> Path:
    """Compile ``native/fmi3_wrapper.c`` into the shared library ``dest``.

    Raises:
        RuntimeError: No compiler, or compilation failed (message has the compiler output).
    """
    support = support or native_support()
    if not support.enabled:
        raise RuntimeError("no C compiler for the native wrapper: " + "; ".join(support.notes))
    cmd = [
        support.compiler or "cc", "-shared", "-fPIC", "-O2", "-fvisibility=hidden",
        f'-DCRANEFMU_LIBPYTHON="{support.libpython}"',
        f'-DCRANEFMU_LIBPYTHON_SONAME="{support.soname}"', f"-I{fmi3_headers()}",
        "-o", str(dest), str(NATIVE_SOURCE3), "-ldl", "-lpthread",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"compiling the FMI 3.0 native wrapper failed ({' '.join(cmd)}):\n"
                           f"{res.stdout}{res.stderr}")
    return dest


@functools.lru_cache(maxsize=4)
def _wrapper3_bytes(compiler: str, libpython: str, soname: str, source: bytes) -> bytes:
    """The compiled wrapper, once per process and configuration (it serves every FMU)."""
    del source  # part of the cache key only: an edited wrapper is compiled again
    with tempfile.TemporaryDirectory(prefix="cranefmu_native3_") as tmp:
        lib = compile_wrapper3(Path(tmp) / "wrapper.so",
                               NativeSupport(compiler or None, libpython, soname))
        return lib.read_bytes()


# -- building -----------------------------------------------------------------------------

def _entry_script3(name: str, tag: str, script: str) -> str:
    # pythonfmu3 finds the class by a regular expression over this file: a class statement
    # naming Fmi3Slave among its bases.
    return f'''"""FMU entry module: {name} (FMI 3.0) from {tag}."""
{USE_OWN_COPY}

_use_own_copy("{tag}", "{script}")
from pythonfmu3 import Fmi3Slave  # noqa: E402

from {tag}.fmus import fmu_class as _fmu_class  # noqa: E402

_{name} = _fmu_class("{name}", 3)


class {name}(_{name}, Fmi3Slave):
    pass
'''


def build_fmu3(name: str, out_dir: Path | str, native: bool | None = None) -> Path:
    """Build one FMI 3.0 FMU.

    Args:
        name: Model name, a key of :data:`FMU_MODULES`.
        out_dir: Folder that receives ``<name>.fmu``.
        native: Use the native Linux wrapper; None (default) uses it when a compiler exists.

    Returns:
        Path of the FMU written.
    """
    from pythonfmu3.builder import FmuBuilder

    if name not in FMU_MODULES:
        raise ValueError(f"unknown FMU {name!r}; known: {', '.join(FMU_MODULES)}")
    _check_pythonfmu3()
    support = native_support()
    use_native = support.enabled if native is None else native
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tag = package_tag()
    cls = fmu_class(name, 3)
    binary = f"binaries/{PLATFORM}/{name}.so"
    with tempfile.TemporaryDirectory(prefix="cranefmu_build3_") as tmp:
        tmpd = Path(tmp)
        pkg = tmpd / tag
        for src in bundled_files():
            dst = pkg / src.relative_to(RUNTIME_DIR)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
        # Not the FMI 2.0 entry module's name: both run in one process (a mixed system), and
        # the libraries import the entry module by name.
        script = tmpd / f"{name}_fmi3_{tag.split('_')[-1]}.py"
        script.write_text(_entry_script3(name, tag, script.name))
        saved_path = list(sys.path)
        try:
            raw = FmuBuilder.build_FMU(script, dest=tmpd / "raw", project_files=[pkg])
        finally:
            sys.path[:] = saved_path
            for mod in [m for m in sys.modules if m == script.stem or m.startswith(tag)]:
                del sys.modules[mod]
        wrapper = _wrapper3_bytes(support.compiler or "", support.libpython, support.soname,
                                  NATIVE_SOURCE3.read_bytes()) if use_native else None
        dest = out_dir / f"{name}.fmu"
        tmp_dest = out_dir / f".{name}.fmu.tmp"
        with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(tmp_dest, "w",
                                                          zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                if info.filename.startswith("sources/"):
                    continue
                data = zin.read(info.filename)
                if info.filename == "modelDescription.xml":
                    data = patch_model_description3(data, cls, tag, wrapper is not None)
                elif wrapper is not None and info.filename == binary:
                    zout.writestr(f"binaries/{PLATFORM}/{name}.pythonfmu3.so", data)
                    data = wrapper
                zout.writestr(info.filename, data)
        os.replace(tmp_dest, dest)
    return dest


def build_all3(out_dir: Path | str, names: list[str] | None = None,
               native: bool | None = None) -> list[Path]:
    """Build every FMI 3.0 FMU (or those in ``names``) into ``out_dir``; return their paths."""
    return [build_fmu3(n, out_dir, native) for n in (names or available_fmus())]
