"""A drive model standing in for a vendor's drive FMU: force command in, force out.

Dynamics (per communication step, exact for a constant command over the step)::

    T_drive dF/dt = F_cmd - F,   F_cmd = sat(F_ref, ±F_max),   |dF/dt| <= dF_max

The rate limit is applied to the change the lag would make over the step, so the
model is exact for the lag alone and conservative when the rate limit is active.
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
)
DRIVE_INPUTS: tuple[VarSpec, ...] = (VarSpec("F_ref", "N", "force command"),)
DRIVE_OUTPUTS: tuple[VarSpec, ...] = (VarSpec("F", "N", "force delivered by the drive"),)

#: Commands beyond this magnitude are not a drive command but a broken signal.
F_REF_ABS_LIMIT = 1e8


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

    def step(self, t: float, h: float, F_ref: float) -> float:
        """Advance from ``t`` to ``t + h`` s with command ``F_ref`` N; return the force in N."""
        if not math.isfinite(F_ref) or abs(F_ref) > F_REF_ABS_LIMIT:
            raise InputError(
                f"input 'F_ref' = {F_ref!r} N at t = {t:.6g} s is outside [-{F_REF_ABS_LIMIT:g}, "
                f"{F_REF_ABS_LIMIT:g}] N"
            )
        cmd = max(-self.F_max, min(self.F_max, F_ref))
        if self.T_drive > 0.0:
            delta = (cmd - self.F) * (1.0 - math.exp(-h / self.T_drive))
        else:
            delta = cmd - self.F
        lim = self.dF_max * h
        self.F += max(-lim, min(lim, delta))
        return self.F

    def get_state(self) -> dict[str, float]:
        """Hidden state as plain JSON-able values."""
        return {"F": self.F}

    def set_state(self, state: dict[str, float]) -> None:
        """Restore what :meth:`get_state` returned."""
        self.F = float(state["F"])
