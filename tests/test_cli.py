"""The ``cranefmu`` command line end to end: run / check / plot, exit codes, failure
reports, Ctrl-C, and the shared reference scenario's accuracy bounds."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cranefmu.cli import main
from cranefmu.cli.run import summary_table
from cranefmu.cosim.results import Results
from fmus_for_tests import build_test_fmu

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "sim_configs"
SCENARIOS = sorted(p for p in CONFIGS.glob("*.toml") if not p.name.startswith("sweep"))


@pytest.fixture(scope="module")
def step_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_test_fmu("step_source", tmp_path_factory.mktemp("test_fmus"))


def _cli(*args: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cranefmu", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=kw.pop("cwd", None), **kw)


@pytest.mark.slow
def test_run_short_reference_scenario_writes_everything(fmu_dir, tmp_path, capsys) -> None:
    out = tmp_path / "ref"
    rc = main(["run", str(CONFIGS / "reference_xyz.toml"), "--fmu-dir", str(fmu_dir),
               "--out", str(out), "--stop", "3.0"])
    text = capsys.readouterr().out
    assert rc == 0, text
    r = Results.load(out / "results.npz")
    assert r.time[-1] == pytest.approx(3.0) and len(r) == 3001
    assert r.meta["order"] == ["trajectory", "plant", "controller"]
    csv = Results.from_csv(out / "results.csv")
    np.testing.assert_array_equal(csv.data, r.data)
    m = json.loads((out / "metrics.json").read_text())
    # Independent check of the metric against the recorded columns.
    e = np.sqrt(sum((r[f"plant.{a}_load"] - r[f"trajectory.{a}_ref"]) ** 2 for a in "xyz"))
    assert m["max_error_3d"] == pytest.approx(float(e.max()))
    assert m["algorithm"] == "gauss-seidel" and m["step"] == 0.001
    pngs = sorted(p.name for p in (out / "plots").glob("*.png"))
    assert pngs == ["axes.png", "errors.png", "forces.png", "path.png", "rope_angles.png",
                    "rope_skew.png"]
    assert "max 3-D load error" in text and "mm" in text
    assert not (out / "error.json").exists()

    for p in (out / "plots").glob("*.png"):
        p.unlink()
    assert main(["plot", str(out)]) == 0
    assert len(list((out / "plots").glob("*.png"))) == 6


def test_default_output_folder_is_results_config_stem(fmu_dir, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(CONFIGS / "y_axis_step.toml"), "--fmu-dir", str(fmu_dir),
                 "--stop", "0.05", "--no-plots"]) == 0
    assert (tmp_path / "results" / "y_axis_step" / "metrics.json").is_file()


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_check_passes_on_every_shipped_config(path, fmu_dir, capsys) -> None:
    assert main(["check", str(path), "--fmu-dir", str(fmu_dir)]) == 0
    assert ": ok" in capsys.readouterr().out


def test_check_refuses_missing_fmus_without_fmu_dir(tmp_path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text('[fmus.plant]\npath = "../fmus/NoSuchPlant.fmu"\n')
    p = _cli("check", str(cfg))
    assert p.returncode == 2
    assert "fmus.plant.path" in p.stderr and "does not exist" in p.stderr
    assert "Traceback" not in p.stderr


BAD_RUNS = [
    ('[simulation]\nstep = "1 ms"\n[fmus.d]\npath = "@FMUS@/Drive.fmu"\n', "simulation.step"),
    ('[fmus.d]\npath = "@FMUS@/Drive.fmu"\n[fmus.d.parameters]\nT_drive = 20.0\n',
     "fmus.d.parameters.T_drive"),
    ('[fmus.d]\npath = "@FMUS@/Drive.fmu"\ncolour = "red"\n', "fmus.d.colour"),
    ('[fmus.d]\npath = "@FMUS@/Drive.fmu"\n[fmus.d.parameters]\nT_drvie = 1.0\n',
     "fmus.d.parameters.T_drvie"),
]


@pytest.mark.parametrize("body, key", BAD_RUNS, ids=[b[1] for b in BAD_RUNS])
def test_bad_config_exits_2_naming_the_key(body, key, fmu_dir, tmp_path, capsys) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(body.replace("@FMUS@", str(fmu_dir)))
    for cmd in ("run", "check"):
        assert main([cmd, str(cfg), "--out", str(tmp_path / "o")] if cmd == "run"
                    else [cmd, str(cfg)]) == 2
        err = capsys.readouterr().err
        assert f"{cfg}: {key}:" in err, err
    assert not (tmp_path / "o").exists()  # nothing ran


def test_bad_config_in_a_real_process_exits_2_without_traceback(fmu_dir, tmp_path) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(BAD_RUNS[1][0].replace("@FMUS@", str(fmu_dir)))
    p = _cli("run", str(cfg), "--out", str(tmp_path / "o"))
    assert p.returncode == 2
    assert "fmus.d.parameters.T_drive" in p.stderr and "[0, 10] s" in p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.slow
def test_usage_errors_exit_2(tmp_path) -> None:
    assert _cli("run").returncode == 2
    p = _cli("run", str(tmp_path / "missing.toml"))
    assert p.returncode == 2 and "cannot read" in p.stderr
    p = _cli("plot", str(tmp_path))
    assert p.returncode == 2 and "results.npz" in p.stderr


def test_set_overrides_a_parameter(fmu_dir, tmp_path, capsys) -> None:
    cfg = tmp_path / "d.toml"
    cfg.write_text(f'[simulation]\nstop = 0.01\n[fmus.d]\npath = "{fmu_dir}/Drive.fmu"\n'
                   "[fmus.d.parameters]\nT_drive = 0.0\ndF_max = 1e9\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--no-plots",
                 "--set", "d.F_ref=250.0", "--set", "simulation.algorithm='jacobi'"]) == 0
    r = Results.load(tmp_path / "o" / "results.npz")
    assert r.meta["algorithm"] == "jacobi"
    np.testing.assert_array_equal(r["d.F"][1:], 250.0)


def _failing_config(tmp_path: Path, step_fmu: Path, fmu_dir: Path, stop: float,
                    **src: float | str) -> Path:
    """StepSource ``src`` (parameters ``src``) feeding a Drive's F_ref."""
    params = ", ".join(f"{k} = {v!r}" if not isinstance(v, str) else f"{k} = '{v}'"
                       for k, v in src.items())
    cfg = tmp_path / "fail.toml"
    cfg.write_text(f"""
[simulation]
step = 0.001
stop = {stop!r}

[fmus.src]
path = "{step_fmu}"
parameters = {{ {params} }}

[fmus.drive]
path = "{fmu_dir}/Drive.fmu"

[[connections]]
from = "src.y"
to = "drive.F_ref"
""")
    return cfg


