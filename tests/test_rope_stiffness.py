"""Online rope-stiffness estimate (:mod:`cranefmu.runtime.control.rope`, ``rope_EA_adapt``).

The estimator alone on a synthetic bounce: a damped 2nd-order resonance
``ẍ + 2ζω ẋ + ω² x = 0``, ``ω = √(EA/(l m))``, integrated finely (RK4) and kicked now and
then, plus white noise of 20 N (the realistic config's load cell), sampled at 4 ms. Then
the controller with it through the FMUs: parameter refusals, FMU state, and (slow) the
realistic scenario with the plant's rope half and one and a half times as stiff as the
controller's model.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cranefmu.analysis.metrics import compute_metrics
from cranefmu.cosim.config import load_config, read_toml
from cranefmu.cosim.master import simulate_system
from cranefmu.runtime.control.controller import CraneController
from cranefmu.runtime.control.rope import RopeStiffnessEstimator
from cranefmu.runtime.drive import DriveModel
from cranefmu.runtime.errors import ParameterError
from cranefmu.runtime.plant import CranePlantModel
from cranefmu.runtime.trajectory import Trajectory
from cranefmu.tools.closed_loop import ClosedLoop
from test_robust_parameters import run_refusals

REALISTIC = Path(__file__).resolve().parents[1] / "sim_configs" / "realistic_xyz.toml"
EA0, M, H, ZETA, T0 = 4.6e6, 2100.0, 0.004, 0.02, 2100.0 * 9.81


def bounce(EA: float, length: Callable[[float], float], t_end: float, *, kick: float = 1000.0,
           every: float = 3.0, noise: float = 20.0, seed: int = 1,
           extra: Callable[[float], float] = lambda t: 0.0) -> tuple[np.ndarray, ...]:
    """Samples (every H s) of time, rope length and rope force ``T0 + x + extra + noise`` of
    the bounce ``x`` (N) of stiffness ``EA`` at the rope length ``length(t)``; a velocity
    kick of ``kick ω`` (an amplitude of ``kick`` N) every ``every`` s (none if 0)."""
    rng = np.random.default_rng(seed)
    n_sub = 20
    x = v = 0.0

    def f(t: float, x: float, v: float) -> tuple[float, float]:
        w = math.sqrt(EA / (length(t) * M))
        return v, -w * w * x - 2.0 * ZETA * w * v

    ts, ls, Fs = [], [], []
    n = int(round(t_end / H))
    for k in range(n):
        t = k * H
        if every > 0.0 and k % int(round(every / H)) == 0:
            v += kick * math.sqrt(EA / (length(t) * M))
        hs = H / n_sub
        for j in range(n_sub):
            tj = t + j * hs
            k1 = f(tj, x, v)
            k2 = f(tj + hs / 2, x + hs / 2 * k1[0], v + hs / 2 * k1[1])
            k3 = f(tj + hs / 2, x + hs / 2 * k2[0], v + hs / 2 * k2[1])
            k4 = f(tj + hs, x + hs * k3[0], v + hs * k3[1])
            x += hs / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v += hs / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        ts.append(t + H)
        ls.append(length(t + H))
        Fs.append(T0 + x + extra(t + H) + noise * rng.standard_normal())
    return np.array(ts), np.array(ls), np.array(Fs)


def estimate(est: RopeStiffnessEstimator, ls: np.ndarray, Fs: np.ndarray) -> np.ndarray:
    """EA_hat (N) after each sample; the controller's smooth tension is T0 here."""
    return np.array([est.update(H, F, T0, l, M) for l, F in zip(ls, Fs, strict=True)])


@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_bounce_frequency_is_found_within_two_percent(factor: float) -> None:
    EA = factor * EA0
    t, ls, Fs = bounce(EA, lambda t: 3.5, 30.0)
    est = RopeStiffnessEstimator(EA0, 3.0, 0.5)
    EA_hat = estimate(est, ls, Fs)
    w_true = math.sqrt(EA / (3.5 * M))
    late = t >= 10.0
    w_hat = np.sqrt(EA_hat[late] / (3.5 * M))
    # Measured: within 0.7 % (soft) and 0.4 % (stiff) of the frequency after 10 s.
    assert np.abs(w_hat / w_true - 1.0).max() < 0.02
    assert est.n_accepted > 50


def test_rope_hoisted_meanwhile() -> None:
    # From 3.5 m to 1.5 m and back in 24 s: the bounce runs from 3.2 to 4.9 Hz.
    def length(t: float) -> float:
        return 2.5 + math.cos(2.0 * math.pi * t / 24.0)

    EA = 0.6 * EA0
    t, ls, Fs = bounce(EA, length, 36.0)
    EA_hat = estimate(RopeStiffnessEstimator(EA0, 3.0, 0.5), ls, Fs)
    # Measured: within 1.6 % of EA (0.8 % of the frequency) after 8 s.
    assert np.abs(EA_hat[t >= 8.0] / EA - 1.0).max() < 0.04


