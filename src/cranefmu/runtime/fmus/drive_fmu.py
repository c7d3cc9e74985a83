"""Drive.fmu: a stand-in for a vendor drive model (see :mod:`cranefmu.runtime.drive`)."""

from __future__ import annotations

from ..drive import DRIVE_INPUTS, DRIVE_OUTPUTS, DRIVE_PARAMS, DriveModel
from .common import CraneFmu


class Drive(CraneFmu):
    """One drive: ``F_ref`` (N) in, ``F`` (N) out; lag, rate limit, saturation."""

    PARAMS = DRIVE_PARAMS
    INPUTS = DRIVE_INPUTS
    OUTPUTS = DRIVE_OUTPUTS
    description = "Drive with first-order lag, rate limit and saturation (vendor stand-in)"

    def _create_model(self, params, strings):
        return DriveModel(**params)

    def _initial_outputs(self, inputs):
        return {"F": self.model.F}

    def _step(self, t, h, inputs):
        return {"F": self.model.step(t, h, inputs["F_ref"])}
