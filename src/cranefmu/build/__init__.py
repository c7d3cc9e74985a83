"""Build the project's FMUs into ``fmus/`` (``cranefmu build``).

Bundled package
    Each FMU carries a copy of this package's run-time modules under a build-specific
    name, ``cranefmu_<version>_<hash>``, where the hash covers every bundled source file
    and the pythonfmu version. pythonfmu FMUs run in the importing process's Python and
    share ``sys.modules``; with a unique name, an FMU built from one version of cranefmu
    never runs another version's code, while FMUs built from the same sources share one
    copy. Every FMU of one build bundles the same file set (the package minus the tooling
    modules of :data:`NOT_BUNDLED`), because the first FMU loaded in a process provides the
    package for all FMUs with that tag. The bundled ``pythonfmu`` package is always
    imported as plain ``pythonfmu`` and therefore shared by *every* pythonfmu FMU in a
    process; its C binary calls that package's methods, so all FMUs in one process must be
    built with the same pythonfmu version (:data:`PYTHONFMU_VERSION`; the build refuses
    another one and the FMU logs a warning when it meets one at run time).

modelDescription.xml
    pythonfmu writes no units, no ``InitialUnknowns`` and no output dependencies, so
    ``fmpy validate`` fails. :func:`patch_model_description` rewrites it from the FMU
    class's ParamSpec/VarSpec tables: a unit (and the finite range) on every Real,
    ``UnitDefinitions`` with SI base-unit exponents (:func:`parse_unit`), a complete
    ``ModelStructure`` (outputs are computed in ``do_step``, so they depend on no input
    directly: ``dependencies=""``), a ``DefaultExperiment``, and only capabilities that
    work (FMU state get/set and serialisation are tested in tests/test_fmu_state.py).

Native wrapper (Linux)
    pythonfmu's Linux binary does not link libpython, so a C host without Python in the
    process cannot load it, and it reports our deliberate refusals as fmi2Discard/fmi2Fatal.
    When a C compiler and a shared libpython exist, the build compiles
    ``native/fmi2_wrapper.c`` into ``binaries/linux64/<id>.so`` and ships pythonfmu's binary
    as ``<id>.pythonfmu.so`` next to it; see that file and :mod:`cranefmu.fmus.base` for
    the loading and the status mapping. ``native/fmi2_guard.c`` (included by it) checks
    every call against FMI 2.0's state machine and the variable table that
    :mod:`cranefmu.build.vartable` writes as ``binaries/linux64/<id>.variables``. Without a
    compiler the plain pythonfmu FMU is written and :func:`native_support` says what that
    means.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..runtime.fmus import FMU_MODULES, fmu_class
from .vartable import variable_table

BUILD_DIR = Path(__file__).resolve().parent
#: The FMU runtime: bundled whole into every FMU (and nothing else is).
RUNTIME_DIR = BUILD_DIR.parent / "runtime"
NATIVE_SOURCE = BUILD_DIR / "native" / "fmi2_wrapper.c"
#: Included by NATIVE_SOURCE: argument and state checks of every FMI function.
NATIVE_GUARD = BUILD_DIR / "native" / "fmi2_guard.c"
#: The pythonfmu release whose C binary and Python package the FMUs are built with.
PYTHONFMU_VERSION = "0.7.0"


# -- bundled package ----------------------------------------------------------------------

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


# -- units --------------------------------------------------------------------------------

#: SI base units as FMI 2.0 ``BaseUnit`` attributes (rad is a base unit there).
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Dimension:
    """A unit as SI base-unit exponents and a factor: value_SI = factor * value + offset."""

    exponents: tuple[int, ...] = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0

    def __mul__(self, other: Dimension) -> Dimension:
        return Dimension(tuple(a + b for a, b in zip(self.exponents, other.exponents, strict=True)),
                         self.factor * other.factor)

    def __truediv__(self, other: Dimension) -> Dimension:
        return self * other ** -1

    def __pow__(self, n: int) -> Dimension:
        return Dimension(tuple(a * n for a in self.exponents), self.factor ** n)

    def base_unit_attrib(self) -> dict[str, str]:
        """Attributes of the ``<BaseUnit>`` element (zero exponents and factor 1 omitted)."""
        attrib = {b: str(e) for b, e in zip(BASE_UNITS, self.exponents, strict=True) if e}
        if self.factor != 1.0:
            attrib["factor"] = repr(self.factor)
        if self.offset != 0.0:
            attrib["offset"] = repr(self.offset)
        return attrib


def _base(symbol: str, factor: float = 1.0) -> Dimension:
    exps = [0] * len(BASE_UNITS)
    exps[BASE_UNITS.index(symbol)] = 1
    return Dimension(tuple(exps), factor)


_KG, _M, _S, _A, _K, _RAD = (_base(b) for b in ("kg", "m", "s", "A", "K", "rad"))
_N = _KG * _M / _S ** 2
_J = _N * _M
_W = _J / _S
_ONE = Dimension()
#: Unit symbols the parser knows.
UNIT_SYMBOLS: dict[str, Dimension] = {
    "1": _ONE, "kg": _KG, "g": _base("kg", 1e-3), "t": _base("kg", 1e3),
    "m": _M, "mm": _base("m", 1e-3), "cm": _base("m", 1e-2), "km": _base("m", 1e3),
    "s": _S, "ms": _base("s", 1e-3), "min": _base("s", 60.0), "h": _base("s", 3600.0),
    "A": _A, "K": _K, "mol": _base("mol"), "cd": _base("cd"),
    "rad": _RAD, "deg": _base("rad", math.pi / 180.0), "sr": _ONE,
    "N": _N, "kN": _N * Dimension(factor=1e3), "J": _J, "W": _W, "kW": _W * Dimension(factor=1e3),
    "Pa": _N / _M ** 2, "Hz": _S ** -1, "V": _W / _A, "Ohm": _W / _A ** 2,
    "rpm": _RAD / _S * Dimension(factor=2 * math.pi / 60.0), "%": Dimension(factor=0.01),
}
_SUPERSCRIPTS = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")
_TOKEN = re.compile(r"\s*(?:(?P<num>-?\d+)|(?P<sym>[A-Za-z%]+)|(?P<op>[*·/()^]))")


def parse_unit(text: str) -> Dimension:
    """Parse a unit such as ``N/(m/s)``, ``m/s²``, ``m/s^2``, ``m/s2``, ``N*m/rad``, ``1/s``, ``1``.

    Grammar: ``expr = term (("*" | "·" | " " | "/") term)*``,
    ``term = (symbol | "1" | "(" expr ")") ["^" int | superscript int]``; ``/`` divides by
    the next term only (``J/kg/K`` = J kg⁻¹ K⁻¹).

    Raises:
        ValueError: An unknown symbol or a malformed expression (message names both).
    """
    # Superscript exponents become "^n" so that one tokenizer handles both spellings, and
    # blanks between two operands mean multiplication ("N m").
    src = re.sub(r"([⁻]?[⁰¹²³⁴⁵⁶⁷⁸⁹]+)",
                 lambda g: "^" + g.group(1).translate(_SUPERSCRIPTS), text.strip())
    src = re.sub(r"(?<=[A-Za-z)])(-?\d+)", r"^\1", src)  # "m/s2" means m/s^2
    src = re.sub(r"(?<=[\w%)])\s+(?=[\w%(])", "*", src)
    tokens: list[tuple[str, str]] = []
    pos = 0
    while pos < len(src):
        t = _TOKEN.match(src, pos)
        if t is None:
            if src[pos:].strip() == "":
                break
            raise ValueError(f"unit {text!r}: cannot read {src[pos:]!r}")
        kind = t.lastgroup or ""
        tokens.append((kind, t.group(kind)))
        pos = t.end()
    i = 0

    def peek() -> tuple[str, str] | None:
        return tokens[i] if i < len(tokens) else None

    def term() -> Dimension:
        nonlocal i
        tok = peek()
        if tok is None:
            raise ValueError(f"unit {text!r}: expression ends early")
        if tok == ("op", "("):
            i += 1
            d = expr()
            if peek() != ("op", ")"):
                raise ValueError(f"unit {text!r}: missing ')'")
            i += 1
        elif tok[0] == "sym" or tok == ("num", "1"):
            i += 1
            if tok[1] not in UNIT_SYMBOLS:
                raise ValueError(f"unit {text!r}: unknown symbol {tok[1]!r}; known: "
                                 f"{', '.join(UNIT_SYMBOLS)}")
            d = UNIT_SYMBOLS[tok[1]]
        else:
            raise ValueError(f"unit {text!r}: unexpected {tok[1]!r}")
        if peek() == ("op", "^"):
            i += 1
            n = peek()
            if n is None or n[0] != "num":
                raise ValueError(f"unit {text!r}: '^' needs an integer exponent")
            i += 1
            d = d ** int(n[1])
        return d

    def expr() -> Dimension:
        nonlocal i
        d = term()
        while (tok := peek()) is not None and tok[0] == "op" and tok[1] in "*·/":
            i += 1
            d = d / term() if tok[1] == "/" else d * term()
        return d

    if not tokens:
        raise ValueError(f"unit {text!r} is empty; use '1' for dimensionless")
    result = expr()
    if i != len(tokens):
        raise ValueError(f"unit {text!r}: unexpected {tokens[i][1]!r}")
    return result


# -- modelDescription.xml -----------------------------------------------------------------

def _fmt(value: float) -> str:
    return repr(float(value))


def patch_model_description(xml: bytes, cls: Any, tag: str, native: bool) -> bytes:
    """Complete pythonfmu's modelDescription.xml (see the module docstring).

    Args:
        xml: modelDescription.xml as pythonfmu wrote it.
        cls: The FMU class (a :class:`cranefmu.fmus.base.CraneSlave` subclass).
        tag: Name of the bundled package.
        native: Whether the Linux binary is the native wrapper (noted in the description).

    Returns:
        The new modelDescription.xml.

    Raises:
        ValueError: A Real variable without a unit in the class's tables, or a bad unit.
    """
    root = ET.fromstring(xml)
    specs = cls.variable_specs()
    root.set("generationTool", f"cranefmu {__version__} (bundle {tag}, PythonFMU "
                               f"{PYTHONFMU_VERSION}{', native wrapper' if native else ''})")
    desc = re.sub(r" \[cranefmu [^\]]*\]$", "", root.get("description") or cls.__name__)
    root.set("description", f"{desc} [cranefmu {__version__}, {tag}]")

    cs = root.find("CoSimulation")
    assert cs is not None
    for key, value in {
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    }.items():
        cs.set(key, value)

    mv = root.find("ModelVariables")
    assert mv is not None
    units: dict[str, Dimension] = {}
    outputs: list[int] = []
    for index, sv in enumerate(mv.findall("ScalarVariable"), start=1):
        name = sv.get("name", "")
        if sv.get("causality") == "output":
            outputs.append(index)
        real = sv.find("Real")
        if real is None:
            continue
        spec = specs.get(name)
        if spec is None or not getattr(spec, "unit", ""):
            raise ValueError(f"{cls.__name__}: Real variable '{name}' has no unit in the "
                             "class's PARAMS/INPUTS/OUTPUTS tables (variable_specs)")
        try:
            units[spec.unit] = parse_unit(spec.unit)
        except ValueError as exc:
            raise ValueError(f"{cls.__name__}: variable '{name}': {exc}") from None
        real.set("unit", spec.unit)
        lo, hi = getattr(spec, "min", -math.inf), getattr(spec, "max", math.inf)
        if math.isfinite(lo):
            real.set("min", _fmt(lo))
        if math.isfinite(hi):
            real.set("max", _fmt(hi))
        if sv.get("causality") == "output":
            sv.set("initial", "calculated")
            real.attrib.pop("start", None)

    # Schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories,
    # DefaultExperiment, VendorAnnotations, ModelVariables, ModelStructure.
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
    if outputs:
        out_el = ET.SubElement(ms, "Outputs")
        for index in outputs:
            # Outputs change only in doStep: no direct feed-through from any input.
            ET.SubElement(out_el, "Unknown", {"index": str(index), "dependencies": ""})
        init_el = ET.SubElement(ms, "InitialUnknowns")
        for index in outputs:
            # No dependencies attribute: in initialisation mode an output may depend on
            # every parameter and input (the controller's initial command does).
            ET.SubElement(init_el, "Unknown", {"index": str(index)})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


# -- native wrapper -----------------------------------------------------------------------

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


def compile_wrapper(dest: Path, support: NativeSupport | None = None) -> Path:
    """Compile ``native/fmi2_wrapper.c`` into the shared library ``dest``.

    Raises:
        RuntimeError: No compiler, or compilation failed (message has the compiler output).
    """
    support = support or native_support()
    if not support.enabled:
        raise RuntimeError("no C compiler for the native wrapper: " + "; ".join(support.notes))
    syms = elf_symbols(pythonfmu_binary(), {"fmi2Instantiate", "finalizePythonInterpreter"})
    # See release_py_state in fmi2_wrapper.c: pythonfmu's exit-time double free.
    delta = []
    if len(syms) == 2:
        offset = syms["finalizePythonInterpreter"] - syms["fmi2Instantiate"]
        delta = [f"-DCRANEFMU_FINALIZE_DELTA={offset}"]
    cmd = [
        support.compiler or "cc", "-shared", "-fPIC", "-O2", "-fvisibility=hidden",
        f'-DCRANEFMU_LIBPYTHON="{support.libpython}"',
        f'-DCRANEFMU_LIBPYTHON_SONAME="{support.soname}"', *delta,
        "-o", str(dest), str(NATIVE_SOURCE), "-ldl", "-lpthread",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"compiling the native wrapper failed ({' '.join(cmd)}):\n"
                           f"{res.stdout}{res.stderr}")
    return dest


@functools.lru_cache(maxsize=4)
def _wrapper_bytes(compiler: str, libpython: str, soname: str, source: bytes) -> bytes:
    """The compiled wrapper, once per process and configuration (it serves every FMU)."""
    del source  # part of the cache key only: an edited wrapper is compiled again
    with tempfile.TemporaryDirectory(prefix="cranefmu_native_") as tmp:
        lib = compile_wrapper(Path(tmp) / "wrapper.so",
                              NativeSupport(compiler or None, libpython, soname))
        return lib.read_bytes()


# -- building -----------------------------------------------------------------------------

def _entry_script(name: str, tag: str, script: str) -> str:
    return f'''"""FMU entry module: {name} from {tag}."""
import ctypes as _ctypes

# pythonfmu 0.7.0's binary executes this file once per fmi2Instantiate with this
# module's dict as globals and then releases one reference to that dict that it
# never owned; without this compensating reference a second instance in the
# same process (or a later garbage collection) crashes the host.
_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))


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


_use_own_copy("{tag}", "{script}")
from {tag}.fmus.{FMU_MODULES[name]} import {name}  # noqa: F401,E402
'''


def _check_pythonfmu() -> None:
    import pythonfmu

    if pythonfmu.__version__ != PYTHONFMU_VERSION:
        raise RuntimeError(
            f"pythonfmu {pythonfmu.__version__} is installed; cranefmu FMUs are built with "
            f"pythonfmu {PYTHONFMU_VERSION} (all pythonfmu FMUs in one process share one "
            "pythonfmu package, and the C binary and the package must match)"
        )


def build_fmu(name: str, out_dir: Path | str, native: bool | None = None) -> Path:
    """Build one FMU.

    Args:
        name: Model name, a key of :data:`FMU_MODULES`.
        out_dir: Folder that receives ``<name>.fmu``.
        native: Use the native Linux wrapper; None (default) uses it when a compiler exists.

    Returns:
        Path of the FMU written.
    """
    from pythonfmu.builder import FmuBuilder

    if name not in FMU_MODULES:
        raise ValueError(f"unknown FMU {name!r}; known: {', '.join(FMU_MODULES)}")
    _check_pythonfmu()
    support = native_support()
    use_native = support.enabled if native is None else native
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tag = package_tag()
    cls = fmu_class(name)
    with tempfile.TemporaryDirectory(prefix="cranefmu_build_") as tmp:
        tmpd = Path(tmp)
        pkg = tmpd / tag
        for src in bundled_files():
            dst = pkg / src.relative_to(RUNTIME_DIR)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
        script = tmpd / f"{name}_{tag.split('_')[-1]}.py"
        script.write_text(_entry_script(name, tag, script.name))
        saved_path = list(sys.path)
        try:
            raw = FmuBuilder.build_FMU(script, dest=tmpd / "raw" / f"{name}.fmu",
                                       project_files=[pkg])
        finally:
            sys.path[:] = saved_path
            for mod in [m for m in sys.modules if m == script.stem or m.startswith(tag)]:
                del sys.modules[mod]
        wrapper = _wrapper_bytes(support.compiler or "", support.libpython, support.soname,
                                 NATIVE_SOURCE.read_bytes() + NATIVE_GUARD.read_bytes()
                                 ) if use_native else None
        dest = out_dir / f"{name}.fmu"
        tmp_dest = out_dir / f".{name}.fmu.tmp"
        with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(tmp_dest, "w",
                                                          zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                data = zin.read(info.filename)
                if info.filename == "modelDescription.xml":
                    data = patch_model_description(data, cls, tag, wrapper is not None)
                    if wrapper is not None:  # what the wrapper checks calls against
                        zout.writestr(f"binaries/linux64/{name}.variables",
                                      variable_table(data))
                elif wrapper is not None and info.filename == f"binaries/linux64/{name}.so":
                    zout.writestr(f"binaries/linux64/{name}.pythonfmu.so", data)
                    data = wrapper
                zout.writestr(info.filename, data)
        os.replace(tmp_dest, dest)
    return dest


def build_all(out_dir: Path | str, names: list[str] | None = None,
              native: bool | None = None) -> list[Path]:
    """Build every FMU (or those in ``names``) into ``out_dir``; return their paths.

    What a missing compiler or libpython means for the FMUs is printed to stderr.
    """
    if native is not False:
        for note in native_support().notes:
            print(f"cranefmu build: note: {note}", file=sys.stderr)
    return [build_fmu(n, out_dir, native) for n in (names or available_fmus())]
