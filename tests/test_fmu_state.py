"""FMU state through fmpy: fmi2GetFMUstate/SetFMUstate and Serialize/DeSerialize.

For every FMU: run with time-varying inputs to t1, save the state, run on to t2 recording
every output; restore and rerun -> bit-identical outputs; serialise the saved state,
deserialise it into a FRESH instance and run from t1 -> the same outputs as the original.
Any model hidden state (integrators, filters, observers, RNG) not in get_state() shows up
as a difference.
"""

from __future__ import annotations

import math

import pytest

from cranefmu.build import available_fmus

#: Amplitude of the test signal added to an input's start value, by unit.
AMPLITUDE = {"N": 300.0, "m": 0.02, "m/s": 0.02, "rad": 0.005, "rad/s": 0.005}
#: Parameters that switch on hidden state that must be saved too (plant sensor noise RNG,
#: sensor lag and delay buffer, elastic rope states, gust generator).
PARAMS = {
    "CranePlant": {"noise_std_position": 1e-4, "noise_std_angle": 1e-4,
                   "noise_std_force": 5.0, "noise_seed": 7.0, "sensor_delay": 0.0075,
                   "angle_sensor_lag": 0.005, "rope_elastic": 1.0, "gust_std": 30.0,
                   "gust_tau": 0.2, "gust_seed": 2.0, "load_force_y": 20.0},
}
#: Communication step (default: the DefaultExperiment's); the reference starts at rest.
STEP = {"CraneTrajectory": 0.1}
N1, N2 = 20, 20


def inputs_at(inst, t: float) -> dict[str, float]:
    """Deterministic inputs: start value plus a unit-dependent sine, distinct per input."""
    out = {}
    for k, v in enumerate(v for v in inst.md.modelVariables if v.causality == "input"):
        amp = AMPLITUDE.get(v.unit or "", 0.0)
        out[v.name] = float(v.start or 0.0) + amp * math.sin(3.0 * t + 0.7 * k)
    return out


def outputs(inst) -> list[str]:
    return [v.name for v in inst.md.modelVariables if v.causality == "output"]


def run(inst, n: int, h: float) -> list[list[float]]:
    rows = []
    names = outputs(inst)
    for _ in range(n):
        inst.set(inputs_at(inst, inst.time))
        inst.step(h)
        rows.append(inst.get(names))
    return rows


@pytest.mark.parametrize("name", available_fmus())
def test_state_restore_and_serialisation_are_bit_exact(fmu_instance, name: str) -> None:
    a = fmu_instance(name, "original")
    h = STEP.get(name, float(a.md.defaultExperiment.stepSize))
    a.initialize(PARAMS.get(name, {}))
    run(a, N1, h)
    t1 = a.time
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    first = run(a, N2, h)
    # The state must matter: the outputs change over the second run.
    assert first[0] != first[-1]

    a.slave.setFMUstate(state)
    a.time = t1
    again = run(a, N2, h)
    assert again == first  # bit-identical, not approximately equal

    b = fmu_instance(name, "fresh")
    b.slave.setupExperiment(startTime=0.0)
    restored = b.slave.deSerializeFMUstate(blob)
    b.slave.setFMUstate(restored)
    b.time = t1
    assert run(b, N2, h) == first
    b.slave.freeFMUstate(restored)
    a.slave.freeFMUstate(state)


def test_restored_state_also_restores_a_refused_step(fmu_instance) -> None:
    """A state saved before an error brings the FMU back (FMI's way out of fmi2Error)."""
    from fmpy.fmi1 import FMICallException

    d = fmu_instance("Drive")
    d.initialize({"T_drive": 0.05})
    run(d, 5, 0.01)
    state, t1 = d.slave.getFMUstate(), d.time
    good = run(d, 3, 0.01)
    d.slave.setFMUstate(state)
    d.time = t1
    d.set({"F_ref": math.nan})
    with pytest.raises(FMICallException):
        d.step(0.01)
    d.slave.setFMUstate(state)
    d.time = t1
    assert run(d, 3, 0.01) == good


def test_state_saved_during_initialisation_restores_parameters(fmu_instance) -> None:
    d = fmu_instance("Drive")
    d.set({"T_drive": 0.2, "F0": 50.0})
    d.slave.setupExperiment(startTime=0.0)
    d.slave.enterInitializationMode()
    blob = d.slave.serializeFMUstate(d.slave.getFMUstate())
    fresh = fmu_instance("Drive", "fresh")
    fresh.slave.setFMUstate(fresh.slave.deSerializeFMUstate(blob))
    assert fresh.get(["T_drive", "F0", "F"]) == [0.2, 50.0, 50.0]
    fresh.slave.exitInitializationMode()
    fresh.set({"F_ref": 50.0})
    fresh.step(0.01)
    assert fresh.get(["F"]) == [50.0]
