"""Scenario configs: the shipped ones load and check; overrides; every kind of bad config is
refused before anything runs with a message naming the file and the key."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cranefmu.cosim.config import ConfigError, apply_overrides, load_config
from cranefmu.runtime.plant import PLANT_PARAMS

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "sim_configs"
SCENARIOS = sorted(p for p in CONFIGS.glob("*.toml") if not p.name.startswith("sweep"))
REFERENCE_PATH = [
    {"t": 0, "x": 4.0, "y": -2.0, "z": -3.5}, {"t": 1, "x": 4.0, "y": -2.0, "z": -3.5},
    {"t": 13, "x": 9.0, "y": 2.0, "z": -1.5}, {"t": 17, "x": 9.0, "y": 2.0, "z": -1.5},
    {"t": 27, "x": 6.0, "y": 0.0, "z": -2.5},
]


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_shipped_scenario_loads_and_checks(path: Path, fmu_dir: Path) -> None:
    sc = load_config(path, fmu_dir=fmu_dir)
    assert sc.system.fmus
    for f in sc.system.fmus:
        assert f.path.parent == fmu_dir.resolve()
    assert sc.system.stop > sc.system.start


def test_reference_scenario_is_the_shared_one(fmu_dir: Path) -> None:
    import json

    sc = load_config(CONFIGS / "reference_xyz.toml", fmu_dir=fmu_dir)
    s = sc.system
    assert (s.step, s.start, s.stop, s.algorithm) == (0.001, 0.0, 32.0, "gauss-seidel")
    by = {f.name: f for f in s.fmus}
    assert sc.models == {"trajectory": "CraneTrajectory", "plant": "CranePlant",
                         "controller": "CraneController"}
    assert json.loads(by["trajectory"].parameters["path"]) == REFERENCE_PATH
    p = by["plant"].parameters
    assert (p["x_bridge0"], p["y_trolley0"], p["l_rope0"], p["m_load"]) == (4.0, -2.0, 3.5,
                                                                           2100.0)
    assert p["friction_scale"] == pytest.approx(1.3)
    right = next(x.default for x in PLANT_PARAMS if x.name == "friction_bridge_right_coulomb")
    assert p["friction_bridge_left_coulomb"] == pytest.approx(1.25 * right)
    assert p["noise_std_position"] > 0 and p["noise_std_angle"] > 0
    assert isinstance(p["noise_seed"], float)  # TOML integer given to a Real parameter
    assert not any("friction" in k for k in by["controller"].parameters)
    assert sc.metrics.settle_time == 3.0
    assert sc.metrics.limits == {"max_error_3d": 0.02, "steady_state_error": 0.001,
                                 "residual_sway_deg": 0.1, "max_skew": 0.005}


def test_overrides_reach_parameters_simulation_and_paths(fmu_dir: Path) -> None:
    sc = load_config(CONFIGS / "reference_xyz.toml",
                     {"plant.m_load": 500, "stop": 2.0, "simulation.algorithm": "jacobi",
                      "metrics.settle_time": 0.5, "fmu_dir": fmu_dir,
                      "fmus.controller.path": str(fmu_dir / "CraneController.fmu")})
    by = {f.name: f for f in sc.system.fmus}
    assert by["plant"].parameters["m_load"] == 500.0
    assert sc.system.stop == 2.0 and sc.system.algorithm == "jacobi"
    assert sc.metrics.settle_time == 0.5


def test_apply_overrides_is_a_copy_and_merges_tables() -> None:
    tree = {"fmus": {"p": {"path": "a.fmu", "parameters": {"m": 1.0}}}}
    out = apply_overrides(tree, {"p.k": 2.0, "fmus": {"p": {"parameters": {"m": 3.0}}}})
    assert out["fmus"]["p"]["parameters"] == {"m": 3.0, "k": 2.0}
    assert tree["fmus"]["p"]["parameters"] == {"m": 1.0}
    with pytest.raises(ValueError, match="a.b.c"):
        apply_overrides(tree, {"a.b.c": 1})


def test_override_errors_name_the_key(fmu_dir: Path) -> None:
    with pytest.raises(ConfigError) as e:
        load_config(CONFIGS / "reference_xyz.toml", {"plant.m_load": 9000.0}, fmu_dir=fmu_dir)
    assert e.value.key == "fmus.plant.parameters.m_load"
    assert "9000" in str(e.value) and "[100, 5100] kg" in str(e.value)


def _write(tmp_path: Path, fmu_dir: Path, body: str) -> Path:
    p = tmp_path / "scenario.toml"
    p.write_text(body.replace("@FMUS@", str(fmu_dir)))
    return p


GOOD = """
[simulation]
step = 0.001
stop = 0.01

