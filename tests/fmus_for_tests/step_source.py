"""StepSource: a tiny test FMU whose output ``y`` steps from ``y0`` to ``y1`` at ``t_step``.

It can also misbehave on purpose: report an error from ``t_fail`` on, or sleep ``sleep_s``
of wall time in every step from ``t_sleep`` on (for the master's step timeout). When
``touch_file`` is set, its first step creates that file (tests wait for it before sending
Ctrl-C, so they know the run is stepping).
"""

import ctypes as _ctypes

# pythonfmu 0.7.0 releases one reference to this module's dict that it never owned (see
# cranefmu.build); without this a second instance in one process crashes the host.
_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))

import time  # noqa: E402

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402


class StepSource(Fmi2Slave):
    """Output y(t + h) after doStep(t, h): y0 before t_step, y1 from t_step on."""

    author = "cranefmu tests"
    description = "step source that can fail or stall on purpose"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y0 = 0.0
        self.y1 = 1.0
        self.t_step = 0.5
        self.t_fail = 1e9
        self.t_sleep = 1e9
        self.sleep_s = 0.0
        self.y = 0.0
        self.touch_file = ""
        self.register_variable(String("touch_file", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.tunable))
        for name in ("y0", "y1", "t_step", "t_fail", "t_sleep", "sleep_s"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.y1 if self.t_step <= 0.0 else self.y0

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        if self.touch_file:
            with open(self.touch_file, "w") as f:
                f.write(f"{t!r}\n")
            self.touch_file = ""
        if t >= self.t_fail - 1e-12:
            self.log(f"StepSource: failing on purpose at t = {t:.6g} s (t_fail = "
                     f"{self.t_fail:g} s)", Fmi2Status.error)
            return False
        if t >= self.t_sleep - 1e-12:
            time.sleep(self.sleep_s)
        self.y = self.y1 if t >= self.t_step - 1e-12 else self.y0
        return True
