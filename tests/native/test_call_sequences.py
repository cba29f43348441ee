"""Random FMI 2.0 call sequences against every FMU of a set.

Hypothesis draws sequences of CALLS calls (instantiate, setup, enter/exit initialisation,
doStep with odd steps, get/set of every type with valid and invalid value references,
get/set/free/serialize/deserialize FMU state, status queries, terminate, reset, free) and a
worker process executes each through ``fmpy.fmi2.FMU2Slave``'s low-level ``fmi2*`` calls, so
that an abort fails the test instead of the session. The worker mirrors the FMI 2.0
co-simulation state machine to tell an allowed call from a forbidden one, and checks:

* ``basic`` (what every set must do): no crash, every call returns within
  CALL_LIMIT s, no fmi2Fatal for a call the state table allows, no NaN or Inf with fmi2OK
  (fmi2GetRealStatus; fmi2GetReal, but for a variable the host itself set to NaN or Inf and
  that fmi2SetReal accepted: the FMU refuses such values at fmi2ExitInitializationMode or
  fmi2DoStep, and reading the host's own value back is no leak);
* ``strict`` (the native set's guarantee, docs/native_hosts.md): also no fmi2Fatal at all, a
  call the state table forbids is fmi2Error, invalid arguments (value references, step size,
  NULL FMU state, truncated or foreign serializations, a step past a defined stop time) are
  fmi2Error, valid getters and life-cycle calls are fmi2OK, and fmi2Instantiate returns NULL
  for a NULL or blank instance name, a wrong GUID or fmi2ModelExchange where the FMU has no
  such interface.

Only the native set runs now; the PythonFMU set joins by adding it to SETS. The default tier
runs a fixed set of QUICK_EXAMPLES sequences per FMU (derandomized: the same every run), the
long tier (``-m long``) EXAMPLES fresh ones. test_an_fmu_state_keeps_its_pending_inputs holds
one case the random sequences found now and then as a fixed sequence.
"""

from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
import time
import traceback
from ctypes import byref, c_char_p, c_size_t, create_string_buffer
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2FMUstate,
    fmi2Integer,
    fmi2Real,
    fmi2Status,
    fmi2StepFinishedTYPE,
    fmi2String,
    fmi2ValueReference,
    free,
)
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from child_process import child_env

CALLS = 200
CALL_LIMIT = 5.0           # s per call
EXAMPLES = int(os.environ.get("NEWT_CALL_SEQUENCES", "100"))  # sequences per FMU, long tier
QUICK_EXAMPLES = 10        # sequences per FMU, default tier

# set -> (session fixture with {name: .fmu}, oracle, NULL instance name / resource location
# drawn for fmi2Instantiate)
SETS = {"native": ("native_fmus", "strict", True)}
# the PythonFMU set: "python": ("python_fmus", "basic", False) (a NULL instance name or
# resource location aborts PythonFMU 0.7's C++ layer before our code runs, and
# std::logic_error "basic_string::_M_construct null not valid"). Not enabled yet: a NULL FMU
# state is fmi2Fatal in PythonFMU's C++ layer too (docs/fmus.md), which the basic oracle would
# have to exempt; tests/fmus/test_fmus_call_rules.py drives that set with its own sequences.

INST, INIT, STEP, FAILED, TERM, ERROR = ("instantiated", "initializationMode", "stepComplete",
                                         "stepFailed", "terminated", "error")
ANY = {INST, INIT, STEP, FAILED, TERM, ERROR}
ALLOWED = {"setup": {INST}, "enter": {INST}, "exit": {INIT}, "step": {STEP},
           "terminate": {STEP, FAILED}, "reset": ANY, "debug": ANY, "free": ANY,
           "get": {INIT, STEP, FAILED, TERM, ERROR}, "set": {INST, INIT, STEP},
           "getstate": ANY, "setstate": ANY, "freestate": ANY, "serialize": ANY,
           "deserialize": ANY, "status": {STEP, FAILED, TERM},
           "boot": ANY, "legal": ANY}   # composites: each FMI call judged on its own
OK, WARNING, DISCARD, ERR, FATAL = range(5)
TYPES = ("Real", "Integer", "Boolean", "String")
# 1e9 s is test_a_huge_step_returns_within_seconds's (a bound on one step's lift-off work is
# what that test checks): here it would only slow the sequences down
STEPS = [1e-3, 1e-3, 1e-3, 3.7e-4, 0.0123, 0.5, 1.0, 100.0, 1e4, 5e-324, 0.0, -1e-3,
         math.nan, math.inf]
