#!/usr/bin/env python
"""Where the time of one macro step goes: FMI calls per FMU, pythonfmu boundary, FMU internals,
master.

Usage::

    python -m newt_cosim.bench.profile_hot_loop [SSP] [--stop 30] [--step 1]
                                                [--json runs/profile.json]

Sections (all on the default scenario, same FMUs as the benchmark):

1. **FMI calls through ctypes** (the floor loop of ``newt_cosim.bench.runners.Floor``, each call
   timed with ``perf_counter_ns``, the timer's own cost subtracted): us per call per FMU for
   fmi2SetReal / fmi2DoStep / fmi2GetReal.
2. **The same calls in pure Python**: the FMUs' Python slave objects (the bundled scripts,
   imported from the extracted FMUs) driven directly with the inputs recorded in 1. The
   difference 1 - 2 is what the pythonfmu C++ layer and ctypes add per call (GIL, argument
   conversion, list building).
3. **cProfile inside the FMUs** (the replay of 2): the functions with most own time, us per step.
4. **Master logic alone**: our master (``orchestrator.algorithms.Master`` + ``Recorder``, as
   ``simulate`` drives them) and the floor loop with every FMI entry point replaced by a C
   function that returns 0 (compiled with gcc), so only the Python side of each loop is timed.
"""

from __future__ import annotations

import argparse
import cProfile
import ctypes
import importlib
import json
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from newt_cosim import paths
from newt_cosim.bench.runners import Floor, unzip_ssp

CALLS = ("set", "step", "get")


def timed_floor(ssp, ssp_dir, h, stop):
    """Section 1: the floor loop with every FMI call timed; also records the inputs per step.

    Every call's duration is kept and the *median* per FMU and call is reported: on a machine
    shared with other jobs a preempted call takes milliseconds, and the median ignores those.
    """
    fl = Floor(ssp, ssp_dir, h, stop)
    names = [f.instanceName for f in fl.fmus]
    dur = np.zeros((fl.n, len(names), 3), dtype=np.int64)
    U_hist = np.zeros((fl.n, len(fl.U)))
    pc = time.perf_counter_ns
    Y, U, src, rec, plan = fl.Y, fl.U, fl.src, fl.rec, fl.plan
    t_empty = min(_bracket_cost() for _ in range(5))
    w0 = time.perf_counter()
    for n in range(fl.n):
        t = n * h
        np.take(Y, src, out=U)
        U_hist[n] = U
        d = dur[n]
        for i, (c, set_real, do_step, get_real, uvr, un, ubuf, yvr, yn, ybuf) in enumerate(plan):
            if un:
                a = pc()
                set_real(c, uvr, un, ubuf)
                b = pc()
                d[i, 0] = b - a
            a = pc()
            do_step(c, t, h, 1)
            b = pc()
            d[i, 1] = b - a
            if yn:
                a = pc()
                get_real(c, yvr, yn, ybuf)
                b = pc()
                d[i, 2] = b - a
        rec[n + 1] = Y
    wall = time.perf_counter() - w0
    info = {"names": names, "per_call_us": _medians(dur, t_empty), "timer_bracket_ns": t_empty,
            "instrumented_wall_s": wall, "n": fl.n}
    return fl, U_hist, info


def _medians(dur, t_empty):
    """us per call: median over the steps (0 where a call is never made), bracket cost removed."""
    med = np.median(dur, axis=0)
    return np.where(dur.max(axis=0) > 0, np.maximum(med - t_empty, 0.0), 0.0) / 1e3


def _bracket_cost(n=100000):
    pc = time.perf_counter_ns
    tot = 0
    for _ in range(n):
        a = pc()
        b = pc()
        tot += b - a
    return tot / n


def _slave(fl, i):
    """The Python slave object of FMU i, from the bundled script in its extracted resources."""
    fmu = fl.fmus[i]
    res = Path(fmu.unzipDirectory) / "resources"
    script = (res / "slavemodule.txt").read_text().strip()  # PythonFMU names its script here
    if str(res) not in sys.path:
        sys.path.insert(0, str(res))
    mod = importlib.import_module(script)
    return getattr(mod, fmu.modelIdentifier)(instance_name=fmu.instanceName, resources=str(res),
                                              visible=False)


