"""Raw FMI 3.0 access to a native FMU (ctypes, every status returned, nothing raised) and the
FMI 3.0 co-simulation state table of the LayerProbe test model: the FMI 3.0 counterpart of
layer_util.py. Also a script: ``python layer_util3.py table DIR`` prints the calls x states
table as JSON (in a subprocess, so that a crash fails a test instead of the session)."""

from __future__ import annotations

import ctypes as C
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from layer_util import LayerProbe  # noqa: E402

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
VR = {v.name: i for i, v in enumerate(LayerProbe.VARIABLES)}
TIME_VR = len(LayerProbe.VARIABLES)

_P = C.c_void_p
_U = C.POINTER(C.c_uint32)
_B = C.c_bool
LOGGER = C.CFUNCTYPE(None, _P, C.c_int, C.c_char_p, C.c_char_p)
_CTYPE = {"Float64": C.c_double, "Int32": C.c_int32, "Boolean": C.c_bool, "String": C.c_char_p}
_SIG = {
    "fmi3GetVersion": (C.c_char_p, []),
    "fmi3InstantiateCoSimulation": (_P, [C.c_char_p, C.c_char_p, C.c_char_p, _B, _B, _B, _B, _U,
                                         C.c_size_t, _P, LOGGER, _P]),
    "fmi3InstantiateModelExchange": (_P, [C.c_char_p, C.c_char_p, C.c_char_p, _B, _B, _P,
                                          LOGGER]),
    "fmi3FreeInstance": (None, [_P]),
    "fmi3SetDebugLogging": (C.c_int, [_P, _B, C.c_size_t, C.POINTER(C.c_char_p)]),
    "fmi3EnterInitializationMode": (C.c_int, [_P, _B, C.c_double, C.c_double, _B, C.c_double]),
    "fmi3ExitInitializationMode": (C.c_int, [_P]),
    "fmi3EnterEventMode": (C.c_int, [_P]),
    "fmi3EnterStepMode": (C.c_int, [_P]),
    "fmi3EnterConfigurationMode": (C.c_int, [_P]),
    "fmi3Terminate": (C.c_int, [_P]),
    "fmi3Reset": (C.c_int, [_P]),
    "fmi3GetFMUState": (C.c_int, [_P, C.POINTER(_P)]),
    "fmi3SetFMUState": (C.c_int, [_P, _P]),
    "fmi3FreeFMUState": (C.c_int, [_P, C.POINTER(_P)]),
    "fmi3SerializedFMUStateSize": (C.c_int, [_P, _P, C.POINTER(C.c_size_t)]),
    "fmi3SerializeFMUState": (C.c_int, [_P, _P, C.c_char_p, C.c_size_t]),
    "fmi3DeserializeFMUState": (C.c_int, [_P, C.c_char_p, C.c_size_t, C.POINTER(_P)]),
    "fmi3DoStep": (C.c_int, [_P, C.c_double, C.c_double, _B, C.POINTER(_B), C.POINTER(_B),
                             C.POINTER(_B), C.POINTER(C.c_double)]),
    "fmi3GetOutputDerivatives": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_int32),
                                           C.POINTER(C.c_double), C.c_size_t]),
    "fmi3GetDirectionalDerivative": (C.c_int, [_P, _U, C.c_size_t, _U, C.c_size_t,
                                               C.POINTER(C.c_double), C.c_size_t,
                                               C.POINTER(C.c_double), C.c_size_t]),
    "fmi3GetFloat32": (C.c_int, [_P, _U, C.c_size_t, C.POINTER(C.c_float), C.c_size_t]),
}
for _t, _c in _CTYPE.items():
    _SIG[f"fmi3Get{_t}"] = (C.c_int, [_P, _U, C.c_size_t, C.POINTER(_c), C.c_size_t])
    _SIG[f"fmi3Set{_t}"] = (C.c_int, [_P, _U, C.c_size_t, C.POINTER(_c), C.c_size_t])


class Raw3:
    """The x86_64-linux binary of an extracted FMI 3.0 native FMU, every call typed; log
    messages in ``messages`` as (status, category, text)."""

    def __init__(self, fmu_dir: Path):
        from fmpy import read_model_description

        self.dir = Path(fmu_dir)
        self.md = read_model_description(str(self.dir))
        self.name = self.md.coSimulation.modelIdentifier
        self.token = self.md.guid
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.lib = C.CDLL(str(self.dir / "binaries" / "x86_64-linux" / f"{self.name}.so"))
        for fname, (res, args) in _SIG.items():
            f = getattr(self.lib, fname)
            f.restype, f.argtypes = res, args
        self.messages: list[tuple] = []
        self._logger = LOGGER(self._log)

    def _log(self, env, status, category, message):
        self.messages.append((status, (category or b"").decode(),
                              message.decode("utf-8", "replace").replace("##", "#")))

    def __getattr__(self, fname):
        return getattr(self.lib, fname)

    def texts(self, since: int = 0) -> list[str]:
        return [m[2] for m in self.messages[since:]]

    def instance(self, name="inst", token=None, logging=False, event_mode=False) -> "Inst3":
        return Inst3(self, name, token, logging, event_mode)


