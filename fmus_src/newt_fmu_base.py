"""Shared pythonfmu base class of the Newt FMUs.

Every Newt FMU declares its interface once, as a list of :class:`Var` (``newt_fmu_vars``: name,
type, causality, unit, start, min/max, description and, for outputs, the inputs it depends on
directly). From that list this base class

* registers the pythonfmu variables (value reference = position in the list),
* writes a complete FMI 2.0 ``modelDescription.xml`` (``to_xml``, by ``newt_fmu_xml``):
  UnitDefinitions, units on every Real, min/max, ModelStructure Outputs *with* ``dependencies``
  and InitialUnknowns, DefaultExperiment and the model metadata; plain pythonfmu omits most of
  this,
* serves get/set with a lean hot path: a Real get or set is one call of a function compiled for
  its list of value references (checked once, cached per list; plain attribute loads and
  stores, never through the instance ``__dict__``, which would slow every later attribute
  access),
* recomputes direct-feedthrough outputs when an input was set since the last evaluation
  (an output read after ``fmi2SetReal`` reflects the new inputs, as FMI requires),
* saves and restores the *complete* state (``canGetAndSetFMUstate``/``canSerializeFMUstate``):
  registered variables plus the physics state the subclass reports,
* turns every exception into a logged, named error and never lets one escape into pythonfmu
  (its C++ layer would report fmi2Fatal and free the Python instance, so that a later
  ``fmi2FreeInstance`` crashes the process): ``fmi2DoStep`` returns ``fmi2Discard``
  (``do_step() -> False``); an initialisation error is logged and latched, and every later step
  is discarded,
* never lets a NaN or Inf out (outputs are checked after every evaluation, calculated
  parameters at initialisation; a failed evaluation restores the previous values),
* checks every Real parameter against its declared ``min``/``max`` (and for being finite) at
  initialisation, before the physics' own checks,
* follows the FMI 2.0 co-simulation state table where the FMI layer lets Python see the call:
  a call the table forbids, or a doStep with a step that is not finite and > 0 or ends past the
  stopTime, is refused like an fmi2Error (logged, latched: every later doStep returns
  fmi2Discard until a state from before is restored or the instance is reset). Neither FMI
  layer that runs these classes (``fmus_src/fmi/newt_py_fmi2.c`` in the linux64 binary,
  PythonFMU 0.7's in the win64 one) lets Python return fmi2Error: ``do_step() -> False`` is
  fmi2Discard, every other call returns fmi2OK, and an exception is fmi2Error (ours) or
  fmi2Fatal (PythonFMU's; see ``exit_initialization_mode``).

A subclass implements ``_build`` (validate parameters, make physics objects, calculated
parameters), ``_initial_state``, ``_advance(t, h)`` (integrate the held inputs over one step),
``_evaluate`` (outputs from state and current inputs) and ``_get_internal``/``_set_internal``
(the physics state as a JSON-able list).

The declaration helpers are re-exported here, so an FMU script imports everything it needs from
this module. This module and its siblings (``newt_fmu_vars``, ``newt_fmu_xml``,
``newt_fmu_access``) are copied into every FMU under unique names by ``build_fmus.py``; they keep
no mutable module-level state (but the table of compiled get/set accessors, pure functions of
variable names) and import nothing of the project but ``newt_physics.units``.
"""

from __future__ import annotations

import json
import math
import sys
from abc import abstractmethod
from typing import Sequence
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from newt_fmu_access import accessor, bounded_store, getter
from newt_fmu_vars import (
    NOMINALS,
    POSITIVE,
    UNITS,
    Var,
    cparam,
    inp,
    nominal_of,
    out,
    param,
    physics_param,
    variability,
)
from newt_fmu_xml import documentation_html, fmu_guid, model_description, variable_rows

__all__ = ["Var", "param", "cparam", "inp", "out", "physics_param", "NewtFmuBase", "UNITS",
           "NOMINALS", "model_description", "fmu_guid", "nominal_of", "POSITIVE"]

_VARIABLE_CLASSES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}

