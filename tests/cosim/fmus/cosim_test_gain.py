"""Test FMU: sampled-data proportional controller u = k·(r − y), held over each step."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

PARAMETER = Fmi2Causality.parameter


class CosimTestGain(Fmi2Slave):
    """At doStep(t, h) the output becomes k·(r(t) − y(t)) and stays so over [t, t + h]."""

    author = "neurofmu tests"
    description = "sampled-data gain for the co-simulation master tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.r = 0.0
        self.y = 0.0
        self.u = 0.0
        self.register_variable(Real("k", causality=PARAMETER, variability=Fmi2Variability.tunable))
        self.register_variable(Real("r", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.input))
        self.register_variable(Real("u", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def exit_initialization_mode(self):
        self.u = self.k * (self.r - self.y)
        return True

    def do_step(self, current_time, step_size):
        if self.k < 0:  # the same warning at every step (the console shows it once)
            self.log("negative gain k: positive feedback", Fmi2Status.warning)
        self.u = self.k * (self.r - self.y)
        return True
