"""SSP export/import (cranefmu.cosim.ssp) against the SSP 1.0 schema, the master, fmpy's runner.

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

from cranefmu.cosim.master import FmuSpec, System, check_system, simulate_system
from cranefmu.cosim.ssp import NS, SspError, export_ssp
from cranefmu.cosim.ssp_read import fmpy_parameter_set, load_ssp, load_ssp_scenario, read_ssp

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
    mds = check_system(system).mds
    for comp in desc.components:
        md_vars = {v.name: v for v in mds[comp.name].modelVariables}
        for name, (kind, typ, unit) in comp.connectors.items():
            assert md_vars[name].causality == kind
            assert md_vars[name].type == typ
            assert unit == md_vars[name].unit  # the build declares a unit on every Real
    # Every unit used is defined with the SI base-unit exponents of the FMU's definition.
    md_units = {u.name: u.baseUnit for u in mds["d1"].unitDefinitions}
    assert set(desc.units) == {"N", "N/s", "s"}
    for uname, base in desc.units.items():
        exps = {k: int(v) for k, v in base.items()}
        assert exps == {k: getattr(md_units[uname], k) for k in ("kg", "m", "s", "A", "K",
                                                                 "mol", "cd", "rad")
                        if getattr(md_units[uname], k)}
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


def test_export_is_deterministic(drive: Path, tmp_path: Path) -> None:
    a = export_ssp(chain(drive), tmp_path / "a.ssp").read_bytes()
    b = export_ssp(chain(drive), tmp_path / "b.ssp").read_bytes()
    assert a == b


def test_fmpy_starts_connected_inputs_at_zero(drive: Path, tmp_path: Path) -> None:
    """No initial exchange in fmpy's SSP runner (docs/using-the-fmus.md, point 3).

    d1 starts at F0 = 500 N and is commanded 500 N, so its output stays 500 N. The master
    (and libcosim, tests/test_osp.py) passes that initial output to d2 before the first
    step; fmpy passes 0.
    """
    from fmpy.ssp.simulation import simulate_ssp

    system = chain(drive)
    system.fmus[0].parameters.update({"F0": 500.0, "F_ref": 500.0})
    ssp = export_ssp(system, tmp_path / "f0.ssp")
    a2 = math.exp(-H / T["d2"])
    master = simulate_system(system)
    assert master["d2.F"][1] == pytest.approx((1 - a2) * 500.0, rel=1e-12)
    res = simulate_ssp(str(ssp), stop_time=3 * H, step_size=H,
                       parameter_set=fmpy_parameter_set(ssp))
    np.testing.assert_allclose(res["d1.F"], 500.0, rtol=1e-12)
    assert res["d2.F"][0] == 0.0  # row 0 = after the first step: its input was 0
    assert res["d2.F"][1] == pytest.approx((1 - a2) * 500.0, rel=1e-12)


def test_fmpy_cannot_set_string_parameters(fmu_paths: dict[str, Path], tmp_path: Path
                                           ) -> None:
    """Point 2: fmpy's simulate_ssp raises for a String value (the trajectory's path)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    path = '[{"t": 0, "x": 1.0, "y": 0.0, "z": -2.0}, {"t": 5, "x": 2.0, "y": 0.0, "z": -2.0}]'
    system = System(fmus=[FmuSpec("trajectory", fmu_paths["CraneTrajectory"],
                                  {"path": path})], stop=0.01)
    ssp = export_ssp(system, tmp_path / "t.ssp")
    assert read_ssp(ssp).components[0].parameters == {"path": path}
    with pytest.raises(SspError, match="trajectory.path"):
        fmpy_parameter_set(ssp)
    pset = ParameterSet(name="p", parameters=[Parameter(name="trajectory.path", type="String",
                                                        value=path)])
    with pytest.raises(Exception, match="Unsupported type: String"):
        simulate_ssp(str(ssp), stop_time=0.01, step_size=H, parameter_set=pset)


def test_fmpy_wires_an_unconnected_input_connector_to_the_previous_source(
        chain_ssp: Path, tmp_path: Path) -> None:
    """Point 5, the reason export_ssp leaves unconnected input connectors out."""
    from xml.etree import ElementTree as ET

    from fmpy.ssp.simulation import simulate_ssp

    with zipfile.ZipFile(chain_ssp) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    root = ET.fromstring(members["SystemStructure.ssd"])
    conns = root.find("ssd:System/ssd:Connections", NS)
    assert conns is not None
    for c in list(conns):
        if c.get("endElement") == "d3":
            conns.remove(c)  # d3.F_ref stays declared as an input connector, unconnected
    members["SystemStructure.ssd"] = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    edited = tmp_path / "edited.ssp"
    with zipfile.ZipFile(edited, "w") as zf:
        for n, data in members.items():
            zf.writestr(n, data)
    res = simulate_ssp(str(edited), stop_time=20 * H, step_size=H,
                       parameter_set=fmpy_parameter_set(edited))
    # d3 should see nothing (F_ref = 0) but follows d1's output, like d2 does.
    np.testing.assert_allclose(res["d3.F_ref"], res["d2.F_ref"])
    assert res["d3.F"][-1] > 100.0