# FMI 2.0 co-simulation states (``_mode``) -> names in messages, and what may be set there
_STATE_NAMES = {"instantiated": "Instantiated", "init": "InitializationMode",
                "step": "StepComplete", "terminated": "Terminated"}
_SET_TABLES = {"instantiated": "_set_before", "init": "_set_before", "step": "_set_after",
               "terminated": "_set_none"}
# a step may end past the stopTime by this much (relative) to allow for rounding in the master
_STOP_TOLERANCE = 1e-9


class NewtFmuBase(Fmi2Slave):
    """Base class: declarative interface, full model description, state, error handling.

    Subclasses set the class attributes ``VARIABLES`` (list of :class:`Var`), ``DESCRIPTION``,
    ``EQUATIONS`` (list of (thesis reference, text) for the documentation), ``CONVENTIONS``
    (list of str), ``DEFAULT_STEP``, ``DEFAULT_STOP`` (the native twins' Model Exchange also
    ``STATES`` and ``EVENT_INDICATORS``) and implement the abstract hooks.
    """

    VARIABLES: Sequence[Var] = ()
    DESCRIPTION = ""
    EQUATIONS: Sequence[tuple] = ()
    CONVENTIONS: Sequence[str] = ()
    DEFAULT_STEP = 1e-3
    DEFAULT_STOP = 1.0
    # the native twins' Model Exchange interface: (state, derivative) pairs of variable names, in
    # the order of the continuous-state vector, and the event indicators as (name, unit,
    # description) (FMI 3.0 declares them as local variables)
    MODEL_EXCHANGE = False  # the native twins declare a ModelExchange interface
    STATES: Sequence[tuple] = ()
    EVENT_INDICATORS: Sequence[tuple] = ()
    # set by build_fmus.py in the bundled copy of each script: the content hash of the build
    BUILD_ID = ""
    MODEL_VERSION = "0.1.0"

    author = "Newt simulation team (models: Lange, KTH 2015)"
    license = "MIT"
    copyright = "Newt simulation team"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = type(self)
        # Fmi2Slave.__init__ sets these to None on the instance: restore the class values
        self.version = cls.MODEL_VERSION
        self.description = cls.DESCRIPTION
        self.author = cls.author
        self.license = cls.license
        self.copyright = cls.copyright
        # FMI 2.0 instanceName: non-empty, not only white space. Raising here is safe (unlike
        # in any later call): PythonFMU's fmi2Instantiate then logs it and returns NULL.
        if not str(self.instance_name).strip():
            raise ValueError(f"{cls.__name__}: fmi2Instantiate needs a non-blank instanceName, "
                             f"not {self.instance_name!r}")
        self._mode = "instantiated"  # -> "init" -> "step" -> "terminated" (see _STATE_NAMES)
        self._state = ()  # physics state: an immutable tuple (see _get_internal)
        self._dirty = True  # always True in "instantiated": every get goes to _refresh
        self._t = 0.0
        self._stop = None  # stopTime of fmi2SetupExperiment (None: not defined)
        self._t_max = _FLOAT_MAX  # latest end of a step accepted (stopTime + tolerance)
        names = [v.name for v in cls.VARIABLES]
        if len(set(names)) != len(names):
            raise ValueError(f"{cls.__name__}: duplicate variable names")
        for v in cls.VARIABLES:
            if v.type == "Real" and v.unit not in UNITS:
                raise ValueError(f"{cls.__name__}.{v.name}: unit '{v.unit}' is not defined")
            setattr(self, v.name, v.start if v.start is not None else _zero(v.type))
            kw = dict(causality=Fmi2Causality[v.causality], description=v.description or None,
                      variability=Fmi2Variability[variability(v)])
            self.register_variable(_VARIABLE_CLASSES[v.type](v.name, **kw))
        # value reference -> attribute name, per type and state: a dict holds only the
        # references allowed, so a wrong type, a reference that does not exist or one that
        # PythonFMU passed as a negative int (>= 2**31) is a KeyError, never a wrapped index
        n = len(cls.VARIABLES)
        self._names_all = tuple(names)
        # every value in one compiled read: fmi2GetFMUstate runs once per macro step under a
        # master that can roll back (orchestrator --tolerance)
        self._get_all = getter(names)

        def table(ok):
            return {t: {i: v.name for i, v in enumerate(cls.VARIABLES) if v.type == t and ok(v)}
                    for t in _VARIABLE_CLASSES}

        self._get_names = table(lambda v: True)
        self._set_before = table(lambda v: v.causality in ("parameter", "input"))
        self._set_after = table(lambda v: v.causality == "input")
        self._set_none = table(lambda v: False)
        self._set_names = self._set_before
        self._real_get = self._get_names["Real"]
        self._real_set = self._set_names["Real"]
        # per tuple of value references as a master passes them every step: one C call that
        # reads them all (get), the names to write (set; cleared when the settable set changes)
        self._real_getters = {}
        self._real_setters = {}
        self._typed_getters = {}  # (type, references) -> compiled getter with the conversion
        self._outputs = tuple(v.name for v in cls.VARIABLES
                              if v.causality in ("output", "calculatedParameter")
                              and v.type == "Real")
        self._param_names = tuple(v.name for v in cls.VARIABLES if v.causality == "parameter")
        self._real_params = tuple(v for v in cls.VARIABLES
                                  if v.causality == "parameter" and v.type == "Real")
        self._cparams = frozenset(v.name for v in cls.VARIABLES
                                  if v.causality == "calculatedParameter")
        self._built_for = None
        # latched error message: steps are refused (see exit_initialization_mode)
        self._error = None
        # every output (any type): snapshot before a step, restored if the step fails; with
        # the calculated parameters: snapshot before an initialisation, restored if it fails
        self._out_all = tuple(v.name for v in cls.VARIABLES if v.causality == "output")
        self._snapshot = getter(self._out_all)
        self._computed = self._out_all + tuple(v.name for v in cls.VARIABLES
                                               if v.causality == "calculatedParameter")
        self._snapshot_computed = getter(self._computed)
        assert len(self._names_all) == n

    # ------------------------------------------------------------------ hooks for subclasses
    @abstractmethod
    def _build(self) -> None:
        """Validate the parameters, build the physics objects, set calculated parameters."""

    @abstractmethod
    def _initial_state(self) -> None:
        """Set ``self._state`` (immutable tuple) from the parameters (start of the simulation)."""

    @abstractmethod
    def _advance(self, t: float, h: float) -> None:
        """Advance ``self._state`` from t to t + h with the inputs held.

        Must replace ``self._state`` by a new tuple (never mutate it): on failure the base
        class restores the old tuple, so a discarded step leaves the FMU unchanged.
        """

    @abstractmethod
    def _evaluate(self):
        """Compute all outputs from the state and the current inputs.

        Return the Real output values just computed (any sequence; used for the cheap
        non-finite check) or None (then every Real output is read back and checked).
        """

    def _get_internal(self) -> list:
        """Physics state not held in registered variables, as a JSON-able list."""
        return list(self._state)

    def _set_internal(self, internal: list) -> None:
        """Restore what :meth:`_get_internal` returned."""
        self._state = tuple(internal)

    # ------------------------------------------------------------------ FMI life cycle
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        # PythonFMU 0.7 calls this from fmi2SetupExperiment with stopTime/tolerance or None
        if self._mode != "instantiated":
            return self._forbidden("fmi2SetupExperiment")
        t0 = float(start_time)
        stop = None if stop_time is None else float(stop_time)
        if not math.isfinite(t0):
            return self._latch(f"fmi2SetupExperiment(startTime = {t0!r}) refused: startTime "
                               "must be finite")
        if stop is not None and not (math.isfinite(stop) and stop >= t0):
            return self._latch(f"fmi2SetupExperiment(stopTime = {stop!r}) refused: stopTime must "
                               f"be finite and >= startTime = {t0!r}")
        self._t = t0
        self._set_stop(stop)

    def _set_stop(self, stop):
        self._stop = stop
        self._t_max = (_FLOAT_MAX if stop is None
                       else stop + _STOP_TOLERANCE * max(1.0, abs(stop)))

    def enter_initialization_mode(self):
        if self._mode != "instantiated":
            return self._forbidden("fmi2EnterInitializationMode")
        self._enter("init")
        self._dirty = True

    def exit_initialization_mode(self):
        # Never raise out of an FMI call: pythonfmu's C++ layer turns an exception into
        # fmi2Fatal *and* releases the Python instance, so a later fmi2FreeInstance crashes the
        # process (double Py_DECREF, pythonfmu 0.7.0). It ignores what this returns (the call
        # answers fmi2OK whatever the logged status), so errors are logged and latched instead;
        # every following fmi2DoStep returns fmi2Discard.
        if self._mode != "init":
            return self._forbidden("fmi2ExitInitializationMode")
        try:
            self._initialise()
        except Exception as exc:
            self._latch(f"initialisation failed: {exc}")
        self._enter("step")

    def terminate(self):
        if self._mode != "step":
            return self._forbidden("fmi2Terminate")
        self._enter("terminated")

    def _enter(self, mode: str):
        self._mode = mode
        self._set_names = getattr(self, _SET_TABLES[mode])
        self._real_set = self._set_names["Real"]
        self._real_setters = {}

    def _forbidden(self, call: str):
        """A call the FMI 2.0 CS state table forbids in the current state: refused as an
        fmi2Error would be (logged and latched)."""
        self._latch(f"{call} is not allowed in the {_STATE_NAMES[self._mode]} state (FMI 2.0 "
                    "co-simulation); refused")

    def _parameter_values(self) -> tuple:
        return tuple(getattr(self, n) for n in self._param_names)

    def _parameter_map(self) -> dict:
        """``{name: value}`` of the parameters, for the physics builders (``from_mapping``): the
        declaration names them once, so no wrapper lists them again in positional order."""
        return dict(zip(self._param_names, self._parameter_values(), strict=True))

    def _parameter_key(self) -> str:
        """The parameters as a key of the physics built from them: ``repr`` tells -0.0 from 0.0
        (``==`` does not), as the physics may."""
        return repr(self._parameter_values())

    def _do_build(self):
        self._built_for = None
        # the declared bounds first: a value outside them is named as itself, not as the
        # overflow it would cause in the physics (which then checks its own conditions)
        self._check_parameters()
        self._build()
        self._built_for = self._parameter_key()

    def _check_parameters(self):
        """Raise naming the first Real parameter that is not finite or outside its declared
        ``min``/``max`` (same wording as ``newt_physics.errors``)."""
        for v in self._real_params:
            val = getattr(self, v.name)
            if math.isfinite(val) and (v.min is None or val >= v.min) and \
                    (v.max is None or val <= v.max):
                continue
            lo = "0" if v.min == POSITIVE else None if v.min is None else f"{v.min:g}"
            if not math.isfinite(val):
                reason = "must be finite"
            elif v.max is not None:
                reason = (f"must lie in ({lo}, {v.max:g}]" if v.min == POSITIVE else
                          f"must lie in [{lo}, {v.max:g}]" if lo is not None else
                          f"must be <= {v.max:g}")
            elif v.min == POSITIVE:
                reason = ("must be > 0" if val <= 0.0 else
                          f"must be > 0 and not subnormal (>= {POSITIVE!r})")
            else:
                reason = f"must be >= {lo}"
            unit = f" {v.unit}" if v.unit not in ("", "1") else ""
            raise ValueError(f"parameter '{v.name}' = {val!r}{unit} is invalid: {reason}")

    def _initialise(self):
        # all or nothing: a failure leaves the outputs and calculated parameters as they were
        # (finite), never half-computed or NaN
        snap = self._snapshot_computed(self)
        old = self._state
        try:
            # the physics (and the calculated parameters) are functions of the parameters
            # alone: built again only when they changed (a master reads outputs in
            # initialisation mode after every set, each read initialising anew)
            if self._built_for != self._parameter_key():
                self._do_build()
            self._initial_state()
            self._check_outputs(self._evaluate())
            self._check_outputs()  # calculated parameters too
        except Exception:
            for n, val in zip(self._computed, snap, strict=True):
                setattr(self, n, val)
            self._state = old
            self._built_for = None  # the calculated parameters restored: build again
            raise
        self._dirty = False

    def do_step(self, current_time, step_size):
        if self._error is not None:
            self._fail(f"doStep(t = {current_time:.9g} s) refused after an earlier error: "
                       f"{self._error}")
            return False
        end = current_time + step_size
        if not (self._mode == "step" and 0.0 < step_size < _INF and -_INF < current_time < _INF
                and end <= self._t_max):
            self._bad_step(current_time, step_size, end)
            return False
        old = self._state  # immutable: restoring it is free
        snap = self._snapshot(self)
        try:
            self._advance(current_time, step_size)
            values = self._evaluate()
            if values is None or not _isfinite(sum(values)):  # _check_outputs' common case
                self._check_outputs(values)
            self._dirty = False
            self._t = end
            return True
        except Exception as exc:
            self._fail(f"doStep(t = {current_time:.9g} s, h = {step_size:.9g} s) failed: {exc}")
            self._state = old
            self._restore(snap)
            return False

    def _bad_step(self, t, h, end):
        """Refuse (latched, as fmi2Error) a doStep the state table or its arguments forbid."""
        if self._mode != "step":
            return self._forbidden("fmi2DoStep")
        what = f"doStep(t = {t:.9g} s, h = {h:.9g} s) refused"
        if not math.isfinite(t):
            reason = "the communication point must be finite"
        elif not 0.0 < h < _INF:
            reason = "the communication step size must be finite and > 0"
        elif not math.isfinite(end):
            reason = "t + h overflows"
        else:
            reason = (f"it ends at {end:.9g} s, past the stopTime {self._stop:.9g} s of "
                      "fmi2SetupExperiment")
        self._latch(f"{what}: {reason}")

    def _latch(self, message: str):
        """Log an error and refuse further steps (until a state from before it is restored)."""
        self._error = message
        self._fail(message)

    # ------------------------------------------------------------------ get / set (hot path)
    def _refresh(self, vtype: str = "Real"):
        """Re-evaluate outputs after inputs (or, in initialisation mode, parameters) changed."""
        mode = self._mode
        if mode == "instantiated":  # nothing computed yet: FMI forbids reading here
            return self._forbidden(f"fmi2Get{vtype}")
        if self._error is not None or mode == "terminated":
            return
        if mode == "init":
            try:
                self._initialise()
            except Exception as exc:  # parameters may still change before exitInitializationMode
                self.log(f"{self.instance_name}: outputs not available yet: {exc}",
                         Fmi2Status.warning)
                self._dirty = False
            return
        snap = self._snapshot(self)
        try:
            self._check_outputs(self._evaluate())
            self._dirty = False
        except Exception as exc:  # keep the last valid outputs; the next doStep discards
            self._restore(snap)
            self._dirty = False
            self._latch(f"evaluating the outputs for the new inputs failed: {exc}")

    def _restore(self, snap):
        for n, val in zip(self._out_all, snap, strict=True):
            setattr(self, n, val)

    def get_real(self, vrs):
        if self._dirty:
            self._refresh()
        key = tuple(vrs)
        get = self._real_getters.get(key)
        if get is None:
            names = self._real_get
            if not all(vr in names for vr in key):
                return self._bad_access(vrs, "Real", False, 0.0)
            get = bounded_store(self._real_getters, key,
                                accessor("get", [names[vr] for vr in key]))
        return get(self)

    def set_real(self, vrs, values):
        key = tuple(vrs)
        put = self._real_setters.get(key)
        if put is None:
            table = self._real_set
            if not all(vr in table for vr in key):
                # the values up to the bad reference are set, then the error is latched
                try:
                    for vr, value in zip(vrs, values, strict=True):
                        setattr(self, table[vr], value)
                except KeyError:
                    self._bad_access(vrs, "Real", True, 0.0)
                self._dirty = True
                return
            put = bounded_store(self._real_setters, key,
                                accessor("set", [table[vr] for vr in key]))
        if type(values) is list and len(values) == len(key):  # what PythonFMU passes
            put(self, values)
        else:  # as the compiled setter's loop would: a length mismatch raises after a prefix
            for name, value in zip(put.names, values, strict=True):
                setattr(self, name, value)
        self._dirty = True

    def _get_typed(self, vrs, vtype, conv):
        if self._dirty:
            self._refresh(vtype)
        key = (vtype, tuple(vrs))
        get = self._typed_getters.get(key)
        if get is None:
            names = self._get_names[vtype]
            if not all(vr in names for vr in key[1]):
                return self._bad_access(vrs, vtype, False, _zero(vtype))
            get = bounded_store(self._typed_getters, key,
                                accessor("get", [names[vr] for vr in key[1]], conv))
        return get(self)

    def _set_typed(self, vrs, values, vtype, conv):
        names = self._set_names[vtype]
        try:
            for vr, value in zip(vrs, values, strict=True):
                setattr(self, names[vr], conv(value))
        except (KeyError, TypeError, ValueError):
            self._bad_access(vrs, vtype, True, None)
        self._dirty = True

    def get_integer(self, vrs):
        return self._get_typed(vrs, "Integer", int)

    def get_boolean(self, vrs):
        return self._get_typed(vrs, "Boolean", bool)

    def get_string(self, vrs):
        return self._get_typed(vrs, "String", str)

    def set_integer(self, vrs, values):
        self._set_typed(vrs, values, "Integer", int)

    def set_boolean(self, vrs, values):
        self._set_typed(vrs, values, "Boolean", bool)

    def set_string(self, vrs, values):
        self._set_typed(vrs, values, "String", str)

    def _bad_access(self, vrs, vtype, settable, fill):
        """Log and latch an invalid get/set; a get still returns one value per reference."""
        table = self._set_names[vtype] if settable else self._get_names[vtype]
        out = []
        for vr in vrs:
            name = table.get(vr)
            if name is None:
                vr_host = vr & 0xFFFFFFFF  # PythonFMU passes a reference >= 2**31 as negative
                if vr_host < len(self._names_all):
                    v = type(self).VARIABLES[vr_host]
                    what = (f"settable {vtype} variable in the {_STATE_NAMES[self._mode]} "
                            "state" if settable else f"readable {vtype} variable")
                    msg = (f"valueReference {vr_host} ('{v.name}', {v.type} {v.causality}) is "
                           f"not a {what}")
                else:
                    msg = f"valueReference {vr_host} does not exist"
                self._latch(msg)
            out.append(fill if name is None else getattr(self, name))
        return out

    # ------------------------------------------------------------------ checks and logging
    def _check_outputs(self, values=None):
        """Raise naming the first non-finite Real output (or calculated parameter).

        ``values`` (what ``_evaluate`` returned: the Real outputs it computed) makes the common
        case one ``sum``; otherwise, and to find the culprit, every Real output is checked
        (one by one: finite values may overflow a sum).
        """
        if values is not None and math.isfinite(sum(values)):
            return
        isfinite = math.isfinite
        for n in self._outputs:
            val = getattr(self, n)
            if not isfinite(val):
                if n in self._cparams:
                    raise ArithmeticError(f"calculated parameter '{n}' = {val!r} is not finite")
                raise ArithmeticError(f"output '{n}' = {val!r} is not finite "
                                      f"(inputs: {self._input_summary()})")

    def _input_summary(self) -> str:
        return ", ".join(f"{v.name} = {getattr(self, v.name)!r}" for v in type(self).VARIABLES
                         if v.causality == "input")

    def _fail(self, message: str):
        self.log(f"{self.instance_name} ({type(self).__name__}): {message}", Fmi2Status.error)

    # ------------------------------------------------------------------ FMU state
    # Allowed in every state (FMI 2.0 CS), Instantiated included; holds everything a later call
    # can observe: the variables, state, time, stopTime, the latched error and the physics state.
    def _get_fmu_state(self):
        try:
            return {"model": type(self).__name__, "vars": list(self._get_all(self)),
                    "mode": self._mode, "t": self._t, "stop": self._stop, "dirty": self._dirty,
                    "error": self._error, "internal": self._get_internal()}
        except Exception as exc:  # never raise into pythonfmu (see exit_initialization_mode)
            self._fail(f"fmi2GetFMUstate failed: {type(exc).__name__}: {exc}")
            return {"invalid": f"fmi2GetFMUstate failed: {exc}"}

    def _set_fmu_state(self, state):
        try:
            if not isinstance(state, dict):
                raise ValueError("not a Newt FMU state")
            if "invalid" in state:
                raise ValueError(state["invalid"])
            model, values, mode = state.get("model"), state["vars"], state["mode"]
            if model != type(self).__name__:
                raise ValueError(f"a state of {model!r}, not of {type(self).__name__}")
            if len(values) != len(self._names_all) or mode not in _STATE_NAMES:
                raise ValueError("not a state of this FMU version")
            t, stop, internal = float(state["t"]), state["stop"], list(state["internal"])
            for n, val in zip(self._names_all, values, strict=True):
                setattr(self, n, val)
            self._t = t
            self._set_stop(None if stop is None else float(stop))
            self._error = state["error"]
            self._set_internal(internal)
            self._enter(mode)
            if mode in ("instantiated", "init"):
                # the calculated parameters restored may predate any build: the next
                # initialisation builds again
                self._built_for = None
            elif self._built_for != self._parameter_key():
                # physics objects from the restored parameters (deterministic); kept if
                # unchanged so that a rollback does not recompute caches (matrix exponentials)
                try:
                    self._do_build()
                except Exception:
                    if self._error is None:
                        raise
                    # a state with a latched error (failed initialisation) need not build
            self._dirty = bool(state["dirty"]) or mode == "instantiated"
        except Exception as exc:
            self._latch(f"fmi2SetFMUstate failed: {type(exc).__name__}: {exc}")

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        # JSON writes floats with repr(): exact round trip (an input the master set to NaN or
        # Inf is written as Python's json writes it, NaN/Infinity, and read back the same)
        try:
            return json.dumps(state).encode("utf-8")
        except Exception as exc:  # never raise into pythonfmu (see exit_initialization_mode)
            return json.dumps({"invalid": f"state not serializable: {exc}"}).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        try:
            state = json.loads(data.decode("utf-8"))
            if not isinstance(state, dict):
                raise ValueError("not a Newt FMU state")
            return state
        except Exception as exc:
            return {"invalid": f"serialized state unreadable: {exc}"}

    # ------------------------------------------------------------------ helpers for subclasses
    def resolve_resource(self, name: str, parameter: str = "table_file") -> str:
        """Absolute path of file ``name`` given by String parameter ``parameter``.

        An absolute path is used as is; a relative name is looked up in the FMU's resources
        folder first (bundled tables), then relative to the working directory.
        """
        import os
        if not name:
            raise ValueError(f"parameter '{parameter}' = '' is invalid: a file name is required")
        if os.path.isabs(name):
            if os.path.isfile(name):
                return name
        else:
            if self.resources:
                cand = os.path.join(self.resources, name)
                if os.path.isfile(cand):
                    return cand
            if os.path.isfile(name):
                return os.path.abspath(name)
        raise ValueError(f"parameter '{parameter}' = {name!r} is invalid: file not found (as a "
                         f"path, nor in the FMU resources {self.resources!r})")

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict = {}) -> Element:  # noqa: B006 (pythonfmu signature)
        cls = type(self)
        from pythonfmu import __version__ as pfmu_version

        build_id = cls.BUILD_ID or "development"
        return model_description(
            cls, guid=fmu_guid(cls.__name__, build_id),
            generation_tool=f"PythonFMU {pfmu_version} with newt_fmu_base (build {build_id})",
            needs_execution_tool=True, log_categories=self.log_categories)

    # ------------------------------------------------------------------ documentation
    @classmethod
    def variable_rows(cls):
        """The declaration as table rows (``newt_fmu_xml.variable_rows``)."""
        return variable_rows(cls)

    @classmethod
    def documentation_html(cls) -> str:
        """``documentation/index.html`` (``newt_fmu_xml.documentation_html``)."""
        return documentation_html(cls)


_INF = math.inf
_isfinite = math.isfinite
_FLOAT_MAX = sys.float_info.max


def _zero(vtype: str):
    return {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[vtype]
