"""Trajectory planner: waypoints -> C4-continuous load reference (position and 4 derivatives).

The path is a list of waypoints ``{"x", "y", "z", optional "t", optional "hold"}`` (load
position in the contract frame in m, ``z`` negative below the trolley; arrival time and
dwell in s). Between the departure from waypoint ``i`` (its arrival time plus its hold) and
the arrival at waypoint ``i + 1`` the load moves rest-to-rest along the straight line with
one time law for all three axes::

    p(t) = p_i + D s(tau),   D = p_{i+1} - p_i,   tau = (t - t_dep,i) / T,
    s(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 + 70 tau^9,

the degree-9 polynomial with ``s(0) = 0``, ``s(1) = 1`` and ``s^(k)(0) = s^(k)(1) = 0`` for
``k = 1..4``. Every derivative up to order four is therefore zero at the waypoints and the
reference is C4-continuous, which the controller's inverse dynamics needs (the linearised
flat-output relation ``F_k = (m_k + m_l) y_l'' + m_k (l_s/g) y_l'''' + F_r``: the paper's
eq. (24) with its typo corrected, see :mod:`.control.feedforward`).

The peak of ``|p_a^(k)|`` on a segment is ``c_k |D_a| / T^k`` with ``c_k = max |s^(k)|`` on
``[0, 1]`` (``c_1 = 315/128``, ``c_2 ≈ 9.372``, ``c_3 = 78.75``, ``c_4 ≈ 622.5``), so the
shortest duration respecting speed ``v``, acceleration ``a`` and jerk ``j`` limits on every
axis is exactly::

    T_min = max_a max( c_1 |D_a| / v_a, (c_2 |D_a| / a_a)^(1/2), (c_3 |D_a| / j_a)^(1/3) ).

``s`` is monotone (``s' = 630 tau^4 (1 - tau)^4 >= 0``), so each axis stays between its two
waypoint values: checking the waypoints against the (box-shaped) workspace checks the path.
"""

from __future__ import annotations

import json
import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ParameterError, TrajectoryError
from .params import ParamSpec, VarSpec, validate

AXES: tuple[str, ...] = ("x", "y", "z")
#: Highest derivative order delivered.
ORDER = 4

TRAJECTORY_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("v_max_x", 1.2, "m/s", "speed limit of the load along x (bridge travel)",
              0.0, 10.0, min_open=True),
    ParamSpec("v_max_y", 1.0, "m/s", "speed limit of the load along y (trolley travel)",
              0.0, 10.0, min_open=True),
    ParamSpec("v_max_z", 0.5, "m/s", "speed limit of the load along z (hoist)",
              0.0, 10.0, min_open=True),
    ParamSpec("a_max_x", 0.5, "m/s2", "acceleration limit of the load along x",
              0.0, 20.0, min_open=True),
    ParamSpec("a_max_y", 0.5, "m/s2", "acceleration limit of the load along y",
              0.0, 20.0, min_open=True),
    ParamSpec("a_max_z", 0.3, "m/s2", "acceleration limit of the load along z",
              0.0, 20.0, min_open=True),
    ParamSpec("j_max_x", 1.0, "m/s3", "jerk limit of the load along x",
              0.0, 100.0, min_open=True),
    ParamSpec("j_max_y", 1.0, "m/s3", "jerk limit of the load along y",
              0.0, 100.0, min_open=True),
    ParamSpec("j_max_z", 0.6, "m/s3", "jerk limit of the load along z",
              0.0, 100.0, min_open=True),
    ParamSpec("x_min", 0.0, "m", "runway start: smallest load x", -1e4, 1e4),
    ParamSpec("x_max", 30.0, "m", "runway end: largest load x", -1e4, 1e4),
    ParamSpec("l_bridge", 8.7, "m", "bridge span (trolley range is ±l_bridge/2)",
              0.0, 100.0, min_open=True),
    ParamSpec("y_margin", 0.35, "m",
              "clearance kept from the bridge ends: |y| <= l_bridge/2 - y_margin", 0.0, 50.0),
    ParamSpec("l_rope_min", 0.5, "m", "shortest rope length: -z >= l_rope_min", 0.0, 100.0,
              min_open=True),
    ParamSpec("l_rope_max", 5.0, "m", "longest rope length: -z <= l_rope_max", 0.0, 100.0,
              min_open=True),
)

TRAJECTORY_INPUTS: tuple[VarSpec, ...] = ()

_DERIV_UNITS = ("m", "m/s", "m/s2", "m/s3", "m/s4")
_DERIV_WORDS = ("position", "velocity", "acceleration", "jerk", "snap")


