"""Random FMI 3.0 call sequences against every FMI 3.0 native twin, under the strict oracle.

The FMI 3.0 counterpart of test_call_sequences.py: the same Hypothesis sequences (drawn from
the same ops, value references and values; types named as in FMI 2.0 and called as Float64,
Int32, Boolean, String), executed in a worker process through ``fmpy.fmi3.FMU3Slave``'s
low-level ``fmi3*`` calls, against a mirror of the FMI 3.0 co-simulation state machine without
event mode: Instantiated, InitializationMode, StepMode, Terminated (also after an error). The
differences to FMI 2.0 the oracle knows: ``setup`` is fmi3EnterInitializationMode with the
experiment's times; a discarded step leaves the FMU in StepMode (fmi3Discard: as before the
call); getters are allowed in Instantiated for the variables with a start value; the status
queries of FMI 2.0 do not exist (``status`` is fmi3GetOutputDerivatives, which the FMU does not
offer: fmi3Error everywhere); the independent variable ``time`` is readable, never settable.
"""

from __future__ import annotations

import math
import os
import sys
import time
from ctypes import (
    byref,
    c_bool,
    c_char_p,
    c_double,
    c_int32,
    c_size_t,
    c_uint8,
    c_uint32,
)
from pathlib import Path
from types import SimpleNamespace

import pytest
from call_oracle import (
    ANY,
    CALL_LIMIT,
    ERR,
    ERROR,
    INIT,
    INST,
    OK,
    STEP,
    TERM,
    WARNING,
    Runner,
    Worker,
    worker_main,
)
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
from hypothesis import HealthCheck, Phase, given, settings
from test_call_sequences import EXAMPLES, _sequence_strategy, check_pending_inputs
from test_call_sequences import workers as workers  # noqa: F401 - the fixture

ALLOWED3 = {"setup": {INST}, "enter": {INST}, "exit": {INIT}, "step": {STEP},
            "terminate": {STEP}, "reset": ANY, "debug": ANY, "free": ANY, "get": ANY,
            "set": {INST, INIT, STEP}, "getstate": ANY, "setstate": ANY, "freestate": ANY,
            "serialize": ANY, "deserialize": ANY, "status": set(), "boot": ANY, "legal": ANY}
FMI3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
CTYPES = {"Real": c_double, "Integer": c_int32, "Boolean": c_bool, "String": c_char_p}
DISCARD = 2


def _as_fmi2(md):
    """``md`` (FMI 3.0) with the FMI 2.0 type names the strategies and the mirror use; the
    independent variable kept apart."""
    back = {v: k for k, v in FMI3.items()}
    keys = ("name", "valueReference", "causality", "variability", "initial", "start", "min",
            "max", "nominal", "unit", "description")
    # the event indicators' locals, after the independent variable, belong to the Model
    # Exchange interface (readable once initialised; test_model_exchange_calls.py)
    time_vr = next((v.valueReference for v in md.modelVariables if v.causality == "independent"),
                   None)
    variables = [SimpleNamespace(type=back[v.type], **{k: getattr(v, k, None) for k in keys})
                 for v in md.modelVariables
                 if time_vr is None or v.valueReference <= time_vr]
    return SimpleNamespace(guid=md.guid, logCategories=md.logCategories,
                           coSimulation=md.coSimulation, modelExchange=md.modelExchange,
                           modelVariables=[v for v in variables if v.causality != "independent"],
                           all=variables)


