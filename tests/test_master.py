"""The co-simulation master: connections, stepping order, Gauss-Seidel vs Jacobi timing,
recording, failures (FMU errors, timeouts) and the results files, through real FMUs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cranefmu.cosim.master import (
    Connection,
    CoSimulationError,
    FmuSpec,
    System,
    SystemDefinitionError,
    check_system,
    simulate_system,
    stepping_order,
)
from cranefmu.cosim.results import Results
from fmus_for_tests import build_test_fmu

H = 1e-3
#: A drive that passes its command through unchanged: no lag, no effective rate limit.
PASS = {"T_drive": 0.0, "dF_max": 1e9, "F_max": 1e7}


@pytest.fixture(scope="module")
def step_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_test_fmu("step_source", tmp_path_factory.mktemp("test_fmus"))


@pytest.fixture(scope="module")
def drive_fmu(fmu_paths: dict[str, Path]) -> Path:
    return fmu_paths["Drive"]


def chain(step_fmu: Path, drive_fmu: Path, algorithm: str, t_step: float = 0.0105,
          y1: float = 1000.0, stop: float = 0.03, **kw) -> System:
    """src (step 0 -> y1 at t_step) -> d1 -> d2 -> d3, all pass-through drives."""
    return System(
        fmus=[FmuSpec("d1", drive_fmu, dict(PASS)), FmuSpec("d2", drive_fmu, dict(PASS)),
              FmuSpec("d3", drive_fmu, dict(PASS)),
              FmuSpec("src", step_fmu, {"y0": 0.0, "y1": y1, "t_step": t_step})],
        connections=[("src.y", "d1.F_ref"), ("d1.F", "d2.F_ref"), ("d2.F", "d3.F_ref")],
        step=H, stop=stop, algorithm=algorithm, **kw)


# -- stepping order (pure) -----------------------------------------------------------------


def _conns(pairs: list[tuple[str, str, int]]) -> list[Connection]:
    return [Connection(a, f"v{i}", b, f"v{i}", False)
            for a, b, n in pairs for i in range(n)]


def test_order_sources_first_then_plant_before_controller() -> None:
    conns = _conns([("trajectory", "controller", 15), ("plant", "controller", 16),
                    ("controller", "plant", 4)])
    assert stepping_order(["controller", "plant", "trajectory"], conns) == \
        ["trajectory", "plant", "controller"]


def test_order_with_drives_in_the_loop() -> None:
    conns = _conns([("trajectory", "controller", 15), ("plant", "controller", 16),
                    ("controller", "drive_t", 1), ("controller", "drive_r", 1),
                    ("controller", "drive_l", 1), ("drive_t", "plant", 1),
                    ("drive_r", "plant", 1), ("drive_l", "plant", 1),
                    ("controller", "plant", 1)])
    order = stepping_order(["plant", "controller", "trajectory", "drive_t", "drive_r",
                            "drive_l"], conns)
    assert order == ["trajectory", "drive_l", "drive_r", "drive_t", "plant", "controller"]


def test_order_of_a_chain_is_topological_not_alphabetical() -> None:
    conns = _conns([("src", "d1", 1), ("d1", "d2", 1), ("d2", "d3", 1)])
    assert stepping_order(["d3", "d2", "d1", "src"], conns) == ["src", "d1", "d2", "d3"]


def test_order_of_the_real_crane_fmus(fmu_paths: dict[str, Path]) -> None:
    s = System(fmus=[FmuSpec("controller", fmu_paths["CraneController"]),
                     FmuSpec("plant", fmu_paths["CranePlant"]),
                     FmuSpec("trajectory", fmu_paths["CraneTrajectory"])])
    info = check_system(s)
    assert info.order == ["trajectory", "plant", "controller"]
    # Every plant input comes from the controller; the load position is not fed back.
    fed = {(c.dst_inst, c.dst_var): c.src_inst for c in info.connections}
    for v in ("F_trolley", "F_bridge_right", "F_bridge_left", "v_hoist_ref"):
        assert fed[("plant", v)] == "controller"
    assert ("controller", "x_load") not in fed
    assert fed[("controller", "x_ref_d4")] == "trajectory"
    assert info.unconnected == []


# -- connections -----------------------------------------------------------------------------


def test_two_outputs_of_one_name_feeding_an_input_is_an_error(fmu_paths) -> None:
    s = System(fmus=[FmuSpec("controller", fmu_paths["CraneController"]),
                     FmuSpec("plant_a", fmu_paths["CranePlant"]),
                     FmuSpec("plant_b", fmu_paths["CranePlant"])])
    with pytest.raises(SystemDefinitionError, match=r"plant_a\.\w+ and plant_b\.\w+"):
        check_system(s)


def test_explicit_connections_override_automatic_ones(fmu_paths) -> None:
    s = System(fmus=[FmuSpec("controller", fmu_paths["CraneController"]),
                     FmuSpec("plant", fmu_paths["CranePlant"]),
                     FmuSpec("drive_t", fmu_paths["Drive"])],
               connections=[("controller.F_trolley", "drive_t.F_ref"),
                            ("drive_t.F", "plant.F_trolley")])
    info = check_system(s)
    fed = {(c.dst_inst, c.dst_var): (c.src_inst, c.src_var, c.explicit)
           for c in info.connections}
    assert fed[("plant", "F_trolley")] == ("drive_t", "F", True)
    assert fed[("drive_t", "F_ref")] == ("controller", "F_trolley", True)
    assert fed[("plant", "F_bridge_left")] == ("controller", "F_bridge_left", False)
    assert info.order.index("drive_t") < info.order.index("plant")


@pytest.mark.parametrize("conn, words", [
    (("d1.nope", "d2.F_ref"), ["d1.nope", "no variable 'nope'"]),
    (("d1.F_ref", "d2.F_ref"), ["d1.F_ref", "causality input"]),
    (("d1.F", "d2.F"), ["d2.F", "causality output"]),
    (("dx.F", "d2.F_ref"), ["no instance 'dx'"]),
    (("d1.F", "d1.F_ref"), ["same instance"]),
])
def test_bad_connections_are_refused(drive_fmu, conn, words) -> None:
    s = System(fmus=[FmuSpec("d1", drive_fmu), FmuSpec("d2", drive_fmu)], connections=[conn])
    with pytest.raises(SystemDefinitionError) as e:
        check_system(s)
    for w in words:
        assert w in str(e.value)


def test_bad_parameters_are_refused_before_running(drive_fmu) -> None:
    with pytest.raises(SystemDefinitionError, match="no variable 'T_drve'"):
        check_system(System(fmus=[FmuSpec("d", drive_fmu, {"T_drive": 0.0, "T_drve": 1.0})]))
    with pytest.raises(SystemDefinitionError, match=r"d\.T_drive is Real; got str"):
        check_system(System(fmus=[FmuSpec("d", drive_fmu, {"T_drive": "slow"})]))
    with pytest.raises(SystemDefinitionError, match=r"d\.F .*cannot be set"):
        check_system(System(fmus=[FmuSpec("d", drive_fmu, {"F": 1.0})]))


# -- timing: Gauss-Seidel vs Jacobi ------------------------------------------------------------


def test_gauss_seidel_passes_a_step_through_a_chain_within_the_step(step_fmu, drive_fmu):
    r = simulate_system(chain(step_fmu, drive_fmu, "gauss-seidel"))
    assert r.meta["order"] == ["src", "d1", "d2", "d3"]
    assert r.meta["algorithm"] == "gauss-seidel"
    src = r["src.y"]
    # The source's output after doStep(t, h) is y(t + h): 0 before 10.5 ms, 1000 from 11 ms.
    expected = np.where(r.time >= 0.0105, 1000.0, 0.0)
    np.testing.assert_array_equal(src, expected)
    for d in ("d1", "d2", "d3"):
        np.testing.assert_array_equal(r[f"{d}.F"], src)


def test_jacobi_adds_one_step_of_delay_per_fmu(step_fmu, drive_fmu):
    r = simulate_system(chain(step_fmu, drive_fmu, "jacobi"))
    assert r.meta["algorithm"] == "jacobi"
    src = r["src.y"]
    first = int(np.argmax(src > 0))
    for lag, d in enumerate(("d1", "d2", "d3"), start=1):
        out = r[f"{d}.F"]
        np.testing.assert_array_equal(out[lag:], src[:-lag])
        assert int(np.argmax(out > 0)) == first + lag
        assert r.time[first + lag] - r.time[first] == pytest.approx(lag * H)


def test_explicit_order_is_used_and_recorded(step_fmu, drive_fmu):
    r = simulate_system(chain(step_fmu, drive_fmu, "gauss-seidel",
                              order=["d3", "d2", "d1", "src"]))
    assert r.meta["order"] == ["d3", "d2", "d1", "src"]
    # Reversed order: each drive reads the previous step's value of its source.
    src = r["src.y"]
    np.testing.assert_array_equal(r["d3.F"][3:], src[:-3])


def test_unconnected_input_keeps_its_start_value(drive_fmu):
    r = simulate_system(System(fmus=[FmuSpec("d", drive_fmu, {**PASS, "F_ref": 300.0,
                                                            "F0": 0.0})], stop=0.005))
    assert r.meta["unconnected_inputs"] == ["d.F_ref"]
    assert r["d.F"][0] == 0.0
    np.testing.assert_array_equal(r["d.F"][1:], 300.0)


def test_drive_lag_through_the_master_matches_the_exact_solution(drive_fmu):
    # T dF/dt = F_ref - F with a constant command: F(t) = F_ref (1 - exp(-t/T)).
    r = simulate_system(System(fmus=[FmuSpec("d", drive_fmu, {"T_drive": 0.02, "dF_max": 1e9,
                                                            "F_ref": 1000.0})], stop=0.1))
    np.testing.assert_allclose(r["d.F"], 1000.0 * (1 - np.exp(-r.time / 0.02)), rtol=1e-12,
                               atol=1e-9)


# -- recording --------------------------------------------------------------------------------


def test_decimation_and_record_selection(step_fmu, drive_fmu):
    r = simulate_system(chain(step_fmu, drive_fmu, "gauss-seidel", stop=0.025, decimation=10,
                              record=["d3.F", "src.y", "d2.F_ref"]))
    assert r.columns == ["d3.F", "src.y", "d2.F_ref"]
    np.testing.assert_allclose(r.time, [0.0, 0.01, 0.02, 0.025], atol=1e-12)
    np.testing.assert_array_equal(r["d2.F_ref"], r["src.y"])  # an input is recordable too
    assert r.meta["decimation"] == 10


def test_decimated_rows_equal_the_full_run(step_fmu, drive_fmu):
    # Record-only variables are read only on recording steps; they must still be current.
    lag = {"T_drive": 0.003, "dF_max": 1e9, "F_max": 1e7}
    s = System(fmus=[FmuSpec("src", step_fmu, {"y1": 50.0, "t_step": 0.0035}),
                     FmuSpec("d", drive_fmu, lag)],
               connections=[("src.y", "d.F_ref")], stop=0.02)
    full = simulate_system(s)
    s.decimation = 4
    dec = simulate_system(s)
    np.testing.assert_array_equal(dec.time, full.time[::4])
    np.testing.assert_array_equal(dec.data, full.data[::4])
    assert np.any(dec["d.F"] != 0.0)


def test_long_run_grows_the_record_buffer(drive_fmu):
    r = simulate_system(System(fmus=[FmuSpec("d", drive_fmu, {"T_drive": 0.5,
                                                            "F_ref": 1.0})], stop=10.0))
    assert len(r) == 10001
    np.testing.assert_allclose(np.diff(r.time), H, rtol=1e-9)
    assert np.all(np.diff(r["d.F"]) > 0)


def test_meta_names_fmus_with_sha256(drive_fmu):
    import hashlib

    r = simulate_system(System(fmus=[FmuSpec("d", drive_fmu)], stop=0.002))
    (f,) = r.meta["fmus"]
    assert f["sha256"] == hashlib.sha256(drive_fmu.read_bytes()).hexdigest()
    assert Path(f["path"]) == drive_fmu.resolve()
    assert r.meta["status"] == "ok" and r.meta["wall_time_s"] > 0


def test_results_files_round_trip_exactly(step_fmu, drive_fmu, tmp_path):
    r = simulate_system(chain(step_fmu, drive_fmu, "jacobi", y1=1.0 / 3.0),
                        out_dir=tmp_path)
    for loaded in (Results.load(tmp_path / "results.npz"),
                   Results.from_csv(tmp_path / "results.csv")):
        assert loaded.columns == r.columns
        np.testing.assert_array_equal(loaded.time, r.time)
        np.testing.assert_array_equal(loaded.data, r.data)
    assert Results.load(tmp_path / "results.npz").meta["order"] == r.meta["order"]
    assert not (tmp_path / "error.json").exists()


# -- failures ---------------------------------------------------------------------------------


def test_fmu_failing_mid_run_leaves_partial_results_and_a_report(step_fmu, drive_fmu,
                                                                 tmp_path):
    # From t = 25.5 ms on the source commands 1e9 N, which the drive refuses.
    s = chain(step_fmu, drive_fmu, "gauss-seidel", t_step=0.0255, y1=1e9, stop=0.1)
    with pytest.raises(CoSimulationError) as e:
        simulate_system(s, out_dir=tmp_path)
    err = e.value
    assert err.instance == "d1"
    assert err.call == "fmi2DoStep"
    assert err.time == pytest.approx(0.025)  # the step [25 ms, 26 ms] failed
    assert any("'F_ref' = 1000000000.0 N at t = 0.025 s" in m for m in err.log), err.log
    assert "d1" in str(err) and "fmi2DoStep" in str(err) and "t = 0.025 s" in str(err)
    p = err.partial
    assert p is not None and p.meta["status"] == "failed"
    assert p.time[-1] == pytest.approx(0.025)
    np.testing.assert_array_equal(p["d3.F"], 0.0)
    rep = json.loads((tmp_path / "error.json").read_text())
    assert rep["instance"] == "d1" and rep["call"] == "fmi2DoStep"
    assert rep["time"] == pytest.approx(0.025)
    assert Results.load(tmp_path / "results.npz").time[-1] == pytest.approx(0.025)
    assert (tmp_path / "results.csv").read_text().count("\n") == len(p) + 1


def test_a_test_fmu_reporting_an_error_is_named_with_its_message(step_fmu, drive_fmu):
    s = System(fmus=[FmuSpec("src", step_fmu, {"t_fail": 0.0125}),
                     FmuSpec("d", drive_fmu)], connections=[("src.y", "d.F_ref")],
               stop=0.05)
    with pytest.raises(CoSimulationError) as e:
        simulate_system(s)
    assert e.value.instance == "src" and e.value.call == "fmi2DoStep"
    assert e.value.time == pytest.approx(0.012)  # doStep(12 ms, 1 ms) reaches 13 ms >= t_fail
    assert "failing on purpose" in str(e.value)


_INIT_FAILURE = """
import sys
from pathlib import Path
from cranefmu.cosim.master import CoSimulationError, FmuSpec, System, simulate_system
try:
    simulate_system(System(fmus=[FmuSpec("d", Path(sys.argv[1]), {"T_drive": -1.0})],
                           stop=0.01))
