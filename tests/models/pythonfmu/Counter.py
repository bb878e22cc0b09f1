"""A test-only FMU for pythonfmu (another exporter than ours): counts its steps.

Each step adds `increment` to `count`, unless `pause` is true. Outputs: `count`
(Integer), `odd` (Boolean, count is odd), `half` (Real, count / 2), and a String
`parity`; `tag` is a String input that does nothing (for the master's refusals).
Reading `count` beyond the parameter `limit` fails (for the master's failure reports).
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class Counter(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.increment = 1
        self.pause = False
        self.count = 0
        self.tag = ""
        self.limit = 1_000_000
        discrete = Fmi2Variability.discrete
        self.register_variable(Integer("increment", causality=Fmi2Causality.input, variability=discrete))
        self.register_variable(Boolean("pause", causality=Fmi2Causality.input, variability=discrete))
        self.register_variable(String("tag", causality=Fmi2Causality.input, variability=discrete))
        self.register_variable(Integer("limit", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("count", causality=Fmi2Causality.output, variability=discrete,
                                       getter=self._checked_count))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output, variability=discrete,
                                       getter=lambda: self.count % 2 == 1))
        self.register_variable(Real("half", causality=Fmi2Causality.output, getter=lambda: self.count / 2))
        self.register_variable(String("parity", causality=Fmi2Causality.output, variability=discrete,
                                      getter=lambda: "odd" if self.count % 2 else "even"))

    def _checked_count(self) -> int:
        if self.count > self.limit:
            raise ValueError(f"count = {self.count} is beyond limit = {self.limit}")
        return self.count

    def do_step(self, current_time, step_size):
        if not self.pause:
            self.count += self.increment
        return True
