"""The FMI 2.0 co-simulation call oracle of the random call-sequence tests: ``Runner`` executes
a sequence of ops on one FMU library through ``fmpy.fmi2``'s low-level ``fmi2*`` calls,
mirrors the state machine (``ALLOWED``: op -> the states the standard allows it in) and collects
the violations of the ``basic`` or ``strict`` oracle (test_call_sequences.py's docstring);
``Worker`` runs it in a child process (``python call_oracle.py DIR ORACLE``), so that an abort
fails the test instead of the session. The FMI 3.0 and Model Exchange oracles subclass it."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
import time
import traceback
from ctypes import byref, c_char_p, c_size_t, create_string_buffer
from pathlib import Path

import pytest
from fmpy import read_model_description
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

from child_process import child_env

CALL_LIMIT = 5.0           # s per call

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
    """Runs sequences in a child process (``python call_oracle.py DIR ORACLE``)."""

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


def worker_main(fmu_dir: str, oracle: str, runner_class=None) -> None:
    """A worker's loop: one sequence per stdin line, its result as one stdout line;
    ``runner_class``: the oracle (default :class:`Runner`)."""
    runner = (runner_class or Runner)(Path(fmu_dir), strict=oracle == "strict")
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


if __name__ == "__main__":
    worker_main(sys.argv[1], sys.argv[2])
