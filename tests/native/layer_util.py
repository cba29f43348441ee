"""Raw FMI 2.0 access to a native FMU (ctypes, every status returned, nothing raised) and the
LayerProbe test model of the native layer. Also a script: ``python layer_util.py table DIR``
prints the calls x states table as JSON (run in a subprocess, so a crash fails a test instead
of the session); ``run_isolated`` runs a case of ``layer_isolated.py`` the same way."""

from __future__ import annotations

import ctypes as C
import json
import sys
import zipfile
from pathlib import Path

from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2StepFinishedTYPE,
)

from newt_fmu_base import NewtFmuBase, cparam, inp, out, param

HERE = Path(__file__).resolve().parent

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
CS, ME = 1, 0
STATUS_KINDS = dict(DoStep=0, Pending=1, LastSuccessfulTime=2, Terminated=3)


class LayerProbe(NewtFmuBase):
    """Declaration of tests/native/probe/LayerProbe.c (a test model, never shipped)."""

    DESCRIPTION = "Test model of the native FMI layer: x' = k u, y = k u + x"
    DEFAULT_STEP = 0.01
    DEFAULT_STOP = 10.0
    VARIABLES = [
        param("k", 2.0, "1", "gain (> 0); the outputs use the value cached by model_build"),
        param("n", 3, description="an Integer parameter", type="Integer"),
        param("flag", True, description="a Boolean parameter", type="Boolean"),
        param("label", "abc", description="a String parameter ('bad' is invalid)", type="String"),
        cparam("k2", "1", "k squared"),
        inp("u", 0.0, "1", "u < 0 fails the step"),
        inp("m", 0, description="added to count each step", type="Integer"),
        inp("b", False, description="a Boolean input", type="Boolean"),
        inp("tag", "none", description="a String input", type="String"),
        out("x", "1", "integral of k u"),
        out("y", "1", "k u + x", depends=("u",)),
        out("count", description="steps taken (+ m each)", type="Integer"),
        out("on", description="b and flag", type="Boolean", depends=("b",)),
    ]

    def _build(self):  # the Python side is never run: the declaration is what counts
        raise NotImplementedError

    def _initial_state(self):
        raise NotImplementedError

    def _advance(self, t, h):
        raise NotImplementedError

    def _evaluate(self):
        raise NotImplementedError


VR = {v.name: i for i, v in enumerate(LayerProbe.VARIABLES)}


def build_probe(out_dir: Path, skip_win64: bool = True) -> Path:
    import build_native

    return build_native.build_fmu(LayerProbe, HERE / "probe" / "LayerProbe.c", out_dir,
                                  skip_win64=skip_win64)


def extract(fmu: Path, dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    return dest


# ---------------------------------------------------------------------------------- ctypes
_P = C.c_void_p
_U = C.POINTER(C.c_uint)
_SIG = {
    "fmi2Instantiate": (_P, [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p,
                             C.POINTER(fmi2CallbackFunctions), C.c_int, C.c_int]),
    "fmi2FreeInstance": (None, [_P]),
    "fmi2GetTypesPlatform": (C.c_char_p, []),
    "fmi2GetVersion": (C.c_char_p, []),
    "fmi2SetDebugLogging": (C.c_int, [_P, C.c_int, C.c_size_t, C.POINTER(C.c_char_p)]),
    "fmi2SetupExperiment": (C.c_int, [_P, C.c_int, C.c_double, C.c_double, C.c_int,
                                      C.c_double]),
    "fmi2EnterInitializationMode": (C.c_int, [_P]),
    "fmi2ExitInitializationMode": (C.c_int, [_P]),
    "fmi2Terminate": (C.c_int, [_P]),
    "fmi2Reset": (C.c_int, [_P]),
    "fmi2CancelStep": (C.c_int, [_P]),
    "fmi2GetReal": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_double)]),
    "fmi2GetInteger": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2GetBoolean": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2GetString": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_char_p)]),
    "fmi2SetReal": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_double)]),
    "fmi2SetInteger": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2SetBoolean": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2SetString": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_char_p)]),
    "fmi2GetFMUstate": (C.c_int, [_P, C.POINTER(_P)]),
    "fmi2SetFMUstate": (C.c_int, [_P, _P]),
    "fmi2FreeFMUstate": (C.c_int, [_P, C.POINTER(_P)]),
    "fmi2SerializedFMUstateSize": (C.c_int, [_P, _P, C.POINTER(C.c_size_t)]),
    "fmi2SerializeFMUstate": (C.c_int, [_P, _P, C.c_char_p, C.c_size_t]),
    "fmi2DeSerializeFMUstate": (C.c_int, [_P, C.c_char_p, C.c_size_t, C.POINTER(_P)]),
    "fmi2GetDirectionalDerivative": (C.c_int, [_P, _U, C.c_size_t, _U, C.c_size_t,
                                               C.POINTER(C.c_double), C.POINTER(C.c_double)]),
    "fmi2SetRealInputDerivatives": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_int),
                                              C.POINTER(C.c_double)]),
    "fmi2GetRealOutputDerivatives": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_int),
                                               C.POINTER(C.c_double)]),
    "fmi2DoStep": (C.c_int, [_P, C.c_double, C.c_double, C.c_int]),
    "fmi2GetStatus": (C.c_int, [_P, C.c_int, C.POINTER(C.c_int)]),
    "fmi2GetRealStatus": (C.c_int, [_P, C.c_int, C.POINTER(C.c_double)]),
    "fmi2GetIntegerStatus": (C.c_int, [_P, C.c_int, C.POINTER(C.c_int)]),
    "fmi2GetBooleanStatus": (C.c_int, [_P, C.c_int, C.POINTER(C.c_int)]),
    "fmi2GetStringStatus": (C.c_int, [_P, C.c_int, C.POINTER(C.c_char_p)]),
}