def test_held_without_a_clear_bounce() -> None:
    est = RopeStiffnessEstimator(EA0, 3.0, 0.5)
    # Noise alone, a bounce of a few newtons in it, and a slow swing of the force of ±2 kN
    # (0.4 Hz: hoist accelerations the smooth tension missed): nothing is taken.
    _, ls, Fs = bounce(0.5 * EA0, lambda t: 3.5, 30.0, kick=10.0,
                       extra=lambda t: 2000.0 * math.sin(2.5 * t))
    EA_hat = estimate(est, ls, Fs)
    assert np.all(EA_hat == EA0) and est.n_accepted == 0
    # Learned once, the estimate stays when the bounce has died away.
    _, ls, Fs = bounce(1.5 * EA0, lambda t: 3.5, 20.0, kick=2000.0, every=20.0, seed=2)
    EA_hat = estimate(est, ls, Fs)
    learned = EA_hat[-1]
    assert learned == pytest.approx(1.5 * EA0, rel=0.02)
    _, ls, Fs = bounce(1.5 * EA0, lambda t: 3.5, 30.0, every=0.0, seed=3)
    assert np.all(estimate(est, ls, Fs) == learned)


@pytest.mark.parametrize(("factor", "bound"), [(4.0, 3.0), (0.25, 1.0 / 3.0)])
def test_clamped_to_the_range_around_the_model(factor: float, bound: float) -> None:
    _, ls, Fs = bounce(factor * EA0, lambda t: 3.5, 30.0, kick=1000.0)
    EA_hat = estimate(RopeStiffnessEstimator(EA0, 3.0, 0.5), ls, Fs)
    lo, hi = EA0 / 3.0, 3.0 * EA0
    assert np.all((EA_hat >= lo) & (EA_hat <= hi))
    assert EA_hat[-1] == pytest.approx(bound * EA0, rel=0.01)


def test_state_roundtrip_is_bit_exact() -> None:
    _, ls, Fs = bounce(0.7 * EA0, lambda t: 3.0, 6.0)
    a = RopeStiffnessEstimator(EA0, 3.0, 0.5)
    estimate(a, ls[:700], Fs[:700])
    b = RopeStiffnessEstimator(EA0, 3.0, 0.5)
    b.set_state(json.loads(json.dumps(a.get_state())))
    ea, eb = estimate(a, ls[700:], Fs[700:]), estimate(b, ls[700:], Fs[700:])
    assert ea[-1] != ea[0] and ea.tolist() == eb.tolist()
    assert a.T_smooth == b.T_smooth


def test_bad_parameters_are_refused_with_name_value_and_range() -> None:
    with pytest.raises(ParameterError, match=r"'rope_EA_adapt' = 1 .*'model_rope_EA' = 0 N "
                                             r"must be in \(0, 1e\+?10\] N"):
        CraneController(rope_EA_adapt=1.0)
    with pytest.raises(ParameterError, match=r"'rope_EA_adapt_range' = 1 1 is outside the "
                                             r"allowed range \(1, 100\] 1"):
        CraneController(model_rope_EA=EA0, rope_EA_adapt=1.0, rope_EA_adapt_range=1.0)
    with pytest.raises(ParameterError, match=r"'rope_EA_adapt_tau' = 0 s .*\[0.001, 1000\] s"):
        CraneController(model_rope_EA=EA0, rope_EA_adapt=1.0, rope_EA_adapt_tau=0.0)
    # Off by default, and on it starts from the model.
    assert CraneController().rope_est is None
    c = CraneController(model_rope_EA=EA0, rope_EA_adapt=1.0)
    assert c.rope_est is not None and c.rope_est.EA_hat == EA0


def test_the_fmu_refuses_the_estimate_without_a_rope_model(fmu_extracted) -> None:
    out = run_refusals(fmu_extracted, "CraneController", [{"rope_EA_adapt": 1.0}])
    assert [out.status(1 + j) for j in range(5)] == [0, 0, 0, 3, 0], out.describe()
    msg = out.errors(4)
    assert "'rope_EA_adapt' = 1" in msg and "'model_rope_EA' = 0 N" in msg, msg


