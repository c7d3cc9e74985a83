"""FMI 3.0 FMUs in the master: a config names an FMI 2.0 or an FMI 3.0 FMU file, a system may
mix them, and the results are those of the FMI 2.0 FMUs bit for bit (the same model code
behind either binding); ``export-ssp`` carries FMI 3.0 FMUs; FMI 3.0 refusals reach the
master's error report."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from cranefmu.cosim.config import load_config
from cranefmu.cosim.master import (
    CoSimulationError,
    FmuSpec,
    System,
    check_system,
    read_model_description,
    simulate_system,
)
from cranefmu.cosim.results import Results

REPO = Path(__file__).resolve().parents[1]
REFERENCE = REPO / "sim_configs" / "reference_xyz.toml"


@pytest.fixture(scope="module")
def both_dirs(fmu_paths, fmu3_paths, tmp_path_factory) -> Path:
    """A folder laid out as ``cranefmu build`` writes it: FMI 2.0 FMUs, FMI 3.0 in fmi3/."""
    root = tmp_path_factory.mktemp("both")
    (root / "fmi3").mkdir()
    for name in fmu_paths:
        (root / f"{name}.fmu").symlink_to(fmu_paths[name])
        (root / "fmi3" / f"{name}.fmu").symlink_to(fmu3_paths[name])
    return root


def _run(system: System, out: Path) -> Results:
    return simulate_system(system, out_dir=out)


def test_a_config_names_either_fmu_and_fmu_dir_keeps_the_fmi3_folder(both_dirs) -> None:
    sc = load_config(REFERENCE, {"fmus.plant.path": "../fmus/fmi3/CranePlant.fmu"},
                     fmu_dir=both_dirs)
    paths = {f.name: f.path for f in sc.system.fmus}
    assert paths["plant"] == (both_dirs / "fmi3" / "CranePlant.fmu").resolve()
    assert paths["controller"] == (both_dirs / "CraneController.fmu").resolve()
    versions = {n: read_model_description(p).fmiVersion for n, p in paths.items()}
    assert versions == {"trajectory": "2.0", "plant": "3.0", "controller": "2.0"}
    chk = check_system(sc.system)
    conns = {(c.dst_inst, c.dst_var): (c.src_inst, c.src_var) for c in chk.connections}
    # FMI 3.0 Float64 and FMI 2.0 Real connect by name like any two Reals.
    assert conns[("plant", "F_trolley")] == ("controller", "F_trolley")
    assert conns[("controller", "l_rope")] == ("plant", "l_rope")


@pytest.mark.slow
def test_mixed_fmi2_fmi3_system_is_bit_identical_to_fmi2(both_dirs, tmp_path) -> None:
    """Trajectory FMI 2.0, plant and controller FMI 3.0, 4 s of the reference scenario."""
    over = {"stop": 4.0}
    ref = load_config(REFERENCE, over, fmu_dir=both_dirs)
    mixed = load_config(REFERENCE, {**over, "fmus.plant.path": "../fmus/fmi3/CranePlant.fmu",
                                    "fmus.controller.path": "../fmus/fmi3/CraneController.fmu"},
                        fmu_dir=both_dirs)
    a = _run(ref.system, tmp_path / "fmi2")
    b = _run(mixed.system, tmp_path / "mixed")
    assert a.columns == b.columns and len(a) == len(b) == 4001
    np.testing.assert_array_equal(a.data, b.data)
    assert (tmp_path / "fmi2" / "results.csv").read_bytes() == \
        (tmp_path / "mixed" / "results.csv").read_bytes()
    assert np.ptp(b["plant.x_load"]) > 0.01  # the load moved


@pytest.mark.slow
def test_reference_xyz_with_fmi3_fmus_gives_the_fmi2_results_csv(both_dirs, tmp_path) -> None:
    """The whole reference scenario (32 s) with every FMU FMI 3.0: the same results.csv."""
    a = load_config(REFERENCE, fmu_dir=both_dirs)
    b = load_config(REFERENCE, fmu_dir=both_dirs / "fmi3")
    assert {read_model_description(f.path).fmiVersion for f in b.system.fmus} == {"3.0"}
    _run(a.system, tmp_path / "fmi2")
    _run(b.system, tmp_path / "fmi3")
    assert (tmp_path / "fmi2" / "results.csv").read_bytes() == \
        (tmp_path / "fmi3" / "results.csv").read_bytes()


def test_fmi3_refusal_reaches_the_error_report(fmu3_paths, tmp_path) -> None:
    system = System(fmus=[FmuSpec("d", fmu3_paths["Drive"], {"T_drive": -1.0})],
                    step=0.01, stop=0.1)
    with pytest.raises(CoSimulationError) as info:
        simulate_system(system, out_dir=tmp_path)
    err = info.value
    assert err.instance == "d" and err.call == "fmi3ExitInitializationMode"
    assert "T_drive" in str(err) and "[0, 10]" in str(err)
    assert (tmp_path / "error.json").is_file()


def test_fmi3_drive_in_the_master_follows_its_lag(fmu3_paths) -> None:
    system = System(fmus=[FmuSpec("d", fmu3_paths["Drive"],
                                  {"T_drive": 0.05, "dF_max": 1e9, "F_ref": 1000.0})],
                    step=0.01, stop=0.1, record=["d.F"])
    r = simulate_system(system)
    t = r.time
    np.testing.assert_allclose(r["d.F"], 1000.0 * (1.0 - np.exp(-t / 0.05)), rtol=1e-12,
                               atol=1e-9)
    assert r.meta["fmus"][0]["guid"] == read_model_description(
        fmu3_paths["Drive"]).instantiationToken


def test_fmi2_and_fmi3_fmus_of_one_model_in_one_process(fmu_paths, fmu3_paths) -> None:
    """The FMI 2.0 Drive feeds the FMI 3.0 Drive (both bundle the same package; their entry
    modules must not shadow each other). Gauss-Seidel steps d2 first, so over [t_k, t_k + h]
    d3 sees d2's output at t_k + h: F3[k+1] = a F3[k] + (1 - a) F2[k+1], a = exp(-h/T)."""
    par = {"T_drive": 0.05, "dF_max": 1e9}
    system = System(fmus=[FmuSpec("d2", fmu_paths["Drive"], {**par, "F_ref": 1000.0}),
                          FmuSpec("d3", fmu3_paths["Drive"], dict(par))],
                    connections=[("d2.F", "d3.F_ref")], auto_connect=False,
                    step=0.01, stop=0.3, record=["d2.F", "d3.F"])
    r = simulate_system(system)
    assert r.meta["order"] == ["d2", "d3"]
    a = np.exp(-0.01 / 0.05)
    f2, f3 = r["d2.F"], r["d3.F"]
    np.testing.assert_allclose(f2, 1000.0 * (1.0 - np.exp(-r.time / 0.05)), rtol=1e-12,
                               atol=1e-9)
    np.testing.assert_allclose(f3[1:], a * f3[:-1] + (1 - a) * f2[1:], rtol=1e-12, atol=1e-9)
    assert f3[-1] > 500.0


