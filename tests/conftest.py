"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from cranefmu.build import available_fmus, build_all

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding every FMU of this checkout, freshly built for this session."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir: Path) -> dict[str, Path]:
    """Model name -> path of its freshly built FMU."""
    return {name: fmu_dir / f"{name}.fmu" for name in available_fmus()}
