"""One instantiated FMI 3.0 co-simulation FMU, wrapping :class:`fmpy.fmi3.FMU3Slave`, with the
protocol of :class:`orchestrator.fmu_instance.FMUInstance`.

The algorithms call a component's ``c_*`` entry points with the FMI 2.0 signatures and buffers
(``double`` Reals, ``int`` Integers and Booleans). Here they are Python callables that adapt
them to FMI 3.0 (``c_entry_points = False`` in its capabilities, so the C kernels leave such a
run to the Python loops):

* Real = Float64 or Float32, Integer = Int8..UInt64 (and Enumeration, Int64 in FMI 3.0),
  Boolean = the one-byte fmi3Boolean; a value that does not fit the master's 32-bit integer
  buffers is an error naming the variable, never wrapped;
* doStep: ``eventModeUsed = false``; an early return (allowed when the FMU declares
  ``mightReturnEarlyFromDoStep``) is continued from ``lastSuccessfulTime`` to the requested
  communication point, so every component still meets the master's grid;
  ``terminateSimulation`` is reported as a discarded step whose termination
  :meth:`requested_termination` then confirms, the one path by which the master ends a run
  an FMU asked to end (:class:`~orchestrator.errors.ComponentTerminated`);
* FMU state get/set/free are FMI 3.0's own functions (same C signatures as FMI 2.0's).
"""

import ctypes
import math
import os

from fmpy.fmi3 import (
    FMU3Slave,
    fmi3Binary,
    fmi3Boolean,
    fmi3Byte,
    fmi3Float32,
    fmi3Float64,
    fmi3IntermediateUpdateCallback,
    fmi3LogMessageCallback,
    fmi3String,
)

from .errors import FMUError
from .fmu_instance import _KEYS, _LIVE, FMUInstance, _dispatch, vr_array

MAX_EARLY_RETURNS = 10_000      # early returns within one communication step, at most
_INT32 = (-2**31, 2**31 - 1)
_INT_CTYPES = {"Int8": ctypes.c_int8, "UInt8": ctypes.c_uint8, "Int16": ctypes.c_int16,
               "UInt16": ctypes.c_uint16, "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32,
               "Int64": ctypes.c_int64, "UInt64": ctypes.c_uint64,
               "Enumeration": ctypes.c_int64}
# the FMI 2.0 function named by the algorithms -> the FMI 3.0 one it stands for, in messages
FMI3_NAMES = {"fmi2GetReal": "fmi3GetFloat64", "fmi2SetReal": "fmi3SetFloat64",
              "fmi2GetInteger": "fmi3GetInt32", "fmi2SetInteger": "fmi3SetInt32",
              "fmi2GetBoolean": "fmi3GetBoolean", "fmi2SetBoolean": "fmi3SetBoolean",
              "fmi2GetString": "fmi3GetString", "fmi2SetString": "fmi3SetString",
              "fmi2DoStep": "fmi3DoStep", "fmi2GetFMUstate": "fmi3GetFMUState",
              "fmi2SetFMUstate": "fmi3SetFMUState", "fmi2FreeFMUstate": "fmi3FreeFMUState"}


def _log3(env, status, category, message):
    _dispatch(env, None, status, category, message)


_LOGGER3 = fmi3LogMessageCallback(_log3)      # module level: valid for the whole process
_NO_UPDATE = fmi3IntermediateUpdateCallback()  # NULL: no intermediate updates asked for


