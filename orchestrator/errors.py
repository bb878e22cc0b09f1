"""The ways a run can fail, told apart so the command line can answer each
properly: a user mistake (exit status 2), a failing FMU or a request whose answer
does not exist (exit status 1), a system that refuses a write (exit status 3)."""

from __future__ import annotations

__all__ = ["ConfigError", "SimulationError", "NoSolutionError", "EnvironmentFault"]


class ConfigError(Exception):
    """A mistake in the user's input; the message is the one line to print,
    naming the file, the key, the value and what is allowed."""


class SimulationError(Exception):
    """An FMU failed during a simulation; the message includes the error
    lines the FMU logged, so the user sees why without rerunning."""


class NoSolutionError(Exception):
    """A well-formed request with no answer, e.g. a design whose index has no
    stabilising optimum; the message is one line with the evidence."""


class EnvironmentFault(Exception):
    """The system refused to write a result (full disk, read-only or missing
    folder, no permission); the message is one line naming the path and the
    OS error."""

    @classmethod
    def writing(cls, path, exc: OSError) -> "EnvironmentFault":
        return cls(f"{path}: cannot be written ({exc.strerror or exc})")
