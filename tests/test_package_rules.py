"""Rules the FMU bundling relies on (see cranefmu.build and docs/ARCHITECTURE.md)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import cranefmu
from cranefmu.build import RUNTIME_DIR, bundled_files

PKG = Path(cranefmu.__file__).resolve().parent
#: What code inside an FMU may import besides the standard library and itself.
RUNTIME_THIRD_PARTY = {"numpy", "pythonfmu", "pythonfmu3"}
#: The only bundled module that may import each FMI library (an FMI 3.0 FMU carries no
#: pythonfmu, an FMI 2.0 FMU no pythonfmu3).
FMI_LIBRARY_OWNER = {"pythonfmu": "fmus/base.py", "pythonfmu3": "fmus/fmi3.py"}


def _imports(path: Path) -> list[tuple[int, int, str]]:
    """(line, relative level, module) of every import in ``path``, nested ones included."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, 0, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            out.append((node.lineno, node.level, node.module or ""))
    return out


def test_package_imports_itself_only_relatively() -> None:
    offenders = [
        f"{path.relative_to(PKG)}:{line}"
        for path in PKG.rglob("*.py")
        for line, level, mod in _imports(path)
        if level == 0 and (mod == "cranefmu" or mod.startswith("cranefmu."))
    ]
    assert not offenders, f"absolute imports of cranefmu inside the package: {offenders}"


def test_the_bundle_is_the_runtime_folder_whole() -> None:
    files = bundled_files()
    assert files, "nothing bundled"
    assert all(p.is_relative_to(RUNTIME_DIR) for p in files)
    on_disk = {p for p in RUNTIME_DIR.rglob("*.py") if "__pycache__" not in p.parts}
    assert set(files) == on_disk


def test_bundled_code_imports_only_stdlib_numpy_pythonfmu_and_itself() -> None:
    offenders = []
    for path in bundled_files():
        depth = len(path.relative_to(RUNTIME_DIR).parts) - 1  # packages below runtime/
        for line, level, mod in _imports(path):
            where = f"{path.relative_to(PKG)}:{line}"
            if level:
                if level - 1 > depth:
                    offenders.append(f"{where} (relative import leaves runtime/)")
                continue
            top = mod.split(".")[0]
            if top not in sys.stdlib_module_names and top not in RUNTIME_THIRD_PARTY:
                offenders.append(f"{where} ({mod})")
    assert not offenders, f"bundled modules import outside the runtime: {offenders}"


def test_each_fmi_library_is_imported_by_its_binding_only() -> None:
    offenders = []
    for path in bundled_files():
        rel = path.relative_to(RUNTIME_DIR).as_posix()
        for line, level, mod in _imports(path):
            owner = FMI_LIBRARY_OWNER.get(mod.split(".")[0]) if level == 0 else None
            if owner is not None and owner != rel:
                offenders.append(f"{rel}:{line} ({mod})")
    assert not offenders, f"FMI library imported outside its binding: {offenders}"


def test_rule_checker_catches_an_escaping_import(tmp_path: Path) -> None:
    bad = tmp_path / "m.py"
    bad.write_text("from ..cosim import master\nimport fmpy\n")
    assert [(lvl, mod) for _, lvl, mod in _imports(bad)] == [(2, "cosim"), (0, "fmpy")]
