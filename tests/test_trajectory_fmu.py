"""CraneTrajectory.fmu through fmpy.simulate_fmu: outputs equal the Python planner; bad paths
and parameters make initialisation fail with the planner's message, never crash the host.

Each simulation runs in its own Python process, so that a crash of the host shows as a
failed test rather than killing pytest, and every run starts from a fresh interpreter.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cranefmu.runtime.trajectory import OUTPUT_NAMES, REFERENCE_PATH, Trajectory

_RUNNER = textwrap.dedent(
    """
    import json, os, sys
    import fmpy
    import numpy as np

    fmu, out, kwargs = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    messages = []

    def logger(component, instance, status, category, message):
        messages.append([int(status), message.decode("utf-8", "replace")])

    report = {"raised": None}
    try:
        res = fmpy.simulate_fmu(fmu, debug_logging=True, logger=logger, **kwargs)
        np.save(out + ".npy", res)
    except Exception as exc:
        report["raised"] = repr(exc)
    report["messages"] = messages
    with open(out + ".json", "w") as f:
        json.dump(report, f)
    sys.stdout.flush()
    # Skip interpreter teardown: with pythonfmu 0.7.0 it occasionally aborts after fmpy
    # unloaded the library (seen for every FMU, ~1 run in 25); the report is written.
    os._exit(0)
    """
)


def _simulate(fmu: Path, tmp_path: Path, **kwargs) -> tuple[np.ndarray | None, dict]:
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-c", _RUNNER, str(fmu), str(out), json.dumps(kwargs)],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, f"host process died (rc {proc.returncode}):\n{proc.stderr}"
    report = json.loads(out.with_suffix(".json").read_text())
    npy = out.with_suffix(".npy")
    return (np.load(npy) if npy.exists() else None), report


def _assert_matches_planner(res: np.ndarray, traj: Trajectory) -> None:
    assert set(OUTPUT_NAMES) <= set(res.dtype.names)
    expected = [traj.evaluate(float(t)) for t in res["time"]]
    for name in OUTPUT_NAMES:
        want = np.array([e[name] for e in expected])
        assert np.allclose(res[name], want, rtol=1e-9, atol=1e-9), name


@pytest.mark.slow
def test_default_path_is_the_reference_scenario(fmu_paths, tmp_path) -> None:
    res, report = _simulate(fmu_paths["CraneTrajectory"], tmp_path,
                            stop_time=32.0, step_size=1e-3, output_interval=1e-3)
    assert report["raised"] is None, report
    assert res is not None and len(res) == 32001
    traj = Trajectory(REFERENCE_PATH)
    _assert_matches_planner(res, traj)
    # The row at t = 7 s is published by do_step(6.999, 0.001): the reference of t + h.
    i = int(np.argmin(np.abs(res["time"] - 7.0)))
    assert res["x_ref"][i] == pytest.approx(6.5) and res["x_ref_d1"][i] > 1.0
    assert res["x_ref"][0] == 4.0 and res["z_ref"][-1] == -2.5


def test_path_and_limits_set_as_start_values(fmu_paths, tmp_path) -> None:
    path = [{"x": 2.0, "y": 1.0, "z": -1.0, "t": 3.0},
            {"x": 3.0, "y": -1.0, "z": -2.0, "hold": 0.5},
            {"x": 1.0, "y": -1.0, "z": -2.0}]
    limits = {"v_max_y": 0.5, "a_max_x": 0.2, "j_max_z": 0.3}
    traj = Trajectory(path, **limits)
    res, report = _simulate(
        fmu_paths["CraneTrajectory"], tmp_path,
        start_time=1.0, stop_time=traj.t_end + 1.0, step_size=2e-3, output_interval=2e-3,
        start_values={"path": json.dumps(path), **limits},
    )
    assert report["raised"] is None, report
    assert res is not None and res["time"][0] == 1.0  # initial outputs = evaluate(start)
    _assert_matches_planner(res, traj)
    assert np.max(np.abs(res["y_ref_d1"])) <= 0.5 * (1 + 1e-9)


@pytest.mark.parametrize(
    ("start_values", "patterns"),
    [({"path": '[{"x": 1, "y": 0, "z": -2}, {"x": 50, "y": 0, "z": -2}]'},
      ["waypoint 1", "x = 50", r"[0, 30]"]),
     ({"path": "not json"}, ["not valid JSON"]),
     ({"v_max_x": 1.0}, ["waypoint 2", "v_max_x", "1.02539"]),
     ({"y_margin": 5.0}, ["y_margin", "5"])],
    ids=["workspace", "json", "limit", "parameter"],
)
def test_refused_path_fails_initialisation_with_message(fmu_paths, tmp_path, start_values,
                                                        patterns) -> None:
    res, report = _simulate(fmu_paths["CraneTrajectory"], tmp_path, stop_time=1.0,
                            step_size=1e-2, start_values=start_values)
    assert res is None
    assert report["raised"] is not None and "ExitInitializationMode" in report["raised"]
    errors = [m for status, m in report["messages"] if status >= 3]
    refused = [m for m in errors if "initialisation refused" in m]
    assert refused, report["messages"]
    for pat in patterns:
        assert pat in refused[0], (pat, refused[0])


def test_model_description_declares_the_contract(fmu_paths) -> None:
    from fmpy import read_model_description

    md = read_model_description(str(fmu_paths["CraneTrajectory"]))
    by_name = {v.name: v for v in md.modelVariables}
    units = {0: "m", 1: "m/s", 2: "m/s2", 3: "m/s3", 4: "m/s4"}
    for name in OUTPUT_NAMES:
        v = by_name[name]
        k = int(name[-1]) if "_d" in name else 0
        assert (v.causality, v.type, v.unit) == ("output", "Real", units[k]), name
    assert not [v for v in md.modelVariables if v.causality == "input"]
    path = by_name["path"]
    assert (path.causality, path.type) == ("parameter", "String")
    assert json.loads(path.start) == json.loads(REFERENCE_PATH)
    assert by_name["v_max_x"].unit == "m/s" and by_name["j_max_z"].unit == "m/s3"