def _output_names() -> tuple[str, ...]:
    names = [f"{a}_ref" for a in AXES]
    names += [f"{a}_ref_d{k}" for a in AXES for k in range(1, ORDER + 1)]
    return tuple(names)


#: Output names in contract order: x_ref, y_ref, z_ref, x_ref_d1 … x_ref_d4, …, z_ref_d4.
OUTPUT_NAMES: tuple[str, ...] = _output_names()

TRAJECTORY_OUTPUTS: tuple[VarSpec, ...] = tuple(
    VarSpec(f"{a}_ref", "m", f"desired load {a} position") for a in AXES
) + tuple(
    VarSpec(f"{a}_ref_d{k}", _DERIV_UNITS[k], f"derivative {k} ({_DERIV_WORDS[k]}) of {a}_ref")
    for a in AXES for k in range(1, ORDER + 1)
)

#: The shared reference scenario (the paper's Fig. 3), the FMU's default ``path``.
REFERENCE_PATH: str = json.dumps([
    {"t": 0, "x": 4.0, "y": -2.0, "z": -3.5},
    {"t": 1, "x": 4.0, "y": -2.0, "z": -3.5},
    {"t": 13, "x": 9.0, "y": 2.0, "z": -1.5},
    {"t": 17, "x": 9.0, "y": 2.0, "z": -1.5},
    {"t": 27, "x": 6.0, "y": 0.0, "z": -2.5},
])

# -- the time law ------------------------------------------------------------------------

#: Coefficients of s(tau) in ascending powers, tau^0 … tau^9.
_S_COEFFS: tuple[float, ...] = (0, 0, 0, 0, 0, 126.0, -420.0, 540.0, -315.0, 70.0)


def _derivative_coeffs(coeffs: Sequence[float], k: int) -> list[float]:
    """Ascending coefficients of the k-th derivative of a polynomial."""
    c = list(coeffs)
    for _ in range(k):
        c = [n * c[n] for n in range(1, len(c))]
    return c


#: Descending coefficients of s^(k), k = 0..4, ready for Horner's scheme.
_S_HORNER: tuple[tuple[float, ...], ...] = tuple(
    tuple(reversed(_derivative_coeffs(_S_COEFFS, k))) for k in range(ORDER + 1)
)


def _peak_abs_derivative(k: int) -> float:
    """``c_k = max |s^(k)(tau)|`` on ``[0, 1]`` (extrema at roots of s^(k+1) or the ends)."""
    d = np.array(_derivative_coeffs(_S_COEFFS, k))
    roots = np.polynomial.polynomial.polyroots(_derivative_coeffs(_S_COEFFS, k + 1))
    cand = [0.0, 1.0] + [r.real for r in roots if abs(r.imag) < 1e-9 and 0.0 <= r.real <= 1.0]
    return float(max(abs(np.polynomial.polynomial.polyval(c, d)) for c in cand))


#: ``c_k`` for k = 0..4 (index 0 is 1: the position moves by exactly D).
PEAK_FACTORS: tuple[float, ...] = tuple(_peak_abs_derivative(k) for k in range(ORDER + 1))

#: Relative slack on limits so that a duration computed from a limit passes its own check.
_LIMIT_RTOL = 1e-9


def _horner(c: tuple[float, ...], x: float) -> float:
    acc: float = 0.0  # a C double in the compiled build (src/cranefmu/build/compile.py)
    for a in c:
        acc = acc * x + a
    return acc


# -- path parsing ------------------------------------------------------------------------

_WAYPOINT_KEYS = {"x", "y", "z", "t", "hold"}


#: Moves shorter than this (m) on every axis are treated as no move.
MOTION_EPS = 1e-9


@dataclass(frozen=True)
class Waypoint:
    """One resolved waypoint.

    Attributes:
        x, y, z: Load position in m (contract frame).
        t: Arrival time in s (given or derived from the limits).
        hold: Dwell after arrival in s.
        t_given: Whether the path gave the arrival time.
    """

    x: float
    y: float
    z: float
    t: float
    hold: float
    t_given: bool

    @property
    def t_depart(self) -> float:
        """Time the load leaves this waypoint, s."""
        return self.t + self.hold


