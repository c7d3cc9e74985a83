"""Compiled runtime: the FMU runtime's modules compiled with Cython in pure-Python mode.

The same ``.py`` files that run interpreted are compiled (type annotations on arguments and
locals, ``float`` -> C double, are what make the compiled code fast; nothing else in the
sources is written for the compiler). ``cranefmu build`` compiles every module of the
bundled package except the package ``__init__.py`` files when Cython (a build/dev
dependency) and a C compiler are present, and puts each extension module next to its
source as ``<module><EXT_SUFFIX>`` (e.g. ``plant.cpython-311-x86_64-linux-gnu.so``).

Falling back
    Python's import system prefers an extension module to a source file of the same name,
    but only when the suffix is one of the running interpreter's
    (``importlib.machinery.EXTENSION_SUFFIXES``): another Python version or platform does
    not see the compiled modules at all and imports the sources. An extension that has the
    right suffix and still cannot load (another libc, a broken file) raises ImportError;
    the FMU's entry module then imports the whole package from the sources
    (:data:`cranefmu.build.bundle` ``entry_script``). The FMU logs which it runs at
    instantiation (:func:`cranefmu.runtime.variant.describe`).

Annotations
    Cython takes annotations of builtin types at their word: ``dict``, ``list``, ``tuple``
    and ``type`` arguments must be exactly that type (a subclass such as ABCMeta for
    ``type`` is refused: write ``type[Any]``, which Cython ignores), and a ``list[float]``
    indexed with a slice object held in a variable is taken for a float (Cython 3.3): such
    arguments are annotated ``Sequence[float]`` (``runtime/sensors.py``). A wrong guess
    shows as a TypeError inside the FMU, and ``tests/test_compiled.py`` runs every shipped
    config both ways.

Floating point
    The C code is compiled without ``-ffast-math`` and with ``-ffp-contract=off`` (no fused
    multiply-add), so every operation on a C double rounds as Python's float does and the
    libm functions are the ones Python's ``math`` calls: compiled and interpreted FMUs give
    the same results (``tests/test_compiled.py``).

Cache
    Compiling takes tens of seconds; the extension modules are kept in
    ``$CRANEFMU_CACHE`` (default ``~/.cache/cranefmu``) under a key of the module's full
    name, its source, the Cython version, the compiler command and flags and the
    interpreter's extension suffix, so a rebuild of unchanged sources only copies them.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

#: Cython directives of every compiled module (pure-Python semantics are kept: Python
#: division and its ZeroDivisionError, bounds-checked indexing, no C integer overflow).
DIRECTIVES: dict[str, object] = {"language_level": 3, "binding": True,
                                 "annotation_typing": True}
#: Extra C compiler flags (see "Floating point" in the module docstring). -O1, not -O2: gcc
#: takes about half the time on Cython's large C files (2.8 against 4.7 s CPU for
#: plant_dynamics.py, 2.9 against 5.3 s for plant.py) and the float arithmetic of the
#: annotated locals is register-allocated either way; -s: no symbol tables in the FMU.
CFLAGS = ("-O1", "-s", "-fPIC", "-shared", "-fwrapv", "-fno-strict-aliasing",
          "-ffp-contract=off", "-fno-fast-math")


class CompileError(RuntimeError):
    """Cython or the C compiler failed on a module (the message has their output)."""


@dataclass
class CompileSupport:
    """What the build machine offers for compiling the runtime.

    Attributes:
        compiler: C compiler command, or None.
        cython: Cython's version, or None when it is not installed.
        notes: Why the build runs interpreted, when it does.
    """

    compiler: str | None
    cython: str | None
    notes: list[str] = field(default_factory=list)

    @property
    def enabled(self) -> bool:
        """True when the runtime can be compiled."""
        return self.compiler is not None and self.cython is not None


def compile_support() -> CompileSupport:
    """Find Cython and a C compiler (``$CC``, ``cc`` or ``gcc``) and Python's headers."""
    notes: list[str] = []
    try:
        import Cython

        cython: str | None = Cython.__version__
    except ImportError:
        cython = None
        notes.append("Cython is not installed (pip install cython): the FMUs run interpreted")
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        notes.append("no C compiler: the FMUs run interpreted")
    include = sysconfig.get_path("include")
    if compiler is not None and not (Path(include) / "Python.h").is_file():
        notes.append(f"no Python.h in {include}: the FMUs run interpreted")
        compiler = None
    return CompileSupport(compiler, cython, notes)


