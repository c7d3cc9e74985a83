"""Rules the FMU bundling relies on (see cranefmu.build and docs/ARCHITECTURE.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import cranefmu

PKG = Path(cranefmu.__file__).resolve().parent


def test_package_imports_itself_only_relatively() -> None:
    offenders = []
    for path in PKG.rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            if any(n == "cranefmu" or n.startswith("cranefmu.") for n in names):
                offenders.append(f"{path.relative_to(PKG)}:{node.lineno}")
    assert not offenders, f"absolute imports of cranefmu inside the package: {offenders}"