class FMI3Instance(FMUInstance):
    """Load, extract and instantiate one FMI 3.0 co-simulation FMU (parameters as
    :class:`~orchestrator.fmu_instance.FMUInstance`)."""

    def _slave(self, md):
        """The FMPy slave of the extracted FMU (an isolated instance loads its proxy)."""
        return FMU3Slave(guid=md.guid, unzipDirectory=self._tmp,
                         modelIdentifier=md.coSimulation.modelIdentifier,
                         instanceName=self.name)

    def _load(self, md):
        self.fmu = self._slave(md)
        f = self.fmu._functions
        self._f = f
        self._type = {v.valueReference: v.type for v in md.modelVariables}
        self._name = {v.valueReference: v.name for v in md.modelVariables}
        self._all_f64 = all(t != "Float32" for t in self._type.values())
        self._all_i32 = all(t not in _INT_CTYPES or t == "Int32" for t in self._type.values())
        self._experiment = (None, 0.0, None)
        self.early_returns = 0
        self._event = fmi3Boolean()
        self._term = fmi3Boolean()
        self._early = fmi3Boolean()
        self._last = fmi3Float64()
        self._refs = tuple(ctypes.byref(x) for x in (self._event, self._term, self._early,
                                                      self._last))
        self.c_get_real, self.c_set_real = self._get_real, self._set_real
        self.c_get_integer, self.c_set_integer = self._get_integer, self._set_integer
        self.c_get_boolean, self.c_set_boolean = self._get_boolean, self._set_boolean
        self.c_get_string, self.c_set_string = self._get_string, self._set_string
        self.c_do_step = self._do_step
        self.c_get_state = f["fmi3GetFMUState"]
        self.c_set_state = f["fmi3SetFMUState"]
        self.c_free_state = f["fmi3FreeFMUState"]

    # ------------------------------------------------------------------ lifecycle

    def instantiate(self, logging_on=True):
        self._key = next(_KEYS)
        _LIVE[self._key] = self
        resources = os.path.join(self._tmp, "resources") + os.path.sep
        try:
            c = self._f["fmi3InstantiateCoSimulation"](
                self.name.encode("utf-8"), self.md.guid.encode("utf-8"),
                resources.encode("utf-8"), False, bool(logging_on), False,
                bool(self.capabilities.early_return), None, 0, self._key, _LOGGER3,
                _NO_UPDATE)
        except Exception as exc:
            raise FMUError(f"component '{self.name}': fmi3InstantiateCoSimulation failed: {exc}",
                           component=self.name) from None
        if not c:
            last = self.last_message()
            raise FMUError(f"component '{self.name}': fmi3InstantiateCoSimulation failed"
                           + (f": {last}" if last else " (the FMU logged no reason)"),
                           component=self.name)
        self.fmu.component = c
        self.component = c
        self.instantiated = True

    def _call(self, fname, *args):
        status = self._f[fname](self.component, *args)
        if status > 1:
            self.raise_status(fname, status)
        return status

    def raise_status(self, fname, status, time=None):
        super().raise_status(FMI3_NAMES.get(fname, fname), status, time)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = start_time
        self._experiment = (tolerance, start_time, stop_time)

    def enter_initialization_mode(self):
        tol, start, stop = self._experiment
        self._call("fmi3EnterInitializationMode", tol is not None, tol or 0.0, start,
                   stop is not None, stop or 0.0)

    def exit_initialization_mode(self):
        self._call("fmi3ExitInitializationMode")

    def do_step(self, t, h):
        self.time = t
        status = self._do_step(self.component, t, h, 1)
        if status > 1:
            self.raise_status("fmi3DoStep", status, t)

    def terminate(self):
        self._call("fmi3Terminate")

    RESET = "fmi3Reset"

    def reset(self):
        super().reset()
        self._experiment = (None, 0.0, None)
        self.early_returns = 0

    def requested_termination(self):
        return self.terminated_at

    def _free_instance(self):
        self.fmu.fmi3FreeInstance(self.component)

    # ------------------------------------------------------------------ FMI 2.0-shaped entry points

    def _do_step(self, c, t, h, no_prior):
        """fmi2DoStep's signature over fmi3DoStep (module docstring): early returns are
        continued to ``t + h``; ``terminateSimulation`` returns discard (2)."""
        f = self._f["fmi3DoStep"]
        end, now, step = t + h, t, h      # the step as given (end - t may differ by an ulp)
        self.terminated_at = None         # a rolled-back request is no longer one
        for _ in range(MAX_EARLY_RETURNS):
            self._term.value = self._early.value = False
            st = f(c, now, step, no_prior, *self._refs)
            if st > 1 and not self._term.value:
                return st
            if self._term.value:
                last = self._last.value
                self.terminated_at = last if math.isfinite(last) else now
                return 2
            if not self._early.value:
                return st
            last = self._last.value
            self.early_returns += 1
            if not (now < last < end) or not math.isfinite(last):
                if math.isfinite(last) and last >= end:
                    return st
                self._note(f"fmi3DoStep returned early at lastSuccessfulTime={last!r} "
                           f"(step {now!r} -> {end!r}): no progress")
                return 3
            now, step = last, end - last
        self._note(f"fmi3DoStep returned early {MAX_EARLY_RETURNS} times in the step "
                   f"{t!r} -> {end!r}")
        return 3

    def _note(self, text):
        """A message of ours about the FMU, kept like its own log lines (raise_status adds
        the last one to the error)."""
        self.log_records.append((3, "orchestrator", text))
        self.log_lines.append(f"[error] orchestrator: {text}")
        self.n_logged += 1

    def _get_real(self, c, vr, n, buf):
        if self._all_f64:
            return self._f["fmi3GetFloat64"](c, vr, n, buf, n)
        for i in range(n):
            one = vr_array([vr[i]])
            if self._type.get(vr[i]) == "Float32":
                x = fmi3Float32()
                st = self._f["fmi3GetFloat32"](c, one, 1, ctypes.byref(x), 1)
                buf[i] = x.value
            else:
                x = fmi3Float64()
                st = self._f["fmi3GetFloat64"](c, one, 1, ctypes.byref(x), 1)
                buf[i] = x.value
            if st > 1:
                return st
        return 0

    def _set_real(self, c, vr, n, buf):
        if self._all_f64:
            return self._f["fmi3SetFloat64"](c, vr, n, buf, n)
        worst = 0
        for i in range(n):
            one = vr_array([vr[i]])
            if self._type.get(vr[i]) == "Float32":
                st = self._f["fmi3SetFloat32"](c, one, 1, (fmi3Float32 * 1)(buf[i]), 1)
            else:
                st = self._f["fmi3SetFloat64"](c, one, 1, (fmi3Float64 * 1)(buf[i]), 1)
            if st > 1:
                return st
            worst = max(worst, st)
        return worst

    def _get_integer(self, c, vr, n, buf):
        if self._all_i32:
            return self._f["fmi3GetInt32"](c, vr, n, buf, n)
        for i in range(n):
            t = self._type.get(vr[i], "Int32")
            x = _INT_CTYPES[t]()
            fname = "fmi3GetInt64" if t == "Enumeration" else f"fmi3Get{t}"
            st = self._f[fname](c, vr_array([vr[i]]), 1, ctypes.byref(x), 1)
            if st > 1:
                return st
            if not _INT32[0] <= x.value <= _INT32[1]:
                self._note(f"{t} '{self._name.get(vr[i], vr[i])}' = {x.value} does not fit "
                           "the master's 32-bit Integer values")
                return 3
            buf[i] = x.value
        return 0

    def _set_integer(self, c, vr, n, buf):
        if self._all_i32:
            return self._f["fmi3SetInt32"](c, vr, n, buf, n)
        for i in range(n):
            t = self._type.get(vr[i], "Int32")
            ct = _INT_CTYPES[t]
            v = int(buf[i])
            lo, hi = _range(ct)
            if not lo <= v <= hi:
                self._note(f"value {v} for {t} '{self._name.get(vr[i], vr[i])}' is out of its "
                           f"range {lo}..{hi}")
                return 3
            fname = "fmi3SetInt64" if t == "Enumeration" else f"fmi3Set{t}"
            st = self._f[fname](c, vr_array([vr[i]]), 1, (ct * 1)(v), 1)
            if st > 1:
                return st
        return 0

    def _get_boolean(self, c, vr, n, buf):
        tmp = (fmi3Boolean * max(n, 1))()
        st = self._f["fmi3GetBoolean"](c, vr, n, tmp, n)
        for i in range(n):
            buf[i] = 1 if tmp[i] else 0
        return st

    def _set_boolean(self, c, vr, n, buf):
        return self._f["fmi3SetBoolean"](c, vr, n, (fmi3Boolean * max(n, 1))(
            *[bool(buf[i]) for i in range(n)]), n)

    def _get_string(self, c, vr, n, buf):
        return self._f["fmi3GetString"](c, vr, n, buf, n)

    def _set_string(self, c, vr, n, buf):
        return self._f["fmi3SetString"](c, vr, n, buf, n)

    # ------------------------------------------------------------------ values

    def _checked(self, fname, fn, *args):
        st = fn(self.component, *args)
        if st > 1:
            self.raise_status(fname, st)
        return st

    def get_real(self, vrs):
        n = len(vrs)
        buf = (fmi3Float64 * n)()
        self._checked("fmi2GetReal", self._get_real, vr_array(vrs), n, buf)
        return list(buf)

    def set_real(self, vrs, values):
        n = len(vrs)
        self._checked("fmi2SetReal", self._set_real, vr_array(vrs), n,
                      (fmi3Float64 * n)(*values))

    def get_integer(self, vrs):
        n = len(vrs)
        buf = (ctypes.c_int32 * n)()
        self._checked("fmi2GetInteger", self._get_integer, vr_array(vrs), n, buf)
        return list(buf)

    def set_integer(self, vrs, values):
        """Integers of any FMI 3.0 width, set each as its own type (a parameter may be wider
        than the 32 bits of the master's connection buffers)."""
        for vr, v in zip(vrs, values, strict=True):
            t = self._type.get(vr, "Int32")
            ct = _INT_CTYPES.get(t, ctypes.c_int32)
            fname = "fmi3SetInt64" if t == "Enumeration" else f"fmi3Set{t}"
            self._call(fname, vr_array([vr]), 1, (ct * 1)(int(v)), 1)

    def get_boolean(self, vrs):
        n = len(vrs)
        buf = (ctypes.c_int * n)()
        self._checked("fmi2GetBoolean", self._get_boolean, vr_array(vrs), n, buf)
        return [bool(b) for b in buf]

    def set_boolean(self, vrs, values):
        n = len(vrs)
        self._call("fmi3SetBoolean", vr_array(vrs), n,
                   (fmi3Boolean * n)(*[bool(v) for v in values]), n)

    def get_string(self, vrs):
        n = len(vrs)
        buf = (fmi3String * n)()
        self._call("fmi3GetString", vr_array(vrs), n, buf, n)
        return [b.decode("utf-8") if b is not None else "" for b in buf]

    def set_string(self, vrs, values):
        n = len(vrs)
        self._call("fmi3SetString", vr_array(vrs), n,
                   (fmi3String * n)(*[str(v).encode("utf-8") for v in values]), n)

    def get_binary(self, vrs):
        n = len(vrs)
        sizes, values = (ctypes.c_size_t * n)(), (fmi3Binary * n)()
        self._call("fmi3GetBinary", vr_array(vrs), n, sizes, values, n)
        return [bytes(values[i][:sizes[i]]) if values[i] else b"" for i in range(n)]

    def set_binary(self, vrs, values):
        n = len(vrs)
        bufs = [(fmi3Byte * max(len(v), 1)).from_buffer_copy(bytes(v) or b"\0") for v in values]
        sizes = (ctypes.c_size_t * n)(*[len(v) for v in values])
        ptrs = (fmi3Binary * n)(*[ctypes.cast(b, fmi3Binary) for b in bufs])
        self._call("fmi3SetBinary", vr_array(vrs), n, sizes, ptrs, n)

    def set_values(self, variables, values):
        binary = [(v, x) for v, x in zip(variables, values, strict=True) if v.type == "Binary"]
        if binary:
            self.set_binary([v.valueReference for v, _ in binary], [x for _, x in binary])
        rest = [(v, x) for v, x in zip(variables, values, strict=True) if v.type != "Binary"]
        if rest:
            super().set_values([v for v, _ in rest], [x for _, x in rest])

    def get_values(self, variables):
        out = [None] * len(variables)
        binary = [i for i, v in enumerate(variables) if v.type == "Binary"]
        if binary:
            for i, b in zip(binary, self.get_binary([variables[i].valueReference
                                                     for i in binary]), strict=True):
                out[i] = b
        rest = [i for i, v in enumerate(variables) if v.type != "Binary"]
        if rest:
            for i, x in zip(rest, super().get_values([variables[i] for i in rest]),
                            strict=True):
                out[i] = x
        return out


def _range(ct):
    bits = 8 * ctypes.sizeof(ct)
    signed = ct(-1).value < 0
    return (-2**(bits - 1), 2**(bits - 1) - 1) if signed else (0, 2**bits - 1)