class Raw:
    """The linux64 binary of an extracted native FMU, every FMI function typed; log messages
    collected in ``messages`` as (instance, status, category, text)."""

    def __init__(self, fmu_dir: Path):
        from fmpy import read_model_description

        self.dir = Path(fmu_dir)
        self.md = read_model_description(str(self.dir))
        self.name = self.md.coSimulation.modelIdentifier
        self.guid = self.md.guid
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.lib = C.CDLL(str(self.dir / "binaries" / "linux64" / f"{self.name}.so"))
        for fname, (res, args) in _SIG.items():
            f = getattr(self.lib, fname)
            f.restype, f.argtypes = res, args
        self.messages: list[tuple] = []
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(
            lambda n, s: C.cast(C.create_string_buffer(1), C.c_void_p).value)  # never used
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(lambda p: None)
        self.callbacks.stepFinished = fmi2StepFinishedTYPE()
        self.callbacks.componentEnvironment = None

    def _log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace").replace("%%", "%")
        self.messages.append(((instance or b"").decode(), status, category.decode(), text))

    def __getattr__(self, fname):
        return getattr(self.lib, fname)

    def resources_uri(self) -> bytes:
        return (self.dir / "resources").as_uri().encode()

    def instance(self, name="inst", **kw) -> "Inst":
        return Inst(self, name, **kw)

    def texts(self, since: int = 0) -> list[str]:
        return [m[3] for m in self.messages[since:]]