REALS = [math.nan, math.inf, -math.inf, 0.0, -1.0, 1e300, 5e-324, -0.0]
STRINGS = ["", "flat", "pothole", "bump", "sine", "chirp", "iso8608", "table", "A", "C", "H",
           "X", "thesis_manoeuvre.csv", "no_such_file.csv", "x" * 1000, "\u00e9\u00e8"]
LOG_CATEGORIES = ["logStatusError", "logAll", "logCalls", "noSuchCategory"]


# --------------------------------------------------------------------------- the worker

class Worker:
    """Runs sequences in a child process (``python test_call_sequences.py DIR``)."""

    def __init__(self, fmu_dir: Path, oracle: str):
        self.args = [sys.executable, str(Path(__file__).resolve()), str(fmu_dir), oracle]
        self.proc = None

    def run(self, ops: list, timeout=CALL_LIMIT * 20) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self.proc = subprocess.Popen(self.args, stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                         text=True, env=child_env(Path(__file__).parent))
        self.proc.stdin.write(json.dumps(ops) + "\n")
        self.proc.stdin.flush()
        line = _readline(self.proc, timeout=timeout)
        if line is None:
            self.proc.kill()
            err = self.proc.stderr.read()[-3000:]
            code = self.proc.wait()
            self.proc = None
            pytest.fail(f"worker died or hung (exit {code}); sequence (Hypothesis prints it "
                        f"whole): {str(ops)[:1500]}\nstderr: {err}")
        return json.loads(line)

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(timeout=30)


def _readline(proc, timeout):
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    if not sel.select(timeout):
        return None
    line = proc.stdout.readline()
    return line or None


def worker_main(fmu_dir: str, oracle: str) -> None:
    runner = Runner(Path(fmu_dir), strict=oracle == "strict")
    for line in sys.stdin:
        try:
            violations = runner.run(json.loads(line))
        except Exception:          # a bug of this test, not of the FMU: report, keep going
            violations = [f"test worker error at call {runner.k}: {traceback.format_exc()}"]
            runner.c = None
        print(json.dumps({"violations": violations, "calls": runner.calls,
                          "states": sorted(runner.seen), "tally": runner.tally,
                          "slowest": runner.slowest}), flush=True)


