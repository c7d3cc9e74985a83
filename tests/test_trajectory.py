"""The trajectory planner: C4 continuity, limits, given times, refusals (runtime.trajectory)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranefmu.runtime.errors import ParameterError, TrajectoryError
from cranefmu.runtime.trajectory import (
    AXES,
    OUTPUT_NAMES,
    REFERENCE_PATH,
    TRAJECTORY_PARAMS,
    Trajectory,
)

DEFAULTS = {p.name: p.default for p in TRAJECTORY_PARAMS}
LIMIT_PREFIX = {1: "v_max", 2: "a_max", 3: "j_max"}

#: A path without given times, with holds, a pure-axis move and a repeated waypoint.
DERIVED_PATH = [
    {"x": 2.0, "y": 0.0, "z": -2.0},
    {"x": 12.0, "y": 3.0, "z": -4.0, "hold": 1.5},
    {"x": 12.0, "y": 3.0, "z": -4.0},
    {"x": 12.0, "y": -3.5, "z": -4.0},
    {"x": 5.0, "y": -1.0, "z": -0.8, "hold": 0.7},
    {"x": 5.2, "y": -1.0, "z": -0.8},
]


def _key(axis: str, k: int) -> str:
    return f"{axis}_ref" if k == 0 else f"{axis}_ref_d{k}"


def _sample(traj: Trajectory, ts: np.ndarray) -> dict[str, np.ndarray]:
    rows = [traj.evaluate(float(t)) for t in ts]
    return {n: np.array([r[n] for r in rows]) for n in OUTPUT_NAMES}


def _moving_segments(traj: Trajectory) -> list[tuple[int, float, float]]:
    """(index of the arrival waypoint, departure time, arrival time) of segments that move."""
    wps = traj.waypoints
    out = []
    for i in range(1, len(wps)):
        if any(getattr(wps[i], a) != getattr(wps[i - 1], a) for a in AXES):
            out.append((i, wps[i - 1].t_depart, wps[i].t))
    return out


# -- smoothness ------------------------------------------------------------------------


@pytest.mark.parametrize("path", [REFERENCE_PATH, DERIVED_PATH], ids=["reference", "derived"])
def test_derivatives_agree_with_central_differences(path) -> None:
    traj = Trajectory(path)
    # Dense interior points plus points straddling every arrival and departure.
    ts = list(np.linspace(-1.0, traj.t_end + 2.0, 700))
    for w in traj.waypoints:
        ts += [w.t, w.t_depart, w.t - 3e-4, w.t + 3e-4, w.t_depart - 3e-4, w.t_depart + 3e-4]
    ts = np.array(ts)
    h = 1e-5
    lo, mid, hi = _sample(traj, ts - h), _sample(traj, ts), _sample(traj, ts + h)
    for a in AXES:
        for k in range(1, 5):
            numeric = (hi[_key(a, k - 1)] - lo[_key(a, k - 1)]) / (2 * h)
            analytic = mid[_key(a, k)]
            scale = max(1e-3, float(np.max(np.abs(analytic))))
            err = float(np.max(np.abs(numeric - analytic)))
            assert err <= 1e-4 * scale, (a, k, err, scale)


@pytest.mark.parametrize("path", [REFERENCE_PATH, DERIVED_PATH], ids=["reference", "derived"])
def test_continuous_up_to_order_four_at_waypoints(path) -> None:
    traj = Trajectory(path)
    eps = 1e-9
    for w in traj.waypoints:
        for t in {w.t, w.t_depart}:
            before, after = traj.evaluate(t - eps), traj.evaluate(t + eps)
            for a in AXES:
                # At a waypoint the load is at rest there: every derivative vanishes.
                assert before[_key(a, 0)] == pytest.approx(getattr(w, a), abs=1e-9)
                assert after[_key(a, 0)] == pytest.approx(getattr(w, a), abs=1e-9)
                for k in range(1, 5):
                    # |p^(k)| <~ C |t - t_w|^(5-k) next to a rest point; eps^(1) * 1e3 bounds it.
                    assert abs(before[_key(a, k)]) < 1e-5
                    assert abs(after[_key(a, k)]) < 1e-5


def test_segment_is_symmetric_straight_line() -> None:
    """Mid-way in time the load is mid-way in space, on the straight line, at peak speed."""
    traj = Trajectory(REFERENCE_PATH)
    mid = traj.evaluate(7.0)  # segment 1 -> 2 runs from t = 1 to t = 13
    assert (mid["x_ref"], mid["y_ref"], mid["z_ref"]) == pytest.approx((6.5, 0.0, -2.5))
    v = np.array([mid["x_ref_d1"], mid["y_ref_d1"], mid["z_ref_d1"]])
    d = np.array([5.0, 4.0, 2.0])
    assert np.allclose(np.cross(v, d), 0.0, atol=1e-12)
    # Even derivatives vanish at the symmetry point of a rest-to-rest move.
    for a in AXES:
        assert mid[f"{a}_ref_d2"] == pytest.approx(0.0, abs=1e-12)
        assert mid[f"{a}_ref_d4"] == pytest.approx(0.0, abs=1e-12)
    quarter = traj.evaluate(4.0)
    assert (quarter["x_ref"] - 4.0) / 5.0 == pytest.approx((quarter["z_ref"] + 3.5) / 2.0)


# -- limits ----------------------------------------------------------------------------


def _check_limits_and_tightness(traj: Trajectory, limits: dict[str, float],
                                n_per_segment: int = 1500) -> None:
    for _i, t0, t1 in _moving_segments(traj):
        ts = np.linspace(t0, t1, n_per_segment)
        s = _sample(traj, ts)
        ratios = []
        for a in AXES:
            for k in (1, 2, 3):
                lim = limits[f"{LIMIT_PREFIX[k]}_{a}"]
                peak = float(np.max(np.abs(s[_key(a, k)])))
                assert peak <= lim * (1 + 1e-9) + 1e-12, (a, k, peak, lim)
                ratios.append(peak / lim)
        # The shortest duration: some limit of some axis is reached.
        assert max(ratios) >= 0.99, (t0, t1, max(ratios))


def test_derived_durations_respect_limits_and_are_tight() -> None:
    traj = Trajectory(DERIVED_PATH)
    _check_limits_and_tightness(traj, DEFAULTS)
    # Holds are honoured: arrival + hold = departure, and the load rests meanwhile.
    w1 = traj.waypoints[1]
    assert w1.t_depart - w1.t == pytest.approx(1.5)
    r = traj.evaluate(w1.t + 1.0)
    assert (r["x_ref"], r["y_ref"], r["z_ref"]) == (12.0, 3.0, -4.0)
    assert all(r[_key(a, k)] == 0.0 for a in AXES for k in range(1, 5))


def test_derived_duration_of_pure_axis_moves_matches_hand_calculation() -> None:
    """1-D rest-to-rest: T = max(c1 D/v, sqrt(c2 D/a), cbrt(c3 D/j)) with c_k from sampling s."""
    tau = np.linspace(0.0, 1.0, 200001)
    s = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
    c = [float(np.max(np.abs(s.deriv(k)(tau)))) for k in (1, 2, 3)]
    assert c[0] == pytest.approx(315 / 128)
    for axis, dist in (("x", 6.0), ("x", 0.3), ("y", 2.0), ("z", 1.5)):
        start = {"x": 5.0, "y": 0.0, "z": -3.5}
        end = dict(start)
        end[axis] += dist
        traj = Trajectory([start, end])
        v, a, j = (DEFAULTS[f"{p}_max_{axis}"] for p in ("v", "a", "j"))
        expected = max(c[0] * dist / v, math.sqrt(c[1] * dist / a), (c[2] * dist / j) ** (1 / 3))
        assert traj.t_end == pytest.approx(expected, rel=1e-6)


coord = st.tuples(st.floats(0.0, 30.0), st.floats(-4.0, 4.0), st.floats(-5.0, -0.5))


@settings(max_examples=25, deadline=None)
@given(
    pts=st.lists(coord, min_size=2, max_size=4),
    scale=st.floats(0.3, 3.0),
    holds=st.lists(st.floats(0.0, 2.0), min_size=4, max_size=4),
)
def test_random_paths_stay_within_limits_and_workspace(pts, scale, holds) -> None:
    limits = {k: v * scale for k, v in DEFAULTS.items() if k[:5] in ("v_max", "a_max", "j_max")}
    path = [{"x": x, "y": y, "z": z, "hold": h} for (x, y, z), h in zip(pts, holds, strict=False)]
    traj = Trajectory(json.dumps(path), **limits)
    _check_limits_and_tightness(traj, limits, n_per_segment=600)
    ts = np.linspace(0.0, traj.t_end, 400)
    s = _sample(traj, ts)
    # Within rounding: a position is x0 + D s(tau) with |D| up to 30 m, so a waypoint on the
    # workspace edge is met to a few 1e-14 * 30 m (hypothesis found -1.06e-12 m at x = 0
    # after a 29.4 m move back); 1 nm is far below any physical margin.
    tol = 1e-9
    assert np.all((s["x_ref"] >= -tol) & (s["x_ref"] <= 30 + tol))
    assert np.all(np.abs(s["y_ref"]) <= 4.0 + tol)
    assert np.all((-s["z_ref"] >= 0.5 - tol) & (-s["z_ref"] <= 5.0 + tol))


# -- given times -----------------------------------------------------------------------


def test_reference_path_times_are_honoured() -> None:
    traj = Trajectory.from_path(REFERENCE_PATH)
    assert traj.arrival_times == (0.0, 1.0, 13.0, 17.0, 27.0)
    wps = json.loads(REFERENCE_PATH)
    for wp in wps:
        r = traj.evaluate(wp["t"])
        assert (r["x_ref"], r["y_ref"], r["z_ref"]) == pytest.approx((wp["x"], wp["y"], wp["z"]))
    # Rest during the dwell 13..17 s, before the start and after the end.
    for t in (-5.0, 0.5, 13.5, 16.99, 27.0, 40.0):
        r = traj.evaluate(t)
        assert all(r[_key(a, k)] == 0.0 for a in AXES for k in range(1, 5)), t
    assert traj.evaluate(-5.0)["x_ref"] == 4.0
    assert traj.evaluate(40.0)["x_ref"] == 6.0
    # Moving just after the departures.
    assert traj.evaluate(1.5)["x_ref_d1"] > 0.0
    assert traj.evaluate(17.5)["x_ref_d1"] < 0.0


def test_list_input_equals_json_input_and_mixed_times() -> None:
    path = [{"x": 3.0, "y": 0.0, "z": -2.0, "t": 2.0},
            {"x": 6.0, "y": 1.0, "z": -2.0},
            {"x": 6.0, "y": 1.0, "z": -3.0, "t": 30.0, "hold": 1.0},
            {"x": 4.0, "y": 1.0, "z": -3.0}]
    a, b = Trajectory(path), Trajectory(json.dumps(path))
    assert a.arrival_times == b.arrival_times
    assert a.arrival_times[0] == 2.0 and a.arrival_times[2] == 30.0
    # The derived arrival is the earliest within limits: 3 m along x dominates.
    assert a.arrival_times[1] == pytest.approx(2.0 + a.min_duration((3.0, 1.0, 0.0)))
    assert a.arrival_times[3] == pytest.approx(31.0 + a.min_duration((-2.0, 0.0, 0.0)))
    for t in np.linspace(0, 40, 97):
        assert a.evaluate(float(t)) == b.evaluate(float(t))
    assert a.evaluate(1.0)["x_ref"] == 3.0  # before the first waypoint's time: hold there


def test_state_is_empty() -> None:
    traj = Trajectory(REFERENCE_PATH)
    before = traj.evaluate(5.0)
    assert traj.get_state() == {}
    traj.set_state({})
    assert traj.evaluate(5.0) == before


# -- refusals --------------------------------------------------------------------------

OK = {"x": 5.0, "y": 0.0, "z": -2.0}


@pytest.mark.parametrize(
    ("path", "params", "patterns"),
    [
        ("[{\"x\": 1, ", {}, ["not valid JSON"]),
        ('{"x": 1, "y": 0, "z": -2}', {}, ["non-empty list"]),
        ("[]", {}, ["non-empty list"]),
        ([OK, {"x": 6.0, "y": 0.0}], {}, ["waypoint 1", "'z'", "missing"]),
        ([OK, {"x": 6.0, "y": 0.0, "z": -2, "speed": 1}], {}, ["waypoint 1", "'speed'"]),
        ([OK, {"x": "far", "y": 0.0, "z": -2}], {}, ["waypoint 1", "'x'", "'far'"]),
        ('[{"x": NaN, "y": 0, "z": -2}]', {}, ["waypoint 0", "'x'", "not finite"]),
        ([{**OK, "hold": -1}], {}, ["waypoint 0", "'hold'", "-1", r"\[0, inf\)"]),
        ([OK, {"x": 31.0, "y": 0.0, "z": -2.0}], {}, ["waypoint 1", "x = 31", r"\[0, 30\]"]),
        ([OK, {"x": 5.0, "y": -4.2, "z": -2.0}], {}, ["waypoint 1", "y = -4.2", r"\[-4, 4\]"]),
        ([OK, {"x": 5.0, "y": 0.0, "z": -5.5}], {}, ["waypoint 1", "5.5", r"\[0.5, 5\]"]),
        ([{"x": 5.0, "y": 0.0, "z": 0.2}], {}, ["waypoint 0", "-0.2", "l_rope_min"]),
        ([{**OK, "t": 3}, {**OK, "x": 6, "t": 3}], {}, ["waypoint 1", "t = 3", "increase"]),
        ([{**OK, "t": 3, "hold": 5}, {**OK, "t": 7}], {}, ["waypoint 1", "hold 5", r"\(8, inf\)"]),
        (REFERENCE_PATH, {"v_max_x": 1.0}, ["waypoint 2", "t = 13", "x velocity", "1.02539",
                                            r"\[0, 1\] m/s", "v_max_x"]),
        ([{**OK, "t": 0}, {**OK, "x": 6.0, "t": 4.31}], {},
         ["waypoint 1", "x acceleration", "0.504", "a_max_x", r"\[0, 0.5\]"]),
        ([{**OK, "t": 0}, {**OK, "y": 1.0, "t": 4.2}], {"a_max_y": 5.0},
         ["waypoint 1", "y jerk", "1.06", "j_max_y", r"\[0, 1\] m/s3"]),
        ([{**OK, "t": 0}, {**OK, "z": -1.0, "t": 4.0}], {}, ["waypoint 1", "z ", "_max_z"]),
    ],
    ids=["json", "not-list", "empty", "missing-key", "unknown-key", "not-number", "nan",
         "neg-hold", "x-runway", "y-bridge", "rope-long", "rope-short", "t-equal",
         "t-in-hold", "speed", "accel", "jerk", "z-limit"],
)
def test_refusals_name_waypoint_limit_and_value(path, params, patterns) -> None:
    with pytest.raises(TrajectoryError) as info:
        Trajectory(path, **params)
    for pat in patterns:
        assert info.match(pat), (pat, str(info.value))


def test_given_time_at_the_limit_is_accepted_and_just_below_refused() -> None:
    start, end = {**OK, "t": 0.0}, {**OK, "x": 8.0}
    t_min = Trajectory([start, end]).t_end
    Trajectory([start, {**end, "t": t_min}])
    with pytest.raises(TrajectoryError, match="waypoint 1"):
        Trajectory([start, {**end, "t": t_min * (1 - 1e-6)}])


@pytest.mark.parametrize(
    ("params", "pattern"),
    [({"x_min": 10.0, "x_max": 5.0}, "x_min"),
     ({"l_rope_min": 3.0, "l_rope_max": 2.0}, "l_rope_min"),
     ({"y_margin": 5.0}, "y_margin"),
     ({"v_max_x": 0.0}, "v_max_x"),
     ({"v_max": 1.0}, "unknown")],
)
def test_bad_parameters_are_refused(params, pattern) -> None:
    with pytest.raises(ParameterError, match=pattern):
        Trajectory(REFERENCE_PATH, **params)


def test_outputs_are_the_contract_names_in_order() -> None:
    expected = ["x_ref", "y_ref", "z_ref"] + [f"{a}_ref_d{k}" for a in AXES for k in range(1, 5)]
    assert list(OUTPUT_NAMES) == expected
    traj = Trajectory(REFERENCE_PATH)
    for t in (-1.0, 0.5, 7.0, 15.0, 20.0, 99.0):  # before, dwell, moving, dwell, moving, after
        assert list(traj.evaluate(t)) == expected


def test_sub_nanometre_move_is_the_same_waypoint() -> None:
    # Found by hypothesis: a subnormal displacement gave a zero duration and 1/T overflow.
    traj = Trajectory([{"x": 0.0, "y": 0.0, "z": -1.0},
                       {"x": 0.0, "y": 2.2250738585072014e-308, "z": -1.0, "hold": 1.0}])
    r = traj.evaluate(0.5)
    assert r["y_ref"] == 0.0 and r["y_ref_d4"] == 0.0
    assert all(np.isfinite(list(r.values())))


def test_waypoint_on_the_workspace_edge_is_accepted() -> None:
    # l_bridge/2 - y_margin is 3.9999999999999996 m in floating point (found by hypothesis).
    traj = Trajectory([{"x": 1.0, "y": 0.0, "z": -1.0}, {"x": 1.0, "y": 4.0, "z": -5.0}])
    assert traj.evaluate(traj.t_end)["y_ref"] == 4.0
    with pytest.raises(TrajectoryError, match="y = 4.001"):
        Trajectory([{"x": 1.0, "y": 0.0, "z": -1.0}, {"x": 1.0, "y": 4.001, "z": -1.0}])