class Inst:
    """One instance with typed helpers; each helper returns the FMI status (and values)."""

    def __init__(self, raw: Raw, name="inst", guid=None, kind=CS, logging=False,
                 resources=True):
        self.raw, self.name = raw, name
        guid = raw.guid if guid is None else guid
        res = raw.resources_uri() if resources else None
        self.c = raw.fmi2Instantiate(name.encode() if name is not None else None, kind,
                                     guid.encode() if guid is not None else None, res,
                                     C.byref(raw.callbacks), 0, int(logging))

    def _vr(self, names):
        refs = [self.raw.vr[n] if isinstance(n, str) else n for n in names]
        return (C.c_uint * len(refs))(*refs), len(refs)

    def get(self, kind, names):
        vr, n = self._vr(names)
        ctype = {"Real": C.c_double, "Integer": C.c_int, "Boolean": C.c_int,
                 "String": C.c_char_p}[kind]
        buf = (ctype * n)()
        st = getattr(self.raw, f"fmi2Get{kind}")(self.c, vr, n, buf)
        vals = list(buf)
        if kind == "String":
            vals = [v.decode() if v is not None else None for v in vals]
        return st, vals

    def set(self, kind, names, values):
        vr, n = self._vr(names)
        ctype = {"Real": C.c_double, "Integer": C.c_int, "Boolean": C.c_int,
                 "String": C.c_char_p}[kind]
        if kind == "String":
            values = [v.encode() if v is not None else None for v in values]
        buf = (ctype * n)(*values)
        return getattr(self.raw, f"fmi2Set{kind}")(self.c, vr, n, buf)

    def real(self, *names):
        st, vals = self.get("Real", names)
        assert st in (OK, WARNING), (st, self.raw.texts()[-3:])
        return vals

    def setup(self, start=0.0, stop=None):
        return self.raw.fmi2SetupExperiment(self.c, 0, 0.0, start, stop is not None,
                                            0.0 if stop is None else stop)

    def init(self, start=0.0, stop=None, **params):
        """setup, enter, parameters (name=value), exit: the status of exit."""
        for st in (self.setup(start, stop), self.raw.fmi2EnterInitializationMode(self.c)):
            if st != OK:
                return st
        for name, value in params.items():
            kind = self.raw.md.modelVariables[self.raw.vr[name]].type
            st = self.set(kind, [name], [value])
            if st != OK:
                return st
        return self.raw.fmi2ExitInitializationMode(self.c)

    def step(self, t, h, no_set=0):
        return self.raw.fmi2DoStep(self.c, t, h, no_set)

    def get_state(self, handle=None):
        s = C.c_void_p(handle)
        st = self.raw.fmi2GetFMUstate(self.c, C.byref(s))
        return st, s.value

    def set_state(self, handle):
        return self.raw.fmi2SetFMUstate(self.c, handle)

    def free_state(self, handle):
        s = C.c_void_p(handle)
        return self.raw.fmi2FreeFMUstate(self.c, C.byref(s))

    def serialize(self, handle):
        size = C.c_size_t()
        st = self.raw.fmi2SerializedFMUstateSize(self.c, handle, C.byref(size))
        if st != OK:
            return st, None
        buf = C.create_string_buffer(size.value)
        st = self.raw.fmi2SerializeFMUstate(self.c, handle, buf, size.value)
        return st, buf.raw

    def deserialize(self, data: bytes):
        s = C.c_void_p()
        st = self.raw.fmi2DeSerializeFMUstate(self.c, data, len(data), C.byref(s))
        return st, s.value

    def free(self):
        if self.c:
            self.raw.fmi2FreeInstance(self.c)
            self.c = None


# ---------------------------------------------------------------------------------- state table
STATES = ("instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated",
          "error")
_ALL = set(STATES)
_GET = _ALL - {"instantiated"}
_SET = {"instantiated", "initializationMode", "stepComplete"}
_STATUS = {"stepComplete", "stepFailed", "terminated"}
# call -> states the FMI 2.0 co-simulation table allows it in (of those this FMU can be in)
ALLOWED = {
    "fmi2SetDebugLogging": _ALL, "fmi2SetupExperiment": {"instantiated"},
    "fmi2EnterInitializationMode": {"instantiated"},
    "fmi2ExitInitializationMode": {"initializationMode"},
    "fmi2Terminate": {"stepComplete", "stepFailed"}, "fmi2Reset": _ALL,
    "fmi2GetReal": _GET, "fmi2GetInteger": _GET, "fmi2GetBoolean": _GET, "fmi2GetString": _GET,
    "fmi2SetReal": _SET, "fmi2SetInteger": _SET, "fmi2SetBoolean": _SET, "fmi2SetString": _SET,
    "fmi2GetFMUstate": _ALL, "fmi2SetFMUstate": _ALL, "fmi2FreeFMUstate": _ALL,
    "fmi2SerializedFMUstateSize": _ALL, "fmi2SerializeFMUstate": _ALL,
    "fmi2DeSerializeFMUstate": _ALL,
    "fmi2GetDirectionalDerivative": _GET, "fmi2SetRealInputDerivatives": _SET,
    "fmi2GetRealOutputDerivatives": {"stepComplete", "stepFailed", "terminated", "error"},
    "fmi2DoStep": {"stepComplete"}, "fmi2CancelStep": set(),
    "fmi2GetStatus": _STATUS, "fmi2GetRealStatus": _STATUS, "fmi2GetIntegerStatus": _STATUS,
    "fmi2GetBooleanStatus": _STATUS, "fmi2GetStringStatus": _STATUS,
}
UNSUPPORTED = {"fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
               "fmi2GetRealOutputDerivatives", "fmi2CancelStep", "fmi2GetStatus",
               "fmi2GetIntegerStatus", "fmi2GetStringStatus"}


