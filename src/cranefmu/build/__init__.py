"""Build the project's FMUs into ``fmus/`` (``cranefmu build``).

One FMU is pythonfmu's build of an entry module that imports the FMU class from the
bundled runtime, then three changes to the archive:

Bundled package (:mod:`cranefmu.build.bundle`)
    The FMU runtime (``src/cranefmu/runtime/``) is bundled whole under the build-specific
    name ``cranefmu_<version>_<hash>``. The bundled ``pythonfmu`` package is always
    imported as plain ``pythonfmu`` and therefore shared by *every* pythonfmu FMU in a
    process; its C binary calls that package's methods, so all FMUs in one process must be
    built with the same pythonfmu version
    (:data:`cranefmu.runtime.fmus.base.PYTHONFMU_VERSION`; the build refuses another one
    and the FMU logs a warning when it meets one at run time).

modelDescription.xml (:mod:`cranefmu.build.model_description`)
    Units, ranges, ``UnitDefinitions`` (:mod:`cranefmu.build.units`), a complete
    ``ModelStructure`` and a ``DefaultExperiment`` from the class's ParamSpec/VarSpec tables.

Compiled runtime (:mod:`cranefmu.build.compile`)
    With Cython and a C compiler, the bundled modules are also compiled (pure-Python mode),
    once per build for all its FMUs, and the extension modules shipped next to their
    sources; the FMU falls back to the sources by itself where they cannot load.
    ``compiled=False`` (``cranefmu build --interpreted``) ships the sources only.

Native wrapper (:mod:`cranefmu.build.native`, Linux)
    ``native/fmi2_wrapper.c`` as ``binaries/linux64/<id>.so`` in front of pythonfmu's
    binary, so C hosts without Python in the process can load the FMU; its
    ``fmi2_guard.c`` checks every call against the variable table
    (:mod:`cranefmu.build.vartable`) written as ``binaries/linux64/<id>.variables``.

FMI 3.0 (:mod:`cranefmu.build.fmi3`)
    The same models as FMI 3.0 co-simulation FMUs (pythonfmu3), into ``fmus/fmi3/``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from ..runtime.fmus import FMU_MODULES, fmu_class
from ..runtime.fmus.base import PYTHONFMU_VERSION
from . import embedded_python
from .bundle import (
    ENTRY_PRELUDE,
    RUNTIME_DIR,
    Bundle,
    available_fmus,
    build_raw,
    build_variant,
    bundled_files,
    check_pythonfmu,
    entry_script,
    member_changes,
    package_tag,
    prepare_build,
    rewrite_fmu,
    stage_bundle,
)
from .compile import CompileError, CompileSupport, compile_package, compile_support
from .model_description import patch_model_description
from .native import (
    NATIVE_COMMON,
    NATIVE_GUARD,
    NATIVE_SOURCE,
    NativeSupport,
    compile_wrapper,
    elf_symbols,
    native_support,
    pythonfmu_binary,
    wrapper_bytes,
)
from .units import BASE_UNITS, Dimension, parse_unit
from .vartable import variable_table

__all__ = [
    "BASE_UNITS", "ENTRY_PRELUDE", "FMU_MODULES", "NATIVE_SOURCE", "PYTHONFMU_VERSION",
    "RUNTIME_DIR", "Bundle", "CompileError", "CompileSupport", "Dimension", "NativeSupport",
    "available_fmus", "build_all", "build_fmu", "build_variant", "bundled_files",
    "compile_package", "compile_support", "compile_wrapper", "elf_symbols", "fmu_class",
    "native_support", "package_tag", "parse_unit", "patch_model_description",
    "pythonfmu_binary", "stage_bundle",
]


def build_fmu(name: str, out_dir: Path | str, native: bool | None = None,
              compiled: bool | None = None, bundle: Bundle | None = None) -> Path:
    """Build one FMU.

    Args:
        name: Model name, a key of :data:`FMU_MODULES`.
        out_dir: Folder that receives ``<name>.fmu``.
        native: Use the native Linux wrapper; None (default) uses it when a compiler exists.
        compiled: Ship the runtime compiled as well; None (default) does when Cython and a C
            compiler exist (:func:`~cranefmu.build.compile.compile_support`). Ignored with
            ``bundle``.
        bundle: The staged bundle of a build of several FMUs (:func:`stage_bundle`); None
            stages one for this FMU.

    Returns:
        Path of the FMU written.
    """
    from pythonfmu.builder import FmuBuilder

    check_pythonfmu()
    with tempfile.TemporaryDirectory(prefix="cranefmu_build_") as tmp:
        tmpd = Path(tmp)
        b = prepare_build(name, out_dir, native, 2,
                          bundle or stage_bundle(tmpd / "bundle", compiled))
        tag, cls, support, use_native = b.tag, b.cls, b.support, b.use_native
        script = f"{name}_{tag.split('_')[-1]}.py"
        raw = build_raw(lambda entry, files: FmuBuilder.build_FMU(
            entry, dest=tmpd / "raw" / f"{name}.fmu", project_files=files),
            tmpd, b.bundle, script, entry_script(name, tag, script, b.bundle.compiled))
        key = (embedded_python.cache_key(NATIVE_SOURCE) + NATIVE_GUARD.read_bytes()
               + NATIVE_COMMON.read_bytes())
        wrapper = wrapper_bytes(support.compiler or "", support.libpython, support.soname,
                                key) if use_native else None
        change = member_changes(
            name, "linux64", lambda md: patch_model_description(md, cls, tag, use_native),
            wrapper, "pythonfmu", variable_table if use_native else None)
        return rewrite_fmu(raw, b.out_dir / f"{name}.fmu", change)


def build_all(out_dir: Path | str, names: list[str] | None = None,
              native: bool | None = None, fmi_versions: tuple[int, ...] = (2, 3),
              compiled: bool | None = None) -> list[Path]:
    """Build every FMU (or those in ``names``) into ``out_dir``; return their paths.

    FMI 2.0 FMUs go into ``out_dir``, FMI 3.0 FMUs into ``out_dir/fmi3`` (see
    :mod:`cranefmu.build.fmi3`); all ship one bundle, compiled once (``compiled`` as in
    :func:`build_fmu`). What a missing compiler, libpython or Cython means for the FMUs is
    printed to stderr; a default build whose compiling fails builds interpreted FMUs.
    """
    notes = list(native_support().notes) if native is not False else []
    if compiled is None:
        notes += compile_support().notes
    for note in notes:
        print(f"cranefmu build: note: {note}", file=sys.stderr)
    names = names or available_fmus()
    with tempfile.TemporaryDirectory(prefix="cranefmu_bundle_") as tmp:
        try:
            bundle = stage_bundle(Path(tmp), compiled)
        except CompileError as exc:
            if compiled is not None:
                raise
            # Compiling is an optimisation: a module Cython cannot compile must not stop a
            # default build (every FMU of one build ships the same bundle).
            print(f"cranefmu build: note: compiling the runtime failed, building interpreted "
                  f"FMUs: {exc}", file=sys.stderr)
            bundle = stage_bundle(Path(tmp), False)
        paths = [build_fmu(n, out_dir, native, bundle=bundle) for n in names
                 ] if 2 in fmi_versions else []
        if 3 in fmi_versions:
            from .fmi3 import SUBDIR, build_all3

            paths += build_all3(Path(out_dir) / SUBDIR, names, native, bundle=bundle)
    return paths
