"""Faulty: a tiny test FMU that misbehaves on purpose from ``t_fault`` on (master tests).

Output ``y`` = ``y0`` before ``t_fault``, ``y1`` from then on when ``mode`` = 0. Other modes
at the first step ending at or after ``t_fault``:

* 1: ``do_step`` returns False (plain pythonfmu reports fmi2Discard),
* 2: ``do_step`` raises RuntimeError (plain pythonfmu reports fmi2Fatal),
* 3: ``do_step`` sleeps ``sleep_s`` s of wall time in every step (master step timeout).

Built with plain pythonfmu (no cranefmu native wrapper), so the statuses are pythonfmu's own.
"""

import ctypes as _ctypes

# pythonfmu 0.7.0 releases one reference to this module's dict that it never owned (see
# cranefmu.build); without this a second instance in one process crashes the host.
_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))

import time  # noqa: E402

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402


class Faulty(Fmi2Slave):
    """y(t + h) after doStep(t, h); faults from t_fault on according to mode."""

    author = "cranefmu tests"
    description = "source that returns False, raises or stalls on purpose"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.mode = 0.0
        self.t_fault = 1e9
        self.y0 = 0.0
        self.y1 = 1.0
        self.sleep_s = 0.0
        self.y = 0.0
        for name in ("mode", "t_fault", "y0", "y1", "sleep_s"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.y0

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        if t < self.t_fault - 1e-12:
            self.y = self.y0
            return True
        mode = int(self.mode)
        if mode == 1:
            self.log(f"Faulty: refusing the step to t = {t:.6g} s on purpose", Fmi2Status.error)
            return False
        if mode == 2:
            raise RuntimeError(f"Faulty: exception on purpose at t = {t:.6g} s")
        if mode == 3:
            time.sleep(self.sleep_s)
        self.y = self.y1
        return True