def python_replay(fl, U_hist, ssp_dir, h, profile=False):
    """Section 2/3: drive the Python slaves directly with the recorded inputs."""
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssv

    from newt_cosim.bench.runners import set_ssv_value

    params = read_ssv(str(Path(ssp_dir) / "resources" / "baseline.ssv")).parameters
    slaves, plans, uoff = [], [], 0
    for i, fmu in enumerate(fl.fmus):
        s = _slave(fl, i)
        md = read_model_description(str(Path(fmu.unzipDirectory)), validate=False)
        var = {v.name: v for v in md.modelVariables}
        for p in params:
            comp, name = p.name.split(".", 1)
            if comp != fmu.instanceName:
                continue
            set_ssv_value({"Real": s.set_real, "Boolean": s.set_boolean, "String": s.set_string,
                           "Integer": s.set_integer}, var[name], p.value)
        s.setup_experiment(0.0)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        c, _, _, _, uvr, un, _, yvr, yn, _ = fl.plan[i]
        plans.append((s, list(uvr), un, uoff, list(yvr), yn))
        uoff += un
        slaves.append(s)
    n_steps = len(U_hist)
    dur = np.zeros((n_steps, len(slaves), 3), dtype=np.int64)
    pc = time.perf_counter_ns if not profile else (lambda: 0)
    rows = U_hist.tolist()  # pythonfmu hands the slave Python lists
    prof = cProfile.Profile() if profile else None
    if prof:
        prof.enable()
    for n in range(n_steps):
        t = n * h
        u = rows[n]
        d = dur[n]
        for i, (s, uvr, un, uo, yvr, yn) in enumerate(plans):
            if un:
                vals = u[uo:uo + un]
                a = pc()
                s.set_real(uvr, vals)
                b = pc()
                d[i, 0] = b - a
            a = pc()
            ok = s.do_step(t, h)
            b = pc()
            d[i, 1] = b - a
            if not ok:
                raise RuntimeError(f"{fl.fmus[i].instanceName}: do_step failed at t = {t}")
            if yn:
                a = pc()
                s.get_real(yvr)
                b = pc()
                d[i, 2] = b - a
    if prof:
        prof.disable()
        return prof
    return _medians(dur, min(_bracket_cost() for _ in range(5)))


def _null_function(tmp):
    """A C function ``int null_fmi(...) { return 0; }`` (gcc), or None without a compiler."""
    src = Path(tmp) / "null_fmi.c"
    lib = Path(tmp) / "libnull_fmi.so"
    src.write_text("int null_fmi(void) { return 0; }\n")
    try:
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True,
                       capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return ctypes.CDLL(str(lib))


def _nulls(dll, real):
    """Null functions with the real entry points' argtypes (same ctypes conversion cost)."""
    out = {}
    for k in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2SetInteger", "fmi2GetInteger",
              "fmi2SetBoolean", "fmi2GetBoolean"):
        f = ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(dll.null_fmi, ctypes.c_void_p).value)
        f.argtypes = real[k].argtypes
        f.restype = ctypes.c_int
        out[k] = f
    return out


