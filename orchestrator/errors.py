"""Exceptions of the orchestrator, one class per kind of failure.

Every exception carries the context that locates the problem (file, line, XML element,
component, variable, simulation time, FMI status) and has a distinct CLI exit code
(``exit_code``). ``str(error)`` reads like a compiler message::

    Newt.ssp!SystemStructure.ssd line 97: end connector 'F_vertical' is not declared on
    component 'QuarterCar' (in Connection 'FrontKinematics.F_v -> QuarterCar.F_vertical')

A file inside an ``.ssp`` archive is named ``archive!member`` (see
:meth:`orchestrator.ssp.SSPPackage.relocate`), never by its temporary extraction path.
"""

import re


class OrchestratorError(Exception):
    """Base class of all orchestrator errors.

    Parameters
    ----------
    message : str
        Human readable description; the location is prefixed and the remaining context
        appended when the message does not already name it.
    file : str or path, optional
        The file at fault (``archive.ssp!member`` inside an archive).
    line : int, optional
        Line in ``file``.
    element : str, optional
        XML element, e.g. ``"Connection 'A.y -> B.u'"``.
    component, variable : str, optional
        Where the problem is.
    time : float, optional
        Simulation time at which a run failed.
    status : str, optional
        FMI status label ('error', 'discard', 'fatal') for FMU failures.
    """

    exit_code = 10
    kind = "error"

    def __init__(self, message, *, file=None, line=None, element=None, component=None,
                 variable=None, time=None, status=None):
        self.message = str(message)
        self.file = None if file is None else str(file)
        self.line = line
        self.element = element
        self.component = component
        self.variable = variable
        self.time = time
        self.status = status
        self.result = None  # partial SimulationResult, attached by simulate() on a failed run
        super().__init__(self.message)

    def __str__(self):
        # formatted on demand: the location may be filled in after raising (relocate, _apply)
        return self._format()

    def _format(self):
        msg = self.message
        loc = ""
        if self.file is not None and self.file not in msg:
            loc = self.file + (f" line {self.line}" if self.line else "") + ": "
        ctx = []
        if self.element and self.element not in msg:
            msg += f" (in {self.element})"
        for key in ("component", "variable"):
            value = getattr(self, key)
            if value is None or f"'{value}'" in msg:
                continue
            # named already as 'Component.variable' (or 'C.v' inside an element label)?
            if re.search(rf"(^|[^\w.]){re.escape(value)}\.\w" if key == "component"
                         else rf"\w\.{re.escape(value)}($|[^\w.])", msg):
                continue
            ctx.append(f"{key} '{value}'")
        if self.time is not None and "t=" not in msg:
            ctx.append(f"t={self.time:.6g}")
        if self.status is not None and self.status not in msg:
            ctx.append(f"status {self.status}")
        return loc + msg + (f" [{', '.join(ctx)}]" if ctx else "")

    def to_dict(self):
        """The error as a JSON-ready mapping (for manifest.json)."""
        return {"type": type(self).__name__, "message": self.message, "text": str(self),
                "file": self.file, "line": self.line, "element": self.element,
                "component": self.component, "variable": self.variable, "time": self.time,
                "status": self.status}


class SSPError(OrchestratorError):
    """Malformed or unsupported SSP archive / SSD / SSV content, missing resources."""
    exit_code = 11


class UnsafeArchiveError(SSPError):
    """An archive member is unsafe: path traversal, absolute path, symlink, zip bomb."""
    exit_code = 12


class ConnectionError_(OrchestratorError):
    """A connection does not resolve or is inconsistent (type, causality, unit, two drivers).

    Named with a trailing underscore so it does not shadow the builtin ``ConnectionError``.
    """
    exit_code = 13


class ParameterError(OrchestratorError):
    """Unknown, non-settable or ill-typed parameter in a parameter set or override."""
    exit_code = 14


class FMUError(OrchestratorError):
    """An FMU cannot be loaded, is unsupported, or an FMI call returned error/discard/fatal."""
    exit_code = 15


class InitialisationError(FMUError):
    """An FMU refused its parameters or failed in initialisation mode (the reason is the
    FMU's own log message, e.g. an out-of-range physical parameter)."""
    exit_code = 17


class ComponentCrashError(FMUError):
    """An isolated component's child process died (signal, abort, exit) or was killed after a
    call timeout (:mod:`orchestrator.isolation`); results up to the last step are kept.
    ``call``: the FMI call it was executing; ``signal``: the signal's name (None after an
    exit); ``cause``: 'signal', 'exit' or 'timeout'."""
    exit_code = 19

    def __init__(self, message, *, call=None, signal=None, cause=None, **kw):
        super().__init__(message, **kw)
        self.call, self.signal, self.cause = call, signal, cause

    def to_dict(self):
        d = super().to_dict()
        d.update(call=self.call, signal=self.signal, cause=self.cause)
        return d


class SimulationError(OrchestratorError):
    """The co-simulation itself failed: non-finite outputs, bad step settings."""
    exit_code = 16


class OutputError(OrchestratorError):
    """The run folder cannot be created or written."""
    exit_code = 18


class SimulationInterrupted(SimulationError):
    """The run was stopped by SIGINT or SIGTERM; results up to the last step are kept."""
    exit_code = 130


class ComponentTerminated(OrchestratorError):
    """A component asked to end the simulation (FMI 2.0 ``fmi2Terminated`` after a discarded
    doStep, FMI 3.0 ``terminateSimulation``): not a failure. The run ends at its last
    completed communication point with status ok; ``component`` and ``time`` (the FMU's last
    successful time) say who ended it and when."""
    exit_code = 0