class Runner:
    """Executes ops on one FMU library, mirrors the state machine, collects violations."""

    allowed = ALLOWED  # op -> states the FMI version's state table allows it in

    def __init__(self, root: Path, strict: bool):
        self.md = read_model_description(str(root))
        self.strict = strict
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(root),
                             modelIdentifier=self.md.coSimulation.modelIdentifier)
        self.resources = (root / "resources").as_uri().encode()
        self.vars = {v.valueReference: v for v in self.md.modelVariables}
        self._logger = fmi2CallbackLoggerTYPE(lambda *args: None)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks.stepFinished = fmi2StepFinishedTYPE()
        self.callbacks.componentEnvironment = None
        self.c = None
        self.calls, self.seen, self.tally = 0, set(), {}  # tally: "op state status" -> n
        self.slowest = (0.0, None, None, None)               # (s, op, state, status)

    # ------------------------------------------------------------------ mirror
    def _reset_mirror(self):
        self.state, self.t, self.stop = INST, 0.0, None
        self.dirty = False         # values set since the outputs were last computed
        self.states = []           # [(fmi2FMUstate, (state, t, stop, dirty, taken here))]

    def _snapshot(self):
        """What the mirror knows of an FMU state it takes. ``dirty`` too: a state taken after a
        set holds inputs its outputs were not evaluated for yet, and a get after restoring it
        evaluates them, which may fail (fmi2Error) as it may without the detour."""
        return self.state, self.t, self.stop, self.dirty

    def _restore(self, mirror):
        """The mirror after an FMU state with ``mirror`` was set."""
        self.state, self.t, _, self.dirty, _ = mirror
        self.stop = None           # not part of the mirror's certainty after a restore

    def _call(self, name, *args):
        """(status, seconds) of fmu.<name>(*args); FMPy raises on status > warning."""
        t0 = time.perf_counter()
        try:
            getattr(self.fmu, name)(*args)
            status = OK
        except FMICallException as exc:
            status = exc.status
        self.calls += 1
        return status, time.perf_counter() - t0

    # ------------------------------------------------------------------ one sequence
    def run(self, ops) -> list:
        self.out, self.k = [], 0
        self.blobs = []            # (bytes, mirror): survive the instance, not the sequence
        self.echo = set()          # Real vrs the host set to NaN/Inf (accepted): for the
        #                            whole sequence, as FMU states and blobs may hold them
        for k, op in enumerate(ops):
            self.k, self.op = k, op
            kind = op[0]
            if kind == "instantiate":
                self._instantiate(*op[1:])
                continue
            if self.c is None:     # a host tries again, with valid arguments
                self._instantiate("ok", True, True, True, False, False)
            if self.c is not None:
                before = self.state
                self.seen.add(before)
                allowed = before in self.allowed[kind]
                getattr(self, "_" + kind)(allowed, *op[1:])
        if self.c is not None:
            self.fmu.fmi2FreeInstance(self.c)
            self.c = None
        return self.out

    def _bad(self, text):
        self.out.append(f"call {self.k} {self.op!r:.300} in state {self.state}: {text}")

    def _check(self, status, dt, allowed, valid=True, expect=None):
        """The oracle for one call (valid None: arguments not judged); then the mirror's
        error/fatal transitions. True if the call succeeded (fmi2OK or fmi2Warning)."""
        key = f"{self.op[2] if self.op[0] == 'legal' else self.op[0]} {self.state} {status}"
        self.tally[key] = self.tally.get(key, 0) + 1
        if dt > self.slowest[0]:
            self.slowest = (dt, str(self.op)[:120], self.state, status)
        if dt > CALL_LIMIT:
            self._bad(f"took {dt:.1f} s")
        if status == FATAL and (allowed or self.strict):
            self._bad("fmi2Fatal")
        if self.strict:
            if not allowed and status != ERR:
                self._bad(f"forbidden in this state, status {status} (expected fmi2Error)")
            elif allowed and valid is False and status != ERR:
                self._bad(f"invalid arguments accepted with status {status}")
            elif allowed and valid and expect and status not in expect:
                self._bad(f"status {status}, expected one of {sorted(expect)}")
        if status == FATAL:
            self.c = None          # abandoned: nothing may be called on it any more
        elif status == ERR:
            self.state = ERROR
        return status in (OK, WARNING)

    # ------------------------------------------------------------------ the calls
    def _instantiate(self, name, cs, guid_ok, resources_ok, visible, logging):
        if self.c is not None:
            self.fmu.fmi2FreeInstance(self.c)
            self.c = None
        raw = {"ok": b"seq", "empty": b"", "blank": b"  ", "null": None}[name]
        guid = self.md.guid.encode() if guid_ok else b"{00000000-0000-0000-0000-000000000000}"
        t0 = time.perf_counter()
        c = self.fmu.fmi2Instantiate(raw, 1 if cs else 0, guid,
                                     self.resources if resources_ok else None,
                                     byref(self.callbacks), int(visible), int(logging))
        self.calls += 1
        if time.perf_counter() - t0 > CALL_LIMIT:
            self._bad("fmi2Instantiate too slow")
        # fmi2ModelExchange: an instance where the FMU declares that interface (every native
        # twin; its calls: test_model_exchange_calls.py), freed again here,
        # so that the sequence goes on without an instance as after a NULL
        me = not cs and self.md.modelExchange is not None
        valid = name == "ok" and (cs or me) and guid_ok
        if self.strict and bool(c) != valid and (valid is False or resources_ok):
            self._bad(f"fmi2Instantiate returned {'an instance' if c else 'NULL'}")
        if c and not cs:
            self.fmu.fmi2FreeInstance(c)
            c = None
        self.c = c or None
        self._reset_mirror()

    def _setup(self, allowed, tol_defined, start, stop_defined, stop_offset):
        stop = start + stop_offset
        status, dt = self._call("fmi2SetupExperiment", self.c, int(tol_defined), 1e-6, start,
                                int(stop_defined), stop)
        valid = not (stop_defined and stop < start)
        if self._check(status, dt, allowed, valid, {OK}) and allowed:
            self.t, self.stop = start, stop if stop_defined else None

    def _enter(self, allowed):
        status, dt = self._call("fmi2EnterInitializationMode", self.c)
        if self._check(status, dt, allowed, True, {OK}) and allowed:
            self.state = INIT

    def _exit(self, allowed):
        status, dt = self._call("fmi2ExitInitializationMode", self.c)
        if self._check(status, dt, allowed, True, {OK, WARNING, ERR}) and allowed:
            self.state, self.dirty = STEP, False

    def _boot(self, allowed):
        for kind in ("setup", "enter", "exit"):
            if self.c is None:
                return
            args = (False, 0.0, False, 1.0) if kind == "setup" else ()
            self.seen.add(self.state)
            getattr(self, "_" + kind)(self.state in self.allowed[kind], *args)

    def _terminate(self, allowed):
        status, dt = self._call("fmi2Terminate", self.c)
        if self._check(status, dt, allowed, True, {OK}) and allowed:
            self.state = TERM

    def _reset(self, allowed):
        status, dt = self._call("fmi2Reset", self.c)
        if self._check(status, dt, allowed, True, {OK}) and allowed:
            keep = self.states
            self._reset_mirror()
            self.states = keep     # FMU states outlive a reset

    def _free(self, allowed):
        self.fmu.fmi2FreeInstance(self.c)
        self.calls += 1
        self.c = None

    def _debug(self, allowed, on, categories):
        cats = (c_char_p * len(categories))(*[c.encode() for c in categories])
        status, dt = self._call("fmi2SetDebugLogging", self.c, int(on), len(categories), cats)
        valid = all(c in {x.name for x in self.md.logCategories} for c in categories)
        self._check(status, dt, allowed, valid, {OK})

    def _step(self, allowed, t_kind, h, no_prior):
        t = {"now": self.t, "later": self.t + 1.0, "nan": math.nan}[t_kind]
        status, dt = self._call("fmi2DoStep", self.c, t, h, int(no_prior))
        past_stop = self.stop is not None and t + h > self.stop + 1e-9 * (1 + abs(self.stop))
        valid = h > 0 and math.isfinite(h) and math.isfinite(t) and not past_stop
        if valid and t_kind != "now":
            valid = None           # another communication point: the standard leaves it open
        ok = self._check(status, dt, allowed, valid, {OK, DISCARD, ERR})
        if not allowed:
            return
        if ok:
            self.state, self.t, self.dirty = STEP, t + h, False
        elif status == DISCARD:
            self.state = FAILED

    def _settable(self, v) -> bool:
        if v.causality == "input":
            return True
        if v.causality == "parameter" and v.variability == "tunable":
            return True
        return v.causality == "parameter" and self.state in (INST, INIT)

    def _refs_valid(self, vtype, vrs, setting=False) -> bool:
        for vr in vrs:
            v = self.vars.get(vr)
            if v is None or v.type != vtype or (setting and not self._settable(v)):
                return False
        return True

    def _get(self, allowed, vtype, vrs):
        ctype = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean,
                 "String": fmi2String}[vtype]
        refs = (fmi2ValueReference * len(vrs))(*vrs)
        values = (ctype * len(vrs))()
        status, dt = self._call(f"fmi2Get{vtype}", self.c, refs, len(vrs), values)
        # after a set the outputs are evaluated for the new values and may fail (fmi2Error)
        self._check(status, dt, allowed, self._refs_valid(vtype, vrs),
                    {OK, ERR} if self.dirty else {OK})
        if status == OK and vtype == "Real":  # the host's own NaN read back is no leak
            bad = [(vr, x) for vr, x in zip(vrs, values, strict=False)
                   if not math.isfinite(x) and vr not in self.echo]
            if bad:
                self._bad(f"fmi2GetReal gave {bad} with fmi2OK")

    def _set(self, allowed, vtype, vrs, values):
        refs = (fmi2ValueReference * len(vrs))(*vrs)
        if vtype == "String":
            values = [v.encode() for v in values]
        ctype = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean,
                 "String": fmi2String}[vtype]
        status, dt = self._call(f"fmi2Set{vtype}", self.c, refs, len(vrs),
                                (ctype * len(vrs))(*values))
        if status in (OK, WARNING) and vrs:
            self.dirty = True
            if vtype == "Real":
                self.echo.update(vr for vr, x in zip(vrs, values, strict=False)
                                 if not math.isfinite(x))
        self._check(status, dt, allowed, self._refs_valid(vtype, vrs, setting=True),
                    {OK, WARNING, ERR})

    def _getstate(self, allowed):


        state = fmi2FMUstate()
        status, dt = self._call("fmi2GetFMUstate", self.c, byref(state))
        if self._check(status, dt, allowed, True, {OK}) and state:
            self.states.append((state, self._snapshot() + (True,)))

    def _setstate(self, allowed, index):
        if index < 0 or not self.states:
            status, dt = self._call("fmi2SetFMUstate", self.c, fmi2FMUstate())
            self._check(status, dt, allowed, False)
            return
        state, mirror = self.states[index % len(self.states)]
        status, dt = self._call("fmi2SetFMUstate", self.c, state)
        # a state of another instance may need a rebuild of what its parameters derive, and
        # that can fail here (TorqueProfile's table with a NULL resource location: fmi2Error)
        expect = {OK} if mirror[-1] else {OK, ERR}
        if self._check(status, dt, allowed, True, expect) and allowed:
            self._restore(mirror)

    def _freestate(self, allowed, index):


        if index < 0 or not self.states:
            status, dt = self._call("fmi2FreeFMUstate", self.c, byref(fmi2FMUstate()))
            self._check(status, dt, allowed, True, {OK, ERR})   # NULL: "ignored" (FMI 2.0)
            return
        state, _ = self.states.pop(index % len(self.states))
        status, dt = self._call("fmi2FreeFMUstate", self.c, byref(state))
        self._check(status, dt, allowed, True, {OK})

    def _serialize(self, allowed, index):
        if not self.states:
            return
        state, mirror = self.states[index % len(self.states)]
        size = c_size_t()
        status, dt = self._call("fmi2SerializedFMUstateSize", self.c, state, byref(size))
        if not self._check(status, dt, allowed, True, {OK}):
            return
        buf = create_string_buffer(size.value)
        status, dt = self._call("fmi2SerializeFMUstate", self.c, state, buf, size.value)
        if self._check(status, dt, self.state in self.allowed["serialize"], True, {OK}):
            self.blobs.append((buf.raw, mirror))

    def _deserialize(self, allowed, index, damage):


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
        state = fmi2FMUstate()
        status, dt = self._call("fmi2DeSerializeFMUstate", self.c,
                                create_string_buffer(blob, max(1, len(blob))), len(blob),
                                byref(state))
        valid = {"none": True, "flipped": None}.get(damage, False)
        if self._check(status, dt, allowed, valid, {OK}) and state:
            self.states.append((state, mirror[:-1] + (False,)))

    # ------------------------------------------------------------------ a call a host would make
    def _legal(self, allowed, seed):
        """A call the state table allows in the mirror's state, with valid arguments, picked
        by ``seed``: keeps sequences moving through the states instead of sitting in error."""
        rnd = random.Random(f"{seed}:{self.k}")   # the position too: simple seeds repeat
        now, refs = self.state, {t: [] for t in TYPES}
        for v in self.md.modelVariables:
            refs[v.type].append(v)
        choices = {INST: ["boot"] * 8 + ["setup", "enter", "set", "getstate"],
                   INIT: ["exit"] * 3 + ["set", "get", "getstate"],
                   STEP: ["step"] * 20 + ["set"] * 6 + ["get"] * 3 + ["getstate", "setstate",
                          "serialize", "deserialize", "status", "terminate"],
                   FAILED: ["setstate", "get", "terminate", "reset"],
                   TERM: ["get", "reset", "getstate"],
                   ERROR: ["setstate"] * 2 + ["reset"] * 3 + ["get", "getstate"]}[now]
        kind = rnd.choice(choices)
        ok = self.allowed[kind]
        self.op = ["legal", seed, kind]
        if kind == "boot":
            self._boot(True)
        elif kind == "setup":
            self._setup(now in ok, False, 0.0, rnd.random() < 0.5, 1e3)
        elif kind in ("enter", "exit", "terminate", "reset", "getstate"):
            getattr(self, "_" + kind)(now in ok)
        elif kind == "step":
            h = rnd.choice([1e-3] * 10 + [3.7e-4, 0.0123, 0.5, 1.0, 100.0])
            self._step(now in ok, "now", h, False)
        elif kind in ("setstate", "serialize"):
            if self.states:
                getattr(self, "_" + kind)(now in ok, rnd.randrange(len(self.states)))
        elif kind == "deserialize":
            if self.blobs:
                self._deserialize(now in ok, rnd.randrange(len(self.blobs)), "none")
        elif kind == "status":
            self._status(now in ok, *rnd.choice([("Real", 2), ("Boolean", 3)]))
        elif kind == "get":
            vtype = rnd.choice([t for t in TYPES if refs[t]])
            vs = rnd.sample(refs[vtype], min(len(refs[vtype]), rnd.randint(1, 4)))
            self._get(now in ok, vtype, [v.valueReference for v in vs])
        elif kind == "set":
            vs = [v for v in self.md.modelVariables if self._settable(v) and
                  (v.type != "String" or v.causality == "input")]
            if vs:
                v = rnd.choice(vs)
                self._set(now in ok, v.type, [v.valueReference], [_near(v, rnd)])

    def _status(self, allowed, which, kind):


        ctype = {"": fmi2Status, "Real": fmi2Real, "Integer": fmi2Integer,
                 "Boolean": fmi2Boolean, "String": fmi2String}[which]
        value = ctype()
        status, dt = self._call(f"fmi2Get{which}Status", self.c, kind, byref(value))
        self._check(status, dt, allowed, 0 <= kind <= 3, {OK, DISCARD, ERR})
        if status == OK and which == "Real" and not math.isfinite(value.value):
            self._bad(f"fmi2GetRealStatus({kind}) = {value.value} with fmi2OK")


