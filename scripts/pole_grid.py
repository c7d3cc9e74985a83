"""Worst linearised closed-loop pole over the scheduling range, scheduled vs fixed IDA-PBC gains.

For each axis (y: trolley 1200 kg; x: bridge + trolley 6200 kg) prints the smallest damping
ratio and the largest real part of the poles of the linearised error dynamics
(:func:`cranefmu.runtime.control.pbc.linearised_axis_closed_loop`) over an N x N grid of load mass
100-5100 kg and rope length 0.5-5 m (corners included) and over the cell midpoints, for

* the gain schedule (:class:`cranefmu.runtime.control.scheduling.GainSchedule`, default design),
* the paper's fixed form ``a1 = a3 = c/l_max, a2 = m`` with the best (c, m, K, K_d) of a
  seeded log-uniform random search among the choices that keep the design conditions on the
  grid (ranked by min(damping/0.4, real part/-0.3)),
* the schedule's gains frozen at the mid-range point,
* the schedule with a first-order drive lag, or with the true load mass / rope length off
  the scheduled values (robustness; not a requirement).

It also prints the range of the linear feedback gains of the schedule (force per cm of
trolley error, per degree of sway).

Usage: ``python scripts/pole_grid.py [--grid 15] [--search 2000] [--seed 1]``
"""

from __future__ import annotations

import argparse

import numpy as np

from cranefmu.runtime.control.pbc import AxisModel, PbcGains, check_design_conditions, linear_gains
from cranefmu.runtime.control.scheduling import (
    REAL_PART_MAX,
    ZETA_MIN,
    GainSchedule,
    PoleReport,
    paper_fixed_gains,
    worst_pole,
)
from cranefmu.runtime.errors import DesignConditionError

AXES = {"y (trolley, m_k = 1200 kg)": 1200.0, "x (bridge + trolley, m_k = 6200 kg)": 6200.0}
M_RANGE = (100.0, 5100.0)
L_RANGE = (0.5, 5.0)


def fmt(rep: PoleReport) -> str:
    ok = "meets" if rep.meets() else "MISSES"
    z, zp, (zm, zl) = rep.min_damping, rep.min_damping_pole, rep.min_damping_at
    r, rp, (rm, rl) = rep.max_real, rep.max_real_pole, rep.max_real_at
    return (f"min damping {z:.4f} (pole {zp.real:+.4f}{zp.imag:+.4f}j 1/s at m_l = {zm:.0f} kg, "
            f"l_s = {zl:.3f} m); max real part {r:+.4f} 1/s (pole {rp.real:+.4f}"
            f"{rp.imag:+.4f}j at m_l = {rm:.0f} kg, l_s = {rl:.3f} m) -> {ok} "
            f"zeta >= {ZETA_MIN}, Re <= {REAL_PART_MAX}")


def best_fixed(m_k: float, m_vals: np.ndarray, l_vals: np.ndarray, n: int,
               seed: int) -> tuple[tuple[float, ...], PbcGains] | None:
    rng = np.random.default_rng(seed)
    coarse_m, coarse_l = m_vals[:: max(1, len(m_vals) // 5)], l_vals[:: max(1, len(l_vals) // 5)]
    best: tuple[float, tuple[float, ...], PbcGains] | None = None
    for _ in range(n):
        c, m, K, Kd = (float(v) for v in np.exp(rng.uniform([-2, -6, -4, -4], [18, 12, 22, 16])))
        gains = paper_fixed_gains(c, m, K, Kd, l_max=L_RANGE[1])
        try:
            for m_l in m_vals:
                for l_s in l_vals:
                    check_design_conditions(AxisModel(m_k, float(m_l), float(l_s)), gains)
        except DesignConditionError:
            continue
        rep = worst_pole(lambda a, b, g=gains: g, m_k, coarse_m, coarse_l)
        score = min(rep.min_damping / ZETA_MIN, rep.max_real / REAL_PART_MAX)
        if best is None or score > best[0]:
            best = (score, (c, m, K, Kd), gains)
    return None if best is None else (best[1], best[2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=15, help="grid nodes per axis (>= 10)")
    ap.add_argument("--search", type=int, default=2000, help="random fixed-gain candidates")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    m_vals, l_vals = np.linspace(*M_RANGE, args.grid), np.linspace(*L_RANGE, args.grid)
    mid_m, mid_l = (m_vals[:-1] + m_vals[1:]) / 2, (l_vals[:-1] + l_vals[1:]) / 2
    print(f"grid {args.grid} x {args.grid}: m_l {M_RANGE} kg, l_s {L_RANGE} m")
    for name, m_k in AXES.items():
        sched = GainSchedule(m_k)
        print(f"\n== axis {name}")
        print(f"scheduled, grid     : {fmt(worst_pole(sched.gains, m_k, m_vals, l_vals))}")
        print(f"scheduled, midpoints: {fmt(worst_pole(sched.gains, m_k, mid_m, mid_l))}")
        found = best_fixed(m_k, m_vals, l_vals, args.search, args.seed)
        if found is None:
            print("fixed (paper form)  : no admissible candidate found")
        else:
            (c, m, K, Kd), gains = found
            rep = worst_pole(lambda a, b, g=gains: g, m_k, m_vals, l_vals)
            print(f"fixed (paper form, best of {args.search}: c = {c:.4g}, m = {m:.4g}, "
                  f"K = {K:.4g}, Kd = {Kd:.4g}):\n                      {fmt(rep)}")
        frozen = sched.gains(0.5 * sum(M_RANGE), 0.5 * sum(L_RANGE))
        rep = worst_pole(lambda a, b, g=frozen: g, m_k, m_vals, l_vals)
        print(f"fixed (schedule frozen at mid-range):\n                      {fmt(rep)}")
        for label, kw in (("drive lag 10 ms", {"drive_lag": 0.01}),
                          ("drive lag 50 ms", {"drive_lag": 0.05}),
                          ("true load +20 %", {"plant_scale": (1.2, 1.0)}),
                          ("true load -20 %", {"plant_scale": (0.8, 1.0)}),
                          ("true load -50 %", {"plant_scale": (0.5, 1.0)}),
                          ("true rope +5 %", {"plant_scale": (1.0, 1.05)}),
                          ("true rope -5 %", {"plant_scale": (1.0, 0.95)})):
            rep = worst_pole(sched.gains, m_k, m_vals, l_vals, **kw)  # type: ignore[arg-type]
            print(f"scheduled, {label:16s}: {fmt(rep)}")
        ks = np.array([linear_gains(sched.model(float(a), float(b)), sched.gains(a, b))
                       for a in m_vals for b in l_vals])
        print(f"schedule feedback: position {ks[:, 0].min() / 100:.0f}..{ks[:, 0].max() / 100:.0f}"
              f" N per cm, sway {np.abs(ks[:, 1]).min() * np.pi / 180:.0f}.."
              f"{np.abs(ks[:, 1]).max() * np.pi / 180:.0f} N per deg, velocity "
              f"{ks[:, 2].min():.0f}..{ks[:, 2].max():.0f} N/(m/s)")


if __name__ == "__main__":
    main()
