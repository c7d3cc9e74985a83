"""Drive dead time ``T_dead``: an exact shift of the command, in whole steps and between them.

Independent expectations: with dead time n·h the output is the undelayed drive's output n
steps earlier (bit for bit); with a dead time of 2.5 steps it equals an undelayed drive
stepped at h/2 whose command starts 5 half steps later; through fmpy the FMU matches the
plain model, and its FMU state carries the delay line.
"""

from __future__ import annotations

import math

import pytest

from cranefmu.runtime.drive import DriveModel
from cranefmu.runtime.errors import ParameterError

H = 0.001


def command(k: int) -> float:
    return 5000.0 * math.sin(0.05 * k) + (3000.0 if k % 17 < 8 else -1000.0)


def run(drive: DriveModel, n: int, h: float = H, cmd=command) -> list[float]:
    return [drive.step(k * h, h, cmd(k)) for k in range(n)]


@pytest.mark.parametrize("n_dead", [1, 5, 20])
def test_dead_time_in_whole_steps_shifts_the_output(n_dead: int) -> None:
    kw = {"T_drive": 0.02, "dF_max": 2e5, "F_max": 6000.0, "F0": 150.0}
    ref = run(DriveModel(**kw), 300)
    got = run(DriveModel(**kw, T_dead=n_dead * H), 300)
    assert got[n_dead:] == ref[:-n_dead]
    # Before the dead time has passed the drive holds its initial force.
    assert got[:n_dead] == [150.0] * n_dead


def test_dead_time_between_steps_is_exact() -> None:
    kw = {"T_drive": 0.015, "dF_max": 1e9, "F_max": 1e6}
    got = run(DriveModel(**kw, T_dead=2.5 * H), 200)
    # Undelayed drive at h/2, command held over pairs of half steps, 5 half steps late.
    fine = DriveModel(**kw)
    ref = [fine.step(j * H / 2, H / 2, 0.0 if j < 5 else command((j - 5) // 2))
           for j in range(400)]
    assert got == pytest.approx(ref[1::2], rel=1e-12, abs=1e-9)


def test_dead_time_without_lag_in_steps() -> None:
    got = run(DriveModel(T_drive=0.0, dF_max=1e9, F_max=1e7, T_dead=3 * H), 50)
    assert got[3:] == [command(k) for k in range(47)]


def test_dead_time_state_roundtrip() -> None:
    a = DriveModel(T_drive=0.01, T_dead=0.0042)
    run(a, 40)
    state = a.get_state()
    first = [a.step((40 + k) * H, H, command(40 + k)) for k in range(30)]
    b = DriveModel(T_drive=0.01, T_dead=0.0042)
    b.set_state(state)
    assert [b.step((40 + k) * H, H, command(40 + k)) for k in range(30)] == first


@pytest.mark.parametrize("value", [-0.01, 1.5])
def test_bad_dead_time_refused(value: float) -> None:
    with pytest.raises(ParameterError) as exc:
        DriveModel(T_dead=value)
    assert "T_dead" in str(exc.value) and "[0, 1] s" in str(exc.value)


def test_dead_time_through_fmpy(fmu_instance) -> None:
    d = fmu_instance("Drive")
    d.initialize({"T_drive": 0.02, "T_dead": 0.005, "F0": 100.0})
    got = []
    for k in range(100):
        d.set({"F_ref": command(k)})
        d.step(H)
        got.append(d.get(["F"])[0])
    assert got == run(DriveModel(T_drive=0.02, T_dead=0.005, F0=100.0), 100)
