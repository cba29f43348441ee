"""One Model Exchange FMU (FMI 2.0 or 3.0) as a component that the master integrates itself.

:class:`ModelExchangeInstance` has the protocol of
:class:`~orchestrator.fmu_instance.FMUInstance` (the algorithms cannot tell it from a
co-simulation FMU): between two communication points ``do_step(t, h)`` integrates the FMU's
continuous states with CVode (:mod:`orchestrator.me_integrator`), its inputs held at the values
set before the step (zero-order hold, as a co-simulation FMU holds them). On the way it handles
the FMU's events as FMI prescribes and as FMPy's ``simulateME`` does:

* **time events**: the integration stops at ``nextEventTime`` (never evaluated beyond it);
* **state events**: zero crossings of the event indicators, located by CVode's root finding;
* **step events**: ``completedIntegratorStep`` returning ``enterEventMode`` (asked after each
  integration segment, as FMPy does, when the FMU needs it);
* **input events**: an event indicator that changes sign when the master sets new inputs at a
  communication point;

each followed by the event iteration (enter event mode, update the discrete states until
``newDiscreteStatesNeeded`` / ``discreteStatesNeedUpdate`` is false, continuous-time mode) and
a restart of the integrator. ``terminateSimulation`` ends the step at the event: the instance
keeps ``terminate_requested`` and ``last_successful_time``, and its ``do_step`` reports
discard (an FMI 2.0 co-simulation FMU's way to ask for the end).

Rollback (``capabilities.rollback``, when the FMU can get and set its state): the FMU state
(continuous and discrete states, time) plus this instance's own state between steps (next time
event, event indicators after the last step, the integrator's last step size), see
:meth:`get_state`. The integrator is restarted at every communication point, so nothing else
of it survives a step.

The raw entry points (``c_get_real`` ... ``c_do_step``) keep the FMI 2.0 signatures of the
co-simulation instance; they are Python callables here (``capabilities.c_entry_points`` is
false), so the C kernels leave a system with such a component to the Python loops.
"""

import ctypes
import os
import tempfile
from ctypes import byref, c_bool, c_double, c_int, c_void_p
from functools import partial
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Model, fmi2EventInfo, fmi2FMUstate, fmi2String
from fmpy.fmi3 import FMU3Model, fmi3LogMessageCallback

from . import fmu_instance as fi
from .archive import safe_extract
from .component import FMI2_ME, FMI3_ME, Capabilities
from .errors import FMUError, OrchestratorError
from .me_integrator import CVodeIntegrator, IntegratorError
from .me_settings import DEFAULT_TOLERANCE

MAX_EVENT_ITERATIONS = 1000  # event iterations at one event instant before giving up
MAX_EVENTS_PER_STEP = 10000  # events within one communication step (chattering guard)
_STATUS = {"warning": 1, "discard": 2, "error": 3, "fatal": 4}

# the names of the FMI 2.0 calls the master reports in messages, for an FMI 3.0 component
_FMI3_NAMES = {"fmi2GetReal": "fmi3GetFloat64", "fmi2SetReal": "fmi3SetFloat64",
               "fmi2GetInteger": "fmi3GetInt32", "fmi2SetInteger": "fmi3SetInt32",
               "fmi2GetBoolean": "fmi3GetBoolean", "fmi2SetBoolean": "fmi3SetBoolean",
               "fmi2GetString": "fmi3GetString", "fmi2SetString": "fmi3SetString",
               "fmi2GetFMUstate": "fmi3GetFMUState", "fmi2SetFMUstate": "fmi3SetFMUState",
               "fmi2FreeFMUstate": "fmi3FreeFMUState"}


def _dispatch3(env, status, category, message):
    inst = fi._LIVE.get(env) if env else None
    if inst is not None:
        inst._logger(status, category, message)
    else:
        fi._dispatch(None, b"", status, category, message)


_LOGGER3 = fmi3LogMessageCallback(_dispatch3)   # module level: valid for the whole process


def _keep(name):
    """Archive members needed at run time: FMI 2.0 and FMI 3.0 binary folder names."""
    return fi.runtime_member(name) or name.startswith(f"binaries/{fmpy.platform_tuple}/")


class _State:
    """A saved ME component: the FMU state plus what this instance keeps between steps."""
    __slots__ = ("fmu", "time", "next_event", "z", "h_last", "n_events")