def drive(inst: Inst, state: str) -> None:
    """Bring a fresh LayerProbe instance into ``state`` (asserting every call's status)."""
    r = inst.raw
    if state == "instantiated":
        return
    if state == "error":
        assert r.fmi2ExitInitializationMode(inst.c) == ERROR  # not allowed: -> error
        return
    assert inst.setup(0.0) == OK and r.fmi2EnterInitializationMode(inst.c) == OK
    if state == "initializationMode":
        return
    assert r.fmi2ExitInitializationMode(inst.c) == OK
    assert inst.set("Real", ["u"], [1.0]) == OK and inst.step(0.0, 0.1) == OK
    if state == "stepFailed":
        assert inst.set("Real", ["u"], [-1.0]) == OK and inst.step(0.1, 0.1) == DISCARD
    if state == "terminated":
        assert r.fmi2Terminate(inst.c) == OK


def _call(inst: Inst, call: str, saved: int, data: bytes) -> int:
    r, c = inst.raw, inst.c
    d = C.c_double()
    i = C.c_int()
    s = C.c_char_p()
    vr, n = inst._vr(["x"])
    if call in ("fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"):
        kind = call[7:]
        name = {"Real": "x", "Integer": "count", "Boolean": "on", "String": "tag"}[kind]
        return inst.get(kind, [name])[0]
    if call.startswith("fmi2Set") and call[7:] in ("Real", "Integer", "Boolean", "String"):
        kind = call[7:]
        name, value = {"Real": ("u", 0.5), "Integer": ("m", 1), "Boolean": ("b", 1),
                       "String": ("tag", "t2")}[kind]
        return inst.set(kind, [name], [value])
    simple = {
        "fmi2SetDebugLogging": lambda: r.fmi2SetDebugLogging(c, 0, 0, None),
        "fmi2SetupExperiment": lambda: inst.setup(0.0),
        "fmi2EnterInitializationMode": lambda: r.fmi2EnterInitializationMode(c),
        "fmi2ExitInitializationMode": lambda: r.fmi2ExitInitializationMode(c),
        "fmi2Terminate": lambda: r.fmi2Terminate(c),
        "fmi2Reset": lambda: r.fmi2Reset(c),
        "fmi2GetFMUstate": lambda: inst.get_state()[0],
        "fmi2SetFMUstate": lambda: inst.set_state(saved),
        "fmi2FreeFMUstate": lambda: inst.free_state(saved),
        "fmi2SerializedFMUstateSize": lambda: r.fmi2SerializedFMUstateSize(
            c, saved, C.byref(C.c_size_t())),
        "fmi2SerializeFMUstate": lambda: inst.serialize(saved)[0],
        "fmi2DeSerializeFMUstate": lambda: inst.deserialize(data)[0],
        "fmi2GetDirectionalDerivative": lambda: r.fmi2GetDirectionalDerivative(
            c, vr, 1, vr, 1, C.byref(C.c_double(1.0)), C.byref(d)),
        "fmi2SetRealInputDerivatives": lambda: r.fmi2SetRealInputDerivatives(
            c, vr, 1, C.byref(C.c_int(1)), C.byref(C.c_double(1.0))),
        "fmi2GetRealOutputDerivatives": lambda: r.fmi2GetRealOutputDerivatives(
            c, vr, 1, C.byref(C.c_int(1)), C.byref(d)),
        "fmi2DoStep": lambda: inst.step(0.1, 0.05),
        "fmi2CancelStep": lambda: r.fmi2CancelStep(c),
        "fmi2GetStatus": lambda: r.fmi2GetStatus(c, STATUS_KINDS["DoStep"], C.byref(i)),
        "fmi2GetRealStatus": lambda: r.fmi2GetRealStatus(
            c, STATUS_KINDS["LastSuccessfulTime"], C.byref(d)),
        "fmi2GetIntegerStatus": lambda: r.fmi2GetIntegerStatus(
            c, STATUS_KINDS["DoStep"], C.byref(i)),
        "fmi2GetBooleanStatus": lambda: r.fmi2GetBooleanStatus(
            c, STATUS_KINDS["Terminated"], C.byref(i)),
        "fmi2GetStringStatus": lambda: r.fmi2GetStringStatus(
            c, STATUS_KINDS["Pending"], C.byref(s)),
    }
    return simple[call]()


