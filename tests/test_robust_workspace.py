"""Workspace limits through fmpy: the plant reports end stop, rope length and bridge skew as
errors at the time they happen; the controller refuses references outside the workspace.

Plant cases use motions with a closed-form time of arrival at the limit (friction off,
``friction_scale = 0``), so "at the time it happens" is checked against physics, not
against the plant's own code:

* trolley end stop: constant force F on trolley (1200 kg) and a light load (100 kg) on a
  short rope (0.5 m). The centre of mass accelerates at exactly ``a = F / (m_t + m_l)``;
  the trolley runs ahead of it by ``m_l/(m_t + m_l) l sin(phi)`` with the rope angle swinging
  between 0 and ``2 atan(a/g)``, i.e. by at most ``delta``. So the trolley reaches the stop
  ``y_stop = l_bridge/2 - y_stop_margin`` between ``sqrt(2 (y_stop - delta)/a)`` and
  ``sqrt(2 y_stop / a)``.
* rope length: the hoist is a first-order speed loop ``T l'' = v_cmd - l'``; from rest with
  ``v_cmd`` held, ``l(t) = l0 + v_cmd (t - T (1 - exp(-t/T)))``.
* bridge skew: opposite forces ``+F`` right, ``-F`` left with the trolley at mid-span excite
  only the skew coordinate ``d = x_bl - x_br`` of the bridge rod (kinetic energy
  ``m_b/24 d'^2``, generalised force ``(F_l - F_r)/2 = -F``): ``d(t) = -6 F t^2 / m_b``.

The plant checks its limits after every internal RK4 substep (``max_substep`` = 1 ms), so
the reported time is within 1 ms after the crossing. All calls run in a child process.
"""

from __future__ import annotations

import math
import re

import pytest

from robust_script import run_script

H = 0.01  # communication step, s
SUBSTEP = 1e-3  # the plant's internal step, s


def run_plant(fmu_extracted, params: dict, inputs: dict, n_steps: int):
    script = [{"op": "new", "inst": "p", "fmu": "CranePlant"},
              {"op": "init", "inst": "p", "params": {"friction_scale": 0.0, **params}},
              {"op": "set", "inst": "p", "values": inputs},
              *[{"op": "step", "inst": "p", "h": H} for _ in range(n_steps)],
              {"op": "terminate", "inst": "p"}, {"op": "free", "inst": "p"}]
    out = run_script({"CranePlant": fmu_extracted["CranePlant"]}, script)
    assert len(out.reports) == len(script), out.describe()
    assert [out.status(i) for i in range(3)] == [0, 0, 0], out.describe()
    steps = [out.status(3 + k) for k in range(n_steps)]
    assert 3 in steps, f"no limit reached in {n_steps} steps: {out.describe()}"
    k = steps.index(3)
    assert steps[:k] == [0] * k and set(steps[k:]) == {3}, steps
    assert out.status(3 + n_steps) == 0 and out.status(4 + n_steps) == 0, out.describe()
    msg = out.errors(3 + k)
    m = re.search(r"at t = ([0-9.eE+-]+) s", msg)
    assert m, msg
    return k, float(m.group(1)), msg


def assert_reported_in(k: int, t_msg: float, t_lo: float, t_hi: float) -> None:
    """The failing step contains the crossing, and the reported time is the first substep
    at or after it."""
    assert t_lo - 1e-9 <= t_msg <= t_hi + SUBSTEP + 1e-9, (t_msg, t_lo, t_hi)
    assert k * H < t_msg <= (k + 1) * H + 1e-9, (k, t_msg)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_trolley_end_stop_is_an_error_when_reached(fmu_extracted, sign: float) -> None:
    m_t, m_l, ln, g = 1200.0, 100.0, 0.5, 9.81
    a = 2.0  # m/s^2 of the centre of mass
    y_stop = 8.7 / 2 - 0.05
    delta = m_l / (m_t + m_l) * ln * math.sin(2.0 * math.atan(a / g))
    t_lo, t_hi = math.sqrt(2 * (y_stop - delta) / a), math.sqrt(2 * y_stop / a)
    k, t_msg, msg = run_plant(
        fmu_extracted, {"m_trolley": m_t, "m_load": m_l, "l_rope0": ln, "g": g},
        {"F_trolley": sign * a * (m_t + m_l)}, n_steps=220)
    assert_reported_in(k, t_msg, t_lo, t_hi)
    assert "end stop" in msg and "y_trolley" in msg and f"{sign * y_stop:g}" in msg, msg


