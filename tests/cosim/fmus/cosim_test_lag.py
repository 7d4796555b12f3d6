"""Test FMU: scalar linear system y' = a·y + b·u integrated exactly under zero-order hold."""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial

PARAMETER = Fmi2Causality.parameter


class CosimTestLag(Fmi2Slave):
    """y(t + h) = e^{ah} y(t) + (e^{ah} − 1)/a · b u (exact for u constant over the step)."""

    author = "neurofmu tests"
    description = "first-order linear system for the co-simulation master tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a = -1.0
        self.b = 1.0
        self.y0 = 0.0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("a", causality=PARAMETER, variability=Fmi2Variability.tunable))
        self.register_variable(Real("b", causality=PARAMETER, variability=Fmi2Variability.tunable))
        self.register_variable(Real("y0", causality=PARAMETER, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def exit_initialization_mode(self):
        self.y = self.y0
        return True

    def do_step(self, current_time, step_size):
        try:
            e = math.exp(self.a * step_size)
            gain = (e - 1.0) / self.a if self.a != 0.0 else step_size
            self.y = e * self.y + gain * self.b * self.u
        except OverflowError:
            self.y = math.inf
        return True