def state_table(fmu_dir: Path) -> list[dict]:
    """Every call of ALLOWED in every state, each on a fresh instance: status and messages."""
    raw = Raw(fmu_dir)
    rows = []
    for state in STATES:
        for call in ALLOWED:
            inst = raw.instance("probe")
            assert inst.c
            _, saved = inst.get_state()  # a valid FMU state and its bytes, from instantiated
            _, data = inst.serialize(saved)
            drive(inst, state)
            since = len(raw.messages)
            status = _call(inst, call, saved, data)
            rows.append(dict(call=call, state=state, status=status, messages=raw.texts(since),
                             then_enter=raw.fmi2EnterInitializationMode(inst.c) if
                             status == ERROR else None))
            if call != "fmi2FreeFMUstate":
                inst.free_state(saved)
            inst.free()
    return rows


# ---------------------------------------------------------------------------------- FMPy runs
class Collector:
    """fmi2CallbackFunctions whose logger keeps (status, text) of every message."""

    def __init__(self):
        from fmpy.fmi2 import calloc, free

        self.messages: list[tuple[int, str]] = []
        self.callbacks = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def _log(self, env, instance, status, category, message):
        self.messages.append((status, message.decode("utf-8", "replace").replace("%%", "%")))


def slave(fmu_dir: Path, collector: Collector, name: str = "inst"):
    """An instantiated FMPy FMU2Slave of an extracted FMU (logging on: PythonFMU logs only then)."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_dir))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(fmu_dir),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate(callbacks=collector.callbacks, loggingOn=True)
    return fmu, {v.name: v for v in md.modelVariables}


def set_values(fmu, variables, values: dict) -> None:
    for name, value in values.items():
        v = variables[name]
        setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean,
                  "String": fmu.setString}[v.type]
        setter([v.valueReference], [value])


def simulate(fmu_dir: Path, params: dict, start: float, steps, outputs, inputs=None):
    """Outputs after initialisation and after each step of sizes ``steps`` (rows); ``inputs``:
    one {name: value} per step, set before it."""
    col = Collector()
    fmu, variables = slave(fmu_dir, col)
    try:
        fmu.setupExperiment(startTime=start)
        fmu.enterInitializationMode()
        set_values(fmu, variables, params)
        fmu.exitInitializationMode()
        refs = [variables[n].valueReference for n in outputs]
        rows = [fmu.getReal(refs)]
        t = start
        for k, h in enumerate(steps):
            if inputs:
                set_values(fmu, variables, inputs[k])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t += h
            rows.append(fmu.getReal(refs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return rows


def init_messages(fmu_dir: Path, params: dict) -> list[tuple[int, str]]:
    """(status, text) logged from instantiation to fmi2ExitInitializationMode with ``params``;
    the status of exitInitializationMode is appended as (status, "")."""
    from fmpy.fmi1 import FMICallException

    col = Collector()
    fmu, variables = slave(fmu_dir, col)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        set_values(fmu, variables, params)
        try:
            fmu.exitInitializationMode()
            status = OK
        except FMICallException as exc:
            status = exc.status
    finally:
        fmu.freeInstance()
    return col.messages + [(status, "")]


def run_isolated(fmu_dir: Path, case: str, timeout: float = 120) -> object:
    """Run ``layer_isolated.CASE`` on ``Raw(fmu_dir)`` in a fresh interpreter; return its result
    (JSON). A crash or a hang fails the calling test."""
    from child_process import run_script

    run = run_script(HERE / "layer_isolated.py", case, fmu_dir, timeout=timeout)
    assert run.returncode == 0, f"exit {run.returncode}:\n{run.stdout[-2000:]}{run.stderr[-3000:]}"
    line = [x for x in run.stdout.splitlines() if x.startswith("RESULT=")][-1]
    return json.loads(line[len("RESULT="):])


if __name__ == "__main__":
    if sys.argv[1] == "table":
        print(json.dumps(state_table(Path(sys.argv[2]))))
