"""Tiny FMUs for the master's tests, built from the scripts in this folder."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build_test_fmu(name: str, out_dir: Path) -> Path:
    """Build ``<name>.py`` of this folder (class ``name`` in CamelCase) into ``out_dir``."""
    from pythonfmu.builder import FmuBuilder

    saved = list(sys.path)
    try:
        fmu = FmuBuilder.build_FMU(HERE / f"{name}.py", dest=out_dir, needsExecutionTool=False)
    finally:
        sys.path[:] = saved
        sys.modules.pop(name, None)
    return Path(fmu)


def build_test_fmu3(name: str, out_dir: Path) -> Path:
    """Build ``<name>.py`` of this folder as a plain pythonfmu3 (FMI 3.0) FMU into ``out_dir``
    (no native wrapper: for Python hosts only)."""
    from pythonfmu3.builder import FmuBuilder

    saved = list(sys.path)
    try:
        fmu = FmuBuilder.build_FMU(HERE / f"{name}.py", dest=out_dir, needsExecutionTool=False)
    finally:
        sys.path[:] = saved
        sys.modules.pop(name, None)
    return Path(fmu)