def _near(v, rnd):
    """A value near the variable's start value (inputs move a little, now and then far;
    parameters keep theirs)."""
    if v.type == "Real":
        start = float(v.start or 0.0)
        if v.causality != "input":
            return start
        if rnd.random() < 0.05:    # far out, so that some steps fail (fmi2Discard)
            return start + rnd.choice([-1, 1]) * 10.0 ** rnd.randint(0, 4)
        return start + rnd.uniform(-1, 1) * 0.01 * max(1.0, abs(start))
    if v.type == "Integer":
        return int(v.start or 0)
    if v.type == "Boolean":
        return int(str(v.start).lower() in ("true", "1"))
    return v.start or ""


# --------------------------------------------------------------------------- strategies

def _weighted(pairs):
    """One of the strategies, with these weights (``st.one_of`` drops repeated strategies,
    so repeating one does not weight it)."""
    strategies = [s for _, s in pairs]
    return st.sampled_from([i for i, (w, _) in enumerate(pairs) for _ in range(w)]).flatmap(
        lambda i: strategies[i])


def _op_strategy(md):
    by_type = {t: [v.valueReference for v in md.modelVariables if v.type == t] for t in TYPES}
    n = len(md.modelVariables)
    all_refs = list(range(n))
    starts = {v.valueReference: v.start for v in md.modelVariables}

    def refs(vtype):
        good = st.sampled_from(by_type[vtype]) if by_type[vtype] else st.nothing()
        bad = st.sampled_from(all_refs + [n, n + 100, 2 ** 32 - 1])
        return st.lists(_weighted([(12, good), (1, bad)]), max_size=4)

    def number(text, kind, default):
        try:
            return kind(text)
        except (TypeError, ValueError):
            return default

    def value(vtype, vr):
        start = starts.get(vr)
        if vtype == "Real":
            base = number(start, float, 0.0)
            near = st.floats(base - 1, base + 1) if math.isfinite(base) else st.just(base)
            return _weighted([(6, st.just(base)), (6, near), (1, st.sampled_from(REALS))])
        if vtype == "Integer":
            return st.sampled_from([number(start, int, 0), 0, -1, 7, 2 ** 31 - 1, -2 ** 31])
        if vtype == "Boolean":
            return st.sampled_from([0, 1])
        return st.sampled_from(([start] if isinstance(start, str) else []) + STRINGS)

    @st.composite
    def set_op(draw):
        vtype = draw(st.sampled_from([t for t in TYPES if by_type[t]]))
        vrs = draw(refs(vtype))
        values = [draw(value(vtype, vr)) for vr in vrs]
        return ["set", vtype, vrs, values]

    get_op = st.sampled_from([t for t in TYPES if by_type[t]]).flatmap(
        lambda t: refs(t).map(lambda vrs: ["get", t, vrs]))
    idx = st.integers(-1, 5)
    weighted = [
        (25, st.tuples(st.just("step"), st.sampled_from(["now"] * 8 + ["later", "nan"]),
                       st.sampled_from(STEPS), st.booleans()).map(list)),
        (15, get_op), (15, set_op()),
        (6, st.just(["boot"])),
        (3, st.tuples(st.just("setup"), st.booleans(), st.sampled_from([0.0, 0.0, 1.5, -2.0]),
                      st.booleans(), st.sampled_from([1.0, 30.0, 0.01, -1.0])).map(list)),
        (3, st.just(["enter"])), (3, st.just(["exit"])),
        (5, st.just(["getstate"])), (5, idx.map(lambda i: ["setstate", i])),
        (3, idx.map(lambda i: ["freestate", i])), (4, idx.map(lambda i: ["serialize", i])),
        (4, st.tuples(st.just("deserialize"), idx,
                      st.sampled_from(["none", "none", "truncated", "empty", "garbage",
                                       "flipped"])).map(list)),
        (3, st.tuples(st.just("status"), st.sampled_from(["", "Real", "Integer", "Boolean",
                                                          "String"]),
                      st.sampled_from([0, 1, 2, 3, 4])).map(list)),
        (2, st.just(["terminate"])), (4, st.just(["reset"])), (1, st.just(["free"])),
        (1, st.tuples(st.just("debug"), st.booleans(),
                      st.lists(st.sampled_from(LOG_CATEGORIES), max_size=2)).map(list)),
    ]
    return _weighted(weighted)


