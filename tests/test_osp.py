"""The exported SSP archive in libcosim (Open Simulation Platform) against the master.

libcosim's fixed-step algorithm is Jacobi: on the same archive it must agree with the
cranefmu master in Jacobi mode to round-off, and with the analytic response of a drive
chain (see tests/test_ssp.py). The crane comparison runs when the plant, controller and
trajectory FMUs exist.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cranefmu.cosim.master import simulate_system
from cranefmu.cosim.osp import OspError, simulate_ssp_libcosim
from cranefmu.cosim.ssp import export_ssp
from cranefmu.cosim.ssp_read import load_ssp
from test_ssp import H, T, chain, expected_chain


def test_libcosim_runs_the_drive_chain_like_the_master(fmu_paths: dict[str, Path],
                                                        tmp_path: Path) -> None:
    system = chain(fmu_paths["Drive"], "jacobi", stop=0.05)
    ssp = export_ssp(system, tmp_path / "chain.ssp")
    osp = simulate_ssp_libcosim(ssp)
    master = simulate_system(system)
    n = round(system.stop / H)
    exp = expected_chain(n, "jacobi")
    np.testing.assert_allclose(osp.time, np.arange(1, n + 1) * H, rtol=0, atol=1e-12)
    for inst in T:
        col = f"{inst}.F"
        # Parameters (T_drive, the input start value F_ref of d1) come from the .ssv files.
        np.testing.assert_allclose(osp[col], exp[inst][1:], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(osp[col], master[col][1:], rtol=1e-13, atol=1e-10)


def test_libcosim_exchanges_initial_outputs(fmu_paths: dict[str, Path], tmp_path: Path
                                            ) -> None:
    """Unlike fmpy's SSP runner, libcosim passes d1's initial output (F0) to d2 before the
    first step, as the master does."""
    system = chain(fmu_paths["Drive"], "jacobi", stop=0.01)
    system.fmus[0].parameters.update({"F0": 500.0, "F_ref": 500.0})
    osp = simulate_ssp_libcosim(export_ssp(system, tmp_path / "f0.ssp"))
    master = simulate_system(system)
    a2 = math.exp(-H / T["d2"])
    assert osp["d2.F"][0] == pytest.approx((1 - a2) * 500.0, rel=1e-12)
    np.testing.assert_allclose(osp["d2.F"], master["d2.F"][1:], rtol=1e-13)


def test_libcosim_errors_name_the_variable(fmu_paths: dict[str, Path], tmp_path: Path
                                           ) -> None:
    ssp = export_ssp(chain(fmu_paths["Drive"]), tmp_path / "chain.ssp")
    with pytest.raises(OspError, match="d9"):
        simulate_ssp_libcosim(ssp, record=["d9.F"])
    with pytest.raises(OspError, match="no Real variable 'G'"):
        simulate_ssp_libcosim(ssp, record=["d1.G"])


def test_master_runs_the_archive_libcosim_ran(fmu_paths: dict[str, Path], tmp_path: Path
                                              ) -> None:
    """``cranefmu run x.ssp`` path: load_ssp -> master, same numbers as libcosim."""
    ssp = export_ssp(chain(fmu_paths["Drive"], "jacobi"), tmp_path / "chain.ssp")
    master = simulate_system(load_ssp(ssp, extract_to=tmp_path / "x"))
    osp = simulate_ssp_libcosim(ssp)
    for inst in T:
        np.testing.assert_allclose(osp[f"{inst}.F"], master[f"{inst}.F"][1:], rtol=1e-13,
                                   atol=1e-10)


# -- the crane ------------------------------------------------------------------------------

REPO = Path(__file__).resolve().parents[1]
LOAD = [f"plant.{a}_load" for a in "xyz"]
REF = [f"trajectory.{a}_ref" for a in "xyz"]
#: Window of the crane comparisons: rest, then 4 s of the first 3-D move with hoisting.
CRANE_STOP = 5.0
#: |libcosim - master| of the 3-D load position. Jacobi vs Jacobi: the same arithmetic
#: (5e-15 m measured). Gauss-Seidel: the master removes the extra step of delay of the
#: Jacobi loop; measured 3.9e-6 m over this window and 5.7e-6 m over the full 32 s
#: (scripts/compare_libcosim.py).
TOL_JACOBI = 1e-9
TOL_GAUSS_SEIDEL = 1e-4


def _load_error(a: Any, b: Any, b_offset: int) -> np.ndarray:
    return np.sqrt(sum((a[c] - b[c][b_offset:]) ** 2 for c in LOAD))


@pytest.mark.slow
@pytest.mark.parametrize("config", ["reference_xyz", "drive_swap"])
def test_libcosim_runs_the_crane_like_the_master(fmu_dir: Path, tmp_path: Path,
                                                 config: str) -> None:
    from cranefmu.cosim.config import load_config

    scenario = load_config(REPO / "sim_configs" / f"{config}.toml", {"stop": CRANE_STOP},
                           fmu_dir=fmu_dir)
    ssp = export_ssp(scenario.system, tmp_path / f"{config}.ssp")
    osp = simulate_ssp_libcosim(ssp, record=LOAD + REF)
    system = load_ssp(ssp, extract_to=tmp_path / "x")
    system.record = LOAD + REF
    # The load really moves in this window (otherwise agreement would prove little).
    assert np.ptp(osp["plant.x_load"]) > 0.1 and np.ptp(osp["plant.z_load"]) > 0.05
    system.algorithm = "jacobi"
    jacobi = simulate_system(system)
    assert _load_error(osp, jacobi, 1).max() <= TOL_JACOBI
    system.algorithm = "gauss-seidel"
    gauss_seidel = simulate_system(system)
    diff_gs = _load_error(osp, gauss_seidel, 1).max()
    print(f"{config}: |libcosim - master| jacobi {_load_error(osp, jacobi, 1).max():.3g} m, "
          f"gauss-seidel {diff_gs:.3g} m, x_load moved {np.ptp(osp['plant.x_load']):.3g} m")
    assert TOL_JACOBI < diff_gs <= TOL_GAUSS_SEIDEL  # different, but within the bound
    # libcosim tracks the reference as well as the master does (paper target 2 cm).
    track = np.sqrt(sum((osp[lo] - osp[r]) ** 2 for lo, r in zip(LOAD, REF, strict=True)))
    assert track.max() <= 0.02


def test_fmpy_ssp_runner_cannot_start_the_crane(fmu_dir: Path, tmp_path: Path) -> None:
    """Documented limitation (docs/using-the-fmus.md): fmpy 0.3.32's simulate_ssp starts
    every connected input at 0 (no initial exchange), so the controller gets l_rope = 0 at
    the first step and refuses it; it also cannot set the trajectory's String ``path``.
    """
    from fmpy.ssp.simulation import simulate_ssp

    from cranefmu.cosim.config import load_config
    from cranefmu.cosim.ssp import SspError
    from cranefmu.cosim.ssp_read import fmpy_parameter_set

    scenario = load_config(REPO / "sim_configs" / "reference_xyz.toml", {"stop": 0.01},
                           fmu_dir=fmu_dir)
    ssp = export_ssp(scenario.system, tmp_path / "ref.ssp")
    with pytest.raises(SspError, match="trajectory.path"):
        fmpy_parameter_set(ssp)
    with pytest.raises(Exception, match="fmi2DoStep failed"):
        simulate_ssp(str(ssp), stop_time=0.01, step_size=1e-3)
