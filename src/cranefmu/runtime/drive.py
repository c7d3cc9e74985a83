"""A drive model standing in for a vendor's drive FMU: force command in, force out.

Dynamics (per communication step, exact for a constant command over the step)::

    T_drive dF/dt = F_cmd - F,   F_cmd = sat(F_ref, ±F_max),   |dF/dt| <= dF_max

The rate limit is applied to the change the lag would make over the step, so the
model is exact for the lag alone and conservative when the rate limit is active.

Dead time ``T_dead``: the lag sees the command delayed, ``F_cmd(t) = sat(F_ref(t − T_dead))``,
with ``F_ref`` held over each communication step (as a master delivers it) and ``F0`` as
the command before the start. A delay line keeps the commands of the last ``T_dead``
seconds with their start times; a step is split where the delayed command changes and
each piece is advanced exactly, so the dead time is exact also when it is not a multiple
of the step (and bit for bit a shift by whole steps when it is). The line is part of the
FMU state.
"""

from __future__ import annotations

import math

from .errors import InputError
from .params import ParamSpec, VarSpec, validate

DRIVE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("T_drive", 0.01, "s", "time constant of the drive's force response (first-order lag)",
              0.0, 10.0),
    ParamSpec("dF_max", 2.0e5, "N/s", "rate limit of the drive force", 0.0, 1e9, min_open=True),
    ParamSpec("F_max", 4.0e4, "N", "saturation of the drive force (symmetric)", 0.0, 1e7,
              min_open=True),
    ParamSpec("F0", 0.0, "N", "drive force at the start", -1e7, 1e7),
    ParamSpec("T_dead", 0.0, "s", "dead time of the drive (command to force), in addition to "
              "its lag; 0 = none", 0.0, 1.0),
)
DRIVE_INPUTS: tuple[VarSpec, ...] = (VarSpec("F_ref", "N", "force command"),)
DRIVE_OUTPUTS: tuple[VarSpec, ...] = (VarSpec("F", "N", "force delivered by the drive"),)

#: Commands beyond this magnitude are not a drive command but a broken signal.
F_REF_ABS_LIMIT = 1e8
#: Two times closer than this are the same instant [s].
_T_EPS = 1e-12


class DriveModel:
    """First-order drive with rate limit and saturation.

    Args:
        **params: Values for :data:`DRIVE_PARAMS` (SI units); others keep their defaults.
    """

    def __init__(self, **params: float) -> None:
        p = validate(DRIVE_PARAMS, params, owner="Drive")
        self.T_drive = p["T_drive"]
        self.dF_max = p["dF_max"]
        self.F_max = p["F_max"]
        self.F = max(-self.F_max, min(self.F_max, p["F0"]))
        self.T_dead = p["T_dead"]
        #: Delay line: [start time, command] of the commands still to come out, oldest
        #: first; the first entry's command holds since before the start.
        self._line: list[list[float]] = [[-math.inf, p["F0"]]]

    def step(self, t: float, h: float, F_ref: float) -> float:
        """Advance from ``t`` to ``t + h`` s with command ``F_ref`` N; return the force in N."""
        if not math.isfinite(F_ref) or abs(F_ref) > F_REF_ABS_LIMIT:
            raise InputError(
                f"input 'F_ref' = {F_ref!r} N at t = {t:.6g} s is outside [-{F_REF_ABS_LIMIT:g}, "
                f"{F_REF_ABS_LIMIT:g}] N"
            )
        if self.T_dead <= 0.0:
            self._advance(h, F_ref)
            return self.F
        line = self._line
        line.append([t, F_ref])
        a, b = t - self.T_dead, t + h - self.T_dead
        # Drop commands that ended before this step's delayed window.
        while len(line) > 1 and line[1][0] <= a + _T_EPS:
            line.pop(0)
        pieces = []
        start = a
        for i, (_, cmd) in enumerate(line):
            end = min(line[i + 1][0] if i + 1 < len(line) else math.inf, b)
            if end - start > _T_EPS:
                pieces.append((end - start, cmd))
                start = end
            if end >= b:
                break
        if len(pieces) == 1:  # one command over the whole step: its length is h exactly
            pieces = [(h, pieces[0][1])]
        for dt, cmd in pieces:
            self._advance(dt, cmd)
        return self.F

    def _advance(self, h: float, F_ref: float) -> None:
        """Lag, rate limit and saturation over ``h`` s with the command held."""
        # float annotations: C doubles in the compiled build (src/cranefmu/build/compile.py).
        cmd: float = max(-self.F_max, min(self.F_max, F_ref))
        delta: float
        if self.T_drive > 0.0:
            delta = (cmd - self.F) * (1.0 - math.exp(-h / self.T_drive))
        else:
            delta = cmd - self.F
        lim = self.dF_max * h
        self.F += max(-lim, min(lim, delta))

    def get_state(self) -> dict[str, object]:
        """Hidden state as plain JSON-able values (the force and the delay line)."""
        return {"F": self.F, "line": [[t if math.isfinite(t) else None, c]
                                      for t, c in self._line]}

    def set_state(self, state: dict[str, object]) -> None:
        """Restore what :meth:`get_state` returned."""
        self.F = float(state["F"])  # type: ignore[arg-type]
        self._line = [[-math.inf if t is None else float(t), float(c)]
                      for t, c in state.get("line", [[None, 0.0]])]  # type: ignore[union-attr]