except CoSimulationError as e:
    print("instance=" + e.instance)
    print("rows=" + str(len(e.partial)))
    print(str(e))
"""


def test_refused_parameter_fails_in_initialisation(drive_fmu):
    # In a subprocess: a Python exception crossing pythonfmu 0.7.0's C layer (the FMU
    # refusing its parameters in getReal/exitInitializationMode) can crash the host later
    # in garbage collection; this test is about the master's report, not that crash.
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", _INIT_FAILURE, str(drive_fmu)],
                       capture_output=True, text=True, timeout=120)
    assert "instance=d" in p.stdout, p.stdout + p.stderr
    assert "rows=0" in p.stdout
    assert "initialisation" in p.stdout
    assert "T_drive" in p.stdout and "[0, 10] s" in p.stdout


def test_step_timeout_stops_the_run_after_the_slow_step(step_fmu, tmp_path):
    s = System(fmus=[FmuSpec("src", step_fmu, {"t_sleep": 0.01, "sleep_s": 0.3})],
               stop=1.0, step_timeout=0.1)
    with pytest.raises(CoSimulationError) as e:
        simulate_system(s, out_dir=tmp_path)
    assert e.value.instance == "src" and e.value.call == "timeout"
    assert e.value.time == pytest.approx(0.009)
    assert "step_timeout" in str(e.value)
    assert json.loads((tmp_path / "error.json").read_text())["call"] == "timeout"


def test_instances_are_freed_after_a_failure(step_fmu, drive_fmu):
    # A second run in the same process works after a failed one (nothing left half-open).
    s = chain(step_fmu, drive_fmu, "gauss-seidel", t_step=0.002, y1=1e9, stop=0.01)
    with pytest.raises(CoSimulationError):
        simulate_system(s)
    r = simulate_system(chain(step_fmu, drive_fmu, "gauss-seidel", stop=0.01))
    assert r.meta["status"] == "ok"


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_timing_in_the_crane_loop(fmu_paths, algorithm):
    """What each FMU reads, recorded from its own inputs: in Gauss-Seidel the controller
    reads the plant measurement and the reference of the same instant; in Jacobi those of
    one step earlier. The plant applies the command computed one step before either way."""
    from cranefmu.cosim.config import load_config

    fmu_dir = fmu_paths["CranePlant"].parent
    sc = load_config(Path(__file__).resolve().parents[1] / "sim_configs" / "reference_xyz.toml",
                     {"stop": 2.0, "simulation.algorithm": algorithm,
                      "simulation.record": ["plant.y_trolley", "controller.y_trolley",
                                            "trajectory.x_ref_d2", "controller.x_ref_d2",
                                            "controller.F_trolley", "plant.F_trolley"]},
                     fmu_dir=fmu_dir)
    r = simulate_system(sc.system)
    assert r.meta["order"] == ["trajectory", "plant", "controller"]
    lag = 0 if algorithm == "gauss-seidel" else 1
    n = len(r)
    for src, dst in (("plant.y_trolley", "controller.y_trolley"),
                     ("trajectory.x_ref_d2", "controller.x_ref_d2")):
        np.testing.assert_array_equal(r[dst][1 + lag:], r[src][1:n - lag])
    np.testing.assert_array_equal(r["plant.F_trolley"][2:], r["controller.F_trolley"][1:-1])
    assert np.ptp(r["plant.y_trolley"]) > 0 and np.ptp(r["trajectory.x_ref_d2"]) > 0
