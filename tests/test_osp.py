"""The exported SSP archive in libcosim (Open Simulation Platform) against the master.

libcosim's fixed-step algorithm is Jacobi: on the same archive it must agree with the
cranefmu master in Jacobi mode to round-off, and with the analytic response of a drive
chain (see tests/test_ssp.py). The crane comparison runs when the plant, controller and
trajectory FMUs exist.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cranefmu.master import simulate_system
from cranefmu.osp import OspError, simulate_ssp_libcosim
from cranefmu.ssp import export_ssp, load_ssp
from test_ssp import H, T, chain, expected_chain

pytest.importorskip("libcosimpy")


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
