"""The master under faults: an FMU returning error/discard/fatal, raising inside its Python
code, exceeding the per-step timeout, Ctrl-C on ``cranefmu run``; and bit-identical reruns.

Every fault must stop the run cleanly: a :class:`CoSimulationError` naming the instance,
the FMI call and the simulation time; results.csv/results.npz with everything recorded up
to that time and error.json with the same report in the output folder; and the process can
run another co-simulation afterwards. The fault runs happen in a child process (this file
run as a script) so that a crash in an FMU's C layer fails the test instead of pytest.

Timing of a failure with Gauss-Seidel (step h = 1 ms, source first): the step from t_k to
t_k + h in which the source first produces its fault (or a value the drive refuses) is
reported at t_k; the recorded rows are t = 0, h, ..., t_k.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cranefmu.cosim.config import load_config
from cranefmu.cosim.master import simulate_system
from cranefmu.cosim.results import Results
from fmus_for_tests import build_test_fmu

REPO = Path(__file__).resolve().parents[1]
H = 1e-3


@pytest.fixture(scope="module")
def faulty_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_test_fmu("faulty", tmp_path_factory.mktemp("faulty"))


def run_child(fmus: list[tuple[str, Path, dict]], connections: list[tuple[str, str]],
              out_dir: Path, stop: float = 0.05, step_timeout: float | None = None) -> dict:
    """Run the system in a child; returns its report (see :func:`_child`)."""
    req = {"fmus": [[n, str(p), params] for n, p, params in fmus],
           "connections": connections, "stop": stop, "step": H,
           "step_timeout": step_timeout, "out_dir": str(out_dir)}
    proc = subprocess.run([sys.executable, __file__], input=json.dumps(req),
                          capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).parent)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"child rc={proc.returncode}, no report; stderr: {proc.stderr[-2000:]}"
    rep = json.loads(lines[-1])
    rep["returncode"] = proc.returncode
    rep["stderr"] = proc.stderr
    return rep


def check_stopped_cleanly(rep: dict, out_dir: Path, instance: str, call: str, t: float,
                          status_word: str | None) -> None:
    assert not rep["ok"], rep
    err = rep["report"]
    assert err["instance"] == instance and err["call"] == call, err
    assert err["time"] == pytest.approx(t, abs=1e-12), err
    text = rep["str"]
    assert instance in text and call in text and f"t = {t:g} s" in text, text
    if status_word:
        assert f"status {status_word}" in text, text
    # Partial results: rows t = 0 .. t, in the CSV, the npz and the error report alike.
    n = round(t / H) + 1
    assert rep["partial_rows"] == n, rep
    res = Results.load(out_dir / "results.npz")
    assert len(res) == n and res.time[-1] == pytest.approx(t, abs=1e-12)
    assert res.meta["status"] == "failed"
    assert (out_dir / "results.csv").read_text().count("\n") == n + 1
    saved = json.loads((out_dir / "error.json").read_text())
    assert saved == err
    # The same process ran another co-simulation afterwards, and exited normally.
    assert rep["after"] == "ok", rep
    assert rep["returncode"] == 0, rep["stderr"][-2000:]


def test_fmu_returning_error_stops_the_run(faulty_fmu, fmu_paths, tmp_path) -> None:
    # From 25.5 ms the source outputs 1e9 N, which the drive refuses with fmi2Error.
    rep = run_child([("src", faulty_fmu, {"t_fault": 0.0255, "y1": 1e9}),
                     ("d", fmu_paths["Drive"], {})], [("src.y", "d.F_ref")], tmp_path)
    check_stopped_cleanly(rep, tmp_path, "d", "fmi2DoStep", 0.025, "error")
    assert any("F_ref" in m and "t = 0.025" in m for m in rep["report"]["log"]), rep


@pytest.mark.parametrize(("mode", "status", "words"), [
    (1, "discard", "refusing the step"),
    (2, "fatal", "exception on purpose"),
])
def test_fmu_returning_discard_or_raising_stops_the_run(faulty_fmu, fmu_paths, tmp_path,
                                                         mode: int, status: str,
                                                         words: str) -> None:
    rep = run_child([("src", faulty_fmu, {"t_fault": 0.0205, "mode": float(mode)}),
                     ("d", fmu_paths["Drive"], {})], [("src.y", "d.F_ref")], tmp_path)
    check_stopped_cleanly(rep, tmp_path, "src", "fmi2DoStep", 0.02, status)
    assert any(words in m for m in rep["report"]["log"]), rep["report"]["log"]


def test_step_timeout_stops_the_run(faulty_fmu, tmp_path) -> None:
    rep = run_child([("src", faulty_fmu, {"t_fault": 0.0105, "mode": 3.0, "sleep_s": 0.3})],
                    [], tmp_path, stop=1.0, step_timeout=0.1)
    check_stopped_cleanly(rep, tmp_path, "src", "timeout", 0.01, None)
    assert "step_timeout" in rep["str"]


def test_refused_initialisation_stops_the_run(fmu_paths, tmp_path) -> None:
    rep = run_child([("plant", fmu_paths["CranePlant"], {"m_load": 9000.0})], [], tmp_path)
    assert not rep["ok"]
    err = rep["report"]
    assert err["instance"] == "plant" and err["call"] == "fmi2ExitInitializationMode", err
    assert "m_load" in rep["str"] and "9000" in rep["str"] and "initialisation" in rep["str"]
    assert rep["partial_rows"] == 0 and rep["after"] == "ok" and rep["returncode"] == 0


@pytest.mark.slow
def test_ctrl_c_stops_cranefmu_run_with_exit_130_and_partial_results(fmu_dir, tmp_path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [str(REPO / ".venv" / "bin" / "cranefmu"), "run",
         str(REPO / "sim_configs" / "reference_xyz.toml"), "--fmu-dir", str(fmu_dir),
         "--stop", "600", "--out", str(out), "--no-plots"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        # Wait until it has loaded the FMUs' binaries (then it is initialising or
        # stepping), plus a little, so that the interrupt lands in the stepping loop.
        maps = Path(f"/proc/{proc.pid}/maps")
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and proc.poll() is None:
            if "cranefmu_master_" in maps.read_text():
                break
            time.sleep(0.1)
        time.sleep(1.5)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (proc.returncode, stderr)
    assert "interrupted" in stderr and "Traceback" not in stderr, stderr
    err = json.loads((out / "error.json").read_text())
    assert err["interrupted"] is True and err["call"] == "interrupted"
    res = Results.load(out / "results.npz")
    assert res.meta["status"] == "interrupted"
    assert len(res) >= 2 and res.time[-1] == pytest.approx(err["time"], abs=1.5e-3)
    assert 0.0 < res.time[-1] < 600.0


def _reference(fmu_dir: Path, **overrides) -> Results:
    sc = load_config(REPO / "sim_configs" / "reference_xyz.toml",
                     {"stop": 1.0, **overrides}, fmu_dir=fmu_dir)
    return simulate_system(sc.system)


def test_two_runs_of_the_same_config_are_bit_identical(fmu_dir) -> None:
    a = _reference(fmu_dir)
    b = _reference(fmu_dir)
    assert a.columns == b.columns
    np.testing.assert_array_equal(a.time, b.time)
    np.testing.assert_array_equal(a.data, b.data)  # bitwise: the noise is seeded
    # The noise is really there: another seed changes the measurements, not the truth's
    # first sample.
    c = _reference(fmu_dir, **{"plant.noise_seed": 2})
    assert not np.array_equal(a["plant.phi_x"], c["plant.phi_x"])
    assert a["plant.x_load"][0] == c["plant.x_load"][0]


# -- child side ------------------------------------------------------------------------------


def _child() -> None:
    from cranefmu.cosim.master import CoSimulationError, FmuSpec, System

    req = json.loads(sys.stdin.read())
    system = System(fmus=[FmuSpec(n, Path(p), params) for n, p, params in req["fmus"]],
                    connections=[tuple(c) for c in req["connections"]], step=req["step"],
                    stop=req["stop"], step_timeout=req["step_timeout"])
    rep: dict = {}
    try:
        simulate_system(system, out_dir=Path(req["out_dir"]))
        rep = {"ok": True}
    except CoSimulationError as exc:
        rep = {"ok": False, "report": exc.report(), "str": str(exc),
               "partial_rows": len(exc.partial) if exc.partial is not None else -1}
    # A clean stop leaves the process able to run again: one good step of the same FMUs.
    again = System(fmus=[FmuSpec(n, Path(p), {}) for n, p, _ in req["fmus"]],
                   connections=system.connections, step=req["step"], stop=req["step"])
    try:
        rep["after"] = simulate_system(again).meta["status"]
    except Exception as exc:  # reported to the test
        rep["after"] = f"{type(exc).__name__}: {exc}"
    print(json.dumps(rep), flush=True)


if __name__ == "__main__":
    _child()