def test_failing_run_exits_1_with_partial_results_and_report(fmu_dir, step_fmu, tmp_path):
    # The source commands 1e9 N from t = 25.5 ms on; the drive refuses it.
    cfg = _failing_config(tmp_path, step_fmu, fmu_dir, 0.1, y0=100.0, y1=1e9, t_step=0.0255)
    out = tmp_path / "out"
    p = _cli("run", str(cfg), "--out", str(out))
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr
    assert "drive" in p.stderr and "fmi2DoStep" in p.stderr and "0.025" in p.stderr
    assert "F_ref" in p.stderr  # the FMU's own message
    rep = json.loads((out / "error.json").read_text())
    assert (rep["instance"], rep["call"]) == ("drive", "fmi2DoStep")
    assert rep["time"] == pytest.approx(0.025) and not rep["interrupted"]
    r = Results.load(out / "results.npz")
    assert r.meta["status"] == "failed" and r.time[-1] == pytest.approx(0.025)
    assert r["src.y"][-1] == 100.0
    assert (out / "results.csv").is_file()


def test_ctrl_c_stops_the_run_with_exit_130_and_partial_results(fmu_dir, step_fmu, tmp_path):
    marker = tmp_path / "stepping"
    cfg = _failing_config(tmp_path, step_fmu, fmu_dir, 60.0, t_sleep=0.0, sleep_s=0.005,
                          touch_file=str(marker))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cranefmu", "run", str(cfg), "--out",
                             str(out), "--no-plots"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "CI": "1"})
    deadline = time.monotonic() + 60.0
    while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    assert marker.exists(), "the run never started stepping"
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    rep = json.loads((out / "error.json").read_text())
    assert rep["interrupted"] and rep["call"] == "interrupted"
    r = Results.load(out / "results.npz")
    assert r.meta["status"] == "interrupted"
    assert 0.0 < r.time[-1] < 60.0
    # The interrupted step completed and was recorded; the report gives the time reached.
    assert r.time[-1] == pytest.approx(rep["time"])


@pytest.mark.slow
def test_reference_scenario_meets_the_accuracy_bounds(fmu_dir, tmp_path) -> None:
    out = tmp_path / "ref"
    assert main(["run", str(CONFIGS / "reference_xyz.toml"), "--fmu-dir", str(fmu_dir),
                 "--out", str(out), "--no-plots"]) == 0
    r = Results.load(out / "results.npz")
    assert r.time[-1] == pytest.approx(32.0)
    m = json.loads((out / "metrics.json").read_text())
    # The shared reference scenario's targets (docs: 2 cm, 1 mm, 0.1 deg, 5 mm).
    assert m["max_error_3d"] <= 0.02
    assert m["steady_state_error"] <= 0.001
    assert m["residual_sway_deg"] <= 0.1
    assert m["max_skew"] <= 0.005
    # Steady window: the reference ends at 27 s, plus 3 s settling.
    assert m["t_motion_end"] == pytest.approx(27.0, abs=0.01)


def test_run_accepts_an_ssp_archive_with_overrides(fmu_dir, tmp_path) -> None:
    from cranefmu.cosim.master import FmuSpec, System
    from cranefmu.cosim.ssp import export_ssp

    system = System(fmus=[FmuSpec("d", fmu_dir / "Drive.fmu",
                                  {"T_drive": 0.0, "dF_max": 1e9, "F_ref": 5.0})], stop=0.01)
    ssp = export_ssp(system, tmp_path / "d.ssp")
    out = tmp_path / "o"
    assert main(["run", str(ssp), "--out", str(out), "--no-plots", "--stop", "0.004",
                 "--set", "d.F_ref=7.0"]) == 0
    r = Results.load(out / "results.npz")
    assert r.time[-1] == pytest.approx(0.004)
    np.testing.assert_array_equal(r["d.F"][1:], 7.0)
    assert main(["run", str(ssp), "--set", "e.F_ref=1.0"]) == 2


def test_summary_shows_both_residual_sways_with_their_limits() -> None:
    text = summary_table({"residual_sway_deg": 0.2, "residual_sway_rel_deg": 0.05},
                         {"residual_sway_deg": 0.1, "residual_sway_rel_deg": 0.1})
    rows = {line.split("  ")[0].strip(): line.split() for line in text.splitlines()[1:]}
    assert rows["residual sway"][-3:] == ["<=", "0.1", "FAILED"]
    assert rows["residual sway about the desired rope"][-4:] == ["deg", "<=", "0.1", "ok"]
