"""CranePlant.fmu: the overhead crane plant (see :mod:`cranefmu.runtime.plant`)."""

from __future__ import annotations

from ..plant import PLANT_INPUTS, PLANT_OUTPUTS, PLANT_PARAMS, CranePlantModel
from .common import CraneFmu


class CranePlant(CraneFmu):
    """Bridge with two drives, trolley, hoist and 3-D rope pendulum; RK4 inside do_step."""

    PARAMS = PLANT_PARAMS
    INPUTS = PLANT_INPUTS
    OUTPUTS = PLANT_OUTPUTS
    DEFAULT_STEP = 1e-3
    description = ("Overhead crane plant: bridge with two drives and skew, trolley, speed-"
                   "controlled hoist, 3-D load pendulum, drive friction, sensor noise")

    def _create_model(self, params, strings):
        return CranePlantModel(**params)

    def _initial_outputs(self, inputs):
        return self.model.outputs()

    def _step(self, t, h, inputs):
        self.model.step(t, h, inputs["F_trolley"], inputs["F_bridge_right"],
                        inputs["F_bridge_left"], inputs["v_hoist_ref"])
        return self.model.outputs()
