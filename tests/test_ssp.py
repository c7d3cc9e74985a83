"""SSP export/import (cranefmu.ssp) against the SSP 1.0 schema, the master and fmpy's SSP runner.

The independent expectation is a chain of three Drive FMUs, whose response is the exact
discretisation of first-order lags (drive.py's model, without the rate limit and the
saturation, which the chosen command never reaches):

    F_1[k] = F_cmd (1 - a_1^k),  F_i[k+1] = a_i F_i[k] + (1 - a_i) u_i[k],  a_i = exp(-h/T_i)

with ``u_i[k] = F_{i-1}[k]`` for Jacobi and ``F_{i-1}[k+1]`` for Gauss-Seidel.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cranefmu.master import FmuSpec, System, check_system, simulate_system
from cranefmu.ssp import (
    NS,
    SspError,
    export_ssp,
    fmpy_parameter_set,
    load_ssp,
    read_ssp,
)

H = 1e-3
F_CMD = 1000.0
T = {"d1": 0.02, "d2": 0.01, "d3": 0.005}


def chain(drive: Path, algorithm: str = "jacobi", stop: float = 0.05) -> System:
    """d1 (command F_CMD as its input start value) -> d2 -> d3, explicit connections."""
    return System(
        fmus=[FmuSpec("d1", drive, {"T_drive": T["d1"], "F_ref": F_CMD}),
              FmuSpec("d2", drive, {"T_drive": T["d2"]}),
              FmuSpec("d3", drive, {"T_drive": T["d3"], "F_max": 39999.5})],
        connections=[("d1.F", "d2.F_ref"), ("d2.F", "d3.F_ref")],
        auto_connect=False, step=H, stop=stop, algorithm=algorithm)


def expected_chain(n: int, algorithm: str) -> dict[str, np.ndarray]:
    """The lag recurrences above at t_k = k h, k = 0 … n."""
    a = {k: math.exp(-H / v) for k, v in T.items()}
    out = {k: np.zeros(n + 1) for k in T}
    for k in range(n):
        out["d1"][k + 1] = a["d1"] * out["d1"][k] + (1 - a["d1"]) * F_CMD
        j = k + 1 if algorithm == "gauss-seidel" else k
        out["d2"][k + 1] = a["d2"] * out["d2"][k] + (1 - a["d2"]) * out["d1"][j]
        out["d3"][k + 1] = a["d3"] * out["d3"][k] + (1 - a["d3"]) * out["d2"][j]
    return out


@pytest.fixture(scope="module")
def drive(fmu_paths: dict[str, Path]) -> Path:
    return fmu_paths["Drive"]


@pytest.fixture(scope="module")
def chain_ssp(drive: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_ssp(chain(drive), tmp_path_factory.mktemp("ssp") / "chain.ssp")


def test_archive_validates_against_the_ssp_schema(chain_ssp: Path) -> None:
    from fmpy.ssp.ssd import read_ssd, read_ssv

    ssd = read_ssd(str(chain_ssp), validate=True)  # raises on any schema violation
    assert [c.name for c in ssd.system.elements] == ["d1", "d2", "d3"]
    with zipfile.ZipFile(chain_ssp) as zf:
        names = set(zf.namelist())
    assert names == {"SystemStructure.ssd", "resources/Drive.fmu", "resources/d1.ssv",
                     "resources/d2.ssv", "resources/d3.ssv"}
    for comp in ssd.system.elements:
        for binding in comp.parameterBindings:
            read_ssv(str(chain_ssp), resource=binding.source, validate=True)


def test_ssd_describes_the_system(chain_ssp: Path, drive: Path) -> None:
    system = chain(drive)
    desc = read_ssp(chain_ssp)
    mds = check_system(system)["mds"]
    for comp in desc.components:
        md_vars = {v.name: v for v in mds[comp.name].modelVariables}
        for name, (kind, typ, _unit) in comp.connectors.items():
            assert md_vars[name].causality == kind
            assert md_vars[name].type == typ
        outputs = {n for n, v in md_vars.items() if v.causality == "output"}
        assert outputs <= set(comp.connectors)
    # d1's input is unconnected: left out (fmpy would wire it to a wrong source).
    assert "F_ref" not in desc.components[0].connectors
    assert desc.connections == [("d1.F", "d2.F_ref"), ("d2.F", "d3.F_ref")]
    # Parameter values survive exactly (repr round-trip), typed as the FMU declares them.
    assert desc.components[0].parameters == {"T_drive": 0.02, "F_ref": F_CMD}
    assert desc.components[2].parameters == {"T_drive": 0.005, "F_max": 39999.5}
    assert (desc.start, desc.stop, desc.step) == (0.0, 0.05, H)
    assert desc.master["algorithm"] == "jacobi"


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_loaded_archive_runs_in_the_master_like_the_original(
        drive: Path, tmp_path: Path, algorithm: str) -> None:
    system = chain(drive, algorithm)
    ssp = export_ssp(system, tmp_path / "c.ssp")
    loaded = load_ssp(ssp, extract_to=tmp_path / "x")
    assert loaded.algorithm == algorithm and loaded.auto_connect is False
    original = simulate_system(system)
    again = simulate_system(loaded)
    n = round(system.stop / H)
    exp = expected_chain(n, algorithm)
    for inst in T:
        np.testing.assert_array_equal(again[f"{inst}.F"], original[f"{inst}.F"])
        np.testing.assert_allclose(again[f"{inst}.F"], exp[inst], rtol=1e-12, atol=1e-9)


def test_fmpy_simulate_ssp_runs_the_archive(chain_ssp: Path) -> None:
    """fmpy's own SSP runner: Jacobi, no initial exchange, rows stamped with the step's start.

    With the parameter set passed explicitly (fmpy ignores the SSD's bindings), fmpy's
    row ``k`` (time ``t_k``) holds the outputs after the step to ``t_k + h``, and every
    connected input starts at 0 instead of the source's initial output. For this chain
    the initial outputs are 0, so the result equals the Jacobi recurrence shifted by one.
    """
    from fmpy.ssp.simulation import simulate_ssp

    n = 50
    res = simulate_ssp(str(chain_ssp), stop_time=n * H, step_size=H,
                       parameter_set=fmpy_parameter_set(chain_ssp))
    exp = expected_chain(n, "jacobi")
    assert len(res) == n
    np.testing.assert_allclose(res["time"], np.arange(n) * H, atol=1e-12)
    for inst in T:
        np.testing.assert_allclose(res[f"{inst}.F"], exp[inst][1:], rtol=1e-12, atol=1e-9)


def test_fmpy_without_the_parameter_set_ignores_the_bindings(chain_ssp: Path) -> None:
    from fmpy.ssp.simulation import simulate_ssp

    res = simulate_ssp(str(chain_ssp), stop_time=10 * H, step_size=H)
    # d1's command F_ref = 1000 N lives only in the binding: fmpy leaves it at 0.
    assert np.all(res["d1.F"] == 0.0)


def test_fmpy_parameter_set_refuses_strings_and_prefix_names(drive: Path, tmp_path: Path
                                                            ) -> None:
    system = chain(drive)
    system.fmus[1].name, system.fmus[2].name = "d1x", "d3"
    system.connections = [("d1.F", "d1x.F_ref"), ("d1x.F", "d3.F_ref")]
    ssp = export_ssp(system, tmp_path / "p.ssp")
    with pytest.raises(SspError, match="'d1' and 'd1x'"):
        fmpy_parameter_set(ssp)


def test_non_finite_parameter_is_refused(drive: Path, tmp_path: Path) -> None:
    system = chain(drive)
    system.fmus[0].parameters["F_max"] = math.inf
    with pytest.raises(Exception, match="F_max"):
        export_ssp(system, tmp_path / "bad.ssp")
    assert not (tmp_path / "bad.ssp").exists()


def test_unreadable_archives_are_refused(tmp_path: Path, chain_ssp: Path) -> None:
    with pytest.raises(SspError, match="does not exist"):
        read_ssp(tmp_path / "none.ssp")
    (tmp_path / "x.ssp").write_text("not a zip")
    with pytest.raises(SspError, match="not a zip"):
        read_ssp(tmp_path / "x.ssp")
    no_ssd = tmp_path / "e.ssp"
    with zipfile.ZipFile(no_ssd, "w") as zf:
        zf.writestr("other.txt", "x")
    with pytest.raises(SspError, match="no SystemStructure.ssd"):
        read_ssp(no_ssd)
    # A component whose FMU is missing from the archive.
    broken = tmp_path / "b.ssp"
    with zipfile.ZipFile(chain_ssp) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            if not item.filename.endswith(".fmu"):
                dst.writestr(item, src.read(item))
    with pytest.raises(SspError, match="resources/Drive.fmu.*not in the archive"):
        read_ssp(broken)


def test_osp_default_experiment_annotation(chain_ssp: Path) -> None:
    from xml.etree import ElementTree as ET

    with zipfile.ZipFile(chain_ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    exp = root.find("ssd:DefaultExperiment", NS)
    assert exp is not None and float(exp.get("stopTime", "nan")) == 0.05
    fixed = exp.find("ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
                     "/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert fixed is not None and float(fixed.get("baseStepSize", "nan")) == H