class Runner3(Runner):
    allowed = ALLOWED3

    def __init__(self, root: Path, strict: bool):
        md3 = read_model_description(str(root))
        self.md = _as_fmi2(md3)
        self.strict = strict
        self.fmu = FMU3Slave(guid=md3.guid, unzipDirectory=str(root),
                             modelIdentifier=md3.coSimulation.modelIdentifier)
        self.resources = (str(root / "resources") + os.sep).encode()
        self.vars = {v.valueReference: v for v in self.md.all}
        self._logger = fmi3LogMessageCallback(lambda *args: None)
        self.fmu.fmi2FreeInstance = self.fmu.fmi3FreeInstance  # what Runner.run ends with
        self.c = None
        self.calls, self.seen, self.tally = 0, set(), {}
        self.slowest = (0.0, None, None, None)

    def _instantiate(self, name, cs, guid_ok, resources_ok, visible, logging):
        if self.c is not None:
            self.fmu.fmi3FreeInstance(self.c)
            self.c = None
        raw = {"ok": b"seq", "empty": b"", "blank": b"  ", "null": None}[name]
        token = self.md.guid.encode() if guid_ok else b"{00000000-0000-0000-0000-000000000000}"
        t0 = time.perf_counter()
        res = self.resources if resources_ok else None
        if cs:
            c = self.fmu.fmi3InstantiateCoSimulation(raw, token, res, visible, logging, False,
                                                     False, None, 0, None, self._logger,
                                                     fmi3IntermediateUpdateCallback())
        else:
            c = self.fmu.fmi3InstantiateModelExchange(raw, token, res, visible, logging, None,
                                                      self._logger)
        self.calls += 1
        if time.perf_counter() - t0 > CALL_LIMIT:
            self._bad("fmi3Instantiate too slow")
        # Model Exchange: an instance where the FMU declares that interface, freed again here
        # (as the FMI 2.0 runner does; its calls: test_model_exchange_calls.py)
        me = not cs and self.md.modelExchange is not None
        valid = name == "ok" and (cs or me) and guid_ok
        if self.strict and bool(c) != valid and (valid is False or resources_ok):
            self._bad(f"fmi3Instantiate returned {'an instance' if c else 'NULL'}")
        if c and not cs:
            self.fmu.fmi3FreeInstance(c)
            c = None
        self.c = c or None
        self._reset_mirror()

    def _setup(self, allowed, tol_defined, start, stop_defined, stop_offset):
        stop = start + stop_offset
        status, dt = self._call("fmi3EnterInitializationMode", self.c, tol_defined, 1e-6, start,
                                stop_defined, stop)
        valid = not (stop_defined and stop < start)
        if self._check(status, dt, allowed, valid, {OK}) and allowed:
            self.t, self.stop = start, stop if stop_defined else None
            self.state = INIT

    def _enter(self, allowed):
        status, dt = self._call("fmi3EnterInitializationMode", self.c, False, 0.0, 0.0, False,
                                0.0)
        if self._check(status, dt, allowed, True, {OK}) and allowed:
            self.state, self.t, self.stop = INIT, 0.0, None

    def _exit(self, allowed):
        status, dt = self._call("fmi3ExitInitializationMode", self.c)
        if self._check(status, dt, allowed, True, {OK, WARNING, ERR}) and allowed:
            self.state, self.dirty = STEP, False

    def _boot(self, allowed):
        for kind in ("enter", "exit"):
            if self.c is None:
                return
            self.seen.add(self.state)
            getattr(self, "_" + kind)(self.state in self.allowed[kind])

    def _terminate(self, allowed):
        status, dt = self._call("fmi3Terminate", self.c)
        if self._check(status, dt, allowed, True, {OK}) and allowed:
            self.state = TERM

    def _reset(self, allowed):
        status, dt = self._call("fmi3Reset", self.c)
        if self._check(status, dt, allowed, True, {OK}) and allowed:
            keep = self.states
            self._reset_mirror()
            self.states = keep

    def _free(self, allowed):
        self.fmu.fmi3FreeInstance(self.c)
        self.calls += 1
        self.c = None

    def _debug(self, allowed, on, categories):
        cats = (c_char_p * len(categories))(*[c.encode() for c in categories])
        status, dt = self._call("fmi3SetDebugLogging", self.c, on, len(categories),
                                cats if categories else None)
        valid = all(c in {x.name for x in self.md.logCategories} for c in categories)
        self._check(status, dt, allowed, valid, {OK})

    def _step(self, allowed, t_kind, h, no_prior):
        t = {"now": self.t, "later": self.t + 1.0, "nan": math.nan}[t_kind]
        flags = [c_bool(True) for _ in range(3)]
        last = c_double(math.nan)
        status, dt = self._call("fmi3DoStep", self.c, t, h, no_prior,
                                *(byref(f) for f in flags), byref(last))
        past_stop = self.stop is not None and t + h > self.stop + 1e-9 * (1 + abs(self.stop))
        valid = h > 0 and math.isfinite(h) and math.isfinite(t) and not past_stop
        if valid and t_kind != "now":
            valid = None
        ok = self._check(status, dt, allowed, valid, {OK, DISCARD, ERR})
        if not allowed:
            return
        if ok:
            if any(f.value for f in flags) or last.value != t + h:
                self._bad(f"fmi3DoStep flags {[f.value for f in flags]}, lastSuccessfulTime "
                          f"{last.value}")
            self.state, self.t, self.dirty = STEP, t + h, False
        # fmi3Discard: the FMU as before the call, still in StepMode

    def _get(self, allowed, vtype, vrs):
        refs = (c_uint32 * len(vrs))(*vrs)
        values = (CTYPES[vtype] * len(vrs))()
        status, dt = self._call(f"fmi3Get{FMI3[vtype]}", self.c, refs, len(vrs), values,
                                len(vrs))
        valid = self._refs_valid(vtype, vrs)
        if self.state == INST:  # only what has a start value (and the time)
            valid = valid and all(self.vars[vr].causality in ("parameter", "input",
                                                              "independent") for vr in vrs)
        self._check(status, dt, allowed, valid, {OK, ERR} if self.dirty else {OK})
        if status == OK and vtype == "Real":
            bad = [(vr, x) for vr, x in zip(vrs, values, strict=False)
                   if not math.isfinite(x) and vr not in self.echo]
            if bad:
                self._bad(f"fmi3GetFloat64 gave {bad} with fmi3OK")

    def _settable(self, v) -> bool:
        return v.causality != "independent" and super()._settable(v)

    def _set(self, allowed, vtype, vrs, values):
        refs = (c_uint32 * len(vrs))(*vrs)
        if vtype == "String":
            values = [v.encode() for v in values]
        status, dt = self._call(f"fmi3Set{FMI3[vtype]}", self.c, refs, len(vrs),
                                (CTYPES[vtype] * len(vrs))(*values), len(vrs))
        if status in (OK, WARNING) and vrs:
            self.dirty = True
            if vtype == "Real":
                self.echo.update(vr for vr, x in zip(vrs, values, strict=False)
                                 if not math.isfinite(x))
        self._check(status, dt, allowed, self._refs_valid(vtype, vrs, setting=True),
                    {OK, WARNING, ERR})

    def _getstate(self, allowed):
        from fmpy.fmi3 import fmi3FMUState

        state = fmi3FMUState()
        status, dt = self._call("fmi3GetFMUState", self.c, byref(state))
        if self._check(status, dt, allowed, True, {OK}) and state:
            self.states.append((state, self._snapshot() + (True,)))

    def _setstate(self, allowed, index):
        from fmpy.fmi3 import fmi3FMUState

        if index < 0 or not self.states:
            status, dt = self._call("fmi3SetFMUState", self.c, fmi3FMUState())
            self._check(status, dt, allowed, False)
            return
        state, mirror = self.states[index % len(self.states)]
        status, dt = self._call("fmi3SetFMUState", self.c, state)
        expect = {OK} if mirror[-1] else {OK, ERR}
        if self._check(status, dt, allowed, True, expect) and allowed:
            self._restore(mirror)

    def _freestate(self, allowed, index):
        from fmpy.fmi3 import fmi3FMUState

        if index < 0 or not self.states:
            status, dt = self._call("fmi3FreeFMUState", self.c, byref(fmi3FMUState()))
            self._check(status, dt, allowed, True, {OK, ERR})
            return
        state, _ = self.states.pop(index % len(self.states))
        status, dt = self._call("fmi3FreeFMUState", self.c, byref(state))
        self._check(status, dt, allowed, True, {OK})

    def _serialize(self, allowed, index):
        if not self.states:
            return
        state, mirror = self.states[index % len(self.states)]
        size = c_size_t()
        status, dt = self._call("fmi3SerializedFMUStateSize", self.c, state, byref(size))
        if not self._check(status, dt, allowed, True, {OK}):
            return
        buf = (c_uint8 * size.value)()
        status, dt = self._call("fmi3SerializeFMUState", self.c, state, buf, size.value)
        if self._check(status, dt, self.state in self.allowed["serialize"], True, {OK}):
            self.blobs.append((bytes(buf), mirror))

    def _deserialize(self, allowed, index, damage):
        from fmpy.fmi3 import fmi3FMUState

        if not self.blobs:
            return
        blob, mirror = self.blobs[index % len(self.blobs)]
        if damage == "truncated":
            blob = blob[:-1]
        elif damage == "empty":
            blob = b""
        elif damage == "garbage":
            blob = bytes((7 * i + 3) % 256 for i in range(len(blob)))
        elif damage == "flipped" and blob:
            blob = blob[:len(blob) // 2] + bytes([blob[len(blob) // 2] ^ 0x40]) + \
                blob[len(blob) // 2 + 1:]
        state = fmi3FMUState()
        status, dt = self._call("fmi3DeserializeFMUState", self.c,
                                (c_uint8 * max(1, len(blob)))(*blob), len(blob),
                                byref(state))
        valid = {"none": True, "flipped": None}.get(damage, False)
        if self._check(status, dt, allowed, valid, {OK}) and state:
            self.states.append((state, mirror[:-1] + (False,)))

    def _status(self, allowed, which, kind):
        """No status queries in FMI 3.0: fmi3GetOutputDerivatives stands in (not offered)."""
        vr = c_uint32(0)
        status, dt = self._call("fmi3GetOutputDerivatives", self.c, byref(vr), 1,
                                byref(c_int32(1)), byref(c_double()), 1)
        self._check(status, dt, allowed, None, {ERR})


class Worker3(Worker):
    def __init__(self, fmu_dir: Path, oracle: str):
        super().__init__(fmu_dir, oracle)
        self.args = [sys.executable, str(Path(__file__).resolve()), str(fmu_dir), oracle]


def _cases():
    root = str(Path(__file__).resolve().parents[2])
    if root not in sys.path:
        sys.path.insert(0, root)
    import build_native

    return build_native.models()


@pytest.mark.long
@pytest.mark.parametrize("name", _cases())
def test_random_fmi3_call_sequences(name, native_fmi3_fmus, workers, tmp_path_factory):
    if name not in native_fmi3_fmus:
        pytest.skip(f"{name} is not built")
    root = Path(extract(str(native_fmi3_fmus[name]), str(tmp_path_factory.mktemp(f"s3_{name}"))))
    md = _as_fmi2(read_model_description(str(root)))
    worker = workers.setdefault(("fmi3", name), Worker3(root, "strict"))
    seen = set()
    phases = [p for p in Phase if p != Phase.shrink or os.environ.get("NEWT_SHRINK")]

    @settings(max_examples=EXAMPLES, deadline=None, database=None, phases=phases,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(ops=_sequence_strategy(md, True))
    def check(ops):
        result = worker.run(ops)
        seen.update(result["states"])
        assert not result["violations"], "\n".join(result["violations"][:10])

    check()
    print(f"fmi3 {name}: {EXAMPLES} sequences, states visited {sorted(seen)}")
    assert {INST, INIT, STEP, ERROR} <= seen, seen


def test_an_fmi3_state_keeps_its_pending_inputs(native_fmi3_fmus, tmp_path_factory):
    """test_call_sequences.test_an_fmu_state_keeps_its_pending_inputs on the FMI 3.0 twin: the
    same sequences, the same statuses (a get in Terminated is allowed in FMI 3.0 too)."""
    root = Path(extract(str(native_fmi3_fmus["FrontKinematics"]),
                        str(tmp_path_factory.mktemp("pending3_FrontKinematics"))))
    worker = Worker3(root, "strict")
    try:
        check_pending_inputs(worker, _as_fmi2(read_model_description(str(root))))
    finally:
        worker.close()


def _main():
    worker_main(sys.argv[1], sys.argv[2], Runner3)


if __name__ == "__main__":
    _main()