def _instantiate_strategy(null_args: bool):
    names = ["ok"] * 6 + ["empty", "blank"] + (["null"] if null_args else [])
    return st.tuples(st.just("instantiate"), st.sampled_from(names),
                     st.sampled_from([True] * 5 + [False]), st.sampled_from([True] * 5 + [False]),
                     st.sampled_from([True] * 9 + [False] * null_args), st.booleans(),
                     st.booleans()).map(list)


def _sequence_strategy(md, null_args: bool):
    first = st.just(["instantiate", "ok", True, True, True, False, False])
    legal = st.integers(0, 2 ** 32).map(lambda seed: ["legal", seed])
    op = _weighted([(85, legal), (15, _op_strategy(md)), (1, _instantiate_strategy(null_args))])
    return st.tuples(first, st.lists(op, min_size=CALLS - 1, max_size=CALLS - 1)).map(
        lambda t: [t[0], *t[1]])


# --------------------------------------------------------------------------- the test

def _cases():
    import build_fmus
    import build_native

    names = {"native_fmus": build_native.models, "python_fmus": lambda: list(build_fmus.FMUS)}
    return [(s, name) for s, (fixture, _, _) in SETS.items() for name in names[fixture]()]


@pytest.fixture(scope="module")
def workers():
    pool = {}
    yield pool
    for w in pool.values():
        w.close()


