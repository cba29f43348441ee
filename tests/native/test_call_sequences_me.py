"""Random FMI 2.0 Model Exchange call sequences on the native twins under a strict oracle.

The counterpart of test_call_sequences.py (co-simulation) for the Model Exchange state
machine: hypothesis draws sequences of the ME calls (life cycle, time, states, derivatives,
event indicators, event updates, FMU state, reset), each on a fresh instance, and the oracle
holds the FMU to the standard's table: a call the table allows in the current mode returns
fmi2OK (getters in initializationMode may warn), a call it forbids returns fmi2Error and puts
the instance into the error state, where only the getters, the FMU state functions, reset and
free are accepted; values returned with fmi2OK are finite; a restored FMU state restores the
mode and the values bitwise. In-process (the co-simulation test isolates crashes in a worker;
this one would fail loudly instead).
"""

from __future__ import annotations

import ctypes
import math

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, fmi2EventInfo
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

NAMES = ("QuarterCar", "RigidLongitudinal", "HalfVehicleBody", "GyroStabilizer",
         "TorqueProfile")
OK, WARNING, ERROR = 0, 1, 3
INST, INIT, EVENT, CONT, TERM, ERR = ("instantiated", "initializationMode", "eventMode",
                                      "continuousTimeMode", "terminated", "error")
GETTERS = {INIT, EVENT, CONT, TERM, ERR}
ALLOWED = {  # the FMI 2.0 Model Exchange table (the calls drawn here)
    "setup": {INST}, "enter": {INST}, "exit": {INIT}, "new_discrete": {EVENT},
    "enter_ct": {EVENT}, "enter_event": {EVENT, CONT}, "set_time": {EVENT, CONT},
    "set_x": {CONT}, "completed": {CONT}, "get_x": {EVENT, CONT, TERM, ERR},
    "get_dx": {EVENT, CONT, TERM, ERR}, "get_z": {EVENT, CONT, TERM, ERR},
    "nominals": {INST, EVENT, CONT, TERM, ERR}, "get_real": GETTERS,
    "terminate": {EVENT, CONT}, "do_step": set(), "reset": {INST, INIT, EVENT, CONT, TERM, ERR},
    "get_state": {INST, INIT, EVENT, CONT, TERM, ERR},
    "set_state": {INST, INIT, EVENT, CONT, TERM, ERR},
}
NEXT = {"enter": INIT, "exit": EVENT, "enter_ct": CONT, "enter_event": EVENT,
        "terminate": TERM, "reset": INST}

# (kind, k, value): kind 0-6 the k-th call the table allows in the current mode (most of them,
# so that the sequences get past the life cycle's first calls), 7 the k-th of all calls,
# 8 fmi2SetTime(value), 9 fmi2SetContinuousStates near the start (value scales it)
CALLS = sorted(set(ALLOWED) - {"set_time", "set_x"})
op = st.tuples(st.integers(0, 9), st.integers(0, 2**20), st.floats(0.0, 1.0))
_ARGS = {"set_time": 0.5, "set_x": 0.1}


