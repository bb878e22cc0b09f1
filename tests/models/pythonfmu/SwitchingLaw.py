"""A test-only FMU for pythonfmu: Karnopp's two-state switching law (eq 5.13),
written again in Python: the damping demand is C_hard when the damper force would
act against the body's absolute velocity, C_soft otherwise; `hard` (Integer)
tells which. Both outputs depend directly on the inputs (computed when read)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class SwitchingLaw(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.C_hard = 1500.0
        self.C_soft = 450.0
        self.wheel_velocity = 0.0
        self.body_velocity = 0.0
        for name in ("C_hard", "C_soft"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        for name in ("wheel_velocity", "body_velocity"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.register_variable(Integer("hard", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       getter=lambda: int(self._hard())))
        self.register_variable(Real("damping_demand", causality=Fmi2Causality.output,
                                    getter=lambda: self.C_hard if self._hard() else self.C_soft))

    def _hard(self) -> bool:
        return self.body_velocity * (self.body_velocity - self.wheel_velocity) > 0.0

    def do_step(self, current_time, step_size):
        return True
