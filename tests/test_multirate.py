"""Multi-rate stepping: an FMU with its own communication step (``FmuSpec.step``).

A Drive without lag (output = its input at the end of its step) sampling the trajectory's
``x_ref`` shows the sample-and-hold exactly: with Gauss-Seidel it holds ``x_ref`` of the end
of each of its steps, with Jacobi that of the start, published at the end. Then the config
key, its refusal, metrics, the SSP export (OSP StepSizeHint, read back and run by
libcosim) and the controller at 4 ms and 10 ms in closed loop.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cranefmu.analysis.metrics import compute_metrics
from cranefmu.cosim.config import ConfigError, load_config
from cranefmu.cosim.master import FmuSpec, System, SystemDefinitionError, simulate_system
from cranefmu.cosim.osp import simulate_ssp_libcosim
from cranefmu.cosim.ssp import export_ssp
from cranefmu.cosim.ssp_read import load_ssp

H = 1e-3
PATH = json.dumps([{"t": 0, "x": 4.0, "y": 0.0, "z": -2.0},
                   {"t": 8, "x": 6.0, "y": 0.0, "z": -2.0}])
CONFIGS = Path(__file__).resolve().parents[1] / "sim_configs"


def sampler(fmu_paths: dict[str, Path], n: int, algorithm: str = "gauss-seidel",
            stop: float = 0.6) -> System:
    return System(
        fmus=[FmuSpec("traj", fmu_paths["CraneTrajectory"], {"path": PATH}),
              FmuSpec("d", fmu_paths["Drive"], {"T_drive": 0.0, "dF_max": 1e9},
                      step=n * H if n > 1 else None)],
        connections=[("traj.x_ref", "d.F_ref")], auto_connect=False, step=H, stop=stop,
        algorithm=algorithm, record=["traj.x_ref", "d.F"])


@pytest.mark.parametrize("n", [4, 10])
def test_gauss_seidel_samples_at_the_end_of_its_step_and_holds(fmu_paths, n: int) -> None:
    res = simulate_system(sampler(fmu_paths, n))
    x, F = res["traj.x_ref"], res["d.F"]
    k = np.arange(len(x))
    last = (k // n) * n  # the latest own-step end at or before t_k
    expect = np.where(k >= n, x[last], F[0])
    np.testing.assert_array_equal(F, expect)
    assert res.meta["fmu_steps"] == {"traj": H, "d": n * H}
    assert np.ptp(x) > 1e-4  # the signal moves, so holding is visible
    # With its own step 1 ms it follows every step.
    res1 = simulate_system(sampler(fmu_paths, 1))
    np.testing.assert_array_equal(res1["d.F"][1:], res1["traj.x_ref"][1:])


def test_jacobi_samples_at_the_start_and_publishes_at_the_end(fmu_paths) -> None:
    n = 4
    res = simulate_system(sampler(fmu_paths, n, "jacobi"))
    x, F = res["traj.x_ref"], res["d.F"]
    for k in range(2 * n, len(x)):
        j_end = (k // n) * n          # interval that ended last, sampled at its start
        assert F[k] == x[j_end - n], k


def test_step_not_a_multiple_is_refused(fmu_paths) -> None:
    system = sampler(fmu_paths, 1)
    system.fmus[1].step = 0.0025
    with pytest.raises(SystemDefinitionError, match=r"fmus\.d\.step = 0\.0025 s is not an "
                       r"integer multiple of the communication step simulation\.step = 0\.001"):
        simulate_system(system)
    system.fmus[1].step = 0.004
    system.stop = 0.6015
    with pytest.raises(SystemDefinitionError, match="not a whole number of its steps"):
        simulate_system(system)


def _config(tmp_path: Path, fmu_dir: Path, step: str) -> Path:
    text = (CONFIGS / "reference_xyz.toml").read_text().replace(
        '[fmus.controller]\npath = "../fmus/CraneController.fmu"',
        f'[fmus.controller]\npath = "../fmus/CraneController.fmu"\nstep = {step}')
    assert f"step = {step}" in text
    p = tmp_path / "sim_configs" / "multi.toml"
    p.parent.mkdir(parents=True)
    p.write_text(text)
    return p


def test_config_step_key(fmu_dir: Path, tmp_path: Path) -> None:
    sc = load_config(_config(tmp_path, fmu_dir, "0.004"), fmu_dir=fmu_dir)
    assert {f.name: f.step for f in sc.system.fmus}["controller"] == 0.004
    with pytest.raises(ConfigError) as exc:
        load_config(_config(tmp_path / "b", fmu_dir, "0.0045"), fmu_dir=fmu_dir)
    msg = str(exc.value)
    assert "fmus.controller.step" in msg and "0.0045" in msg and "integer multiple" in msg


def test_metrics_and_ssp_record_the_step(fmu_paths, tmp_path: Path) -> None:
    system = sampler(fmu_paths, 4, "jacobi", stop=0.2)
    res = simulate_system(system)
    assert compute_metrics(res)["fmu_steps"] == {"traj": H, "d": 4 * H}
    ssp = export_ssp(system, tmp_path / "multi.ssp")
    ssd = zipfile.ZipFile(ssp).read("SystemStructure.ssd").decode()
    assert '<osp:StepSizeHint value="0.004"' in ssd
    back = load_ssp(ssp)
    assert {f.name: f.step for f in back.fmus} == {"traj": None, "d": 0.004}
    # libcosim honours it as a decimation factor: the drive holds for 4 base steps, like
    # the master's Jacobi multi-rate stepping (its time series has no sample of the last
    # own step at the stop time itself).
    osp = simulate_ssp_libcosim(ssp, record=["traj.x_ref", "d.F"])
    np.testing.assert_allclose(osp["d.F"][:-1], res["d.F"][1:-1], rtol=0, atol=1e-12)
    changes = np.nonzero(np.diff(osp["d.F"]))[0]
    assert len(changes) > 20 and np.all(changes % 4 == changes[0] % 4)


REFERENCE_PATH = [
    {"t": 0, "x": 4.0, "y": -2.0, "z": -3.5}, {"t": 1, "x": 4.0, "y": -2.0, "z": -3.5},
    {"t": 13, "x": 9.0, "y": 2.0, "z": -1.5}, {"t": 17, "x": 9.0, "y": 2.0, "z": -1.5},
    {"t": 27, "x": 6.0, "y": 0.0, "z": -2.5},
]


@pytest.mark.slow
@pytest.mark.parametrize("ctrl_step", [0.004, 0.01])
def test_controller_at_its_own_sample_time_in_closed_loop(fmu_paths, ctrl_step: float) -> None:
    plant = {"x_bridge0": 4.0, "y_trolley0": -2.0, "l_rope0": 3.5, "m_load": 2100.0,
             "friction_scale": 1.3, "friction_bridge_left_coulomb": 750.0,
             "noise_seed": 1.0, "noise_std_position": 1e-4, "noise_std_angle": 1e-5,
             "noise_std_force": 20.0}
    system = System(
        fmus=[FmuSpec("traj", fmu_paths["CraneTrajectory"], {"path": json.dumps(REFERENCE_PATH)}),
              FmuSpec("plant", fmu_paths["CranePlant"], plant),
              FmuSpec("ctrl", fmu_paths["CraneController"], {"Ts": ctrl_step},
                      step=ctrl_step)],
        step=H, stop=32.0,
        record=["plant.x_load", "plant.y_load", "plant.z_load", "traj.x_ref", "traj.y_ref",
                "traj.z_ref", "ctrl.F_trolley", "plant.skew_true"])
    res = simulate_system(system)
    err = np.sqrt(sum((res[f"plant.{a}_load"] - res[f"traj.{a}_ref"]) ** 2 for a in "xyz"))
    F = res["ctrl.F_trolley"]
    n = round(ctrl_step / H)
    changes = np.nonzero(np.diff(F))[0] + 1
    print(f"controller at {ctrl_step * 1e3:g} ms: max error {err.max() * 1e3:.3f} mm, "
          f"steady {err[res.time >= 30].max() * 1e3:.3f} mm")
    assert np.all(changes % n == 0)  # outputs change only at its own steps
    assert len(changes) > 0.9 * len(F) / n
    assert err.max() < 1e-3
    assert err[res.time >= 30.0].max() < 1e-3
    assert np.abs(res["plant.skew_true"]).max() < 1e-3
