"""The package's import graph: acyclic (imports inside functions included) and layered
runtime < cosim < analysis < sweep/tools/build < cli (docs/ARCHITECTURE.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import cranefmu

PKG = Path(cranefmu.__file__).resolve().parent

#: Layer of each top-level part of the package; a module may import only its own layer or
#: lower ones. ``exitcodes`` and the package's ``__init__`` are leaves anyone may import.
LAYERS = {"__init__": 0, "exitcodes": 0, "runtime": 0, "cosim": 1, "analysis": 2,
          "sweep": 3, "tools": 3, "build": 3, "cli": 4, "__main__": 4}


def module_name(path: Path, root: Path) -> str:
    """Dotted name of the module file ``path`` of the package at ``root``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join([root.name, *parts])


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module -> the package's own modules it imports anywhere in its code (nested imports
    included; ``from pkg import name`` counts as importing ``pkg.name`` when that is a
    module, else ``pkg``)."""
    files = {module_name(p, root): p for p in root.rglob("*.py") if "__pycache__" not in p.parts}
    graph: dict[str, set[str]] = {m: set() for m in files}
    for mod, path in files.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".")
                    base = base[:len(base) - node.level + (1 if is_pkg else 0)]
                    pkg = ".".join(base + ([node.module] if node.module else []))
                else:
                    pkg = node.module or ""
                targets = [f"{pkg}.{a.name}" if f"{pkg}.{a.name}" in files else pkg
                           for a in node.names]
            graph[mod] |= {t for t in targets if t in files and t != mod}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle ``[a, b, ..., a]``, or None when the graph is acyclic."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        path.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m):] + [m]
            if m not in state and (cycle := visit(m)) is not None:
                return cycle
        path.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (cycle := visit(n)) is not None:
            return cycle
    return None


def _layer(mod: str) -> int:
    parts = mod.split(".")
    return LAYERS[parts[1] if len(parts) > 1 else "__init__"]


def test_the_package_has_no_import_cycle() -> None:
    assert find_cycle(import_graph(PKG)) is None


def test_modules_import_only_their_own_layer_or_lower_ones() -> None:
    graph = import_graph(PKG)
    upward = sorted(f"{a} -> {b}" for a, bs in graph.items() for b in bs
                    if _layer(b) > _layer(a))
    assert not upward, f"imports of a higher layer: {upward}"


def test_only_the_cli_and_main_import_the_cli() -> None:
    graph = import_graph(PKG)
    users = sorted(a for a, bs in graph.items() if any(b.startswith("cranefmu.cli") for b in bs)
                   and not (a.startswith("cranefmu.cli") or a == "cranefmu.__main__"))
    assert not users


def test_the_checker_finds_a_cycle_through_an_import_inside_a_function(tmp_path: Path) -> None:
    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "sub" / "__init__.py").write_text("")
    (root / "a.py").write_text("from .sub import b\n")
    (root / "sub" / "b.py").write_text("def f():\n    from .. import c\n")
    (root / "c.py").write_text("import os\nfrom .a import x\n")
    graph = import_graph(root)
    assert graph["pkg.a"] == {"pkg.sub.b"} and graph["pkg.sub.b"] == {"pkg.c"}
    assert find_cycle(graph) == ["pkg.a", "pkg.sub.b", "pkg.c", "pkg.a"]
    (root / "c.py").write_text("import os\n")
    assert find_cycle(import_graph(root)) is None
