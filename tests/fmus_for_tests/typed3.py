"""Typed3: an FMI 3.0 test FMU (plain pythonfmu3) with Boolean and Int32 ports.

``nb = not b``, ``j = 2 i + 1``, ``y = i + (1 if b else 0)``, computed in doStep.
"""

from pythonfmu3 import Boolean, Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, Int32


class Typed3(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "cranefmu tests"
        self.time = 0.0
        self.b = False
        self.i = 0
        self.nb = True
        self.j = 1
        self.y = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Boolean("b", causality=Fmi3Causality.input,
                                       variability=Fmi3Variability.discrete, start=False))
        self.register_variable(Int32("i", causality=Fmi3Causality.input,
                                     variability=Fmi3Variability.discrete, start=0))
        self.register_variable(Boolean("nb", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.discrete))
        self.register_variable(Int32("j", causality=Fmi3Causality.output,
                                     variability=Fmi3Variability.discrete))
        self.register_variable(Float64("y", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.continuous))

    def do_step(self, current_time, step_size):
        self.nb = not self.b
        self.j = 2 * self.i + 1
        self.y = self.i + (1.0 if self.b else 0.0)
        self.time = current_time + step_size
        return True