def test_export_ssp_writes_the_fmi3_fmus(both_dirs, tmp_path) -> None:
    from cranefmu.cosim.ssp import export_ssp
    from cranefmu.cosim.ssp_read import read_ssp

    sc = load_config(REFERENCE, {"stop": 0.5}, fmu_dir=both_dirs / "fmi3")
    out = export_ssp(sc.system, tmp_path / "ref3.ssp")
    with zipfile.ZipFile(out) as z:
        for name in ("CranePlant", "CraneController", "CraneTrajectory"):
            inner = z.read(f"resources/{name}.fmu")
            assert inner == (both_dirs / "fmi3" / f"{name}.fmu").read_bytes()
        ssd = z.read("SystemStructure.ssd").decode()
    assert 'unit="N"' in ssd and "<ssc:Real" in ssd and "Float64" not in ssd
    desc = read_ssp(out)
    assert len(desc.components) == 3


def test_fmi3_boolean_and_int32_ports_through_the_master(tmp_path) -> None:
    """FMI 3.0 Booleans are 1-byte C bools and Int32 the master's Integer: a.nb -> b.b and
    a.j -> b.i between two instances of a test FMU (tests/fmus_for_tests/typed3.py)."""
    from fmus_for_tests import build_test_fmu3

    fmu = build_test_fmu3("typed3", tmp_path)
    md = read_model_description(fmu)
    assert {v.name: v.type for v in md.modelVariables if v.name in ("b", "i", "y")} == \
        {"b": "Boolean", "i": "Integer", "y": "Real"}  # in the master's type names
    system = System(fmus=[FmuSpec("a", fmu, {"b": True, "i": 3}), FmuSpec("c", fmu)],
                    connections=[("a.nb", "c.b"), ("a.j", "c.i")], auto_connect=False,
                    step=0.1, stop=0.3, record=["a.nb", "a.j", "c.b", "c.i", "c.y", "c.nb",
                                                "c.j"])
    r = simulate_system(system)
    last = {name: r[name][-1] for name in r.columns}
    # a: b = True, i = 3 -> nb = False, j = 7; c reads them in the same step (a first).
    assert last == {"a.nb": 0.0, "a.j": 7.0, "c.b": 0.0, "c.i": 7.0, "c.y": 7.0,
                    "c.nb": 1.0, "c.j": 15.0}


def test_libcosim_refuses_an_archive_with_fmi3_fmus_instead_of_crashing(both_dirs,
                                                                       tmp_path) -> None:
    from cranefmu.cosim.osp import OspError, simulate_ssp_libcosim
    from cranefmu.cosim.ssp import export_ssp

    sc = load_config(REFERENCE, {"stop": 0.01,
                                 "fmus.plant.path": "../fmus/fmi3/CranePlant.fmu"},
                     fmu_dir=both_dirs)
    out = export_ssp(sc.system, tmp_path / "mixed.ssp")
    with pytest.raises(OspError, match=r"FMI 3.0 here: plant \(resources/CranePlant.fmu\)"):
        simulate_ssp_libcosim(out)