@pytest.mark.parametrize(("l0", "v", "limit", "bound"), [
    (0.5, -0.5, 0.3, "l_rope_min"),   # hauling in past the upper hook limit
    (5.0, 0.5, 5.5, "l_rope_max"),    # paying out past the lower hook limit
])
def test_rope_length_out_of_range_is_an_error_when_reached(fmu_extracted, l0, v, limit,
                                                           bound) -> None:
    T = 0.05

    def length(t: float) -> float:
        return l0 + v * (t - T * (1.0 - math.exp(-t / T)))

    lo, hi = 0.0, 5.0  # bisection for the crossing time
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if (length(mid) - limit) * (length(0.0) - limit) > 0:
            lo = mid
        else:
            hi = mid
    k, t_msg, msg = run_plant(fmu_extracted, {"l_rope0": l0, "T_hoist": T,
                                              "v_hoist_max": abs(v)},
                              {"v_hoist_ref": v}, n_steps=120)
    assert_reported_in(k, t_msg, hi - 1e-6, hi + 1e-6)
    assert "l_rope" in msg and f"{limit:g}" in msg, msg


def test_bridge_skew_beyond_its_limit_is_an_error_when_reached(fmu_extracted) -> None:
    m_b, F, skew_max = 5000.0, 500.0, 0.05
    t_hit = math.sqrt(skew_max * m_b / (6.0 * F))
    k, t_msg, msg = run_plant(fmu_extracted, {"m_bridge": m_b, "skew_max": skew_max},
                              {"F_bridge_right": F, "F_bridge_left": -F}, n_steps=60)
    assert_reported_in(k, t_msg, t_hit - 1e-6, t_hit + 1e-6)
    assert "skew" in msg and f"{skew_max:g}" in msg, msg
    value = float(re.search(r"= (-?[0-9.eE+-]+) m", msg).group(1))
    assert value < -skew_max  # right drive pushed forward: the left end lags behind


# -- controller ---------------------------------------------------------------------------

#: (reference inputs, words of the refusal). Defaults: runway [0, 30] m, trolley
#: |y| <= 8.7/2 - 0.05 = 4.3 m, desired rope length [0.3, 5.5] m; at rest the desired
#: trolley position is the load reference and the rope length is -z_ref.
OUTSIDE = [
    ({"x_ref": 35.0}, "desired trolley x"),
    ({"x_ref": -1.0}, "desired trolley x"),
    ({"y_ref": 4.4}, "desired trolley y"),
    ({"y_ref": -4.4}, "desired trolley y"),
    ({"z_ref": -6.0}, "desired rope length"),
    ({"z_ref": -0.2}, "desired rope length"),
]
INSIDE = {"x_ref": 29.9, "y_ref": 4.25, "z_ref": -5.4}


def test_controller_refuses_references_outside_the_workspace(fmu_extracted) -> None:
    script: list[dict] = []
    for k, (ref, _) in enumerate(OUTSIDE):
        i = f"c{k}"
        script += [{"op": "new", "inst": i, "fmu": "CraneController"},
                   {"op": "init", "inst": i},
                   {"op": "step", "inst": i, "h": H},
                   {"op": "set", "inst": i, "values": ref},
                   {"op": "step", "inst": i, "h": H},
                   {"op": "terminate", "inst": i}, {"op": "free", "inst": i},
                   # The same reference already at initialisation.
                   {"op": "new", "inst": i + "i", "fmu": "CraneController"},
                   {"op": "set", "inst": i + "i", "values": ref},
                   {"op": "init", "inst": i + "i"},
                   {"op": "free", "inst": i + "i"}]
    script += [{"op": "new", "inst": "ok", "fmu": "CraneController"},
               {"op": "set", "inst": "ok", "values": INSIDE}, {"op": "init", "inst": "ok"},
               {"op": "step", "inst": "ok", "h": H}, {"op": "free", "inst": "ok"}]
    out = run_script({"CraneController": fmu_extracted["CraneController"]}, script)
    assert len(out.reports) == len(script), out.describe()
    for k, (ref, words) in enumerate(OUTSIDE):
        b = 11 * k
        st = [out.status(b + j) for j in range(11)]
        assert st == [0, 0, 0, 0, 3, 0, 0, 0, 0, 3, 0], (ref, st, out.reports[b + 4])
        for msg, when in ((out.errors(b + 4), "t = 0.02"), (out.errors(b + 9), "t = 0 ")):
            assert "workspace" in msg and words in msg and when in msg, (ref, msg)
    n = len(script)
    # A reference just inside every limit is accepted.
    assert [out.status(i) for i in range(n - 5, n)] == [0] * 5, out.describe()
