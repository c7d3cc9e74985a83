"""The native Linux wrapper (``native/fmi2_wrapper.c``): finding a compiler and libpython,
compiling it, and the ELF reader that locates pythonfmu's symbols.

pythonfmu's Linux binary does not link libpython, so a C host without Python in the
process cannot load it, and it reports our deliberate refusals as fmi2Discard/fmi2Fatal.
When a C compiler and a shared libpython exist, the build compiles the wrapper into
``binaries/linux64/<id>.so`` and ships pythonfmu's binary as ``<id>.pythonfmu.so`` next to
it; see that file and :mod:`cranefmu.runtime.fmus.base` for the status mapping, and
``native/find_python.c`` and :mod:`.embedded_python` for how it finds Python and numpy on
the importing machine. Without a compiler the plain pythonfmu FMU is written and
:func:`native_support` says what that means.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from . import embedded_python

NATIVE_SOURCE = Path(__file__).resolve().parent / "native" / "fmi2_wrapper.c"
#: Included by NATIVE_SOURCE: argument and state checks of every FMI function.
NATIVE_GUARD = NATIVE_SOURCE.parent / "fmi2_guard.c"
#: Included by the guard and by native/fmi3_wrapper.c: what both wrappers share.
NATIVE_COMMON = NATIVE_SOURCE.parent / "guard_common.c"


@dataclass
class NativeSupport:
    """What the build machine offers for the native Linux wrapper.

    Attributes:
        compiler: C compiler command, or None.
        libpython: Absolute path of the shared libpython the wrapper loads in C hosts.
        soname: Its soname (fallback when the path does not exist on the target).
        notes: Human-readable consequences of anything missing.
    """

    compiler: str | None
    libpython: str
    soname: str
    notes: list[str] = field(default_factory=list)

    @property
    def enabled(self) -> bool:
        """True when the wrapper can be compiled."""
        return self.compiler is not None and sys.platform.startswith("linux")


def native_support() -> NativeSupport:
    """Find a C compiler and the running Python's shared libpython (from sysconfig)."""
    cv = sysconfig.get_config_var
    libdir = cv("LIBDIR") or ""
    soname = cv("INSTSONAME") or cv("LDLIBRARY") or ""
    path = os.path.join(libdir, soname) if libdir and soname else ""
    notes: list[str] = []
    if not cv("Py_ENABLE_SHARED") or not os.path.exists(path):
        notes.append(f"this Python has no shared libpython ({path or 'none'}): C hosts without "
                     "Python in the process cannot load the FMUs; Python hosts (fmpy) can")
        path, soname = "", ""
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not sys.platform.startswith("linux"):
        compiler = None
        notes.append("the native wrapper is built on Linux only")
    elif compiler is None:
        notes.append("no C compiler: the FMUs use pythonfmu's plain binary, which C hosts "
                     "load only with libpython preloaded (e.g. LD_PRELOAD="
                     f"{os.path.join(libdir, cv('INSTSONAME') or '')}); refused steps "
                     "report fmi2Discard and refused inputs/parameters fmi2Fatal instead "
                     "of fmi2Error")
    return NativeSupport(compiler, path, soname, notes)


def elf_symbols(path: Path, names: set[str]) -> dict[str, int]:
    """Values (addresses) of the named symbols in an ELF64 little-endian file's symbol tables.

    Reads ``.symtab`` and ``.dynsym``; names that are absent are left out.
    """
    data = Path(path).read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return {}
    shoff = int.from_bytes(data[0x28:0x30], "little")
    shentsize = int.from_bytes(data[0x3A:0x3C], "little")
    shnum = int.from_bytes(data[0x3C:0x3E], "little")
    sections = []
    for k in range(shnum):
        h = data[shoff + k * shentsize: shoff + (k + 1) * shentsize]
        sections.append((int.from_bytes(h[4:8], "little"), int.from_bytes(h[24:32], "little"),
                         int.from_bytes(h[32:40], "little"), int.from_bytes(h[40:44], "little"),
                         int.from_bytes(h[56:64], "little")))
    found: dict[str, int] = {}
    for sh_type, off, size, link, entsize in sections:
        if sh_type not in (2, 11) or entsize != 24:  # SHT_SYMTAB, SHT_DYNSYM
            continue
        str_off = sections[link][1]
        for e in range(off, off + size, 24):
            name_off = int.from_bytes(data[e:e + 4], "little")
            end = data.index(b"\0", str_off + name_off)
            name = data[str_off + name_off:end].decode(errors="replace")
            value = int.from_bytes(data[e + 8:e + 16], "little")
            if name in names and value:
                found[name] = value
    return found


def pythonfmu_binary() -> Path:
    """pythonfmu's Linux binary that the wrapper forwards to."""
    import pythonfmu

    return (Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64"
            / "libpythonfmu-export.so")


def _fmi2_flags() -> list[str]:
    """Compiler flags of ``native/fmi2_wrapper.c`` beyond the common ones."""
    syms = elf_symbols(pythonfmu_binary(), {"fmi2Instantiate", "finalizePythonInterpreter"})
    # See release_py_state in fmi2_wrapper.c: pythonfmu's exit-time double free.
    if len(syms) == 2:
        offset = syms["finalizePythonInterpreter"] - syms["fmi2Instantiate"]
        return [f"-DCRANEFMU_FINALIZE_DELTA={offset}"]
    return []


def compile_wrapper(dest: Path, support: NativeSupport | None = None, *,
                    source: Path = NATIVE_SOURCE, flags: Sequence[str] | None = None) -> Path:
    """Compile a native wrapper (default ``native/fmi2_wrapper.c``) into the shared library
    ``dest``, linked with ``native/find_python.c`` (:func:`embedded_python.compile_flags`);
    ``flags`` are the source's own compiler flags (default: the FMI 2.0 wrapper's).

    Raises:
        RuntimeError: No compiler, or compilation failed (message has the compiler output).
    """
    support = support or native_support()
    if not support.enabled:
        raise RuntimeError("no C compiler for the native wrapper: " + "; ".join(support.notes))
    with tempfile.TemporaryDirectory(prefix="cranefmu_native_h_") as gen:
        cmd = [
            support.compiler or "cc", "-shared", "-fPIC", "-O2", "-fvisibility=hidden",
            f'-DCRANEFMU_LIBPYTHON="{support.libpython}"',
            f'-DCRANEFMU_LIBPYTHON_SONAME="{support.soname}"',
            *(_fmi2_flags() if flags is None else flags),
            "-o", str(dest), str(source), *embedded_python.compile_flags(Path(gen)),
            "-ldl", "-lpthread",
        ]
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"compiling the native wrapper failed ({' '.join(cmd)}):\n"
                           f"{res.stdout}{res.stderr}")
    return dest


@functools.lru_cache(maxsize=8)
def wrapper_bytes(compiler: str, libpython: str, soname: str, source: bytes,
                  path: Path = NATIVE_SOURCE, flags: tuple[str, ...] | None = None) -> bytes:
    """The compiled wrapper ``path``, once per process and configuration (it serves every
    FMU); ``source`` is its text, so that an edited wrapper is compiled again."""
    del source  # part of the cache key only
    with tempfile.TemporaryDirectory(prefix="cranefmu_native_") as tmp:
        lib = compile_wrapper(Path(tmp) / "wrapper.so",
                              NativeSupport(compiler or None, libpython, soname),
                              source=path, flags=flags)
        return lib.read_bytes()