def ext_suffix() -> str:
    """Suffix of extension modules of this Python, e.g. ``.cpython-311-x86_64-linux-gnu.so``."""
    return str(sysconfig.get_config_var("EXT_SUFFIX"))


def variant_key(support: CompileSupport) -> str:
    """Text that names the compiled variant (part of the bundle name's hash)."""
    return (f"compiled cython {support.cython} cc {Path(support.compiler or '').name} "
            f"{' '.join(CFLAGS)} {ext_suffix()}")


#: Modules (paths relative to the package) that stay interpreted: they run at start-up or on
#: errors only (tables, checks, the FMI library bindings, whose per-step methods are
#: fmus/common.py's), and compiling costs 2-6 s of CPU per module.
COLD_MODULES = frozenset({"errors.py", "params.py", "variant.py", "plant_params.py",
                          "control/controller_params.py", "fmus/base.py", "fmus/fmi3.py"})


def compiled_sources(pkg: Path) -> list[Path]:
    """Modules of the bundled package ``pkg`` that are compiled: every one except the
    ``__init__.py`` files and :data:`COLD_MODULES`, so a module added later is compiled."""
    return [p for p in sorted(pkg.rglob("*.py"))
            if p.name != "__init__.py" and "__pycache__" not in p.parts
            and p.relative_to(pkg).as_posix() not in COLD_MODULES]


def _cache_root() -> Path:
    return Path(os.environ.get("CRANEFMU_CACHE") or Path.home() / ".cache" / "cranefmu") \
        / "compiled"


def _module_name(pkg: Path, src: Path) -> str:
    return ".".join((pkg.name, *src.relative_to(pkg).with_suffix("").parts))


def _compile_one(pkg: Path, src: Path, support: CompileSupport) -> Path:
    """Compile ``src`` (a module of package ``pkg``) into ``<module><EXT_SUFFIX>`` beside it."""
    name = _module_name(pkg, src)
    key = hashlib.sha256("\0".join((name, variant_key(support))).encode()
                         + b"\0" + src.read_bytes()).hexdigest()[:24]
    dest = src.with_name(src.stem + ext_suffix())
    cached = _cache_root() / key / dest.name
    if cached.is_file():
        shutil.copy2(cached, dest)
        return dest
    with tempfile.TemporaryDirectory(prefix="cranefmu_cython_") as tmp:
        c_file = Path(tmp) / (src.stem + ".c")
        # The module's full name (package.sub.module) is what its init function and its
        # relative imports are compiled for.
        run = subprocess.run(
            [sys.executable, "-m", "cython", "-3", "--module-name", name,
             *(f"-X{k}={v}" for k, v in DIRECTIVES.items() if k != "language_level"),
             "-o", str(c_file), str(src)],
            capture_output=True, text=True)
        if run.returncode != 0:
            raise CompileError(f"Cython failed on {src.name}:\n{run.stdout}{run.stderr}")
        so = Path(tmp) / dest.name
        run = subprocess.run(
            [str(support.compiler), *CFLAGS, "-I", sysconfig.get_path("include"),
             str(c_file), "-o", str(so)], capture_output=True, text=True)
        if run.returncode != 0:
            raise CompileError(f"compiling {src.name} failed:\n{run.stdout}{run.stderr}")
        cached.parent.mkdir(parents=True, exist_ok=True)
        tmp_cached = cached.with_name(cached.name + f".{os.getpid()}.tmp")
        shutil.copy2(so, tmp_cached)
        os.replace(tmp_cached, cached)  # atomic: concurrent builds never see half a file
        shutil.copy2(so, dest)
    return dest


def compile_package(pkg: Path, support: CompileSupport) -> list[Path]:
    """Compile every module of the package folder ``pkg`` (named as it is imported in the
    FMU, ``cranefmu_<version>_<hash>``) in place; return the extension modules written.

    Raises:
        CompileError: Cython or the C compiler failed (the message has its output).
    """
    sources = compiled_sources(pkg)
    with ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1))) as pool:
        return list(pool.map(lambda s: _compile_one(pkg, s, support), sources))