class ModelExchangeInstance(fi.FMUInstance):
    """Load, extract and instantiate one Model Exchange FMU (FMI 2.0 or 3.0).

    Parameters are those of :class:`~orchestrator.fmu_instance.FMUInstance`, plus
    ``tolerance``: the integrator's relative tolerance (default: the FMU's
    ``DefaultExperiment tolerance``, else :data:`DEFAULT_TOLERANCE`).
    """

    def __init__(self, name, fmu_path, model_description, cache=None, sha256=None,
                 tolerance=None):
        md = model_description
        self.name = name
        self.log = fi.logging.getLogger(f"orchestrator.fmu.{name}")
        self.log_lines = fi.collections.deque(maxlen=fi.MAX_LOG_LINES)
        self.log_records = fi.collections.deque(maxlen=fi.MAX_LOG_LINES)
        self.n_logged = 0
        self.time = None
        self.fmu = None
        self.instantiated = False
        self.failed_status = None
        self.terminated_at = None
        self.breadcrumbs = None     # the run's orchestrator.breadcrumbs.Breadcrumbs
        self._cache = self._tmp = None
        self.fmi3 = md.fmiVersion.startswith("3")
        me = md.modelExchange
        self.capabilities = Capabilities(FMI3_ME if self.fmi3 else FMI2_ME,
                                         rollback=bool(me.canGetAndSetFMUstate),
                                         variable_step=True, c_entry_points=False)
        self.tolerance = self._tolerance(tolerance, md)
        self.nx, self.nz = len(md.derivatives), int(md.numberOfEventIndicators or 0)
        self.needs_completed_step = bool(me.needsCompletedIntegratorStep)
        try:
            if cache is not None and sha256:
                self._tmp = str(cache.acquire(fmu_path, sha256))
                self._cache = cache
            else:
                self._tmp = tempfile.mkdtemp(prefix=f"orchestrator_fmu_{fi._safe(name)}_")
                safe_extract(fmu_path, self._tmp, keep=_keep)
            extracted = _token(Path(self._tmp) / "modelDescription.xml", self.fmi3)
            if extracted != md.guid:
                raise FMUError(f"GUID mismatch: checked {md.guid}, extracted {extracted}",
                               file=fmu_path, component=name)
            self.md = md
            self.fmu = self._model(md)
        except OrchestratorError:
            self._cleanup()
            raise
        except Exception as exc:
            self._cleanup()
            raise FMUError(f"cannot load FMU: {exc}", file=fmu_path, component=name) from None
        self._bind_values()
        self.c_do_step = self._c_do_step
        self.component = None
        self.integrator = None
        self.next_event = None            # time of the next time event, or None
        self.terminate_requested = False  # the FMU asked to end the simulation
        self.last_successful_time = None
        self.n_events = 0
        self._z = np.zeros(max(self.nz, 1))
        self._h_last = 0.0
        self._start = self._stop = None
        self._steps = 0
        self._saved = {}                  # handles of the states saved via c_get_state

    def _model(self, md):
        """The FMPy model of the extracted FMU (an isolated instance loads its proxy)."""
        cls = FMU3Model if self.fmi3 else FMU2Model
        return cls(guid=md.guid, unzipDirectory=self._tmp,
                   modelIdentifier=md.modelExchange.modelIdentifier, instanceName=self.name)

    @staticmethod
    def _tolerance(tolerance, md):
        if tolerance is None:
            de = md.defaultExperiment
            tolerance = (float(de.tolerance) if de is not None and de.tolerance not in (None, "")
                         else DEFAULT_TOLERANCE)
        tolerance = float(tolerance)
        if not (0 < tolerance < 1):
            raise FMUError(f"integrator tolerance {tolerance:g} must be in (0, 1)")
        return tolerance

    def _name(self, fname):
        return _FMI3_NAMES.get(fname, fname.replace("fmi2", "fmi3")) if self.fmi3 else fname

    # ------------------------------------------------------------------ raw entry points

    def _bind_values(self):
        f = self.fmu._functions
        if not self.fmi3:
            for attr, fname in (("c_get_real", "fmi2GetReal"), ("c_set_real", "fmi2SetReal"),
                                ("c_get_integer", "fmi2GetInteger"),
                                ("c_set_integer", "fmi2SetInteger"),
                                ("c_get_boolean", "fmi2GetBoolean"),
                                ("c_set_boolean", "fmi2SetBoolean"),
                                ("c_get_string", "fmi2GetString"),
                                ("c_set_string", "fmi2SetString")):
                setattr(self, attr, f[fname])
            return

        def same(fn, c, vr, n, buf):        # FMI 3.0: one more argument, nValues
            return fn(c, vr, n, buf, n)

        def get_bool(c, vr, n, buf):        # fmi3Boolean is a C bool, fmi2Boolean an int
            tmp = (c_bool * n)()
            st = f["fmi3GetBoolean"](c, vr, n, tmp, n)
            for i in range(n):
                buf[i] = 1 if tmp[i] else 0
            return st

        def set_bool(c, vr, n, buf):
            return f["fmi3SetBoolean"](c, vr, n, (c_bool * n)(*[bool(buf[i]) for i in range(n)]),
                                       n)

        self.c_get_real = partial(same, f["fmi3GetFloat64"])
        self.c_set_real = partial(same, f["fmi3SetFloat64"])
        self.c_get_integer = partial(same, f["fmi3GetInt32"])
        self.c_set_integer = partial(same, f["fmi3SetInt32"])
        self.c_get_boolean, self.c_set_boolean = get_bool, set_bool
        self.c_get_string = partial(same, f["fmi3GetString"])
        self.c_set_string = partial(same, f["fmi3SetString"])

    def _call(self, fname, *args):
        """Call an FMI function by its FMI 2.0 name (the FMI 3.0 one for an FMI 3.0 FMU)."""
        name = self._name(fname)
        if self.breadcrumbs is not None:
            self.breadcrumbs.call(self.name, name, self.time)
        status = self.fmu._functions[name](self.component, *args)
        if status > 1:
            self.raise_status(name, status)
        return status

    def raise_status(self, fname, status, time=None):
        # a discarded step after terminateSimulation ends the run cleanly: FMUInstance asks
        # requested_termination() and raises ComponentTerminated
        super().raise_status(self._name(fname), status, time)

    # ------------------------------------------------------------------ lifecycle

    def instantiate(self, logging_on=True):
        if not self.fmi3:
            super().instantiate(logging_on)
        else:
            self._key = next(fi._KEYS)
            fi._LIVE[self._key] = self
            res = os.path.join(self._tmp, "resources") + os.path.sep
            self.component = self.fmu._functions["fmi3InstantiateModelExchange"](
                self.name.encode("utf-8"), self.md.guid.encode("utf-8"), res.encode("utf-8"),
                False, bool(logging_on), c_void_p(self._key), _LOGGER3)
            if not self.component:
                last = self.last_message()
                raise FMUError(f"component '{self.name}': fmi3InstantiateModelExchange failed"
                               + (f": {last}" if last else " (the FMU logged no reason)"),
                               component=self.name)
            self.fmu.component = self.component
            self.instantiated = True
        self._bind_model()

    def _bind_model(self):
        """The ME functions with the instance bound, for the integrator's callbacks."""
        f, c, v = self.fmu._functions, self.component, "fmi3" if self.fmi3 else "fmi2"
        self._set_time = partial(f[f"{v}SetTime"], c)
        self._set_x = partial(f[f"{v}SetContinuousStates"], c)
        self._get_x = partial(f[f"{v}GetContinuousStates"], c)
        self._get_dx = partial(f[f"{v}GetContinuousStateDerivatives" if self.fmi3
                                 else "fmi2GetDerivatives"], c)
        self._get_z = partial(f[f"{v}GetEventIndicators"], c)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = self._start = start_time
        self._stop = stop_time
        if not self.fmi3:       # FMI 3.0 takes these at fmi3EnterInitializationMode
            self._call("fmi2SetupExperiment", True, self.tolerance, start_time,
                       stop_time is not None, stop_time or 0.0)

    def enter_initialization_mode(self):
        if self.fmi3:
            self._call("fmi3EnterInitializationMode", True, self.tolerance,
                       self._start or 0.0, self._stop is not None, self._stop or 0.0)
        else:
            self._call("fmi2EnterInitializationMode")

    def exit_initialization_mode(self):
        """Leave initialisation mode, run the initial event iteration and start the
        integrator in continuous-time mode."""
        self._call("fmi2ExitInitializationMode")
        t = self._start or 0.0
        self.time = self.last_successful_time = t
        self._event_iteration(t, initial=True)
        if self.terminate_requested:
            raise FMUError(f"component '{self.name}' asked to end the simulation in its "
                           f"initial event update at t={t:.6g}", component=self.name, time=t)
        nominal = np.ones(max(self.nx, 1))
        if self.nx:
            self._check(self._name("fmi2GetNominalsOfContinuousStates"),
                        self.fmu._functions[self._name("fmi2GetNominalsOfContinuousStates")](
                            self.component, nominal.ctypes.data_as(
                                ctypes.POINTER(c_double)), self.nx), t)
        nominal = np.where(np.isfinite(nominal) & (nominal > 0), np.abs(nominal), 1.0)
        self.integrator = CVodeIntegrator(self.nx, self.nz, self._rhs, self._roots,
                                          self.tolerance, self.tolerance * nominal)
        self._z = self._indicators(t)

    def terminate(self):
        self._call("fmi2Terminate")

    def _free_integrator(self):
        if self.integrator is not None:
            self._steps = self.integrator.n_steps
            self.integrator.free()
            self.integrator = None

    def close(self, terminate=True):
        self._free_integrator()
        if not self.fmi3:
            return super().close(terminate)
        freed = False
        try:
            if self.failed_status == "fatal":
                fi._LEAKED.append(self)
            if self.instantiated and self.failed_status != "fatal":
                if terminate and self.failed_status is None:
                    try:
                        self.terminate()
                    except FMUError:
                        pass
                self.fmu._functions["fmi3FreeInstance"](self.component)
            if self.fmu is not None and self.failed_status != "fatal":
                self.fmu.freeLibrary()
                freed = self.failed_status is None
        finally:
            self.instantiated = False
            self.fmu = None
            self._cleanup(reuse=freed)

    # ------------------------------------------------------------------ the model's equations

    def _check(self, fname, status, t):
        if status > 1:
            self.raise_status(fname, status, t)

    def _rhs(self, t, x, dx):
        """CVode's right-hand side; a discard makes CVode retry with a smaller step."""
        for fname, call, args in (("SetTime", self._set_time, (t,)),
                                  ("SetContinuousStates", self._set_x, (x, self.nx)),
                                  ("Derivatives", self._get_dx, (dx, self.nx))):
            st = call(*args)
            if st == 2:
                return 1
            if st > 2:
                self.raise_status(self._ename(fname), st, t)
        return 0

    def _roots(self, t, x, z):
        st = self._set_time(t)
        if st <= 1 and x is not None:
            st = self._set_x(x, self.nx)
        if st <= 1:
            st = self._get_z(z, self.nz)
        if st > 1:
            self.raise_status(self._ename("EventIndicators"), st, t)
        return 0

    def _ename(self, what):
        v = "fmi3" if self.fmi3 else "fmi2"
        if what == "Derivatives":
            return "fmi3GetContinuousStateDerivatives" if self.fmi3 else "fmi2GetDerivatives"
        if what == "EventIndicators":
            return f"{v}GetEventIndicators"
        return f"{v}{what}"

    def _indicators(self, t):
        z = np.zeros(max(self.nz, 1))
        if self.nz:
            self._check(self._ename("EventIndicators"),
                        self._get_z(z.ctypes.data_as(ctypes.POINTER(c_double)), self.nz), t)
        return z

    def _states(self, t):
        x = np.zeros(max(self.nx, 1))
        if self.nx:
            self._check(self._ename("GetContinuousStates"),
                        self._get_x(x.ctypes.data_as(ctypes.POINTER(c_double)), self.nx), t)
        return x[:self.nx]

    # ------------------------------------------------------------------ events

    def _event_iteration(self, t, initial=False):
        """Event mode (unless just initialised), discrete-state updates until none is
        needed, continuous-time mode. Sets ``next_event`` and ``terminate_requested``."""
        f = self.fmu._functions
        if not initial:
            self._call("fmi2EnterEventMode")
        for _ in range(MAX_EVENT_ITERATIONS):
            if self.fmi3:
                need, stop, nom, val, defined = (c_bool() for _ in range(5))
                nxt = c_double()
                st = f["fmi3UpdateDiscreteStates"](self.component, byref(need), byref(stop),
                                                   byref(nom), byref(val), byref(defined),
                                                   byref(nxt))
                self._check("fmi3UpdateDiscreteStates", st, t)
                need, stop, defined, nxt = need.value, stop.value, defined.value, nxt.value
            else:
                info = fmi2EventInfo()
                self._check("fmi2NewDiscreteStates",
                            f["fmi2NewDiscreteStates"](self.component, byref(info)), t)
                need, stop = info.newDiscreteStatesNeeded, info.terminateSimulation
                defined, nxt = info.nextEventTimeDefined, info.nextEventTime
            if stop:
                self.terminate_requested = True
                self.last_successful_time = t
                return
            if not need:
                break
        else:
            raise FMUError(f"component '{self.name}': event iteration did not converge at "
                           f"t={t:.6g} in {MAX_EVENT_ITERATIONS} iterations",
                           component=self.name, time=t)
        self.next_event = float(nxt) if defined else None
        self._call("fmi2EnterContinuousTimeMode")
        if not initial:
            self.n_events += 1

    # ------------------------------------------------------------------ one step

    def _c_do_step(self, component, t, h, no_set_prior=1):
        """``fmi2DoStep`` for the master's loops: integrate over [t, t + h]; the status
        (0 ok, 2 discard when the FMU asked to end the simulation)."""
        self.do_step(t, h, no_set_prior)
        return 2 if self.terminate_requested else 0

    def do_step(self, t, h, no_set_prior=1):
        """Integrate from ``t`` to ``t + h`` with the inputs as set, handling every event on
        the way. Raises FMUError when the FMU or the integrator fails (time, reason)."""
        if self.terminate_requested:
            return
        self.time = t
        t_end = t + h
        if self.breadcrumbs is not None:     # one mark per step: not one per CVode callback
            calls = f"{self._ename('SetTime')}, {self._ename('Derivatives')}, ..."
            self.breadcrumbs.call(self.name, f"the integration of its states ({calls})", t)
        eps = 1e-13 * max(1.0, abs(t_end))
        if self.nz:                  # new inputs may have moved an indicator across zero
            z = self._indicators(t)
            if np.any((z[:self.nz] > 0) != (self._z[:self.nz] > 0)):
                self._event_iteration(t)
        restart, events = True, 0
        try:
            while not self.terminate_requested and t < t_end - eps:
                t_next = t_end
                if self.next_event is not None and self.next_event < t_end - eps:
                    t_next = max(self.next_event, t)
                if restart:
                    self.integrator.reset(t, self._states(t), min(self._h_last, t_next - t))
                    restart = False
                if t_next - t > eps:
                    t_reached, roots = self.integrator.advance(t_next)
                else:
                    t_reached, roots = t_next, None
                if t_next - t_reached <= eps:
                    t_reached = t_next     # land on the stop time itself, not an ulp off
                self._check(self._ename("SetTime"), self._set_time(t_reached), t_reached)
                if self.nx:
                    self._check(self._ename("SetContinuousStates"),
                                self._set_x(self.integrator.x.ctypes.data_as(
                                    ctypes.POINTER(c_double)), self.nx), t_reached)
                self._h_last = self.integrator.h_last or self._h_last
                step_event = self._completed_step(t_reached, no_set_prior)
                t = t_reached
                self.last_successful_time = t
                if self.terminate_requested:
                    break
                timed = self.next_event is not None and t >= self.next_event - eps
                if roots is not None or timed or step_event:
                    self._event_iteration(t)
                    restart = True
                    events += 1
                    if events > MAX_EVENTS_PER_STEP:
                        raise FMUError(f"component '{self.name}': more than "
                                       f"{MAX_EVENTS_PER_STEP} events in the step from "
                                       f"t={self.time:.6g} (chattering?)", component=self.name,
                                       time=t)
        except IntegratorError as exc:
            if isinstance(exc.cause, OrchestratorError):
                raise exc.cause from None
            raise FMUError(f"component '{self.name}': the integrator (CVode, relative "
                           f"tolerance {self.tolerance:g}) failed between t={t:.6g} and "
                           f"t={t_end:.6g}: {exc}", component=self.name, time=t) from None
        if not self.terminate_requested:
            self.last_successful_time = t_end
        self._z = self._indicators(self.last_successful_time)
        self.time = t_end

    def _completed_step(self, t, no_set_prior):
        if not self.needs_completed_step:
            return False
        if self.fmi3:
            enter, stop = c_bool(), c_bool()
        else:
            enter, stop = c_int(), c_int()
        name = self._ename("CompletedIntegratorStep")
        # a master that may roll back may set a state before this point
        prior = bool(no_set_prior) and not self.capabilities.rollback
        self._check(name, self.fmu._functions[name](self.component, prior, byref(enter),
                                                    byref(stop)), t)
        if stop.value:
            self.terminate_requested = True
            self.last_successful_time = t
        return bool(enter.value)

    def report(self):
        """The manifest's ``model_exchange`` entry of this component."""
        ig = self.integrator
        return {"kind": self.capabilities.kind, "integrator": "CVode (BDF, dense Newton)",
                "relative_tolerance": self.tolerance, "states": self.nx,
                "event_indicators": self.nz, "events": self.n_events,
                "integrator_steps": ig.n_steps if ig is not None else self._steps,
                "terminate_requested": self.terminate_requested,
                "last_successful_time": self.last_successful_time}

    # ------------------------------------------------------------------ rollback

    def get_state(self, t=None):
        """Save the component: FMU state plus this instance's own (see the module doc)."""
        s = _State()
        s.fmu = fmi2FMUstate()
        self._check(self._name("fmi2GetFMUstate"), self.fmu._functions[
            self._name("fmi2GetFMUstate")](self.component, byref(s.fmu)), t)
        s.time, s.next_event, s.z = self.time, self.next_event, self._z.copy()
        s.h_last, s.n_events = self._h_last, self.n_events
        return s

    def set_state(self, s, t=None):
        self._check(self._name("fmi2SetFMUstate"), self.fmu._functions[
            self._name("fmi2SetFMUstate")](self.component, s.fmu), t)
        self.time, self.next_event, self._z = s.time, s.next_event, s.z.copy()
        self._h_last, self.n_events = s.h_last, s.n_events
        self.terminate_requested = False
        self.last_successful_time = s.time

    def free_state(self, s):
        if s is not None and s.fmu:
            self.fmu._functions[self._name("fmi2FreeFMUstate")](self.component, byref(s.fmu))

    # the same as raw entry points with the fmi2GetFMUstate/SetFMUstate/FreeFMUstate
    # signatures (component, byref(fmi2FMUstate) / fmi2FMUstate): the pointer holds a handle
    # of the saved state, for callers that save states that way
    def c_get_state(self, component, pstate):
        try:
            s = self.get_state(self.time)
        except FMUError as exc:
            return _STATUS.get(exc.status, 3)
        key = next(fi._KEYS)
        self._saved[key] = s
        pstate._obj.value = key
        return 0

    def c_set_state(self, component, state):
        s = self._saved.get(getattr(state, "value", state))
        if s is None:
            return 3
        try:
            self.set_state(s, self.time)
        except FMUError as exc:
            return _STATUS.get(exc.status, 3)
        return 0

    def c_free_state(self, component, pstate):
        s = self._saved.pop(pstate._obj.value, None)
        pstate._obj.value = None
        self.free_state(s)
        return 0

    def requested_termination(self):
        """The time at which the FMU asked to end the simulation, or None."""
        return self.last_successful_time if self.terminate_requested else None

    # ------------------------------------------------------------------ values

    def _values(self, fname, entry, ctype, vrs, values=None):
        n = len(vrs)
        buf = (ctype * n)(*(values or ()))
        st = entry(self.component, fi.vr_array(vrs), n, buf)
        if st > 1:
            self.raise_status(fname, st)
        return buf

    def get_real(self, vrs):
        return list(self._values("fmi2GetReal", self.c_get_real, c_double, vrs))

    def set_real(self, vrs, values):
        self._values("fmi2SetReal", self.c_set_real, c_double, vrs, [float(v) for v in values])

    def get_integer(self, vrs):
        return list(self._values("fmi2GetInteger", self.c_get_integer, c_int, vrs))

    def set_integer(self, vrs, values):
        self._values("fmi2SetInteger", self.c_set_integer, c_int, vrs, [int(v) for v in values])

    def get_boolean(self, vrs):
        return [bool(b) for b in self._values("fmi2GetBoolean", self.c_get_boolean, c_int, vrs)]

    def set_boolean(self, vrs, values):
        self._values("fmi2SetBoolean", self.c_set_boolean, c_int, vrs,
                     [1 if v else 0 for v in values])

    def get_string(self, vrs):
        buf = self._values("fmi2GetString", self.c_get_string, fmi2String, vrs)
        return [b.decode("utf-8") if b is not None else "" for b in buf]

    def set_string(self, vrs, values):
        self._values("fmi2SetString", self.c_set_string, fmi2String, vrs,
                     [str(v).encode("utf-8") for v in values])


def _token(md_path, fmi3):
    """The guid (FMI 2.0) or instantiationToken (FMI 3.0) of an extracted modelDescription."""
    if not fmi3:
        return fi._extracted_guid(md_path)
    from defusedxml import ElementTree as DET
    try:
        return DET.parse(str(md_path)).getroot().get("instantiationToken")
    except Exception:
        return None