[fmus.d]
path = "@FMUS@/Drive.fmu"
[fmus.d.parameters]
T_drive = 0.02
"""

#: (name, TOML text, key that the message must name, words it must contain)
BAD = [
    ("unknown top key", GOOD + "\n[plots]\nx = 1\n", "plots", ["unknown key"]),
    ("unknown simulation key", GOOD.replace("stop = 0.01", "stop = 0.01\nstpe = 1"),
     "simulation.stpe", ["unknown key"]),
    ("unknown fmu key", GOOD.replace('Drive.fmu"', 'Drive.fmu"\nparams = 1'),
     "fmus.d.params", ["unknown key"]),
    ("missing fmu file", GOOD.replace("Drive.fmu", "Drvie.fmu"), "fmus.d.path",
     ["does not exist", "Drvie.fmu"]),
    ("missing path", GOOD.replace('path = "@FMUS@/Drive.fmu"', ""), "fmus.d.path",
     ["missing"]),
    ("wrong type of a setting", GOOD.replace("step = 0.001", 'step = "fast"'),
     "simulation.step", ["expected a number", "fast"]),
    ("out-of-range setting", GOOD.replace("step = 0.001", "step = -0.001"),
     "simulation.step", ["outside the allowed range"]),
    ("stop not a whole number of steps", GOOD.replace("stop = 0.01", "stop = 0.0105"),
     "simulation.stop", ["whole number of steps"]),
    ("bad algorithm", GOOD.replace("stop = 0.01", 'stop = 0.01\nalgorithm = "euler"'),
     "simulation.algorithm", ["gauss-seidel", "jacobi"]),
    ("decimation not an integer", GOOD.replace("stop = 0.01", "stop = 0.01\ndecimation = 2.5"),
     "simulation.decimation", ["expected an integer"]),
    ("unknown fmu parameter", GOOD.replace("T_drive = 0.02", "T_drvie = 0.02"),
     "fmus.d.parameters.T_drvie", ["no such variable", "T_drive"]),
    ("output given as parameter", GOOD.replace("T_drive = 0.02", "F = 1.0"),
     "fmus.d.parameters.F", ["causality is output"]),
    ("wrong parameter type", GOOD.replace("T_drive = 0.02", 'T_drive = "slow"'),
     "fmus.d.parameters.T_drive", ["expected a number", "slow"]),
    ("boolean for a Real", GOOD.replace("T_drive = 0.02", "T_drive = true"),
     "fmus.d.parameters.T_drive", ["expected a number"]),
    ("parameter outside its ParamSpec range", GOOD.replace("T_drive = 0.02", "T_drive = 11.0"),
     "fmus.d.parameters.T_drive", ["T_drive", "11", "[0, 10] s"]),
    ("NaN parameter", GOOD.replace("T_drive = 0.02", "T_drive = nan"),
     "fmus.d.parameters.T_drive", ["outside the allowed range"]),
    ("bad connection target", GOOD + '\n[[connections]]\nfrom = "d.F"\nto = "e.F_ref"\n',
     "connections[0].to", ["e.F_ref", "instance"]),
    ("connection to a missing variable", GOOD + '\n[[connections]]\nfrom = "d.G"\nto = "d.F_ref"\n',
     "connections", ["d.G"]),
    ("connection key typo", GOOD + '\n[[connections]]\nfrm = "d.F"\nto = "d.F_ref"\n',
     "connections[0].frm", ["unknown key"]),
    ("bad instance name",
     GOOD.replace("[fmus.d]", '[fmus."d-1"]').replace("fmus.d.", 'fmus."d-1".'),
     "fmus.d-1", ["identifiers"]),
    ("record of an unknown variable", GOOD.replace("stop = 0.01", 'stop = 0.01\nrecord = ["d.G"]'),
     "simulation.record", ["d.G"]),
    ("order missing an instance", GOOD.replace("stop = 0.01", 'stop = 0.01\norder = ["x"]'),
     "simulation.order", ["every instance"]),
    ("unknown metric limit", GOOD + "\n[metrics.limits]\nmax_err = 0.1\n",
     "metrics.limits.max_err", ["unknown metric", "max_error_3d"]),
    ("not TOML", GOOD + "\n[fmus.d\n", "", ["not valid TOML"]),
    ("no fmus", "[simulation]\nstop = 1.0\n", "fmus", ["at least one"]),
]


@pytest.mark.parametrize("name, body, key, words", BAD, ids=[b[0] for b in BAD])
def test_bad_config_is_refused_naming_the_key(tmp_path, fmu_dir, name, body, key, words):
    path = _write(tmp_path, fmu_dir, body)
    with pytest.raises(ConfigError) as e:
        load_config(path)
    msg = str(e.value)
    assert e.value.key == key, msg
    assert msg.startswith(str(path)), msg
    for w in words:
        assert w in msg, msg


def test_good_minimal_config_loads(tmp_path, fmu_dir) -> None:
    sc = load_config(_write(tmp_path, fmu_dir, GOOD))
    (f,) = sc.system.fmus
    assert f.parameters == {"T_drive": 0.02} and sc.system.stop == 0.01


def test_cross_checks_of_our_models_run_before_anything(tmp_path, fmu_dir) -> None:
    # y_trolley0 = 5 m is inside its ParamSpec range but beyond the 8.7 m bridge's end.
    body = f"""
