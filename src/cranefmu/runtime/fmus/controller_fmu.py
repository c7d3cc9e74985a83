"""CraneController.fmu: the gain-scheduled IDA-PBC controller.

A thin wrapper of :class:`cranefmu.runtime.control.controller.CraneController`.
"""

from __future__ import annotations

from ..control.controller import (
    CONTROLLER_INPUTS,
    CONTROLLER_OUTPUTS,
    CONTROLLER_PARAMS,
)
from ..control.controller import CraneController as ControllerModel
from .common import CraneFmu


class CraneController(CraneFmu):
    """Controller: plant measurements and load reference in, drive commands out."""

    PARAMS = CONTROLLER_PARAMS
    INPUTS = CONTROLLER_INPUTS
    OUTPUTS = CONTROLLER_OUTPUTS
    DEFAULT_STEP = 1e-3
    DEFAULT_STOP = 32.0
    description = ("Gain-scheduled IDA-PBC trajectory controller of an overhead crane "
                   "(feedforward, disturbance observers, bridge synchronisation, hoist)")

    def _create_model(self, params, strings):
        return ControllerModel(**params)

    def _initial_outputs(self, inputs):
        return self.model.initial_outputs(inputs, self._time)

    def _step(self, t, h, inputs):
        return self.model.step(t, h, inputs)
