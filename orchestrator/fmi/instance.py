"""One live FMI 2.0 Co-Simulation instance, loaded with fmpy's low-level API,
whose log is kept so that a failing call can say why.

Each instance has its own logger callback. (fmpy's logger proxy keeps one
Python logger for the whole process, so with several instances the messages
of one would land in another's log.) Our FMUs pass finished strings with
'%' doubled; the logger undoes that.
"""

from __future__ import annotations

from fmpy import calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from orchestrator.errors import SimulationError
from orchestrator.fmi import libraries
from orchestrator.fmi.value_kinds import C_TYPE

STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
FATAL = STATUS.index("Fatal")
GET = {kind: f"fmi2Get{kind}" for kind in C_TYPE}
SET = {kind: f"fmi2Set{kind}" for kind in C_TYPE}


class FmuInstance:
    """Instantiate `md` (an fmpy ModelDescription) from its unzipped folder, or in `library`, a
    loaded library of orchestrator.fmi.libraries, which `free` returns there."""

    def __init__(self, name: str, md, unzipdir: str | None = None, logging_on: bool = False,
                 guid: str | None = None, library: FMU2Slave | None = None):
        self.name = name
        self.md = md
        self.unzipdir = library.unzipDirectory if library is not None else unzipdir
        self.fatal = False  # a call returned fmi2Fatal: FMI 2.0 then allows no further call to the FMU
        self.variables = {v.name: v for v in md.modelVariables}
        self.log: list[tuple[int, str]] = []
        self.time = None  # the simulation time of the calls being made, for error messages
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._borrowed = library is not None
        if self._borrowed:
            self.slave = library
            self.slave.guid, self.slave.instanceName = guid or md.guid, name
        else:
            self.slave = FMU2Slave(guid=guid or md.guid, unzipDirectory=unzipdir,
                                   modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.call("fmi2Instantiate", self.slave.instantiate, callbacks=self._callbacks, loggingOn=logging_on)
        self.c = self.slave.component
        # fmi2Get<kind> and fmi2Set<kind>, looked up once: the Python master calls them at every step
        self._functions = {name: getattr(self.slave, name) for name in (*GET.values(), *SET.values())}
        self.can_interpolate = bool(md.coSimulation.canInterpolateInputs)
        self.output_derivative_order = int(md.coSimulation.maxOutputDerivativeOrder or 0)

    def _on_log(self, env, instance_name, status, category, message):
        self.log.append((status, message.decode(errors="replace").replace("%%", "%")))

    def error_lines(self) -> list[str]:
        """Messages logged with status Discard or worse."""
        return [text for status, text in self.log if status >= 2]

    def call(self, what: str, fn, *args, **kwargs):
        """Call fn; on failure raise the `failure` of the call."""
        try:
            return fn(*args, **kwargs)
        except Exception as exc:
            status = getattr(exc, "status", None)  # fmpy's FMICallException has the returned status
            raise self.failure(what, status, str(exc)) from None

    def failure(self, what: str, status: int | None, reason: str = "") -> SimulationError:
        """The error of a call that returned `status` (None: it raised for `reason`): what, the
        simulation time (``self.time``, set by the master) and the FMU's last error lines, else
        the status or the reason."""
        self.fatal = self.fatal or status == FATAL
        if status is not None:
            reason = f"status {status} ({STATUS[status] if 0 <= status < len(STATUS) else 'not an fmi2Status'})"
        detail = "; ".join(self.error_lines()[-3:]) or reason
        at = "" if self.time is None else f" at t = {self.time:.9g} s"
        return SimulationError(f"component '{self.name}' ({self.md.modelName}): {what}{at} failed: {detail}")

    def get_array(self, kind: str, vrs, values) -> None:
        """fmi2Get<kind> of len(values) variables into the ctypes array `values`."""
        name = GET[kind]
        self.call(name, self._functions[name], self.c, vrs, len(values), values)

    def set_array(self, kind: str, vrs, values) -> None:
        """fmi2Set<kind> of len(values) variables from the ctypes array `values`."""
        name = SET[kind]
        self.call(name, self._functions[name], self.c, vrs, len(values), values)

    def set_values(self, values: dict) -> None:
        """Set variables by name, each with the fmi2Set function of its type."""
        for name, value in values.items():
            var = self.variables[name]
            vr = [var.valueReference]
            if var.type == "Real":
                self.call(f"setting {name}", self.slave.setReal, vr, [float(value)])
            elif var.type in ("Integer", "Enumeration"):
                self.call(f"setting {name}", self.slave.setInteger, vr, [int(value)])
            elif var.type == "Boolean":
                self.call(f"setting {name}", self.slave.setBoolean, vr, [bool(value)])
            else:
                self.call(f"setting {name}", self.slave.setString, vr, [str(value)])

    def free(self) -> None:
        """Terminate and free the instance, and unload its library or return it to
        orchestrator.fmi.libraries (the caller makes no call after fmi2Fatal: see `fatal`)."""
        try:
            self.slave.terminate()
        except Exception:
            pass  # an instance in the Error state cannot terminate; it is freed all the same
        if self._borrowed:
            self.slave.fmi2FreeInstance(self.c)
            libraries.returned(self.slave)
        else:
            self.slave.freeInstance()
