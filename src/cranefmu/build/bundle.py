"""The bundled package: which files go into every FMU, under which name, and the entry module.

Each FMU carries a copy of :data:`RUNTIME_DIR` (the FMU runtime, bundled whole) under a
build-specific name, ``cranefmu_<version>_<hash>``, where the hash covers every bundled
source file, the pythonfmu version and the variant (interpreted, or compiled with which
Cython, compiler flags and Python, :mod:`cranefmu.build.compile`), so a compiled and an
interpreted build never share a name. pythonfmu FMUs run in the importing process's
Python and share ``sys.modules``; with a unique name, an FMU built from one version of
cranefmu never runs another version's code, while FMUs built from the same sources share
one copy. The first FMU loaded in a process provides the package for all FMUs with that
tag, so every FMU of one build bundles the same file set: :func:`stage_bundle` prepares
(and compiles) the package once per build, and every FMU of the build, FMI 2.0 and 3.0,
ships that one.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..runtime.fmus import FMU_MODULES, fmu_class
from ..runtime.fmus.base import PYTHONFMU_VERSION
from .compile import compile_package, compile_support, variant_key
from .native import NativeSupport, native_support

#: The FMU runtime: bundled whole into every FMU (and nothing else is).
RUNTIME_DIR = Path(__file__).resolve().parent.parent / "runtime"

#: First lines of every pythonfmu entry module written by cranefmu (the FMUs' and the test
#: and benchmark stand-ins): pythonfmu 0.7.0's binary executes the entry file once per
#: fmi2Instantiate with the module's dict as globals and then releases one reference to
#: that dict that it never owned; without this compensating reference a second instance
#: in the same process (or a later garbage collection) crashes the host.
ENTRY_PRELUDE = '''import ctypes as _ctypes

# pythonfmu 0.7.0's binary executes this file once per fmi2Instantiate with this
# module's dict as globals and then releases one reference to that dict that it
# never owned; without this compensating reference a second instance in the
# same process (or a later garbage collection) crashes the host.
_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))
'''


def bundled_files() -> list[Path]:
    """Source files copied into every FMU: every module of :data:`RUNTIME_DIR`."""
    return [p for p in sorted(RUNTIME_DIR.rglob("*.py"))
            if "__pycache__" not in p.relative_to(RUNTIME_DIR).parts]


def build_variant(compiled: bool | None = None) -> str:
    """The variant text of a build: ``"interpreted"`` or the compiled variant's key.

    Args:
        compiled: True/False; None (default) compiles when Cython and a C compiler exist.

    Raises:
        RuntimeError: ``compiled=True`` without Cython or a C compiler.
    """
    support = compile_support()
    if compiled is None:
        compiled = support.enabled
    if not compiled:
        return "interpreted"
    if not support.enabled:
        raise RuntimeError("cannot compile the runtime: " + "; ".join(support.notes))
    return variant_key(support)


def package_tag(variant: str | None = None) -> str:
    """Name under which this version of the package is bundled, e.g. ``cranefmu_0_1_0_ab12cd34``.

    The hash covers the relative path and content of every bundled file, the pythonfmu
    version and the ``variant`` (:func:`build_variant`; None: that of a default build on
    this machine), so any change to code that runs inside an FMU gives a new name.
    """
    if variant is None:
        variant = build_variant()
    h = hashlib.sha256(f"pythonfmu {PYTHONFMU_VERSION}\nvariant {variant}\n".encode())
    for p in bundled_files():
        h.update(p.relative_to(RUNTIME_DIR).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return f"cranefmu_{__version__.replace('.', '_')}_{h.hexdigest()[:8]}"


@dataclass(frozen=True)
class Bundle:
    """The runtime package as every FMU of one build ships it (:func:`stage_bundle`).

    Attributes:
        tag: The package name, :func:`package_tag` of the variant.
        variant: ``"interpreted"`` or the compiled variant's key (:func:`build_variant`).
        extensions: The compiled modules: path inside the package -> file (none when
            interpreted).
    """

    tag: str
    variant: str
    extensions: dict[str, Path]

    @property
    def compiled(self) -> bool:
        """True when the bundle ships compiled modules next to the sources."""
        return self.variant != "interpreted"


def stage_bundle(folder: Path, compiled: bool | None = None) -> Bundle:
    """Prepare the bundle of one build in ``folder`` (kept by the caller until the build's
    FMUs are written): the sources and, unless interpreted, every compiled module
    (:func:`cranefmu.build.compile.compile_package`, once for all FMUs of the build).

    Args:
        folder: An empty scratch folder.
        compiled: As :func:`build_variant`.

    Raises:
        cranefmu.build.compile.CompileError: Cython or the C compiler failed.
    """
    variant = build_variant(compiled)
    tag = package_tag(variant)
    if variant == "interpreted":
        return Bundle(tag, variant, {})
    pkg = Path(folder) / tag
    for src in bundled_files():
        dst = pkg / src.relative_to(RUNTIME_DIR)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    built = compile_package(pkg, compile_support())
    return Bundle(tag, variant, {p.relative_to(pkg).as_posix(): p for p in built})


def available_fmus() -> list[str]:
    """Model names whose FMU class module exists in this checkout."""
    return [n for n, m in FMU_MODULES.items() if (RUNTIME_DIR / "fmus" / f"{m}.py").exists()]


def check_pythonfmu() -> None:
    """Refuse to build with another pythonfmu than :data:`PYTHONFMU_VERSION`.

    Raises:
        RuntimeError: The installed pythonfmu is another version.
    """
    import pythonfmu

    if pythonfmu.__version__ != PYTHONFMU_VERSION:
        raise RuntimeError(
            f"pythonfmu {pythonfmu.__version__} is installed; cranefmu FMUs are built with "
            f"pythonfmu {PYTHONFMU_VERSION} (all pythonfmu FMUs in one process share one "
            "pythonfmu package, and the C binary and the package must match)"
        )


def build_raw(build: Callable[[Path, list[Path]], Path], tmpd: Path, bundle: Bundle,
              script: str, source: str) -> Path:
    """Stage the bundled package's sources and the entry module ``script`` (text
    ``source``) in ``tmpd``, run an FMI library's builder on them, ``build(entry,
    project_files) -> FMU``, and add the bundle's compiled modules to the FMU next to their
    sources. The process's ``sys.path`` and ``sys.modules`` are left as they were (the
    builder imports the entry module and the bundle; the compiled modules are never loaded
    by the build)."""
    tag = bundle.tag
    pkg = tmpd / tag
    for src in bundled_files():
        dst = pkg / src.relative_to(RUNTIME_DIR)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    entry = tmpd / script
    entry.write_text(source)
    saved_path = list(sys.path)

    def ours(m: str) -> bool:
        return m == entry.stem or m == tag or m.startswith(tag + ".")

    # An FMU of this bundle may be loaded in this process (a test, a tool that builds and
    # runs): its modules stay as they are. Dropping them made its next instance import the
    # sources anew next to compiled modules Python never loads twice (a mixed package).
    loaded = {m: mod for m, mod in sys.modules.items() if ours(m)}
    try:
        raw = build(entry, [pkg])
    finally:
        sys.path[:] = saved_path
        for mod in [m for m in sys.modules if ours(m)]:
            del sys.modules[mod]
        sys.modules.update(loaded)
    if bundle.extensions:
        # Stored: rewrite_fmu compresses every member once more anyway.
        with zipfile.ZipFile(raw, "a", zipfile.ZIP_STORED) as z:
            for rel, path in bundle.extensions.items():
                z.write(path, f"resources/{tag}/{rel}")
    return raw


def rewrite_fmu(raw: Path, dest: Path,
                change: Callable[[str, bytes], Iterable[tuple[str, bytes]]]) -> Path:
    """Write ``dest`` from the FMU ``raw``, member by member through ``change(name, data) ->
    members to write`` (none drops it), atomically (a reader never sees half an FMU)."""
    tmp_dest = dest.with_name(f".{dest.name}.tmp")
    with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(tmp_dest, "w",
                                                      zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            for name, data in change(info.filename, zin.read(info.filename)):
                # Compiled modules (megabytes of them): the fastest level, which takes a
                # quarter of the time of the default for 10 % more bytes.
                zout.writestr(name, data, compresslevel=1 if name.endswith(".so")
                              and name.startswith("resources/") else None)
    os.replace(tmp_dest, dest)
    return dest


def member_changes(name: str, platform: str, patch: Callable[[bytes], bytes],
                   wrapper: bytes | None, library: str,
                   table: Callable[[bytes], str | bytes] | None = None,
                   drop: tuple[str, ...] = ()) -> Callable[[str, bytes], list[tuple[str, bytes]]]:
    """The ``change`` of :func:`rewrite_fmu` that turns an FMI library's FMU of model
    ``name`` into ours (both FMI versions' builders).

    Args:
        name: The model identifier.
        platform: Folder of the Linux binary under ``binaries/``.
        patch: modelDescription.xml as the library wrote it -> ours.
        wrapper: The native wrapper, which replaces the library's binary
            ``binaries/<platform>/<name>.so``; that one is kept as ``<name>.<library>.so``.
            None ships the library's binary as it is.
        table: Our modelDescription.xml -> the variable table the wrapper checks calls
            against (:mod:`cranefmu.build.vartable`), written as
            ``binaries/<platform>/<name>.variables``; None writes none.
        drop: Prefixes of the members left out.
    """
    binary = f"binaries/{platform}/{name}.so"

    def change(member: str, data: bytes) -> list[tuple[str, bytes]]:
        if member.startswith(drop):
            return []
        if member == "modelDescription.xml":
            md = patch(data)
            if table is None:
                return [(member, md)]
            return [(member, md), (f"binaries/{platform}/{name}.variables", table(md))]
        if wrapper is not None and member == binary:
            return [(f"binaries/{platform}/{name}.{library}.so", data), (member, wrapper)]
        return [(member, data)]
    return change


#: Source of the entry modules' path fix (the FMI 2.0 and the FMI 3.0 entry modules).
USE_OWN_COPY = '''
def _use_own_copy(tag, entry):
    """Put this FMU's copy first on the path of every imported package of the bundle.

    All FMUs built from the same sources share the package; the first one loaded provides
    it, and a host may delete that FMU's extracted folder when done with it (fmpy's
    simulate_fmu does). pythonfmu has just put this FMU's resources folder on sys.path.
    """
    import os
    import sys

    for base in sys.path:
        root = os.path.join(base, tag)
        if os.path.isfile(os.path.join(base, entry)) and os.path.isdir(root):
            break
    else:
        return
    for mod_name, mod in list(sys.modules.items()):
        path = getattr(mod, "__path__", None)
        if (mod_name == tag or mod_name.startswith(tag + ".")) and isinstance(path, list):
            sub = os.path.join(root, *mod_name.split(".")[1:])
            if sub in path:
                path.remove(sub)
            path.insert(0, sub)
'''


#: Entry-module lines that create the FMU class ``{target}`` (model ``{name}``, FMI
#: ``{version}``) from a compiled bundle: creating it imports the binding and the models.
#: When an extension module cannot load (another libc, a damaged file; another Python
#: never sees them, their suffix is not its own), the whole bundle is imported from its
#: sources instead and the reason kept for the log (``runtime/variant.py``).
_COMPILED_IMPORT = '''
def _sources_only(tag, reason):
    """Import the bundle ``tag`` from its .py files from now on (this process)."""
    import importlib.machinery as mach
    import sys

    class SourcesOnly:
        @staticmethod
        def find_spec(fullname, path=None, target=None):
            if fullname != tag and not fullname.startswith(tag + "."):
                return None
            details = (mach.SourceFileLoader, mach.SOURCE_SUFFIXES)
            for entry in (path if path is not None else sys.path):
                spec = mach.FileFinder(entry, details).find_spec(fullname)
                if spec is not None:
                    return spec
            return None

    for mod in [m for m in sys.modules if m == tag or m.startswith(tag + ".")]:
        del sys.modules[mod]
    if not any(getattr(f, "cranefmu_tag", None) == tag for f in sys.meta_path):
        SourcesOnly.cranefmu_tag = tag
        sys.meta_path.insert(0, SourcesOnly)
    __import__(tag).COMPILED_FALLBACK = reason


try:
    from {tag}.fmus import fmu_class as _fmu_class

    {target} = _fmu_class("{name}", {version})
except ImportError as _exc:
    _sources_only("{tag}", f"{{type(_exc).__name__}}: {{_exc}}")
    from {tag}.fmus import fmu_class as _fmu_class  # noqa: E402

    {target} = _fmu_class("{name}", {version})
'''


def fmu_class_lines(tag: str, compiled: bool, name: str, version: int, target: str) -> str:
    """Entry-module lines that set ``target`` to the FMU class of model ``name`` for FMI
    ``version`` from the bundle ``tag`` (the FMI 2.0 and the FMI 3.0 entry modules), with
    the fallback to the sources when the bundle is ``compiled`` (:data:`_COMPILED_IMPORT`)."""
    if compiled:
        return _COMPILED_IMPORT.format(tag=tag, name=name, version=version, target=target)
    return (f"from {tag}.fmus import fmu_class as _fmu_class  # noqa: E402\n\n"
            f"{target} = _fmu_class(\"{name}\", {version})\n")


def entry_script(name: str, tag: str, script: str, compiled: bool = False) -> str:
    """Source of the FMI 2.0 entry module ``script`` of FMU ``name`` bundling package
    ``tag`` (``compiled``: the bundle ships compiled modules)."""
    return f'''"""FMU entry module: {name} from {tag}."""
{ENTRY_PRELUDE}
{USE_OWN_COPY}

_use_own_copy("{tag}", "{script}")
{fmu_class_lines(tag, compiled, name, 2, name)}'''


@dataclass(frozen=True)
class FmuBuild:
    """What building one FMU of either FMI version starts from (:func:`prepare_build`)."""

    bundle: Bundle  # the runtime package the FMU ships
    cls: Any  # the FMU class of the model for this FMI version
    support: NativeSupport
    use_native: bool  # ship the native Linux wrapper in front of the library's binary
    out_dir: Path  # exists

    @property
    def tag(self) -> str:
        """The bundle name."""
        return self.bundle.tag


def prepare_build(name: str, out_dir: Path | str, native: bool | None,
                  fmi_version: int, bundle: Bundle) -> FmuBuild:
    """Check the model name, decide on the native wrapper (None: when a compiler exists)
    and create ``out_dir``: the steps both FMI versions' builders share."""
    if name not in FMU_MODULES:
        raise ValueError(f"unknown FMU {name!r}; known: {', '.join(FMU_MODULES)}")
    support = native_support()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return FmuBuild(bundle, fmu_class(name, fmi_version), support,
                    support.enabled if native is None else native, out)