def master_loop(ssp, h, stop, dll, algorithm, extrapolation):
    """Section 4: our master's loop (step + record, as ``simulate`` drives it), null FMI functions.

    Returns ``(loop, close, profile)``: ``loop()`` runs all steps once; ``profile()`` returns a
    cProfile of 20 000 steps.
    """
    from orchestrator.algorithms import Master
    from orchestrator.fmu_instance import FMUInstance
    from orchestrator.initialisation import initialise
    from orchestrator.observers import Layout, Recorder
    from orchestrator.ssd import read_ssd
    from orchestrator.ssp import open_ssp
    from orchestrator.system import load_system, select_variables

    ctx = open_ssp(ssp)
    pkg = ctx.__enter__()
    system = load_system(read_ssd(pkg.ssd_path), pkg, None, None)
    insts = [FMUInstance(c.name, c.fmu_path, c.model_description) for c in system.components]
    for i in insts:
        i.instantiate()
    n = int(round(stop / h))
    initialise(system, insts, 0.0, stop, 1e-10, 100)
    for i in insts:  # the real FMUs stay initialised; the master only ever sees the null calls
        nul = _nulls(dll, i.fmu._functions)
        i.c_set_real, i.c_do_step, i.c_get_real = (nul["fmi2SetReal"], nul["fmi2DoStep"],
                                                   nul["fmi2GetReal"])
        i.c_set_integer, i.c_get_integer = nul["fmi2SetInteger"], nul["fmi2GetInteger"]
        i.c_set_boolean, i.c_get_boolean = nul["fmi2SetBoolean"], nul["fmi2GetBoolean"]
    recorded = select_variables(system, ["QuarterCar.y_v", "QuarterCar.wheel_travel"])

    def loop(n_steps=n):
        m = Master(system, insts, algorithm, extrapolation, recorded, ())
        m.read_outputs()
        rec = Recorder()
        rec.start(Layout.of(system, recorded, m.ypos, m.zpos, m.ny, m.nz), 0.0, n_steps + 1,
                  grid=(0.0, h))
        rec.sample(0.0, m.current_row(0), m.Z)
        step, sample, row, Z = m.step, rec.sample, m.current_row, m.Z
        every = max(1, n_steps // 100)
        next_tick = every
        for k in range(n_steps):  # the loop of orchestrator.algorithm.FixedStep
            step(k, k * h, h)
            sample(None, row(k + 1), Z)
            if k + 1 == next_tick:
                next_tick += every

    def profile():
        prof = cProfile.Profile()
        prof.enable()
        loop(min(n, 20000))
        prof.disable()
        return prof, min(n, 20000)

    def close():
        for i in insts:
            i.fmu.fmi2FreeInstance(i.component)  # PythonFMU libraries stay loaded
            i.instantiated = False
            i._cleanup()
        ctx.__exit__(None, None, None)

    return loop, close, profile


def floor_loop(ssp, ssp_dir, h, stop, dll):
    """Section 4: the floor loop with null FMI functions; ``(loop, close)``."""
    fl = Floor(ssp, ssp_dir, h, stop)
    nul = _nulls(dll, fl.fmus[0]._functions)
    fl.plan = [(c, nul["fmi2SetReal"], nul["fmi2DoStep"], nul["fmi2GetReal"], *rest)
               for (c, _, _, _, *rest) in fl.plan]
    return fl.loop, fl.close, fl.n


def null_loops(ssp, ssp_dir, h, stop, dll, rounds=5):
    """Section 4: interleaved rounds, process CPU time per loop, median per step (us)."""
    loops = {}
    fl, fl_close, n = floor_loop(ssp, ssp_dir, h, stop, dll)
    loops["floor"] = fl
    closers, profilers = [fl_close], {}
    for alg, ex in (("jacobi", 0), ("jacobi", 2), ("gauss-seidel", 0), ("gauss-seidel", 2)):
        lp, cl, pr = master_loop(ssp, h, stop, dll, alg, ex)
        loops[f"{alg} ex{ex}"] = lp
        closers.append(cl)
        profilers[f"{alg} ex{ex}"] = pr
    cpu = {k: [] for k in loops}
    for r in range(rounds):
        keys = list(loops)
        keys = keys[r % len(keys):] + keys[:r % len(keys)]
        for k in keys:
            c0 = time.process_time()
            loops[k]()
            cpu[k].append(time.process_time() - c0)
    us = {k: 1e6 * statistics.median(v) / n for k, v in cpu.items()}
    prof = {k: pr() for k, pr in profilers.items()}
    for cl in closers:
        cl()
    return us, prof


def _top(prof, n_steps, limit=14):
    """Top functions by own time; for a list of profiles of the same work, the minimum per
    function (a preemption by another process inflates one run, not all)."""
    profs = prof if isinstance(prof, list) else [prof]
    best = {}
    for p in profs:
        for (file, line, fn), (_cc, nc, tt, ct, _callers) in pstats.Stats(p).stats.items():
            if Path(file).name == Path(__file__).name:
                continue  # this script's own loop and timer stubs
            key = f"{Path(file).name}:{line}({fn})"
            old = best.get(key)
            best[key] = (tt, ct, nc) if old is None else (min(old[0], tt), min(old[1], ct), nc)
    rows = [(tt, ct, nc, key) for key, (tt, ct, nc) in best.items()]
    rows.sort(reverse=True)
    return [{"function": r[3], "calls_per_step": r[2] / n_steps,
             "own_us_per_step": 1e6 * r[0] / n_steps, "cum_us_per_step": 1e6 * r[1] / n_steps}
            for r in rows[:limit]]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ssp", nargs="?", default=None)
    ap.add_argument("--stop", type=float, default=30.0)
    ap.add_argument("--step", type=float, default=1.0, help="ms")
    ap.add_argument("--json", default=str(paths.runs_dir() / "profile.json"))
    args = ap.parse_args(argv)
    from newt_cosim.run import ensure_ssp

    ssp = Path(args.ssp) if args.ssp else ensure_ssp()
    h, stop = args.step * 1e-3, args.stop
    tmp = Path(tempfile.mkdtemp(prefix="newt_profile_"))
    ssp_dir = unzip_ssp(ssp, tmp / "ssp")
    out = {"step": h, "stop": stop}

    fl, U_hist, s1 = timed_floor(ssp, ssp_dir, h, stop)
    py = python_replay(fl, U_hist, ssp_dir, h)
    profs = [python_replay(fl, U_hist, ssp_dir, h, profile=True) for _ in range(3)]
    names = s1["names"]
    c = np.array(s1["per_call_us"])
    L = [f"1-2. us per call per FMU, median over {s1['n']} steps of {1e3 * h:g} ms (timer bracket "
         f"{s1['timer_bracket_ns']:.0f} ns subtracted): through ctypes + pythonfmu | Python slave "
         f"alone | difference",
         f"{'FMU':<18} " + " ".join(f"{k + ' C':>8} {k + ' py':>8} {'diff':>6}" for k in CALLS)
         + f" {'total C':>8} {'total py':>8}"]
    for i, nm in enumerate(names):
        L.append(f"{nm:<18} "
                 + " ".join(f"{c[i, j]:8.2f} {py[i, j]:8.2f} {c[i, j] - py[i, j]:6.2f}"
                            for j in range(3))
                 + f" {c[i].sum():8.2f} {py[i].sum():8.2f}")
    L.append(f"{'sum':<18} " + " ".join(f"{c[:, j].sum():8.2f} {py[:, j].sum():8.2f} "
                                         f"{c[:, j].sum() - py[:, j].sum():6.2f}" for j in range(3))
             + f" {c.sum():8.2f} {py.sum():8.2f}")
    out["fmi_calls"] = {"names": names, "ctypes_us": c.tolist(), "python_us": py.tolist()}
    fl.close()

    top = _top(profs, len(U_hist), 22)
    L += ["", "3. cProfile of the FMUs' Python code (replay without timers), top own time, us per "
              "macro step, minimum of 3 runs (cProfile inflates small functions)",
          f"{'function':<62} {'calls':>6} {'own us':>7} {'cum us':>7}"]
    for r in top:
        L.append(f"{r['function'][:62]:<62} {r['calls_per_step']:6.1f} {r['own_us_per_step']:7.2f} "
                 f"{r['cum_us_per_step']:7.2f}")
    out["fmu_profile"] = top

    dll = _null_function(tmp)
    if dll is None:
        L += ["", "4. skipped: no gcc for the null FMI function"]
    else:
        us, prof4 = null_loops(ssp, ssp_dir, h, stop, dll)
        out["null_loops_us_per_step"] = us
        L += ["", "4. Python side of each loop with null FMI functions (C 'return 0', same ctypes "
                  "argtypes): CPU us per macro step, median of 5 interleaved rounds"]
        for k, v in us.items():
            extra = "" if k == "floor" else f"   (beyond the floor loop: {v - us['floor']:+.2f})"
            L.append(f"  {k:<18} {v:7.2f}{extra}")
        for k, (p4, n4) in prof4.items():
            mt = _top(p4, n4, 8)
            out.setdefault("master_profiles", {})[k] = mt
            L.append(f"  cProfile, {k}, null FMI functions (own us per step; cProfile inflates):")
            for r in mt:
                L.append(f"    {r['function'][:60]:<60} {r['calls_per_step']:5.1f} "
                         f"{r['own_us_per_step']:6.2f}")
    text = "\n".join(L)
    print(text)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2))
        print(f"written: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