def test_cli_export_then_run_the_archive(fmu_dir: Path, fmu_paths: dict[str, Path],
                                         tmp_path: Path) -> None:
    from cranefmu.cli import main
    from cranefmu.cosim.config import load_config
    from cranefmu.cosim.results import Results

    config = Path(__file__).resolve().parents[1] / "sim_configs" / "reference_xyz.toml"
    ssp = tmp_path / "ref.ssp"
    assert main(["export-ssp", str(config), str(ssp), "--fmu-dir", str(fmu_dir),
                 "--stop", "0.2"]) == 0
    assert main(["run", str(ssp), "--out", str(tmp_path / "run"), "--no-plots"]) == 0
    from fmpy.ssp.ssd import read_ssd

    read_ssd(str(ssp), validate=True)  # the crane archive is valid SSP 1.0 as well
    scenario = load_config(config, fmu_dir=fmu_dir)
    again = load_ssp_scenario(ssp, extract_to=tmp_path / "x")
    assert again.metrics.limits == scenario.metrics.limits
    assert again.metrics.settle_time == scenario.metrics.settle_time
    assert {f.name: f.parameters for f in again.system.fmus} == \
        {f.name: f.parameters for f in scenario.system.fmus}
    from_ssp = Results.load(tmp_path / "run" / "results.npz")
    direct = simulate_system(load_config(config, {"stop": 0.2}, fmu_dir=fmu_dir).system)
    assert from_ssp.columns == direct.columns
    np.testing.assert_array_equal(from_ssp.data, direct.data)


def test_cli_export_of_a_bad_config_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture
                                            ) -> None:
    from cranefmu.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\nstep = -1.0\n[fmus.a]\npath = 'x.fmu'\n")
    assert main(["export-ssp", str(bad), str(tmp_path / "x.ssp")]) == 2
    assert "simulation.step" in capsys.readouterr().err
    assert not (tmp_path / "x.ssp").exists()


FOREIGN_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="foreign"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="foreign">
    <ssd:Elements>
      <ssd:Component name="a" source="resources/drive.fmu">
        <ssd:Connectors>
          <ssd:Connector name="F" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="a">
                <ssv:Parameters>
                  <ssv:Parameter name="F_ref"><ssv:Real value="1000"/></ssv:Parameter>
                  <ssv:Parameter name="T_drive"><ssv:Real value="0.02"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="b" source="resources/drive.fmu">
        <ssd:Connectors>
          <ssd:Connector name="F_ref" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="F" endElement="b" endConnector="F_ref"
          >%(transformation)s</ssd:Connection>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.03"/>
</ssd:SystemStructureDescription>
"""


def _foreign(drive: Path, path: Path, transformation: str = "") -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", FOREIGN_SSD % {"transformation": transformation})
        zf.write(drive, "resources/drive.fmu")
    return path


def test_load_ssp_reads_an_archive_from_another_tool(drive: Path, tmp_path: Path) -> None:
    """Inline parameter values, no cranefmu annotation: master defaults, SSD wiring only."""
    from fmpy.ssp.ssd import read_ssd

    ssp = _foreign(drive, tmp_path / "foreign.ssp")
    read_ssd(str(ssp), validate=True)  # the hand-written SSD itself is valid SSP 1.0
    system = load_ssp(ssp, extract_to=tmp_path / "x")
    assert [f.name for f in system.fmus] == ["a", "b"]
    assert system.fmus[0].parameters == {"F_ref": 1000.0, "T_drive": 0.02}
    assert system.connections == [("a.F", "b.F_ref")] and system.auto_connect is False
    assert (system.algorithm, system.step, system.stop) == ("gauss-seidel", 1e-3, 0.03)
    res = simulate_system(system)
    a1, a2 = math.exp(-H / 0.02), math.exp(-H / 0.01)
    k = np.arange(31)
    f_a = F_CMD * (1 - a1 ** k)
    np.testing.assert_allclose(res["a.F"], f_a, rtol=1e-12, atol=1e-9)
    f_b = np.zeros(31)
    for i in range(30):  # Gauss-Seidel: b reads a's output of the same step
        f_b[i + 1] = a2 * f_b[i] + (1 - a2) * f_a[i + 1]
    np.testing.assert_allclose(res["b.F"], f_b, rtol=1e-12, atol=1e-9)


def test_load_ssp_refuses_what_the_master_would_not_apply(drive: Path, tmp_path: Path
                                                          ) -> None:
    ssp = _foreign(drive, tmp_path / "lt.ssp",
                   transformation='<ssc:LinearTransformation factor="2"/>')
    with pytest.raises(SspError, match="a.F -> b.F_ref has a transformation"):
        load_ssp(ssp, extract_to=tmp_path / "x")