class Inst3:
    """One co-simulation instance; each helper returns the FMI status (and values)."""

    def __init__(self, raw: Raw3, name, token, logging, event_mode):
        self.raw = raw
        token = raw.token if token is None else token
        res = str(raw.dir / "resources") + "/"
        self.c = raw.fmi3InstantiateCoSimulation(
            name.encode() if name is not None else None,
            token.encode() if token is not None else None, res.encode(), False, logging,
            event_mode, False, None, 0, None, raw._logger, None)

    def _vr(self, names):
        refs = [self.raw.vr[n] if isinstance(n, str) else n for n in names]
        return (C.c_uint32 * len(refs))(*refs), len(refs)

    def get(self, kind, names):
        vr, n = self._vr(names)
        buf = (_CTYPE[kind] * n)()
        st = getattr(self.raw, f"fmi3Get{kind}")(self.c, vr, n, buf, n)
        vals = list(buf)
        if kind == "String":
            vals = [v.decode() if v is not None else None for v in vals]
        return st, vals

    def set(self, kind, names, values):
        vr, n = self._vr(names)
        if kind == "String":
            values = [v.encode() if v is not None else None for v in values]
        buf = (_CTYPE[kind] * n)(*values)
        return getattr(self.raw, f"fmi3Set{kind}")(self.c, vr, n, buf, n)

    def enter(self, start=0.0, stop=None):
        return self.raw.fmi3EnterInitializationMode(self.c, False, 0.0, start, stop is not None,
                                                    0.0 if stop is None else stop)

    def init(self, start=0.0, stop=None, **params):
        st = self.enter(start, stop)
        if st != OK:
            return st
        for name, value in params.items():
            st = self.set(self.raw.types[name], [name], [value])
            if st != OK:
                return st
        return self.raw.fmi3ExitInitializationMode(self.c)

    def step(self, t, h):
        flags = [C.c_bool(True) for _ in range(3)]
        last = C.c_double(-1.0)
        st = self.raw.fmi3DoStep(self.c, t, h, False, *(C.byref(f) for f in flags),
                                 C.byref(last))
        self.last_step = ([f.value for f in flags], last.value)
        return st

    def get_state(self, handle=None):
        s = C.c_void_p(handle)
        return self.raw.fmi3GetFMUState(self.c, C.byref(s)), s.value

    def set_state(self, handle):
        return self.raw.fmi3SetFMUState(self.c, handle)

    def free_state(self, handle):
        s = C.c_void_p(handle)
        return self.raw.fmi3FreeFMUState(self.c, C.byref(s))

    def serialize(self, handle):
        size = C.c_size_t()
        st = self.raw.fmi3SerializedFMUStateSize(self.c, handle, C.byref(size))
        if st != OK:
            return st, None
        buf = C.create_string_buffer(size.value)
        st = self.raw.fmi3SerializeFMUState(self.c, handle, buf, size.value)
        return st, buf.raw

    def deserialize(self, data: bytes):
        s = C.c_void_p()
        st = self.raw.fmi3DeserializeFMUState(self.c, data, len(data), C.byref(s))
        return st, s.value

    def free(self):
        if self.c:
            self.raw.fmi3FreeInstance(self.c)
            self.c = None


# ---------------------------------------------------------------------------------- state table
STATES = ("Instantiated", "InitializationMode", "StepMode", "StepMode after a discard",
          "Terminated", "Terminated after an error")
_ALL = set(STATES)
_SET = {"Instantiated", "InitializationMode", "StepMode", "StepMode after a discard"}
_STEP = {"StepMode", "StepMode after a discard"}
# call -> states the FMI 3.0 co-simulation state machine (without event mode) allows it in
ALLOWED = {
    "fmi3SetDebugLogging": _ALL, "fmi3EnterInitializationMode": {"Instantiated"},
    "fmi3ExitInitializationMode": {"InitializationMode"}, "fmi3Terminate": _STEP,
    "fmi3Reset": _ALL,
    # parameters have start values: readable in every state, Instantiated included
    "fmi3GetFloat64": _ALL, "fmi3GetInt32": _ALL, "fmi3GetBoolean": _ALL,
    "fmi3GetString": _ALL,
    "fmi3SetFloat64": _SET, "fmi3SetInt32": _SET, "fmi3SetBoolean": _SET, "fmi3SetString": _SET,
    "fmi3GetFMUState": _ALL, "fmi3SetFMUState": _ALL, "fmi3FreeFMUState": _ALL,
    "fmi3SerializedFMUStateSize": _ALL, "fmi3SerializeFMUState": _ALL,
    "fmi3DeserializeFMUState": _ALL,
    "fmi3DoStep": _STEP,
    # what the FMU does not offer: refused in every state
    "fmi3EnterEventMode": set(), "fmi3EnterStepMode": set(),
    "fmi3EnterConfigurationMode": set(), "fmi3GetOutputDerivatives": set(),
    "fmi3GetDirectionalDerivative": set(), "fmi3GetFloat32": set(),
}