[fmus.plant]
path = "{fmu_dir}/CranePlant.fmu"
[fmus.plant.parameters]
y_trolley0 = 5.0
"""
    with pytest.raises(ConfigError) as e:
        load_config(_write(tmp_path, fmu_dir, body))
    assert e.value.key == "fmus.plant.parameters"
    assert "y_trolley0" in str(e.value)


def test_infeasible_trajectory_is_refused_at_check(tmp_path, fmu_dir) -> None:
    body = f"""
[fmus.traj]
path = "{fmu_dir}/CraneTrajectory.fmu"
[fmus.traj.parameters]
path = '[{{"t": 0, "x": 4.0, "y": 0.0, "z": -2.0}}, {{"t": 1, "x": 14.0, "y": 0.0, "z": -2.0}}]'
"""
    with pytest.raises(ConfigError) as e:
        load_config(_write(tmp_path, fmu_dir, body))
    assert e.value.key == "fmus.traj.parameters"
    assert "v_max_x" in str(e.value)


def test_relative_paths_start_at_the_config_file(tmp_path, fmu_dir) -> None:
    import shutil

    (tmp_path / "sub").mkdir()
    shutil.copy(fmu_dir / "Drive.fmu", tmp_path / "Drive.fmu")
    p = tmp_path / "sub" / "s.toml"
    p.write_text('[fmus.d]\npath = "../Drive.fmu"\n')
    sc = load_config(p)
    assert sc.system.fmus[0].path == (tmp_path / "Drive.fmu").resolve()
    assert math.isclose(sc.system.step, 1e-3)


def test_fmu_without_a_binary_for_this_machine_is_refused(tmp_path, fmu_dir) -> None:
    import zipfile

    import fmpy

    src = zipfile.ZipFile(fmu_dir / "Drive.fmu")
    bad = tmp_path / "Drive.fmu"
    with zipfile.ZipFile(bad, "w") as z:
        for item in src.infolist():
            if not item.filename.startswith(f"binaries/{fmpy.platform}/"):
                z.writestr(item, src.read(item.filename))
    p = tmp_path / "s.toml"
    p.write_text('[fmus.d]\npath = "Drive.fmu"\n')
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert e.value.key == "fmus.d.path" and fmpy.platform in str(e.value)
