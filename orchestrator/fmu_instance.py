"""One instantiated FMI 2.0 co-simulation FMU, wrapping :class:`fmpy.fmi2.FMU2Slave`.

Log messages of the FMU go to the Python logger ``orchestrator.fmu.<component>`` and into a
bounded list kept for the run manifest. Every FMI status worse than warning raises an
:class:`~orchestrator.errors.FMUError` naming component, function, time and status.

For the hot loop the raw ctypes entry points (``c_get_real``, ``c_set_real``, ``c_do_step``)
and the component pointer are exposed: FMU2Slave's convenience wrappers build new ctypes
arrays and Python lists on every call.

Logging: FMPy's native logger proxy (``fmpy.logging.addLoggerProxy``, which formats the
variadic message in C) keeps ONE process-wide target, the callback registered last. So all
instances share one module-level callback that lives as long as the process (never a freed
one) and routes each message to its instance by ``componentEnvironment`` (a per-instance
key), falling back on the instance name.

Loading an FMU runs its code: :class:`FMUInstance` loads the FMU's shared library into this
process (and a pythonfmu FMU runs its Python script), as in any FMI tool. Only load FMUs you
trust; the archive checks protect the file system during extraction, not against the binary.
"""

import collections
import ctypes
import itertools
import logging
import math
import shutil
import tempfile
import weakref
from pathlib import Path

import fmpy
from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2FMUstate,
    fmi2Integer,
    fmi2LastSuccessfulTime,
    fmi2Real,
    fmi2String,
    fmi2Terminated,
    fmi2ValueReference,
)

from .archive import safe_extract
from .errors import ComponentTerminated, FMUError, OrchestratorError
from .loader import capabilities_of

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_LEVELS = (logging.INFO, logging.WARNING, logging.WARNING, logging.ERROR, logging.CRITICAL,
           logging.INFO)
MAX_LOG_LINES = 200


# instances by componentEnvironment key; the logger callback below dispatches to them
_LIVE = weakref.WeakValueDictionary()
_KEYS = itertools.count(1)
_LEAKED = []     # instances after fmi2Fatal: never freed, their callbacks must stay valid


def _dispatch(env, instance, status, category, message):
    inst = _LIVE.get(env) if env else None
    if inst is None:
        name = instance.decode("utf-8", "replace") if instance else ""
        inst = next((i for i in list(_LIVE.values()) if i.name == name), None)
    if inst is not None:
        inst._logger(status, category, message)
    else:
        logging.getLogger("orchestrator.fmu").log(
            _LEVELS[status] if 0 <= status < 6 else logging.ERROR, "%s",
            message.decode("utf-8", "replace") if message else "")


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)     # module level: valid for the whole process


def status_label(status):
    return STATUS[status] if 0 <= status < len(STATUS) else f"illegal({status})"


def vr_array(vrs):
    """A ctypes array of value references."""
    return (fmi2ValueReference * len(vrs))(*vrs)


