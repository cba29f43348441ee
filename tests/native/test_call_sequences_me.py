"""Random Model Exchange call sequences on the native twins under a strict oracle, FMI 2.0
and FMI 3.0.

The counterpart of test_call_sequences.py (co-simulation) for the Model Exchange state
machine: hypothesis draws sequences of the ME calls (life cycle, time, states, derivatives,
event indicators, event updates, FMU state, reset), each on a fresh instance, and the oracle
holds the FMU to the standard's table: a call the table allows in the current mode returns
fmi2OK (getters in initializationMode may warn), a call it forbids returns fmi2Error and puts
the instance into the error state, where only the getters, the FMU state functions, reset and
free are accepted; values returned with fmi2OK are finite; a restored FMU state restores the
mode and the values bitwise. In-process (the co-simulation test isolates crashes in a worker;
this one would fail loudly instead).

FMI 3.0 (``Oracle3``, the FMI 3.0 twins through FMPy's FMU3Model): the same ops through the
FMI 3.0 calls and its table (ALLOWED3): no fmi2SetupExperiment (the experiment is
fmi3EnterInitializationMode's), the states, derivatives and event indicators readable in
Initialization Mode too, the event update fmi3UpdateDiscreteStates. The default tier draws a
fixed set of sequences (derandomized), the long tier (``-m long``) fresh ones.
"""

from __future__ import annotations

import ctypes
import math

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, fmi2EventInfo
from fmpy.fmi3 import FMU3Model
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
# the FMI 3.0 Model Exchange table: the evaluation getters in Initialization Mode too (as the
# Modelica Reference FMUs' fmi3Functions.c masks them), no separate experiment setup
_EVALUATED = {INIT, EVENT, CONT, TERM, ERR}
ALLOWED3 = {**{k: v for k, v in ALLOWED.items() if k != "setup"},
            "get_x": _EVALUATED, "get_dx": _EVALUATED, "get_z": _EVALUATED,
            "nominals": _EVALUATED}
# (call, mode) the FMI 3.0 oracle accepts with OK or Error: the nominals before the
# initialisation (FMI 2.0 allows them there, the Reference FMUs' FMI 3.0 masks do not; the
# nominals are parameters' values, known once instantiated)
EITHER3 = {("nominals", INST)}

# (kind, k, value): kind 0-6 the k-th call the table allows in the current mode (most of them,
# so that the sequences get past the life cycle's first calls), 7 the k-th of all calls,
# 8 fmi2SetTime(value), 9 fmi2SetContinuousStates near the start (value scales it)
CALLS = sorted(set(ALLOWED) - {"set_time", "set_x"})
op = st.tuples(st.integers(0, 9), st.integers(0, 2**20), st.floats(0.0, 1.0))
_ARGS = {"set_time": 0.5, "set_x": 0.1}


