"""Random FMI 2.0 call sequences against one PythonFMU FMU, as a loose host would make them
(odd steps, values, references, states, garbage serializations, resets), mostly the calls a host
would make next in each state and any call now and then. Run by
``test_fmus_call_rules.test_random_call_sequences`` in a subprocess (an abort fails that test,
not the session)::

    python call_rules_driver.py FMU_DIR NAME SEED N_SEQUENCES N_CALLS

prints one JSON line of statistics (calls, slowest call, fmi2Fatal, NaN/Inf read with fmi2OK,
forbidden calls not refused, sequences, successful steps, refusals) and exits with ``os._exit``
(PythonFMU's teardown at a normal exit is not what is tested here).
"""

from __future__ import annotations

import json
import math
import os
import random
import sys
import time

from fmu_helpers import FMICallException, Slave


def run(fmu_dir: str, name: str, seed: int, n_seq: int, n_calls: int) -> dict:
    """The statistics of ``n_seq`` sequences of ``n_calls`` calls each on FMU ``name``."""
    rng = random.Random(seed)
    rng = random.Random(seed)
    probe = Slave(fmu_dir, "probe")
    mvars = probe.md.modelVariables
    n_vr = len(mvars)
    computed = {v.valueReference for v in mvars if v.causality in ("output", "calculatedParameter")}
    by_type = {t: [v.valueReference for v in mvars if v.type == t]
               for t in ("Real", "Integer", "Boolean", "String")}
    settable = {"instantiated": {"parameter", "input"}, "init": {"parameter", "input"},
                "step": {"input"}, "terminated": set()}
    ODD = [0.0, -0.0, -1.0, 1e-300, 5e-324, 1e300, -1e300, math.nan, math.inf, -math.inf]
    stats = {"calls": 0, "max_call_s": 0.0, "slowest": "", "fatal": [], "nan_ok": [],
             "unrefused": [], "sequences": 0, "ok_steps": 0, "refused": 0}
    ALL_OPS = ["setup", "enter", "exit", "step", "get", "set", "getstate", "setstate", "serialize",
               "terminate", "reset"]
    # mostly what a host would call next in each state; any call now and then
    LIKELY = {"instantiated": ["setup", "set", "enter", "getstate"],
              "init": ["set", "get", "exit", "exit", "getstate"],
              "step": ["step"] * 6 + ["get", "get", "set", "getstate", "setstate", "serialize",
                                      "terminate"],
              "terminated": ["get", "getstate", "setstate", "reset"]}

    def value_for(vr, vtype):
        # mostly a plausible value (near the start value), sometimes an odd one
        v = mvars[vr] if vr < n_vr else None
        start = v.start if v is not None and v.type == vtype else None
        if vtype == "Real":
            if rng.random() < 0.03:
                return rng.choice(ODD)
            base = float(start) if start not in (None, "") else 0.0
            return base * rng.uniform(0.8, 1.2) + rng.uniform(-0.05, 0.05)
        if vtype == "Integer":
            return rng.randint(-3, 3)
        if vtype == "Boolean":
            return rng.random() < 0.5
        return start if start is not None and rng.random() < 0.8 else rng.choice(["", "bump", "x"])

    def vrs_of(vtype, mode, setting):
        good = [vr for vr in by_type[vtype]
                if not setting or mvars[vr].causality in settable[mode]]
        out = []
        for _ in range(rng.randint(1, 3)):
            r = rng.random()
            if r < 0.9 and good:
                out.append(rng.choice(good))
            elif r < 0.95:
                out.append(rng.randrange(n_vr))  # maybe another type or causality
            else:
                out.append(rng.choice([n_vr, n_vr + 7, 2 ** 32 - 1, 2 ** 31]))
        return out

    def allowed_vr(vr, vtype, mode, setting):
        if vr >= n_vr or mvars[vr].type != vtype:
            return False
        return not setting or mvars[vr].causality in settable[mode]

    for k in range(n_seq):
        s = Slave(fmu_dir, f"seq{k}")
        f = s.fmu
        mode, t, pool = "instantiated", 0.0, []
        for _ in range(n_calls):
            op = rng.choice(ALL_OPS if rng.random() < 0.15 else LIKELY[mode])
            expect_refusal = False
            n_msg = len(s.messages)
            t0 = time.perf_counter()
            label = op
            try:
                if op == "setup":
                    start = rng.choice([0.0, 1.0]) if rng.random() < 0.9 else math.nan
                    stop = rng.choice([None, start + 10.0]) if rng.random() < 0.9 else rng.choice(
                        [start - 1.0, math.inf, start])
                    label = f"setup({start}, {stop})"
                    expect_refusal = mode != "instantiated" or not math.isfinite(start) or (
                        stop is not None and not (math.isfinite(stop) and stop >= start))
                    f.setupExperiment(startTime=start, stopTime=stop)
                    if not expect_refusal:
                        t = start
                elif op == "enter":
                    expect_refusal = mode != "instantiated"
                    f.enterInitializationMode()
                    mode = "init" if mode == "instantiated" else mode
                elif op == "exit":
                    expect_refusal = mode != "init"
                    f.exitInitializationMode()
                    mode = "step" if mode == "init" else mode
                elif op == "step":
                    h = rng.uniform(1e-4, 0.05) if rng.random() < 0.9 else rng.choice(
                        [0.0, -0.01, math.nan, math.inf, 1e9, 5e-324, 100.0])
                    label = f"doStep({t}, {h})"
                    expect_refusal = mode != "step" or not (0.0 < h < math.inf)
                    status = f.fmi2DoStep(f.component, t, h, 1)
                    if status == 0:
                        t += h
                        stats["ok_steps"] += 1
                elif op == "get":
                    vtype = rng.choice([t for t in by_type if by_type[t]] if rng.random() < 0.9
                                       else list(by_type))
                    vrs = vrs_of(vtype, mode, False)
                    label = f"get{vtype}({vrs})"
                    expect_refusal = mode == "instantiated" or not all(
                        allowed_vr(vr, vtype, mode, False) for vr in vrs)
                    values = getattr(f, f"get{vtype}")(vrs)
                    if vtype == "Real" and not all(
                            math.isfinite(v) for vr, v in zip(vrs, values, strict=True)
                            if vr in computed):
                        stats["nan_ok"].append(f"{label} -> {values}")
                elif op == "set":
                    usable = [t for t in by_type if any(mvars[vr].causality in settable[mode]
                                                        for vr in by_type[t])]
                    vtype = rng.choice(usable if usable and rng.random() < 0.9 else list(by_type))
                    vrs = vrs_of(vtype, mode, True)
                    values = [value_for(vr, vtype) for vr in vrs]
                    label = f"set{vtype}({vrs}, {values})"
                    expect_refusal = not all(allowed_vr(vr, vtype, mode, True) for vr in vrs)
                    getattr(f, f"set{vtype}")(vrs, values)
                elif op == "getstate":
                    pool.append((f.getFMUstate(), mode, t))
                elif op == "setstate" and pool:
                    st, mode, t = rng.choice(pool)
                    f.setFMUstate(st)
                elif op == "serialize" and pool:
                    st, st_mode, st_t = rng.choice(pool)
                    data = bytes(f.serializeFMUstate(st))
                    choice = rng.random()
                    if choice < 0.2:
                        data = data[: len(data) // 2]  # truncated: refused when set
                        st_mode = None
                    elif choice < 0.3:
                        data = b""
                        st_mode = None
                    new = f.deSerializeFMUstate(data)
                    if st_mode is None:
                        expect_refusal = True
                        f.setFMUstate(new)
                        f.freeFMUstate(new)
                    else:
                        pool.append((new, st_mode, st_t))
                elif op == "terminate":
                    expect_refusal = mode != "step"
                    f.terminate()
                    mode = "terminated" if mode == "step" else mode
                elif op == "reset":
                    f.reset()
                    mode, t = "instantiated", 0.0
            except FMICallException as exc:
                if "fatal" in str(exc).lower():
                    stats["fatal"].append(label)
            took = time.perf_counter() - t0
            stats["calls"] += 1
            if took > stats["max_call_s"]:
                stats["max_call_s"], stats["slowest"] = took, label
            new_msgs = s.messages[n_msg:]
            if any(st == "FATAL" for st, _, _ in new_msgs):
                stats["fatal"].append(label)
            if expect_refusal:
                stats["refused"] += 1
                if not any(st == "ERROR" for st, _, _ in new_msgs):
                    stats["unrefused"].append(f"{label} in {mode}")
        for st, _, _ in pool:
            f.freeFMUstate(st)
        if mode == "step":
            f.terminate()
        f.fmi2FreeInstance(f.component)
        stats["sequences"] += 1
    return stats


if __name__ == "__main__":
    print(json.dumps(run(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]),
                         int(sys.argv[5]))), flush=True)
    os._exit(0)