def drive(inst: Inst3, state: str) -> None:
    """Bring a fresh LayerProbe instance into ``state`` (asserting every call's status)."""
    r = inst.raw
    if state == "Instantiated":
        return
    if state == "Terminated after an error":
        assert r.fmi3ExitInitializationMode(inst.c) == ERROR  # not allowed: -> Terminated
        return
    assert inst.enter(0.0) == OK
    if state == "InitializationMode":
        return
    assert r.fmi3ExitInitializationMode(inst.c) == OK
    assert inst.set("Float64", ["u"], [1.0]) == OK and inst.step(0.0, 0.1) == OK
    if state == "StepMode after a discard":
        assert inst.set("Float64", ["u"], [-1.0]) == OK and inst.step(0.1, 0.1) == DISCARD
    if state == "Terminated":
        assert r.fmi3Terminate(inst.c) == OK


def _call(inst: Inst3, call: str, saved: int, data: bytes) -> int:
    r, c = inst.raw, inst.c
    d = C.c_double()
    vr, n = inst._vr(["x"])
    kinds = ("Float64", "Int32", "Boolean", "String")
    if call.startswith("fmi3Get") and call[7:] in kinds:
        kind = call[7:]
        name = {"Float64": "k", "Int32": "n", "Boolean": "flag", "String": "label"}[kind]
        return inst.get(kind, [name])[0]
    if call.startswith("fmi3Set") and call[7:] in kinds:
        kind = call[7:]
        name, value = {"Float64": ("u", 0.5), "Int32": ("m", 1), "Boolean": ("b", True),
                       "String": ("tag", "t2")}[kind]
        return inst.set(kind, [name], [value])
    simple = {
        "fmi3SetDebugLogging": lambda: r.fmi3SetDebugLogging(c, False, 0, None),
        "fmi3EnterInitializationMode": lambda: inst.enter(0.0),
        "fmi3ExitInitializationMode": lambda: r.fmi3ExitInitializationMode(c),
        "fmi3Terminate": lambda: r.fmi3Terminate(c),
        "fmi3Reset": lambda: r.fmi3Reset(c),
        "fmi3GetFMUState": lambda: inst.get_state()[0],
        "fmi3SetFMUState": lambda: inst.set_state(saved),
        "fmi3FreeFMUState": lambda: inst.free_state(saved),
        "fmi3SerializedFMUStateSize": lambda: r.fmi3SerializedFMUStateSize(
            c, saved, C.byref(C.c_size_t())),
        "fmi3SerializeFMUState": lambda: inst.serialize(saved)[0],
        "fmi3DeserializeFMUState": lambda: inst.deserialize(data)[0],
        "fmi3DoStep": lambda: inst.step(0.1, 0.05),
        "fmi3EnterEventMode": lambda: r.fmi3EnterEventMode(c),
        "fmi3EnterStepMode": lambda: r.fmi3EnterStepMode(c),
        "fmi3EnterConfigurationMode": lambda: r.fmi3EnterConfigurationMode(c),
        "fmi3GetOutputDerivatives": lambda: r.fmi3GetOutputDerivatives(
            c, vr, 1, C.byref(C.c_int32(1)), C.byref(d), 1),
        "fmi3GetDirectionalDerivative": lambda: r.fmi3GetDirectionalDerivative(
            c, vr, 1, vr, 1, C.byref(C.c_double(1.0)), 1, C.byref(d), 1),
        "fmi3GetFloat32": lambda: r.fmi3GetFloat32(c, vr, 1, C.byref(C.c_float()), 1),
    }
    return simple[call]()


def state_table(fmu_dir: Path) -> list[dict]:
    """Every call of ALLOWED in every state, each on a fresh instance: status, messages and
    whether the instance then still accepts fmi3EnterInitializationMode."""
    raw = Raw3(fmu_dir)
    rows = []
    for state in STATES:
        for call in ALLOWED:
            inst = raw.instance("probe")
            assert inst.c
            _, saved = inst.get_state()  # a valid FMU state and its bytes, from Instantiated
            _, data = inst.serialize(saved)
            drive(inst, state)
            since = len(raw.messages)
            status = _call(inst, call, saved, data)
            rows.append(dict(call=call, state=state, status=status, messages=raw.texts(since),
                             then_enter=inst.enter(0.0) if status == ERROR else None))
            if call != "fmi3FreeFMUState":
                inst.free_state(saved)
            inst.free()
    return rows


if __name__ == "__main__":
    if sys.argv[1] == "table":
        print(json.dumps(state_table(Path(sys.argv[2]))))