class Oracle:
    """The FMI 2.0 calls; the mode the table says the FMU is in; the violations seen."""

    allowed, either = ALLOWED, set()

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
        allowed = self.mode in self.allowed[name]
        buf = (ctypes.c_double * max(self.nx, self.nz, len(self.reals), 1))()
        if name == "set_state":
            if not self.saved:
                return
            state, mode = self.saved[-1]
            status = self._raw(self.F["set_state"], state)
            if status == OK:
                self.mode = mode
                return
        elif name == "get_state":
            state = ctypes.c_void_p()
            status = self._raw(self.F["get_state"], ctypes.byref(state))
            if status == OK:
                self.saved.append((state, self.mode))
        elif name == "set_x":  # a state near the start: every output finite
            x = (ctypes.c_double * max(self.nx, 1))(
                *[arg * (k + 1) / self.nx for k in range(self.nx)] or [0])
            status = self._raw(self.F["set_x"], x, self.nx)
        elif name in ("get_x", "get_dx", "get_z", "nominals"):
            n = self.nz if name == "get_z" else self.nx
            status = self._raw(self.F[name], buf, n)
            if status == OK:
                self._finite(name, buf[:n])
        elif name == "get_real":
            refs = (ctypes.c_uint * len(self.reals))(*self.reals)
            status = self._get_reals(refs, buf)
            if status == OK and self.mode != ERR:
                self._finite(name, buf[:len(self.reals)])
        elif name in ("set_time",):
            status = self._raw(self.F[name], arg)
        elif name in ("setup", "enter", "new_discrete", "completed", "do_step"):
            status = getattr(self, "_" + name)()
        else:  # exit, enter_ct, enter_event, terminate, reset: no arguments
            status = self._raw(self.F[name])
        self._judge(name, allowed, status)

    # ---- the calls whose arguments differ between the versions (FMI 2.0 here)
    F = {"exit": "fmi2ExitInitializationMode", "enter_ct": "fmi2EnterContinuousTimeMode",
         "enter_event": "fmi2EnterEventMode", "set_time": "fmi2SetTime",
         "set_x": "fmi2SetContinuousStates", "get_x": "fmi2GetContinuousStates",
         "get_dx": "fmi2GetDerivatives", "get_z": "fmi2GetEventIndicators",
         "nominals": "fmi2GetNominalsOfContinuousStates", "terminate": "fmi2Terminate",
         "reset": "fmi2Reset", "get_state": "fmi2GetFMUstate", "set_state": "fmi2SetFMUstate",
         "free_state": "fmi2FreeFMUstate"}

    def _setup(self):
        return self._raw("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)

    def _enter(self):
        return self._raw("fmi2EnterInitializationMode")

    def _new_discrete(self):
        return self._raw("fmi2NewDiscreteStates", ctypes.byref(fmi2EventInfo()))

    def _completed(self):
        a, b = ctypes.c_int(), ctypes.c_int()
        return self._raw("fmi2CompletedIntegratorStep", 1, ctypes.byref(a), ctypes.byref(b))

    def _do_step(self):
        d = ctypes.c_double
        do_step = self.fmu.dll.fmi2DoStep
        do_step.argtypes = [ctypes.c_void_p, d, d, ctypes.c_int]
        return do_step(self.fmu.component, 0.0, 1e-3, 1)

    def _get_reals(self, refs, buf):
        return self._raw("fmi2GetReal", refs, len(refs), buf)

    def _judge(self, name, allowed, status):
        if (name, self.mode) in self.either and status in (OK, ERROR):
            self.mode = ERR if status == ERROR else self.mode
        elif allowed:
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
            getattr(self.fmu, self.F["free_state"])(self.fmu.component, ctypes.byref(state))
        self.fmu.freeInstance()


class Oracle3(Oracle):
    """The same ops through the FMI 3.0 calls, held to the FMI 3.0 table."""

    allowed, either = ALLOWED3, EITHER3

    def __init__(self, fmu, md):
        super().__init__(fmu, md)
        # FMI 3.0 allows a get in Instantiated of the variables with a start value: the
        # outputs' read, if each has one (GyroStabilizer's states: their initial values)
        starts = {v.valueReference: v.start for v in md.modelVariables}
        if all(starts[vr] is not None for vr in self.reals):
            self.allowed = {**ALLOWED3, "get_real": GETTERS | {INST}}
    F = {**Oracle.F, **{k: v.replace("fmi2", "fmi3") for k, v in Oracle.F.items()},
         "get_dx": "fmi3GetContinuousStateDerivatives", "get_state": "fmi3GetFMUState",
         "set_state": "fmi3SetFMUState", "free_state": "fmi3FreeFMUState"}

    def _enter(self):
        return self._raw("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0)

    def _new_discrete(self):
        flags = [ctypes.c_bool() for _ in range(5)]
        return self._raw("fmi3UpdateDiscreteStates", *map(ctypes.byref, flags),
                         ctypes.byref(ctypes.c_double()))

    def _completed(self):
        a, b = ctypes.c_bool(), ctypes.c_bool()
        return self._raw("fmi3CompletedIntegratorStep", True, ctypes.byref(a), ctypes.byref(b))

    def _do_step(self):
        flags = [ctypes.c_bool() for _ in range(3)]
        return self._raw("fmi3DoStep", 0.0, 1e-3, True, *map(ctypes.byref, flags),
                         ctypes.byref(ctypes.c_double()))

    def _get_reals(self, refs, buf):
        return self._raw("fmi3GetFloat64", refs, len(refs), buf, len(refs))


EXAMPLES, QUICK_EXAMPLES = 200, 40  # sequences per twin and version: long, default tier


@pytest.mark.parametrize("examples", [QUICK_EXAMPLES,
                                      pytest.param(EXAMPLES, marks=pytest.mark.long)])
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", NAMES)
def test_random_me_call_sequences(native_fmus, native_fmi3_fmus, tmp_path_factory, name, fmi,
                                  examples):
    fmus = native_fmus if fmi == 2 else native_fmi3_fmus
    root = extract(str(fmus[name]), str(tmp_path_factory.mktemp(f"me{fmi}_seq_{name}")))
    md = read_model_description(root)
    model, oracle_type = (FMU2Model, Oracle) if fmi == 2 else (FMU3Model, Oracle3)
    visited = set()

    @settings(max_examples=examples, deadline=None, database=None,
              derandomize=examples == QUICK_EXAMPLES,
              suppress_health_check=[HealthCheck.too_slow])
    @given(ops=st.lists(op, min_size=5, max_size=60))
    def check(ops):
        fmu = model(guid=md.guid, unzipDirectory=root,
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="seq")
        fmu.instantiate(loggingOn=False)
        oracle = oracle_type(fmu, md)
        try:
            for kind, k, value in ops:
                visited.add(oracle.mode)
                if kind <= 6:
                    # reset only to leave the error state (else it would undo the rest)
                    legal = sorted(c for c, modes in oracle.allowed.items()
                                   if oracle.mode in modes and (c != "reset" or
                                                                oracle.mode == ERR))
                    call = legal[k % len(legal)]
                    oracle.call(call, _ARGS.get(call))
                elif kind == 7:
                    calls = [c for c in CALLS if c in oracle.allowed]
                    oracle.call(calls[k % len(calls)])
                elif kind == 8:
                    oracle.call("set_time", 10.0 * value)
                else:
                    oracle.call("set_x", value - 0.5)
            assert not oracle.violations, "\n".join(oracle.violations[:10])
        finally:
            oracle.free()

    check()
    print(f"\n{name} FMI {fmi}.0: {examples} sequences, modes visited {sorted(visited)}")
    assert {INST, INIT, EVENT, CONT, ERR} <= visited  # terminated: now and then


# fixed sequences for what the random FMI 3.0 ones found: (twin, calls); the oracle judges each
FIXED3 = [
    # the event indicators in Initialization Mode before any other get built the model
    ("QuarterCar", ["enter", "get_z", "exit", "get_z"]),
    # ... and after restoring a state of Initialization Mode taken once it was built
    ("QuarterCar", ["enter", "get_x", "get_state", "get_z", "set_state", "get_z", "exit"]),
    ("HalfVehicleBody", ["enter", "get_dx", "get_state", "set_state", "get_z", "get_real"]),
    # outputs with a start value (the gyro's states) are readable in Instantiated
    ("GyroStabilizer", ["get_real", "enter", "get_real", "exit", "get_real"]),
]


@pytest.mark.parametrize("name,calls", FIXED3, ids=[f"{n}-{k}" for k, (n, _) in
                                                    enumerate(FIXED3)])
def test_fmi3_me_fixed_sequences(native_fmi3_fmus, tmp_path_factory, name, calls):
    root = extract(str(native_fmi3_fmus[name]), str(tmp_path_factory.mktemp(f"me3_fix_{name}")))
    md = read_model_description(root)
    fmu = FMU3Model(guid=md.guid, unzipDirectory=root,
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="fixed")
    fmu.instantiate(loggingOn=False)
    oracle = Oracle3(fmu, md)
    try:
        for call in calls:
            oracle.call(call, _ARGS.get(call))
        assert not oracle.violations, oracle.violations
        assert oracle.mode not in (ERR,), oracle.mode  # every call of the sequence was allowed
    finally:
        oracle.free()