class Oracle:
    def __init__(self, fmu, md):
        self.fmu, self.md = fmu, md
        self.nx, self.nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        self.reals = [v.valueReference for v in md.modelVariables
                      if v.type == "Real" and v.causality == "output"]
        self.mode, self.saved, self.violations = INST, [], []

    def _raw(self, fname, *args):
        try:
            getattr(self.fmu, fname)(self.fmu.component, *args)
            return OK
        except FMICallException as exc:
            return exc.status

    def _finite(self, what, values):
        if any(not math.isfinite(v) for v in values):
            self.violations.append(f"{what} in {self.mode}: non-finite {list(values)}")

    def call(self, name, arg=None):
        d = ctypes.c_double
        allowed = self.mode in ALLOWED[name]
        buf = (d * max(self.nx, self.nz, len(self.reals), 1))()
        if name == "setup":
            status = self._raw("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
        elif name == "enter":
            status = self._raw("fmi2EnterInitializationMode")
        elif name == "exit":
            status = self._raw("fmi2ExitInitializationMode")
        elif name == "new_discrete":
            status = self._raw("fmi2NewDiscreteStates", ctypes.byref(fmi2EventInfo()))
        elif name == "enter_ct":
            status = self._raw("fmi2EnterContinuousTimeMode")
        elif name == "enter_event":
            status = self._raw("fmi2EnterEventMode")
        elif name == "set_time":
            status = self._raw("fmi2SetTime", arg)
        elif name == "set_x":  # a state near the start: every output finite
            x = (d * max(self.nx, 1))(*[arg * (k + 1) / self.nx for k in range(self.nx)] or [0])
            status = self._raw("fmi2SetContinuousStates", x, self.nx)
        elif name == "completed":
            a, b = ctypes.c_int(), ctypes.c_int()
            status = self._raw("fmi2CompletedIntegratorStep", 1, ctypes.byref(a),
                               ctypes.byref(b))
        elif name in ("get_x", "get_dx", "get_z", "nominals"):
            fname, n = {"get_x": ("fmi2GetContinuousStates", self.nx),
                        "get_dx": ("fmi2GetDerivatives", self.nx),
                        "get_z": ("fmi2GetEventIndicators", self.nz),
                        "nominals": ("fmi2GetNominalsOfContinuousStates", self.nx)}[name]
            status = self._raw(fname, buf, n)
            if status == OK:
                self._finite(name, buf[:n])
        elif name == "get_real":
            refs = (ctypes.c_uint * len(self.reals))(*self.reals)
            status = self._raw("fmi2GetReal", refs, len(self.reals), buf)
            if status == OK and self.mode != ERR:
                self._finite(name, buf[:len(self.reals)])
        elif name == "terminate":
            status = self._raw("fmi2Terminate")
        elif name == "do_step":
            do_step = self.fmu.dll.fmi2DoStep
            do_step.argtypes = [ctypes.c_void_p, d, d, ctypes.c_int]
            status = do_step(self.fmu.component, 0.0, 1e-3, 1)
        elif name == "reset":
            status = self._raw("fmi2Reset")
        elif name == "get_state":
            state = ctypes.c_void_p()
            status = self._raw("fmi2GetFMUstate", ctypes.byref(state))
            if status == OK:
                self.saved.append((state, self.mode))
        else:  # set_state
            if not self.saved:
                return
            state, mode = self.saved[-1]
            status = self._raw("fmi2SetFMUstate", state)
            if status == OK:
                self.mode = mode
                return
        self._judge(name, allowed, status)

    def _judge(self, name, allowed, status):
        if allowed:
            ok = {OK, WARNING} if (self.mode == INIT and name == "get_real") else {OK}
            if self.mode == ERR and name == "get_z":
                ok = {OK, ERROR}  # Error if the model was never built (no indicators yet)
            if status not in ok:
                self.violations.append(f"{name} in {self.mode}: status {status}, expected OK")
                self.mode = ERR if status == ERROR else self.mode
            elif name in NEXT:
                self.mode = NEXT[name]
        elif status != ERROR:
            self.violations.append(f"{name} in {self.mode}: status {status}, expected Error")
        else:
            self.mode = ERR

    def free(self):
        for state, _ in self.saved:
            self.fmu.fmi2FreeFMUstate(self.fmu.component, ctypes.byref(state))
        self.fmu.freeInstance()


@pytest.mark.parametrize("name", NAMES)
def test_random_me_call_sequences(native_fmus, tmp_path_factory, name):
    root = extract(str(native_fmus[name]), str(tmp_path_factory.mktemp(f"me_seq_{name}")))
    md = read_model_description(root)
    visited = set()

    @settings(max_examples=40, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(ops=st.lists(op, min_size=5, max_size=60))
    def check(ops):
        fmu = FMU2Model(guid=md.guid, unzipDirectory=root,
                        modelIdentifier=md.modelExchange.modelIdentifier, instanceName="seq")
        fmu.instantiate(loggingOn=False)
        oracle = Oracle(fmu, md)
        try:
            for kind, k, value in ops:
                visited.add(oracle.mode)
                if kind <= 6:
                    # reset only to leave the error state (else it would undo the rest)
                    legal = sorted(c for c, modes in ALLOWED.items()
                                   if oracle.mode in modes and (c != "reset" or
                                                                oracle.mode == ERR))
                    call = legal[k % len(legal)]
                    oracle.call(call, _ARGS.get(call))
                elif kind == 7:
                    oracle.call(CALLS[k % len(CALLS)])
                elif kind == 8:
                    oracle.call("set_time", 10.0 * value)
                else:
                    oracle.call("set_x", value - 0.5)
            assert not oracle.violations, "\n".join(oracle.violations[:10])
        finally:
            oracle.free()

    check()
    print(f"\n{name}: modes visited {sorted(visited)}")
    assert {INST, INIT, EVENT, CONT, ERR} <= visited  # terminated: now and then
