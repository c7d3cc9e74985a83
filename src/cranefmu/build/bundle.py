"""The bundled package: which files go into every FMU, under which name, and the entry module.

Each FMU carries a copy of :data:`RUNTIME_DIR` (the FMU runtime, bundled whole) under a
build-specific name, ``cranefmu_<version>_<hash>``, where the hash covers every bundled
source file and the pythonfmu version. pythonfmu FMUs run in the importing process's
Python and share ``sys.modules``; with a unique name, an FMU built from one version of
cranefmu never runs another version's code, while FMUs built from the same sources share
one copy. The first FMU loaded in a process provides the package for all FMUs with that
tag, so every FMU of one build bundles the same file set.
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


def package_tag() -> str:
    """Name under which this version of the package is bundled, e.g. ``cranefmu_0_1_0_ab12cd34``.

    The hash covers the relative path and content of every bundled file and the pythonfmu
    version, so any change to code that runs inside an FMU gives a new name.
    """
    h = hashlib.sha256(f"pythonfmu {PYTHONFMU_VERSION}\n".encode())
    for p in bundled_files():
        h.update(p.relative_to(RUNTIME_DIR).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return f"cranefmu_{__version__.replace('.', '_')}_{h.hexdigest()[:8]}"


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


def build_raw(build: Callable[[Path, list[Path]], Path], tmpd: Path, tag: str, script: str,
              source: str) -> Path:
    """Stage the bundled package and the entry module ``script`` (text ``source``) in
    ``tmpd`` and run an FMI library's builder on them, ``build(entry, project_files) ->
    FMU``; the process's ``sys.path`` and ``sys.modules`` are left as they were (the
    builder imports the entry module and the bundle)."""
    pkg = tmpd / tag
    for src in bundled_files():
        dst = pkg / src.relative_to(RUNTIME_DIR)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    entry = tmpd / script
    entry.write_text(source)
    saved_path = list(sys.path)
    try:
        return build(entry, [pkg])
    finally:
        sys.path[:] = saved_path
        for mod in [m for m in sys.modules if m == entry.stem or m.startswith(tag)]:
            del sys.modules[mod]


def rewrite_fmu(raw: Path, dest: Path,
                change: Callable[[str, bytes], Iterable[tuple[str, bytes]]]) -> Path:
    """Write ``dest`` from the FMU ``raw``, member by member through ``change(name, data) ->
    members to write`` (none drops it), atomically (a reader never sees half an FMU)."""
    tmp_dest = dest.with_name(f".{dest.name}.tmp")
    with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(tmp_dest, "w",
                                                      zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            for name, data in change(info.filename, zin.read(info.filename)):
                zout.writestr(name, data)
    os.replace(tmp_dest, dest)
    return dest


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


def entry_script(name: str, tag: str, script: str) -> str:
    """Source of the FMI 2.0 entry module ``script`` of FMU ``name`` bundling package ``tag``."""
    return f'''"""FMU entry module: {name} from {tag}."""
{ENTRY_PRELUDE}
{USE_OWN_COPY}

_use_own_copy("{tag}", "{script}")
from {tag}.fmus import fmu_class as _fmu_class  # noqa: E402

{name} = _fmu_class("{name}", 2)
'''


@dataclass(frozen=True)
class FmuBuild:
    """What building one FMU of either FMI version starts from (:func:`prepare_build`)."""

    tag: str  # the bundle name, package_tag()
    cls: Any  # the FMU class of the model for this FMI version
    support: NativeSupport
    use_native: bool  # ship the native Linux wrapper in front of the library's binary
    out_dir: Path  # exists


def prepare_build(name: str, out_dir: Path | str, native: bool | None,
                  fmi_version: int) -> FmuBuild:
    """Check the model name, decide on the native wrapper (None: when a compiler exists)
    and create ``out_dir``: the steps both FMI versions' builders share."""
    if name not in FMU_MODULES:
        raise ValueError(f"unknown FMU {name!r}; known: {', '.join(FMU_MODULES)}")
    support = native_support()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return FmuBuild(package_tag(), fmu_class(name, fmi_version), support,
                    support.enabled if native is None else native, out)