class FMUInstance:
    """Load, extract and instantiate one FMU as a co-simulation slave.

    Parameters
    ----------
    name : str
        Component (instance) name, used for logging and error messages.
    fmu_path : path-like
        The .fmu file.
    model_description : fmpy ModelDescription
        As checked by :func:`orchestrator.system.read_fmu`; its GUID must match the extracted
        FMU's (guards against the file changing between check and run).
    cache : orchestrator.cache.ExtractionCache, optional
        Lease the extracted FMU from this cache (with ``sha256``, the FMU file's hash) instead
        of extracting it into a temporary folder; given back by :meth:`close`.
    sha256 : str, optional
    """

    def __init__(self, name, fmu_path, model_description, cache=None, sha256=None):
        self.name = name
        self.log = logging.getLogger(f"orchestrator.fmu.{name}")
        self.log_lines = collections.deque(maxlen=MAX_LOG_LINES)
        self.log_records = collections.deque(maxlen=MAX_LOG_LINES)   # (status, category, text)
        self.n_logged = 0
        self.time = None
        self.fmu = None
        self.instantiated = False
        self.failed_status = None   # 'error' / 'fatal' after a failed call
        self.breadcrumbs = None     # the run's orchestrator.breadcrumbs.Breadcrumbs
        self._cache = None
        self._tmp = None
        try:
            if cache is not None and sha256:
                self._tmp = str(cache.acquire(fmu_path, sha256))
                self._cache = cache
            else:
                self._tmp = tempfile.mkdtemp(prefix=f"orchestrator_fmu_{_safe(name)}_")
                safe_extract(fmu_path, self._tmp, keep=runtime_member)
            md = model_description
            extracted = _extracted_guid(Path(self._tmp) / "modelDescription.xml")
            if extracted != model_description.guid:
                raise FMUError(f"GUID mismatch: checked {model_description.guid}, extracted "
                               f"{extracted}", file=fmu_path, component=name)
            self.md = md
            self.capabilities = capabilities_of(md)
            self._load(md)
        except OrchestratorError:
            self._cleanup()
            raise
        except Exception as exc:
            self._cleanup()
            raise FMUError(f"cannot load FMU: {exc}", file=fmu_path, component=name) from None
        self.component = None
        self.terminated_at = None      # (FMU's last successful time) once it asked to end

    def _load(self, md):
        """Load the library and bind the raw entry points (the FMI 2.0 functions themselves)."""
        self.fmu = self._slave(md)
        f = self.fmu._functions
        self.c_get_real = f["fmi2GetReal"]
        self.c_set_real = f["fmi2SetReal"]
        self.c_get_integer = f["fmi2GetInteger"]
        self.c_set_integer = f["fmi2SetInteger"]
        self.c_get_boolean = f["fmi2GetBoolean"]
        self.c_set_boolean = f["fmi2SetBoolean"]
        self.c_get_string = f["fmi2GetString"]
        self.c_set_string = f["fmi2SetString"]
        self.c_do_step = f["fmi2DoStep"]
        self.c_get_state = f["fmi2GetFMUstate"]     # (c, fmi2FMUstate*)
        self.c_set_state = f["fmi2SetFMUstate"]     # (c, fmi2FMUstate)
        self.c_free_state = f["fmi2FreeFMUstate"]   # (c, fmi2FMUstate*)
        self.c_get_boolean_status = f["fmi2GetBooleanStatus"]

    def _slave(self, md):
        """The FMPy slave of the extracted FMU (an isolated instance loads its proxy)."""
        return FMU2Slave(guid=md.guid, unzipDirectory=self._tmp,
                         modelIdentifier=md.coSimulation.modelIdentifier,
                         instanceName=self.name)

    # ------------------------------------------------------------------ lifecycle

    def _logger(self, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        self.log_lines.append(f"[{status_label(status)}] {cat}: {text}")
        self.log_records.append((status, cat, text))
        self.n_logged += 1
        self.log.log(_LEVELS[status] if 0 <= status < 6 else logging.ERROR, "%s", text)

    def errors_logged_since(self, n):
        """Texts of the messages with status error/fatal logged after the first ``n``."""
        new = min(self.n_logged - n, len(self.log_records))
        recs = list(self.log_records)[len(self.log_records) - new:] if new > 0 else []
        return [text for status, _, text in recs if status >= 3]

    def last_message(self):
        """The FMU's last log message without its instance-name prefix ('' if none)."""
        if not self.log_records:
            return ""
        return self.clean(self.log_records[-1][2])

    def clean(self, text):
        """Drop a leading '<instance name>: ' or '<instance name> (<class>): ' (the component
        is named in our message already)."""
        for prefix in (f"{self.name}: ",):
            if text.startswith(prefix):
                return text[len(prefix):]
        if text.startswith(f"{self.name} ("):
            head, sep, tail = text.partition("): ")
            if sep and " " not in head[len(self.name) + 2:]:
                return tail
        return text

    def instantiate(self, logging_on=True):
        cb = fmi2CallbackFunctions()
        cb.logger = _LOGGER
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._key = next(_KEYS)
        cb.componentEnvironment = self._key
        _LIVE[self._key] = self
        try:
            from fmpy.logging import addLoggerProxy  # formats the variadic message in C
            addLoggerProxy(ctypes.byref(cb))          # (re)points the proxy at _LOGGER
        except Exception:                             # pragma: no cover - platform specific
            pass
        self._callbacks = cb                          # keep alive while the FMU runs
        try:
            self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        except Exception:
            last = self.last_message()
            raise FMUError(f"component '{self.name}': fmi2Instantiate failed"
                           + (f": {last}" if last else " (the FMU logged no reason)"),
                           component=self.name) from None
        self.component = self.fmu.component
        self.instantiated = True

    def _call(self, fname, *args):
        if self.breadcrumbs is not None:
            self.breadcrumbs.call(self.name, fname, self.time)
        status = self.fmu._functions[fname](self.component, *args)
        if status > 1:
            self.raise_status(fname, status)
        return status

    def requested_termination(self):
        """After a discarded doStep: the FMU's last successful time if it asked to end the
        simulation, else None.

        FMI 2.0: ``fmi2GetBooleanStatus(fmi2Terminated)`` is true and the FMU's last message,
        if any, is not a warning or an error: an FMU that reports a problem with its discard
        is failing, not finishing (PythonFMU's C++ layer answers fmi2Terminated = true after
        every discarded step, also those its model refuses with a reason)."""
        if self.log_records and self.log_records[-1][0] >= 1:
            return None
        done, last = fmi2Boolean(0), fmi2Real(math.nan)
        try:
            if self.c_get_boolean_status(self.component, fmi2Terminated, ctypes.byref(done)) > 1 \
                    or not done.value:
                return None
            st = self.fmu._functions["fmi2GetRealStatus"](self.component,
                                                          fmi2LastSuccessfulTime,
                                                          ctypes.byref(last))
        except Exception:       # an FMU without the status functions did not ask to end
            return None
        return last.value if st <= 1 and math.isfinite(last.value) else math.nan

    def raise_status(self, fname, status, time=None):
        """Raise FMUError for a failed FMI call, with the FMU's last log line; a discarded
        doStep of an FMU that asked to end the simulation raises
        :class:`~orchestrator.errors.ComponentTerminated` instead (every path that steps it,
        the Python loops and the C kernels, reports a failed call through here)."""
        reason = self.last_message()     # before asking the FMU anything more
        if status == 2 and fname in ("fmi2DoStep", "fmi3DoStep"):
            last = self.terminated_at if self.terminated_at is not None \
                else self.requested_termination()
            if last is not None:
                self.terminated_at = last
                t = self.time if time is None else time
                lt = last if math.isfinite(last) else t
                raise ComponentTerminated(
                    f"component '{self.name}' ended the simulation at t={lt:.6g} "
                    f"({fname} from t={t:.6g})", component=self.name, time=lt, status="terminated")
        label = status_label(status)
        if status >= 3:
            self.failed_status = label
        last = f": {reason}" if reason else ""
        t = self.time if time is None else time
        raise FMUError(f"component '{self.name}': {fname} returned {label}"
                       + (f" at t={t:.6g}" if t is not None else "") + last,
                       component=self.name, time=t, status=label)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = start_time
        self._call("fmi2SetupExperiment", tolerance is not None, tolerance or 0.0, start_time,
                   stop_time is not None, stop_time or 0.0)

    def enter_initialization_mode(self):
        self._call("fmi2EnterInitializationMode")

    def exit_initialization_mode(self):
        self._call("fmi2ExitInitializationMode")

    def do_step(self, t, h):
        self.time = t
        status = self.c_do_step(self.component, t, h, 1)
        if status > 1:
            self.raise_status("fmi2DoStep", status, t)

    def terminate(self):
        self._call("fmi2Terminate")

    def reset(self):
        """Bring an instance that finished a run cleanly back to the state right after
        :meth:`instantiate`, for another run in this process (:mod:`orchestrator.reuse`):
        ``fmi2Reset`` / ``fmi3Reset``, or, for an FMU with structural parameters (which only
        a new instance takes), a new instance from the library already loaded. The per-run
        record (log, time, termination) starts afresh. Raises FMUError if the FMU refuses."""
        if not self.instantiated or self.failed_status is not None:
            raise FMUError(f"component '{self.name}' cannot be reset after a failure",
                           component=self.name)
        if any(v.causality == "structuralParameter" for v in self.md.modelVariables):
            self._free_instance()
            self.instantiated = False
            self.instantiate()
        else:
            self._call(self.RESET)
        self.log_lines.clear()
        self.log_records.clear()
        self.n_logged = 0
        self.time = self.terminated_at = self.breadcrumbs = None

    RESET = "fmi2Reset"

    # the component's state for a rollback (raw entry points: FMPy's wrappers cost more than
    # the master's whole step)
    def get_state(self, t=None):
        st = fmi2FMUstate()
        status = self.c_get_state(self.component, ctypes.byref(st))
        if status > 1:
            self.raise_status("fmi2GetFMUstate", status, t)
        return st

    def set_state(self, state, t=None):
        status = self.c_set_state(self.component, state)
        if status > 1:
            self.raise_status("fmi2SetFMUstate", status, t)

    def free_state(self, state):
        if state:
            self.c_free_state(self.component, ctypes.byref(state))

    def close(self, terminate=True):
        """Terminate (if allowed) and free the instance, unload the library, remove files.

        After fmi2Error only fmi2FreeInstance is legal; after fmi2Fatal nothing is, so the
        instance and library are then deliberately leaked.
        """
        freed = False
        try:
            if self.failed_status == "fatal":
                _LEAKED.append(self)       # FMI: nothing may be called; keep callbacks valid
            if self.instantiated and self.failed_status != "fatal":
                if terminate and self.failed_status is None:
                    try:
                        self.terminate()
                    except FMUError:
                        pass
                self._free_instance()
            if self.fmu is not None and self.failed_status != "fatal":
                self.fmu.freeLibrary()
                freed = self.failed_status is None
        finally:
            self.instantiated = False
            self.fmu = None
            # a cached folder is reused only after a clean free (an FMU after an error or
            # fatal may keep its library loaded, or files and state behind)
            self._cleanup(reuse=freed)

    def _free_instance(self):
        self.fmu.fmi2FreeInstance(self.component)

    def _cleanup(self, reuse=False):
        if self._tmp:
            if self._cache is not None:
                self._cache.release(self._tmp, reuse=reuse)
            else:
                shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = self._cache = None

    # ------------------------------------------------------------------ values

    def get_real(self, vrs):
        n = len(vrs)
        buf = (fmi2Real * n)()
        self._call("fmi2GetReal", vr_array(vrs), n, buf)
        return list(buf)

    def set_real(self, vrs, values):
        n = len(vrs)
        self._call("fmi2SetReal", vr_array(vrs), n, (fmi2Real * n)(*values))

    def get_integer(self, vrs):
        n = len(vrs)
        buf = (fmi2Integer * n)()
        self._call("fmi2GetInteger", vr_array(vrs), n, buf)
        return list(buf)

    def set_integer(self, vrs, values):
        n = len(vrs)
        self._call("fmi2SetInteger", vr_array(vrs), n, (fmi2Integer * n)(*values))

    def get_boolean(self, vrs):
        n = len(vrs)
        buf = (fmi2Boolean * n)()
        self._call("fmi2GetBoolean", vr_array(vrs), n, buf)
        return [bool(b) for b in buf]

    def set_boolean(self, vrs, values):
        n = len(vrs)
        self._call("fmi2SetBoolean", vr_array(vrs), n,
                   (fmi2Boolean * n)(*[1 if v else 0 for v in values]))

    def get_string(self, vrs):
        n = len(vrs)
        buf = (fmi2String * n)()
        self._call("fmi2GetString", vr_array(vrs), n, buf)
        return [b.decode("utf-8") if b is not None else "" for b in buf]

    def set_string(self, vrs, values):
        n = len(vrs)
        self._call("fmi2SetString", vr_array(vrs), n,
                   (fmi2String * n)(*[str(v).encode("utf-8") for v in values]))

    def set_values(self, variables, values):
        """Set values of mixed-type variables, batched per type."""
        groups = {}
        for var, val in zip(variables, values, strict=True):
            groups.setdefault(var.type, ([], []))
            groups[var.type][0].append(var.valueReference)
            groups[var.type][1].append(val)
        for t, (vrs, vals) in groups.items():
            if t == "Real":
                self.set_real(vrs, vals)
            elif t in ("Integer", "Enumeration"):
                self.set_integer(vrs, vals)
            elif t == "Boolean":
                self.set_boolean(vrs, vals)
            elif t == "String":
                self.set_string(vrs, vals)

    def get_values(self, variables):
        """Get values of mixed-type variables (in the given order)."""
        out = [None] * len(variables)
        groups = {}
        for i, var in enumerate(variables):
            groups.setdefault(var.type, []).append(i)
        for t, idx in groups.items():
            vrs = [variables[i].valueReference for i in idx]
            vals = (self.get_real(vrs) if t == "Real" else
                    self.get_integer(vrs) if t in ("Integer", "Enumeration") else
                    self.get_boolean(vrs) if t == "Boolean" else self.get_string(vrs))
            for i, v in zip(idx, vals, strict=True):
                out[i] = v
        return out


def runtime_member(name):
    """Whether an FMU archive member is needed to run the FMU here: the model description,
    this platform's binaries and the resources (FMI 2.0 gives an FMU nothing else at run time).
    Sources, documentation and other platforms' binaries stay in the archive: for the native
    FMUs they are 22 of 24 files, and their extraction and removal cost most of a run's setup."""
    return (name == "modelDescription.xml" or name.startswith("resources/")
            or name.startswith(f"binaries/{fmpy.platform}/")            # FMI 2.0
            or name.startswith(f"binaries/{fmpy.platform_tuple}/"))     # FMI 3.0


def _safe(name):
    return "".join(ch if ch.isalnum() else "_" for ch in name)[:40]


def _extracted_guid(md_path):
    from defusedxml import ElementTree as DET
    try:
        root = DET.parse(str(md_path)).getroot()
        return root.get("guid") or root.get("instantiationToken")
    except Exception:
        return None
