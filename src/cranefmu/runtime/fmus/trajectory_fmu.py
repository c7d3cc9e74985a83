"""CraneTrajectory.fmu: the load reference from waypoints (:mod:`cranefmu.runtime.trajectory`)."""

from __future__ import annotations

from ..trajectory import (
    REFERENCE_PATH,
    TRAJECTORY_INPUTS,
    TRAJECTORY_OUTPUTS,
    TRAJECTORY_PARAMS,
    Trajectory,
)
from .common import CraneFmu, StringParam


class CraneTrajectory(CraneFmu):
    """Source FMU: outputs ``x_ref … z_ref_d4`` (m, m/s, m/s2, m/s3, m/s4); no inputs.

    ``do_step(t, h)`` publishes the reference of ``t + h``, so a controller stepped after it
    reads the reference and the plant measurement of the same instant.
    """

    PARAMS = TRAJECTORY_PARAMS
    STRING_PARAMS = (
        StringParam(
            "path", REFERENCE_PATH,
            'load waypoints as JSON: [{"x": m, "y": m, "z": m (negative below the trolley), '
            '"t": arrival s (optional), "hold": dwell s (optional)}, ...]',
        ),
    )
    INPUTS = TRAJECTORY_INPUTS
    OUTPUTS = TRAJECTORY_OUTPUTS
    DEFAULT_STOP = 32.0
    description = "C4-continuous load reference through waypoints with speed/accel./jerk limits"

    def _create_model(self, params, strings):
        return Trajectory.from_path(strings["path"], **params)

    def _initial_outputs(self, inputs):
        return self.model.evaluate(self._time)

    def _step(self, t, h, inputs):
        return self.model.evaluate(t + h)
