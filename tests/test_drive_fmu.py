"""Drive.fmu through fmpy against the analytic response of its model.

Drive (cranefmu.runtime.drive): T dF/dt = sat(F_ref, ±F_max) - F, |dF/dt| <= dF_max, exact per step
for a constant command. With only the lag active, after n steps of h from F0 with command
c: F = c + (F0 - c) exp(-n h / T).
"""

from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException


def run(inst, n: int, h: float, F_ref: float) -> list[float]:
    out = []
    for _ in range(n):
        inst.set({"F_ref": F_ref})
        inst.step(h)
        out.append(inst.get(["F"])[0])
    return out


def test_first_order_lag_matches_exponential(fmu_instance) -> None:
    d = fmu_instance("Drive")
    T, F0, c, h = 0.05, 200.0, 1000.0, 0.01
    d.initialize({"T_drive": T, "dF_max": 1e9, "F_max": 1e6, "F0": F0})
    assert d.get(["F"]) == [F0]  # initial output before any step
    got = run(d, 30, h, c)
    expected = [c + (F0 - c) * math.exp(-(k + 1) * h / T) for k in range(30)]
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_variable_step_sizes_give_the_same_lag(fmu_instance) -> None:
    d = fmu_instance("Drive")
    d.initialize({"T_drive": 0.1})
    for h in (0.01, 0.05, 0.002, 0.1):
        d.set({"F_ref": 500.0})
        d.step(h)
    assert d.get(["F"])[0] == pytest.approx(500.0 * (1 - math.exp(-0.162 / 0.1)), rel=1e-12)


def test_rate_limit_ramps_at_dF_max(fmu_instance) -> None:
    d = fmu_instance("Drive")
    rate, h = 1.0e4, 0.01
    d.initialize({"T_drive": 0.0, "dF_max": rate, "F_max": 1e6})
    got = run(d, 20, h, 1000.0)
    # No lag: the force ramps at the limit until it reaches the command (after 0.1 s).
    expected = [min(rate * (k + 1) * h, 1000.0) for k in range(20)]
    assert got == pytest.approx(expected, rel=1e-12)


def test_saturation_limits_the_command(fmu_instance) -> None:
    d = fmu_instance("Drive")
    T, h = 0.02, 0.01
    d.initialize({"T_drive": T, "dF_max": 1e9, "F_max": 500.0})
    got = run(d, 10, h, 5000.0)
    assert got == pytest.approx([500.0 * (1 - math.exp(-(k + 1) * h / T)) for k in range(10)],
                                rel=1e-12)
    assert max(got) <= 500.0
    F10 = got[-1]
    got = run(d, 10, h, -5000.0)
    assert got[-1] == pytest.approx(-500.0 + (F10 + 500.0) * math.exp(-10 * h / T), rel=1e-12)


@pytest.mark.parametrize("bad", [math.nan, math.inf, 1e9])
def test_bad_F_ref_is_an_error_naming_the_input(fmu_instance, bad: float) -> None:
    d = fmu_instance("Drive")
    d.initialize()
    run(d, 3, 0.01, 100.0)
    d.set({"F_ref": bad})
    with pytest.raises(FMICallException) as exc:
        d.step(0.01)
    assert exc.value.status == 3  # fmi2Error, not Discard
    msg = d.messages(min_status=3)
    assert "F_ref" in msg and "t = 0.03" in msg
    # Further steps (and, in FMI 2.0's state stepFailed, sets) stay refused until the FMU
    # is reset or restored.
    with pytest.raises(FMICallException):
        d.set({"F_ref": 0.0})
    with pytest.raises(FMICallException):
        d.step(0.01)
    d.slave.terminate()


def test_out_of_range_parameter_refused_at_initialisation(fmu_instance) -> None:
    d = fmu_instance("Drive")
    d.set({"T_drive": -1.0})
    d.slave.setupExperiment(startTime=0.0)
    d.slave.enterInitializationMode()
    with pytest.raises(FMICallException) as exc:
        d.slave.exitInitializationMode()
    assert exc.value.status == 3
    msg = d.messages(min_status=3)
    assert "T_drive" in msg and "-1" in msg and "[0, 10]" in msg


def test_fixed_parameter_after_initialisation_is_refused(fmu_instance) -> None:
    d = fmu_instance("Drive")
    d.initialize()
    with pytest.raises(FMICallException) as exc:
        d.set({"F_max": 1.0})
    assert exc.value.status == 3
    assert "F_max" in d.messages(min_status=3)
    # The instance is still usable for stepping and terminating.
    run(d, 2, 0.01, 10.0)
    d.slave.terminate()


def test_reset_restarts_after_an_error(fmu_instance) -> None:
    d = fmu_instance("Drive")
    d.initialize({"T_drive": 0.05})
    d.set({"F_ref": math.nan})
    with pytest.raises(FMICallException):
        d.step(0.01)
    d.slave.reset()
    d.initialize({"T_drive": 0.05})
    assert run(d, 1, 0.01, 1000.0)[0] == pytest.approx(1000.0 * (1 - math.exp(-0.2)),
                                                        rel=1e-12)