@pytest.mark.parametrize("examples", [QUICK_EXAMPLES,
                                      pytest.param(EXAMPLES, marks=pytest.mark.long)])
@pytest.mark.parametrize("fmu_set,name", _cases())
def test_random_call_sequences(fmu_set, name, examples, request, workers, tmp_path_factory):
    fixture, oracle, null_args = SETS[fmu_set]
    fmus = request.getfixturevalue(fixture)
    if name not in fmus:
        pytest.skip(f"{name} is not in the {fmu_set} set")
    root = Path(extract(str(fmus[name]), str(tmp_path_factory.mktemp(f"seq_{name}"))))
    md = read_model_description(str(root))
    worker = workers.setdefault((fmu_set, name), Worker(root, oracle))
    seen, calls, tally, slowest = set(), [0], {}, [(0.0,)]

    # no shrinking unless asked (NEWT_SHRINK=1): a violation names its call already, and
    # shrinking a 200-call sequence takes minutes
    phases = [p for p in Phase if p != Phase.shrink or os.environ.get("NEWT_SHRINK")]
    @settings(max_examples=examples, deadline=None, database=None, phases=phases,
              derandomize=examples == QUICK_EXAMPLES,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(ops=_sequence_strategy(md, null_args))
    def check(ops):
        result = worker.run(ops)
        seen.update(result["states"])
        calls[0] = result["calls"]
        tally.update(result["tally"])
        slowest[0] = max(slowest[0], result["slowest"], key=lambda x: x[0])
        assert not result["violations"], "\n".join(result["violations"][:10])

    check()
    steps = {k.split()[-1]: n for k, n in tally.items() if k.startswith(f"step {STEP} ")}
    share = {st_: sum(n for k, n in tally.items() if k.split()[1] == st_) for st_ in sorted(seen)}
    print(f"{fmu_set} {name}: {examples} sequences, {calls[0]} FMI calls, states visited "
          f"{sorted(seen)}, calls per state {share}, doStep in stepComplete by status {steps}, "
          f"slowest call "
          f"{slowest[0]}")
    assert {INST, INIT, STEP, ERROR} <= seen, seen


def pending_input_sequences(md) -> dict:
    """FrontKinematics with wheel_travel set far outside the linkage's range (its outputs
    cannot be evaluated) and then terminated and read, directly and through an FMU state taken
    before the outputs were evaluated (restored as taken, and through its serialized form), and
    through one taken before the set: ``{case: (ops, status of the get in terminated)}``. The
    FMI standard allows the get in terminated; the outputs the FMU returns there are those of
    its inputs, which here fail: Error, whether or not an FMU state lies between set and get."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = ["instantiate", "ok", True, True, True, False, False]
    far = ["set", "Real", [vr["wheel_travel"]], [100.0]]
    end = [["terminate"], ["get", "Real", [vr["Ax"], vr["gamma"]]]]
    return {
        "direct": ([start, ["boot"], far, *end], ERR),
        "restored": ([start, ["boot"], far, ["getstate"], ["setstate", 0], *end], ERR),
        "deserialized": ([start, ["boot"], far, ["getstate"], ["serialize", 0],
                          ["deserialize", 0, "none"], ["setstate", 1], *end], ERR),
        "taken_before": ([start, ["boot"], ["getstate"], far, ["setstate", 0], *end], OK),
    }


def check_pending_inputs(worker, md) -> dict:
    """Run pending_input_sequences on ``worker``: no violation of the oracle, and the get in
    terminated returned the status expected (the case really reaches it)."""
    got, before = {}, {}
    for case, (ops, want) in pending_input_sequences(md).items():
        result = worker.run(ops)
        assert not result["violations"], (case, result["violations"])
        tally = result["tally"]    # the worker's, over every sequence it ran
        got[case] = {k: n - before.get(k, 0) for k, n in tally.items()
                     if k.startswith(f"get {TERM} ") and n > before.get(k, 0)}
        before = tally
        assert got[case] == {f"get {TERM} {want}": 1}, (case, got[case])
    return got


def test_an_fmu_state_keeps_its_pending_inputs(native_fmus, tmp_path_factory):
    """The mirror restores with an FMU state whether inputs were set since the outputs were
    last evaluated (the random sequences had it forget that: a get in terminated after such a
    restore is fmi2Error, as without the FMU state, where the oracle wanted fmi2OK)."""
    root = Path(extract(str(native_fmus["FrontKinematics"]),
                        str(tmp_path_factory.mktemp("pending_FrontKinematics"))))
    worker = Worker(root, "strict")
    try:
        check_pending_inputs(worker, read_model_description(str(root)))
    finally:
        worker.close()


@pytest.mark.parametrize("fmu_set,name", _cases())
def test_a_huge_step_returns_within_seconds(fmu_set, name, request, workers, tmp_path_factory):
    """fmi2DoStep(0, 1e9) right after initialisation (QuarterCar and HalfVehicleBody with
    tyre_lift_off and the (front) wheel on a 5 cm step, so the tyre leaves the road) returns,
    whatever its status, within CALL_LIMIT s: the work of one step is bounded."""

    fixture, oracle, _ = SETS[fmu_set]
    fmus = request.getfixturevalue(fixture)
    if name not in fmus:
        pytest.skip(f"{name} is not in the {fmu_set} set")
    root = Path(extract(str(fmus[name]), str(tmp_path_factory.mktemp(f"huge_{name}"))))
    vr = {v.name: v.valueReference for v in read_model_description(str(root)).modelVariables}
    ops = [["instantiate", "ok", True, True, True, False, False]]
    if "tyre_lift_off" in vr:  # the road input: QuarterCar's y_g, HalfVehicleBody's y_gf
        road = vr["y_g"] if "y_g" in vr else vr["y_gf"]
        ops += [["set", "Boolean", [vr["tyre_lift_off"]], [1]],
                ["set", "Real", [road], [0.05]]]
    ops += [["boot"], ["step", "now", 1e9, False]]
    worker = Worker(root, oracle)
    try:
        result = worker.run(ops, timeout=CALL_LIMIT * 4)
    finally:
        worker.close()
    assert not result["violations"], result["violations"]


if __name__ == "__main__":
    worker_main(sys.argv[1], sys.argv[2])