def test_fmu_state_restore_with_the_estimate_is_bit_exact(fmu_instance) -> None:
    """fmi2Get/SetFMUstate and (de)serialisation with the estimate on while it adapts: the
    rope force carries a bounce at 1.2 times the modelled stiffness's frequency."""
    names = ["v_hoist_ref", "l_rope_d", "F_trolley", "m_load_hat"]
    w = math.sqrt(1.2 * EA0 / (2.0 * M))

    def run(inst, n: int) -> list[list[float]]:
        rows = []
        for _ in range(n):
            t = inst.time + 0.001
            inst.set({"l_rope": 2.0, "z_ref": -2.0 * (1.0 + T0 / EA0),
                      "F_rope": T0 + 800.0 * math.exp(-0.3 * t) * math.sin(w * t)})
            inst.step(0.001)
            rows.append(inst.get(names))
        return rows

    params = {"model_rope_EA": EA0, "rope_EA_adapt": 1.0}
    a = fmu_instance("CraneController", "original")
    a.initialize(params)
    run(a, 600)
    t1 = a.time
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    first = run(a, 300)
    assert first[0] != first[-1]
    a.slave.setFMUstate(state)
    a.time = t1
    assert run(a, 300) == first
    b = fmu_instance("CraneController", "fresh")
    b.initialize(params)
    restored = b.slave.deSerializeFMUstate(blob)
    b.slave.setFMUstate(restored)
    b.time = t1
    assert run(b, 300) == first
    b.slave.freeFMUstate(restored)
    # The estimate mattered: a fresh instance from the model's EA commands otherwise.
    c = fmu_instance("CraneController", "unadapted")
    c.initialize({"model_rope_EA": EA0})
    run(c, 600)
    assert run(c, 300) != first


def vertical_steady_error(fmu_dir: Path, plant_EA: float, adapt: float) -> float:
    """Largest |z_load − z_ref| (m) in the steady window of realistic_xyz (t ≥ 30 s, the
    load at rest at 2.5 m) with the plant's rope stiffness ``plant_EA`` (N)."""
    sc = load_config(REALISTIC, {"plant.rope_EA": plant_EA, "controller.rope_EA_adapt": adapt,
                                 "fmu_dir": fmu_dir})
    res = simulate_system(sc.system)
    m = compute_metrics(res, sc)
    cols = {c.rpartition(".")[2]: c for c in res.columns}
    steady = res.time >= m["t_motion_end"] + m["settle_time"] - 1e-9
    return float(np.abs(res[cols["z_load"]] - res[cols["z_ref"]])[steady].max())


@pytest.mark.slow
@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_realistic_crane_with_the_rope_off_its_model(fmu_dir: Path, factor: float) -> None:
    EA = factor * EA0
    off = vertical_steady_error(fmu_dir, EA, 0.0)
    on = vertical_steady_error(fmu_dir, EA, 1.0)
    # Without the estimate the load hangs off by the stretch the model misses,
    # l T (1/EA − 1/EA0) at 2.5 m with 2.1 t: 11.20 mm (soft), 3.73 mm (stiff); measured
    # 11.18 mm and 3.74 mm.
    missed = abs(2.5 * T0 * (1.0 / EA - 1.0 / EA0))
    assert off == pytest.approx(missed, rel=0.15)
    # With it, a small part of that: measured 1.19 mm soft, 0.23 mm stiff (0.11 and 0.06
    # of it). The config's fast load-force path (40 1/s, no notch) moves the trolley at
    # the bounce and shifts the frequency the rope rings at, so the estimate settles 5 %
    # low / 2.6 % high; with a 10 1/s load-force observer it is within 0.2 %.
    assert on < 0.15 * missed



def estimate_in_closed_loop(plant_EA: float, controller: dict[str, float]) -> float:
    """EA_hat / plant_EA at the end of the realistic path, in-process (the models of the
    FMUs stepped as the master does, tools/closed_loop.py), with the controller's
    parameters updated with ``controller``."""
    cfg = read_toml(REALISTIC)
    fmus = cfg["fmus"]
    pl = CranePlantModel(**{**fmus["plant"]["parameters"], "rope_EA": plant_EA})
    ctrl = CraneController(**{**fmus["controller"]["parameters"], **controller})
    drives = {k: DriveModel(**fmus[n]["parameters"])
              for k, n in (("F_trolley", "drive_trolley"), ("F_bridge_right", "drive_bridge_right"),
                           ("F_bridge_left", "drive_bridge_left"))}
    traj = Trajectory.from_path(fmus["trajectory"]["parameters"]["path"])
    h = cfg["simulation"]["step"]
    for _ in ClosedLoop(pl, ctrl, traj, h, drives=drives).run(
            int(round(cfg["simulation"]["stop"] / h))):
        pass
    assert ctrl.rope_est is not None
    return ctrl.rope_est.EA_hat / plant_EA


@pytest.mark.slow
@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_the_fast_load_force_path_biases_the_estimate(factor: float) -> None:
    # The config's load-force estimate (40 1/s, rate filter 60 1/s, no notch) moves the
    # trolley at the bounce and shifts the frequency the rope rings at: the estimate
    # settles off by a few percent (measured 0.950 soft, 1.026 stiff). With a 10 1/s
    # observer and its 20 1/s filter it is within 0.2 % (0.998, 1.002).
    fast = estimate_in_closed_loop(factor * EA0, {})
    slow = estimate_in_closed_loop(factor * EA0, {"observer_pole_load": 10.0,
                                                  "load_force_filter_pole": 20.0})
    assert abs(slow - 1.0) < 0.005
    assert 0.01 < abs(fast - 1.0) < 0.08