def _number(i: int, key: str, value: Any, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TrajectoryError(
            f"path waypoint {i}: '{key}' = {value!r} is not a number (expected a finite "
            f"value in {unit})"
        )
    v = float(value)
    if not math.isfinite(v):
        raise TrajectoryError(f"path waypoint {i}: '{key}' = {v!r} {unit} is not finite")
    return v


def parse_path(path: str | Sequence[Mapping[str, Any]]) -> list[dict[str, float | None]]:
    """Parse a path (JSON text or a list of dicts) into checked raw waypoints.

    Args:
        path: JSON list (or Python list) of ``{"x", "y", "z"[, "t"][, "hold"]}``; x, y, z in
            m, t and hold in s.

    Returns:
        One dict per waypoint with float ``x, y, z, hold`` and ``t`` (float or None).

    Raises:
        TrajectoryError: Malformed JSON, not a non-empty list, unknown or missing keys,
            values that are not finite numbers, a negative hold.
    """
    if isinstance(path, str):
        try:
            data = json.loads(path)
        except json.JSONDecodeError as exc:
            raise TrajectoryError(
                f"path is not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno}); "
                'expected a list like [{"x": 4, "y": -2, "z": -3.5, "t": 0}, ...]'
            ) from None
    else:
        data = path
    if isinstance(data, (str, bytes)) or not isinstance(data, Sequence) or len(data) == 0:
        raise TrajectoryError(
            f"path must be a non-empty list of waypoints, got {type(data).__name__} "
            f"{str(data)[:60]!r}"
        )
    out: list[dict[str, float | None]] = []
    for i, wp in enumerate(data):
        if not isinstance(wp, Mapping):
            raise TrajectoryError(
                f"path waypoint {i}: {wp!r} is not an object with keys x, y, z[, t][, hold]"
            )
        unknown = sorted(set(wp) - _WAYPOINT_KEYS)
        if unknown:
            raise TrajectoryError(
                f"path waypoint {i}: unknown key(s) {', '.join(map(repr, unknown))}; "
                "allowed keys: x, y, z, t, hold"
            )
        missing = [k for k in AXES if k not in wp]
        if missing:
            raise TrajectoryError(
                f"path waypoint {i}: missing key(s) {', '.join(map(repr, missing))}; "
                "every waypoint needs x, y, z (m)"
            )
        raw: dict[str, float | None] = {a: _number(i, a, wp[a], "m") for a in AXES}
        raw["t"] = _number(i, "t", wp["t"], "s") if wp.get("t") is not None else None
        hold = _number(i, "hold", wp.get("hold", 0.0), "s")
        if hold < 0.0:
            raise TrajectoryError(
                f"path waypoint {i}: 'hold' = {hold:g} s is outside the allowed range [0, inf) s"
            )
        raw["hold"] = hold
        out.append(raw)
    return out


# -- the planner -------------------------------------------------------------------------


class Trajectory:
    """Validated load trajectory through waypoints, C4-continuous (see the module docstring).

    Args:
        path: Waypoints as JSON text or a list of dicts (see :func:`parse_path`).
        **params: Values for :data:`TRAJECTORY_PARAMS` (SI units); others keep defaults.

    Raises:
        ParameterError: A parameter out of range, or inconsistent ones (``x_min >= x_max``,
            ``l_rope_min >= l_rope_max``, ``y_margin >= l_bridge/2``).
        TrajectoryError: A malformed path, a waypoint outside the workspace, arrival times
            not increasing, or a given arrival time that breaks a speed/acceleration/jerk
            limit. Messages name the waypoint index (0-based), the coordinate or limit, the
            value and the allowed range.
    """

    def __init__(self, path: str | Sequence[Mapping[str, Any]], **params: float) -> None:
        p = validate(TRAJECTORY_PARAMS, params, owner="CraneTrajectory")
        self._check_param_consistency(p)
        self.params = p
        #: limits[k-1][axis] for derivative order k = 1 (speed), 2 (accel.), 3 (jerk).
        self._limits = tuple(
            {a: p[f"{pre}_max_{a}"] for a in AXES} for pre in ("v", "a", "j")
        )
        raw = parse_path(path)
        for i, wp in enumerate(raw):
            self._check_workspace(i, wp)
        self.waypoints: tuple[Waypoint, ...] = self._resolve_times(raw)
        # Segments with motion as (t_dep, 1/T, p_start, per-axis (D, D/T, ..., D/T^4)); a
        # waypoint equal to its predecessor only adds a dwell.
        segs = []
        rest = []
        for a_wp, b_wp in zip(self.waypoints[:-1], self.waypoints[1:], strict=True):
            d = tuple(getattr(b_wp, a) - getattr(a_wp, a) for a in AXES)
            if any(d):
                T = b_wp.t - a_wp.t_depart
                segs.append((a_wp.t_depart, 1.0 / T, tuple(getattr(a_wp, a) for a in AXES),
                             tuple(tuple(dj / T**n for n in range(ORDER + 1)) for dj in d)))
                # At rest the waypoint itself, not p_start + D (which may differ by rounding).
                rest.append(self._rest(tuple(getattr(b_wp, a) for a in AXES)))
        self._segments = tuple(segs)
        self._starts = [s[0] for s in segs]
        self._rest_first = self._rest(tuple(getattr(self.waypoints[0], a) for a in AXES))
        self._rest_at = tuple(rest)

    @classmethod
    def from_path(cls, path_json: str | Sequence[Mapping[str, Any]],
                  **params: float) -> Trajectory:
        """Build a validated trajectory from the FMU's ``path`` string (or a list)."""
        return cls(path_json, **params)

    # -- checks -------------------------------------------------------------------------

    @staticmethod
    def _check_param_consistency(p: Mapping[str, float]) -> None:
        if not p["x_min"] < p["x_max"]:
            raise ParameterError(
                f"parameters 'x_min' = {p['x_min']:g} m and 'x_max' = {p['x_max']:g} m: "
                "the runway needs x_min < x_max"
            )
        if not p["l_rope_min"] < p["l_rope_max"]:
            raise ParameterError(
                f"parameters 'l_rope_min' = {p['l_rope_min']:g} m and 'l_rope_max' = "
                f"{p['l_rope_max']:g} m: need l_rope_min < l_rope_max"
            )
        if not p["y_margin"] < p["l_bridge"] / 2:
            raise ParameterError(
                f"parameter 'y_margin' = {p['y_margin']:g} m is outside the allowed range "
                f"[0, {p['l_bridge'] / 2:g}) m (half of l_bridge = {p['l_bridge']:g} m)"
            )

    def _check_workspace(self, i: int, wp: Mapping[str, float | None]) -> None:
        p = self.params
        x, y, z = (float(wp[a]) for a in AXES)  # type: ignore[arg-type]
        # Bounds get MOTION_EPS of slack: l_bridge/2 - y_margin is 3.9999999999999996 m for
        # the defaults, and a waypoint at y = 4.0 m must not be refused for round-off.
        eps = MOTION_EPS
        if not p["x_min"] - eps <= x <= p["x_max"] + eps:
            raise TrajectoryError(
                f"path waypoint {i}: x = {x:g} m is outside the runway [{p['x_min']:g}, "
                f"{p['x_max']:g}] m (x_min, x_max)"
            )
        y_lim = p["l_bridge"] / 2 - p["y_margin"]
        if abs(y) > y_lim + eps:
            raise TrajectoryError(
                f"path waypoint {i}: y = {y:g} m is outside [{-y_lim:g}, {y_lim:g}] m "
                f"(±(l_bridge/2 - y_margin), l_bridge = {p['l_bridge']:g} m, "
                f"y_margin = {p['y_margin']:g} m)"
            )
        if not p["l_rope_min"] - eps <= -z <= p["l_rope_max"] + eps:
            raise TrajectoryError(
                f"path waypoint {i}: z = {z:g} m means rope length -z = {-z:g} m, outside "
                f"[{p['l_rope_min']:g}, {p['l_rope_max']:g}] m (l_rope_min, l_rope_max); "
                "z is negative below the trolley"
            )

    def min_duration(self, delta: Sequence[float]) -> float:
        """Shortest rest-to-rest duration (s) for displacement ``delta`` (m per axis x, y, z).

        ``T_min = max_a max_k (c_k |D_a| / L_{a,k})^(1/k)`` over speed, acceleration and jerk.
        """
        t_min = 0.0
        for k, lim in enumerate(self._limits, start=1):
            for a, d in zip(AXES, delta, strict=True):
                t_min = max(t_min, (PEAK_FACTORS[k] * abs(d) / lim[a]) ** (1.0 / k))
        return t_min

    def _resolve_times(self, raw: list[dict[str, float | None]]) -> tuple[Waypoint, ...]:
        out: list[Waypoint] = []
        for i, wp in enumerate(raw):
            x, y, z = (float(wp[a]) for a in AXES)  # type: ignore[arg-type]
            hold = float(wp["hold"])  # type: ignore[arg-type]
            t_given = wp["t"]
            if i == 0:
                t = 0.0 if t_given is None else float(t_given)
                out.append(Waypoint(x, y, z, t, hold, t_given is not None))
                continue
            prev = out[-1]
            if max(abs(x - prev.x), abs(y - prev.y), abs(z - prev.z)) <= MOTION_EPS:
                # A sub-nanometre move would get a vanishing duration and an overflowing
                # D/T^4: it is the same waypoint.
                x, y, z = prev.x, prev.y, prev.z
            delta = (x - prev.x, y - prev.y, z - prev.z)
            t_min = self.min_duration(delta)
            if t_given is None:
                t = prev.t_depart + t_min
            else:
                t = float(t_given)
                if not t > prev.t_depart:
                    dwell = f" plus its hold {prev.hold:g} s" if prev.hold else ""
                    raise TrajectoryError(
                        f"path waypoint {i}: arrival t = {t:g} s is not after the departure "
                        f"from waypoint {i - 1} at {prev.t_depart:g} s (its arrival "
                        f"{prev.t:g} s{dwell}); times must increase: allowed range "
                        f"({prev.t_depart:g}, inf) s"
                    )
                self._check_given_duration(i, prev, delta, t, t_min)
            out.append(Waypoint(x, y, z, t, hold, t_given is not None))
        return tuple(out)

    def _check_given_duration(self, i: int, prev: Waypoint, delta: Sequence[float],
                              t: float, t_min: float) -> None:
        T = t - prev.t_depart
        for k, lim in enumerate(self._limits, start=1):
            for a, d in zip(AXES, delta, strict=True):
                peak = PEAK_FACTORS[k] * abs(d) / T**k
                if peak > lim[a] * (1.0 + _LIMIT_RTOL):
                    name = f"{'vaj'[k - 1]}_max_{a}"
                    unit = _DERIV_UNITS[k]
                    raise TrajectoryError(
                        f"path waypoint {i}: arrival t = {t:g} s makes the segment from "
                        f"waypoint {i - 1} reach |{a} {_DERIV_WORDS[k]}| = {peak:.6g} {unit}, "
                        f"outside the allowed range [0, {lim[a]:g}] {unit} ({name}); the "
                        f"earliest arrival within all limits is t = {prev.t_depart + t_min:.6g} s"
                    )

    # -- evaluation ---------------------------------------------------------------------

    @staticmethod
    def _rest(pos: Sequence[float]) -> dict[str, float]:
        out = dict.fromkeys(OUTPUT_NAMES, 0.0)
        for a, v in zip(AXES, pos, strict=True):
            out[f"{a}_ref"] = float(v)
        return out

    @property
    def t_end(self) -> float:
        """Arrival time at the last waypoint, s (the reference is constant afterwards)."""
        return self.waypoints[-1].t

    @property
    def arrival_times(self) -> tuple[float, ...]:
        """Arrival time at every waypoint, s (given or derived)."""
        return tuple(w.t for w in self.waypoints)

    def evaluate(self, t: float) -> dict[str, float]:
        """Reference at time ``t`` (s): ``x_ref, y_ref, z_ref`` (m) and ``*_ref_dk`` (m/s^k).

        ``p_a^(k)(t) = D_a s^(k)(tau) / T^k`` on a moving segment; at rest (before the first
        departure, during holds, after the last arrival) the position with zero derivatives.
        """
        k = bisect_right(self._starts, t) - 1
        if k < 0:
            return dict(self._rest_first)
        t0, inv_T, (x0, y0, z0), (cx, cy, cz) = self._segments[k]
        tau: float = (t - t0) * inv_T
        if tau >= 1.0:
            return dict(self._rest_at[k])
        s0, s1, s2, s3, s4 = (_horner(c, tau) for c in _S_HORNER)
        return {
            "x_ref": x0 + cx[0] * s0, "y_ref": y0 + cy[0] * s0, "z_ref": z0 + cz[0] * s0,
            "x_ref_d1": cx[1] * s1, "x_ref_d2": cx[2] * s2,
            "x_ref_d3": cx[3] * s3, "x_ref_d4": cx[4] * s4,
            "y_ref_d1": cy[1] * s1, "y_ref_d2": cy[2] * s2,
            "y_ref_d3": cy[3] * s3, "y_ref_d4": cy[4] * s4,
            "z_ref_d1": cz[1] * s1, "z_ref_d2": cz[2] * s2,
            "z_ref_d3": cz[3] * s3, "z_ref_d4": cz[4] * s4,
        }

    # -- state (the planner is a pure function of time) -------------------------------

    def get_state(self) -> dict[str, Any]:
        """Hidden state: none (the reference is a pure function of time)."""
        return {}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`get_state`'s result (nothing to restore)."""
