"""The closed loop in-process (no FMI): trajectory, plant and controller models stepped in
the master's Gauss-Seidel order, for tuning, benchmarks and tests of the models alone.

One communication step from ``t`` to ``t + h``: the plant integrates over ``[t, t + h]``
with the commands the controller computed from the inputs valid at ``t`` (through a
:class:`~cranefmu.runtime.drive.DriveModel` per force when drives are given), then the
controller reads the measurement and the reference of ``t + h`` and computes the commands
for the next step. This is the timing of trajectory -> plant -> controller in
:func:`cranefmu.cosim.master.simulate_system` (docs/ARCHITECTURE.md, "Timing in a loop");
``delay=True`` applies the commands one step later, as Jacobi stepping does.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from ..runtime.control.controller import CONTROLLER_INPUTS, CraneController
from ..runtime.drive import DriveModel
from ..runtime.plant import CranePlantModel
from ..runtime.trajectory import Trajectory

#: Controller outputs that drive the plant, in the order of ``CranePlantModel.step``.
COMMANDS = ("F_trolley", "F_bridge_right", "F_bridge_left", "v_hoist_ref")


class ClosedLoop:
    """Plant, controller and trajectory models connected as the FMUs are.

    Attributes:
        inputs: Controller inputs (plant measurements and reference) valid at the end of
            the last step (at the start time before the first step).
        commands: The controller's outputs computed from :attr:`inputs`.
    """

    def __init__(self, plant: CranePlantModel, controller: CraneController,
                 trajectory: Trajectory, h: float = 1e-3, *,
                 drives: Mapping[str, DriveModel] | None = None, delay: bool = False) -> None:
        """Args:
            plant, controller, trajectory: The models (freshly built or restored).
            h: Communication step in s.
            drives: Command name (one of the forces of :data:`COMMANDS`) -> the drive
                model between the controller and the plant.
            delay: Apply each command one step later (Jacobi timing).
        """
        self.plant, self.controller, self.trajectory = plant, controller, trajectory
        self.h = h
        self.drives = dict(drives or {})
        self.delay = delay
        out = plant.outputs()
        self._measured = [v.name for v in CONTROLLER_INPUTS if v.name in out]
        self.inputs = self.inputs_at(0.0)
        self.commands = controller.initial_outputs(self.inputs)
        self._applied = self.commands

    def inputs_at(self, t: float) -> dict[str, float]:
        """The plant's current measurements plus the reference at time ``t`` (s)."""
        out = self.plant.outputs()
        d = {k: out[k] for k in self._measured}
        d.update(self.trajectory.evaluate(t))
        return d

    def step(self, t: float) -> None:
        """One communication step from ``t`` to ``t + h`` (module docstring)."""
        h = self.h
        act = self._applied if self.delay else self.commands
        u = [self.drives[k].step(t, h, act[k]) if k in self.drives else act[k]
             for k in COMMANDS]
        self.plant.step(t, h, *u)
        self.inputs = self.inputs_at(t + h)
        self._applied = self.commands
        self.commands = self.controller.step(t, h, self.inputs)

    def run(self, n_steps: int) -> Iterator[float]:
        """Take ``n_steps`` steps from 0; after each, yield its start time ``t = k h`` (s)."""
        for k in range(n_steps):
            t = k * self.h  # not accumulated, as in the master
            self.step(t)
            yield t
