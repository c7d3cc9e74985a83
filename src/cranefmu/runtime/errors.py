"""Exceptions shared by the physics, the controller, the FMUs and the master.

Every message names the offending variable, its value and what was allowed, so that an
FMU can pass it on verbatim in its log and a user can act on it.
"""

from __future__ import annotations


class CraneError(Exception):
    """Base class of every error cranefmu raises on purpose."""


class ParameterError(CraneError, ValueError):
    """A parameter is unknown, not a finite number, or outside its physical range."""


class DesignConditionError(ParameterError):
    """Controller design parameters break an IDA-PBC design condition (paper eqs. 14-21)."""


class InputError(CraneError, ValueError):
    """An input is NaN/inf or far outside physics at simulation time ``t``."""


class WorkspaceLimitError(CraneError):
    """The crane left its workspace (end stop, rope length, skew) at simulation time ``t``."""


class TrajectoryError(CraneError, ValueError):
    """A planned path leaves the workspace or breaks a speed/acceleration/jerk limit."""
