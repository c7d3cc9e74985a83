"""Shared fixtures: the FMUs are built once per test session into a temporary folder
(``fmu_dir``: a default build, compiled when possible; ``interpreted_fmu_dir``: sources only).

``fmu_dir``/``fmu_paths`` give the built FMUs; ``fmu_instance`` opens one through fmpy
with a logger that records every message (see :class:`FmuInstance`).
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

import pytest
from hypothesis import settings

from cranefmu.build import FMU_MODULES, build_all

REPO = Path(__file__).resolve().parents[1]

# CI sees the same property-test examples every run (a failure there is reproducible);
# local runs keep exploring new examples.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding every FMU of this checkout, freshly built for this session."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(out, fmi_versions=(2,))
    return out


@pytest.fixture(scope="session")
def interpreted_fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding every FMU built ``--interpreted`` (sources only; FMI 3.0 in
    ``fmi3/``), once per session. ``fmu_dir`` is a default build: compiled where Cython and
    a C compiler exist."""
    out = tmp_path_factory.mktemp("fmus_interpreted")
    build_all(out, compiled=False)
    return out


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir: Path) -> dict[str, Path]:
    """Model name -> path of its freshly built FMU (every model of the project)."""
    paths = {name: fmu_dir / f"{name}.fmu" for name in FMU_MODULES}
    missing = [name for name, p in paths.items() if not p.is_file()]
    assert not missing, f"cranefmu build did not produce: {', '.join(missing)}"
    return paths


@pytest.fixture(scope="session")
def fmu3_paths(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Model name -> path of its freshly built FMI 3.0 FMU (built once per session)."""
    from cranefmu.build.fmi3 import build_all3

    out = tmp_path_factory.mktemp("fmus3")
    build_all3(out)
    paths = {name: out / f"{name}.fmu" for name in FMU_MODULES}
    missing = [name for name, p in paths.items() if not p.is_file()]
    assert not missing, f"cranefmu build did not produce FMI 3.0: {', '.join(missing)}"
    return paths


@pytest.fixture(scope="session")
def fmu_extracted(fmu_paths: dict[str, Path],
                  tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Model name -> folder with its FMU extracted (once per session)."""
    from fmpy import extract

    root = tmp_path_factory.mktemp("extracted")
    return {name: Path(extract(str(p), str(root / name))) for name, p in fmu_paths.items()}


@pytest.fixture(scope="session")
def fmu3_extracted(fmu3_paths: dict[str, Path],
                   tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Model name -> folder with its FMI 3.0 FMU extracted (once per session)."""
    from fmpy import extract

    root = tmp_path_factory.mktemp("extracted3")
    return {name: Path(extract(str(p), str(root / name))) for name, p in fmu3_paths.items()}


class FmuInstance:
    """One FMU instance opened through fmpy, addressed by variable name.

    Attributes:
        slave: The ``fmpy.fmi2.FMU2Slave``.
        md: Its model description.
        vr: Variable name -> value reference.
        log: ``(status, category, message)`` of every message the FMU logged.
    """

    def __init__(self, name: str, unzip_dir: Path, instance_name: str) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.md = read_model_description(str(unzip_dir))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzip_dir),
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=instance_name)

        def logger(env, inst, status, category, message):  # noqa: ANN001
            self.log.append((int(status), (category or b"").decode(),
                             (message or b"").decode()))

        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        # Kept as attributes: the C side holds pointers to these for the instance's life.
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.freed = False
        self.time = 0.0

    def set(self, values: Mapping[str, float | str]) -> None:
        """Set Reals (and Strings) by name."""
        reals = {k: v for k, v in values.items() if not isinstance(v, str)}
        strings = {k: v for k, v in values.items() if isinstance(v, str)}
        if reals:
            self.slave.setReal([self.vr[k] for k in reals], [float(v) for v in reals.values()])
        if strings:
            self.slave.setString([self.vr[k] for k in strings], list(strings.values()))

    def get(self, names: list[str] | tuple[str, ...]) -> list[float]:
        """Reals by name."""
        return list(self.slave.getReal([self.vr[n] for n in names]))

    def initialize(self, params: Mapping[str, float | str] | None = None,
                   start: float = 0.0) -> None:
        """Set parameters, set up the experiment at ``start`` s and initialise."""
        self.set(params or {})
        self.slave.setupExperiment(startTime=start)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.time = start

    def step(self, h: float) -> None:
        """One doStep of ``h`` s from the current time."""
        self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def messages(self, min_status: int = 0) -> str:
        """Every logged message with at least ``min_status``, one per line."""
        return "\n".join(m for s, _, m in self.log if s >= min_status)

    def free(self) -> None:
        """Free the instance (idempotent)."""
        if not self.freed:
            self.freed = True
            self.slave.freeInstance()


@pytest.fixture
def fmu_instance(fmu_extracted: dict[str, Path]) -> Iterator[Callable[..., FmuInstance]]:
    """Factory ``fmu_instance(name, instance_name="test") -> FmuInstance``; all freed after."""
    opened: list[FmuInstance] = []

    def make(name: str, instance_name: str = "test") -> FmuInstance:
        inst = FmuInstance(name, fmu_extracted[name], instance_name)
        opened.append(inst)
        return inst

    yield make
    for inst in opened:
        inst.free()


@pytest.fixture(scope="session")
def short_reference_run(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Results folder of ``cranefmu run sim_configs/reference_xyz.toml --stop 6`` (the load
    starts moving at t = 1 s; at 6 s it is 1.5 m along x): results, metrics, plots and
    report, written once per session."""
    from cranefmu.cli import main

    out = tmp_path_factory.mktemp("short_reference") / "run"
    rc = main(["run", str(REPO / "sim_configs" / "reference_xyz.toml"), "--fmu-dir",
               str(fmu_dir), "--out", str(out), "--stop", "6.0"])
    assert rc == 0
    return out
