"""The runners compared by ``newt-cosim bench`` (:mod:`newt_cosim.bench.master`), and their
worker process.

Every runner takes the same SSP, macro step ``h`` and stop time and returns a :class:`Run`:
the wall time of the whole call (load, initialise, step, free), the number of macro steps and the
compared signals (``QuarterCar.y_v``, ``QuarterCar.wheel_travel``) on the times they belong to.

* ``ours``: :func:`orchestrator.simulate` (Jacobi / Gauss-Seidel, extrapolation 0 / 2).
* ``ours-adaptive``: the same with ``tolerance=`` (error-controlled macro step, rollback; the
  maximum step of ``newt-cosim run --tolerance``, 10 ms); ``h`` is then the tolerance, and the
  run keeps the coupling trace (held inputs and estimated defects) for the per-phase table.
* ``fmpy``: :func:`fmpy.ssp.simulation.simulate_ssp` with the baseline parameter set given
  explicitly (it ignores SSD ParameterBindings), after :func:`fmpy_shims` has patched the two
  setup-time defects that stop it on our SSP (no String parameters; an unconnected input wired
  to a stale source). Its rows hold the values *after* the step at the time *before* it; the
  runner re-labels them.
* ``libcosim``: ``CosimExecution.from_ssp_file(folder, step_ns)`` with the baseline set applied
  through the initial-value API (libcosim ignores system-level ParameterBindings), a time-series
  observer on the two signals, ``simulate_until``.
* ``floor``: the cost of the FMI calls alone. The same FMUs through FMPy's raw ctypes entry
  points: per macro step one ``np.take`` that copies the connected outputs into the inputs
  (Jacobi, zero-order hold), then per FMU one batched fmi2SetReal, one fmi2DoStep, one batched
  fmi2GetReal into preallocated buffers, and one row copy for the record. No status checks,
  no extrapolation, no finiteness check, no progress or signal handling.
* ``reference``: the monolithic scipy solution (:func:`newt_cosim.reference.reference`).

The worker (``python -m newt_cosim.bench.runners``) reads one JSON command per line on stdin and
answers one JSON line; FMU and libcosim log output is diverted to stderr so it cannot corrupt
the protocol.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Run", "RUNNERS", "run", "worker_main"]

SIGNALS = ("QuarterCar.y_v", "QuarterCar.wheel_travel")


@dataclass
class Run:
    """One run: wall time (s), macro steps done, times (s) and signal values (name -> array).

    ``loop_wall`` / ``loop_cpu``: wall and process CPU time of the stepping loop alone (setup and
    teardown excluded), where the runner lets it be measured, else None.
    """

    wall: float
    n_steps: int
    time: np.ndarray
    values: dict
    loop_wall: float | None = None
    loop_cpu: float | None = None
    rejected: int = 0
    trace: dict | None = None


class _LoopClock:
    """``progress`` callback of :func:`orchestrator.simulate`: times the stepping loop.

    simulate calls it about 100 times with the completed fraction; the time between the first
    and the last call, divided by the fraction of steps in between, is the loop time.
    """

    def __init__(self):
        self.first = self.last = None

    def __call__(self, fraction):
        mark = (fraction, time.perf_counter(), time.process_time())
        if self.first is None:
            self.first = mark
        self.last = mark

    def times(self):
        if self.first is None or self.last[0] <= self.first[0]:
            return None, None
        df = self.last[0] - self.first[0]
        return (self.last[1] - self.first[1]) / df, (self.last[2] - self.first[2]) / df


def _n_steps(stop, h):
    return int(round(stop / h))


# --------------------------------------------------------------------------- ours

def _ours(ssp, ssp_dir, h, stop, algorithm, extrapolation, isolate=None):
    from orchestrator import Settings, simulate
    from orchestrator.settings import Algorithm, Components, Experiment, Output

    clock = _LoopClock()
    settings = Settings(experiment=Experiment(stop_time=stop),
                        algorithm=Algorithm(name=algorithm, step=h, extrapolation=extrapolation),
                        components=Components(isolate=isolate),
                        output=Output(progress=clock, record=list(SIGNALS)))
    w0 = time.perf_counter()
    res = simulate(ssp, settings)
    wall = time.perf_counter() - w0
    return Run(wall, _n_steps(stop, h), np.asarray(res.time),
               {s: np.asarray(res[s]) for s in SIGNALS}, *clock.times())


def _ours_adaptive(ssp, ssp_dir, tol, stop, algorithm, extrapolation):
    from newt_cosim.scenario import ADAPTIVE_MAX_STEP
    from orchestrator import Settings, simulate
    from orchestrator.settings import Algorithm, Coupling, ErrorControl, Experiment, Output

    clock = _LoopClock()
    settings = Settings(experiment=Experiment(stop_time=stop),
                        algorithm=Algorithm(name=algorithm, extrapolation=extrapolation),
                        error_control=ErrorControl(tolerance=tol, max_step=ADAPTIVE_MAX_STEP),
                        coupling=Coupling(trace=True),
                        output=Output(progress=clock, record=list(SIGNALS)))
    w0 = time.perf_counter()
    res = simulate(ssp, settings)
    wall = time.perf_counter() - w0
    acc = np.asarray(res.steps["accepted"], dtype=bool)
    return Run(wall, int(acc.sum()), np.asarray(res.time),
               {s: np.asarray(res[s]) for s in SIGNALS}, *clock.times(),
               rejected=int((~acc).sum()), trace=res.steps["coupling"])


# --------------------------------------------------------------------------- FMPy simulate_ssp

def _fmpy_parameter_set(ssp_dir):
    from fmpy.ssp.ssd import read_ssv

    return read_ssv(str(Path(ssp_dir) / "resources" / "baseline.ssv"))


def fmpy_shims():
    """Patch the two FMPy 0.3.32 SSP defects our SSP hits (idempotent; setup-time code only).

    * ``set_value`` has no String branch: our parameter set raises "Unsupported type: String".
    * ``get_connections`` wires an *unconnected* input (``RigidLongitudinal.psi``) to the source
      of the input resolved before it (a stale loop variable): psi would get ``T_r`` (~1.9 "rad")
      and RigidLongitudinal discards its step at t = 5.001 s (mu_f = inf). The patched version
      drops connections into inputs that no ssd:Connection ends at.

    Neither is called in the stepping loop, so the timing of FMPy's loop is unchanged.
    """
    import fmpy.ssp.simulation as fs

    if getattr(fs.set_value, "_newt_shim", False):
        return
    original_set, original_connections = fs.set_value, fs.get_connections

    def set_value(component, name, value):
        variable = component.variables[name]
        if variable.type == "String":
            component.fmu.setString([variable.valueReference], [str(value)])
        else:
            original_set(component, name, value)

    def get_connections(system, connectors=None):
        ends = {(c.endElement, c.endConnector) for c in system.connections}
        return [(a, b) for a, b in original_connections(system, connectors)
                if b.kind != "input" or b.parent is None or (b.parent.name, b.name) in ends]

    set_value._newt_shim = True
    fs.set_value, fs.get_connections = set_value, get_connections


def fmpy_as_is(ssp, ssp_dir, h=1e-3, stop=6.0):
    """FMPy's simulate_ssp unmodified on our SSP: the errors it raises.

    Returns ``{"full parameter set": message, "without String parameters": message}`` (None
    where it ran through ``stop``). Must run before :func:`fmpy_shims` in the process.
    """
    import fmpy.ssp.simulation as fs

    if getattr(fs.set_value, "_newt_shim", False):
        raise RuntimeError("fmpy_as_is must run before fmpy_shims in this process")
    out = {}
    full = _fmpy_parameter_set(ssp_dir)
    no_str = _fmpy_parameter_set(ssp_dir)
    no_str.parameters = [p for p in no_str.parameters if p.type != "String"]
    for label, ps, t_end in (("full parameter set", full, 5 * h),
                             ("without String parameters", no_str, stop)):
        try:
            fs.simulate_ssp(str(ssp), stop_time=t_end, step_size=h, parameter_set=ps)
            out[label] = None
        except Exception as exc:  # noqa: BLE001 - reported, not handled
            out[label] = f"{type(exc).__name__}: {exc}"
    return out


def _fmpy(ssp, ssp_dir, h, stop):
    import fmpy.ssp.simulation as fs

    fmpy_shims()
    ps = _fmpy_parameter_set(ssp_dir)
    w0 = time.perf_counter()
    res = fs.simulate_ssp(str(ssp), stop_time=stop, step_size=h, parameter_set=ps)
    wall = time.perf_counter() - w0
    # row i: the outputs after the step that *starts* at res['time'][i] (accumulated float time)
    t = np.asarray(res["time"], dtype=float) + h
    return Run(wall, len(res), t, {s: np.asarray(res[s], dtype=float) for s in SIGNALS})


# --------------------------------------------------------------------------- libcosim

def _libcosim(ssp, ssp_dir, h, stop):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from orchestrator import read_ssv

    log_output_level(CosimLogLevel.ERROR)
    n = _n_steps(stop, h)
    h_ns = int(round(h * 1e9))
    params = read_ssv(Path(ssp_dir) / "resources" / "baseline.ssv").parameters
    w0 = time.perf_counter()
    ex = CosimExecution.from_ssp_file(str(ssp_dir), step_size=h_ns)
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    refs = {c: {v.name.decode(): v.reference for v in ex.slave_variables(i)}
            for c, i in idx.items()}
    setters = {"Real": (ex.real_initial_value, float), "Integer": (ex.integer_initial_value, int),
               "Boolean": (ex.boolean_initial_value, lambda v: str(v).lower() in ("true", "1")),
               "String": (ex.string_initial_value, str)}
    for p in params:
        comp, var = p.name.split(".", 1)
        fn, conv = setters[p.type]
        fn(idx[comp], refs[comp][var], conv(p.value))
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    keys = [tuple(s.split(".")) for s in SIGNALS]
    for c, v in keys:
        obs.start_time_series(idx[c], refs[c][v], CosimVariableType.REAL)
    l0, c0 = time.perf_counter(), time.process_time()
    if not ex.simulate_until(n * h_ns):
        raise RuntimeError("libcosim simulate_until failed")
    loop_wall, loop_cpu = time.perf_counter() - l0, time.process_time() - c0
    values, t = {}, None
    for (c, v), name in zip(keys, SIGNALS, strict=True):
        times, _, vals = obs.time_series_real_samples(idx[c], refs[c][v], from_step=0,
                                                      sample_count=n + 1)
        values[name] = np.asarray(vals, dtype=float)
        t = np.asarray(times, dtype=float) * 1e-9
    del obs, ex
    wall = time.perf_counter() - w0
    return Run(wall, n, t, values, loop_wall, loop_cpu)


# --------------------------------------------------------------------------- floor

def set_ssv_value(setters, variable, value) -> None:
    """Set one .ssv parameter ``value`` on an FMU through ``setters[variable.type](vrs, values)``
    (type conversion shared by the floor and the hot-loop profile)."""
    t = variable.type
    typed = (float(value) if t == "Real" else str(value).lower() in ("true", "1")
             if t == "Boolean" else str(value) if t == "String" else int(value))
    setters[t]([variable.valueReference], [typed])


class Floor:
    """The same FMUs stepped by a bare loop of raw FMI calls through FMPy (see module doc).

    Setup (extraction, instantiation, parameters from the baseline .ssv, initialisation, one
    Jacobi propagation of the initial outputs) happens in :meth:`__init__`; :meth:`loop` is
    the timed part of a run together with the setup (the wall time covers both, as for the other
    runners).
    """

    def __init__(self, ssp, ssp_dir, h, stop):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference
        from fmpy.ssp.ssd import read_ssd, read_ssv

        ssp_dir = Path(ssp_dir)
        ssd = read_ssd(str(ssp))  # FMPy reads the SSD from the archive
        comps = [e for e in ssd.system.elements]
        params = read_ssv(str(ssp_dir / "resources" / "baseline.ssv")).parameters
        self.h, self.n = h, _n_steps(stop, h)
        self._dirs, self.fmus, mds = [], [], []
        for c in comps:
            fmu_path = str(ssp_dir / c.source)
            md = read_model_description(fmu_path, validate=False)
            d = extract(fmu_path)
            self._dirs.append(d)
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=d,
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=c.name)
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            var = {v.name: v for v in md.modelVariables}
            for p in params:
                comp, name = p.name.split(".", 1)
                if comp != c.name:
                    continue
                v = var[name]
                set_ssv_value({"Real": fmu.setReal, "Boolean": fmu.setBoolean,
                               "String": fmu.setString, "Integer": fmu.setInteger}, v, p.value)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            self.fmus.append(fmu)
            mds.append(var)
        names = [c.name for c in comps]
        links = [(names.index(k.startElement), k.startConnector, names.index(k.endElement),
                  k.endConnector) for k in ssd.system.connections]
        # outputs read per FMU: connection sources + the recorded signals, flat vector Y
        outs = [[] for _ in comps]
        for sc, sv, _, _ in links:
            if sv not in outs[sc]:
                outs[sc].append(sv)
        for s in SIGNALS:
            c, v = s.split(".")
            if v not in outs[names.index(c)]:
                outs[names.index(c)].append(v)
        ypos, off = {}, 0
        for ci, vs in enumerate(outs):
            for v in vs:
                ypos[(ci, v)] = off
                off += 1
        self.Y = np.zeros(off)
        ins = [[(dv, ypos[(sc, sv)]) for sc, sv, dc, dv in links if dc == ci]
               for ci in range(len(comps))]
        self.src = np.array([y for lst in ins for _, y in lst], dtype=np.intp)
        self.U = np.zeros(max(len(self.src), 1))
        self.rec = np.zeros((self.n + 1, off))
        self.rec_cols = [ypos[(names.index(s.split(".")[0]), s.split(".")[1])] for s in SIGNALS]
        plan, uoff = [], 0
        for ci, fmu in enumerate(self.fmus):
            f = fmu._functions
            yvr = [mds[ci][v].valueReference for v in outs[ci]]
            uvr = [mds[ci][v].valueReference for v, _ in ins[ci]]
            y0 = ypos[(ci, outs[ci][0])] if outs[ci] else 0
            ybuf = (fmi2Real * len(yvr)).from_buffer(self.Y, 8 * y0) if yvr else None
            ubuf = (fmi2Real * len(uvr)).from_buffer(self.U, 8 * uoff) if uvr else None
            plan.append((fmu.component, f["fmi2SetReal"], f["fmi2DoStep"], f["fmi2GetReal"],
                         (fmi2ValueReference * len(uvr))(*uvr), len(uvr), ubuf,
                         (fmi2ValueReference * len(yvr))(*yvr), len(yvr), ybuf))
            uoff += len(uvr)
        self.plan = plan
        for c, _, _, get, _, _, _, yvr, yn, ybuf in plan:   # outputs after initialisation
            if yn:
                get(c, yvr, yn, ybuf)
        self.rec[0] = self.Y

    def loop(self):
        """The timed stepping loop: nothing but the FMI calls, one gather and one row copy."""
        Y, U, src, rec, plan, h = self.Y, self.U, self.src, self.rec, self.plan, self.h
        take = np.take
        for n in range(self.n):
            t = n * h
            take(Y, src, out=U)
            for c, set_real, do_step, get_real, uvr, un, ubuf, yvr, yn, ybuf in plan:
                if un:
                    set_real(c, uvr, un, ubuf)
                do_step(c, t, h, 1)
                if yn:
                    get_real(c, yvr, yn, ybuf)
            rec[n + 1] = Y

    def close(self):
        for fmu in self.fmus:
            fmu.terminate()
            # fmi2FreeInstance only: PythonFMU libraries stay loaded (unloading them
            # intermittently corrupts the heap, see tests/conftest.py)
            fmu.fmi2FreeInstance(fmu.component)
        for d in self._dirs:
            shutil.rmtree(d, ignore_errors=True)


def _floor(ssp, ssp_dir, h, stop):
    w0 = time.perf_counter()
    fl = Floor(ssp, ssp_dir, h, stop)
    l0, c0 = time.perf_counter(), time.process_time()
    fl.loop()
    loop_wall, loop_cpu = time.perf_counter() - l0, time.process_time() - c0
    fl.close()
    wall = time.perf_counter() - w0
    if not np.isfinite(fl.rec).all():
        raise RuntimeError("floor loop produced non-finite values")
    t = h * np.arange(fl.n + 1)
    return Run(wall, fl.n, t,
               {s: fl.rec[:, j].copy() for s, j in zip(SIGNALS, fl.rec_cols, strict=True)},
               loop_wall, loop_cpu)


# --------------------------------------------------------------------------- reference

def _reference(ssp, ssp_dir, h, stop):
    from newt_cosim.reference import reference

    w0 = time.perf_counter()
    ref = reference(stop_time=stop, step=h)
    wall = time.perf_counter() - w0
    return Run(wall, _n_steps(stop, h), ref.time,
               {"QuarterCar.y_v": ref["y_v"], "QuarterCar.wheel_travel": ref["wheel_travel"]})


# --------------------------------------------------------------------------- registry

#: runner name -> (label, function(ssp, ssp_dir, h, stop) -> Run)
RUNNERS = {
    "ours-jacobi-0": ("ours Jacobi ex0", lambda *a: _ours(*a, "jacobi", 0)),
    "ours-jacobi-2": ("ours Jacobi ex2", lambda *a: _ours(*a, "jacobi", 2)),
    "ours-gs-0": ("ours Gauss-Seidel ex0", lambda *a: _ours(*a, "gauss-seidel", 0)),
    "ours-gs-2": ("ours Gauss-Seidel ex2", lambda *a: _ours(*a, "gauss-seidel", 2)),
    # the cost of running one FMU in a child process (orchestrator.isolation): the same run
    # as ours-jacobi-0 with QuarterCar isolated, one round trip per macro step
    "ours-jacobi-0-isolated": ("ours Jacobi ex0 +isolated",
                               lambda *a: _ours(*a, "jacobi", 0, ["QuarterCar"])),
    "ours-adaptive-jacobi-1": ("ours adaptive Jacobi ex1",
                               lambda *a: _ours_adaptive(*a, "jacobi", 1)),
    "ours-adaptive-gs-1": ("ours adaptive G-S ex1",
                           lambda *a: _ours_adaptive(*a, "gauss-seidel", 1)),
    "fmpy": ("FMPy simulate_ssp", _fmpy),
    "libcosim": ("libcosim", _libcosim),
    "floor": ("floor (raw FMI calls)", _floor),
    "reference": ("monolithic scipy reference", _reference),
}


def run(name, ssp, ssp_dir, h, stop) -> Run:
    """Run runner ``name`` once."""
    return RUNNERS[name][1](ssp, ssp_dir, h, stop)


def _rss_mib():
    """Peak resident set of this process, MiB.

    ``VmHWM`` of /proc/self/status, not ``ru_maxrss``: Linux carries ru_maxrss over ``exec``, so
    a worker would inherit the driver's peak.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker_main(argv=None) -> int:
    """Serve one runner: ``{"op": "run"|"as_is"|"rss", ...}`` per stdin line -> one JSON line."""
    argv = sys.argv[1:] if argv is None else argv
    name, ssp, ssp_dir = argv[0], argv[1], argv[2]
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # FMU / libcosim printing goes to stderr, never into the protocol
    sys.stdout = sys.stderr
    if name == "fmpy":
        import fmpy.ssp.simulation  # noqa: F401 - imported before the first timed run
    elif name == "libcosim":
        import libcosimpy.CosimExecution  # noqa: F401
    elif name.startswith("ours"):
        import orchestrator  # noqa: F401
    proto.write(json.dumps({"ready": True, "rss_mib": _rss_mib()}) + "\n")
    for line in sys.stdin:
        cmd = json.loads(line)
        try:
            if cmd["op"] == "rss":
                out = {"rss_mib": _rss_mib()}
            elif cmd["op"] == "as_is":
                out = {"error": fmpy_as_is(ssp, ssp_dir, stop=float(cmd.get("stop", 6.0)))}
            else:
                c0 = time.process_time()
                r = run(name, ssp, ssp_dir, float(cmd["step"]), float(cmd["stop"]))
                cpu = time.process_time() - c0  # all threads of the process (libcosim has several)
                out = {"wall": r.wall, "cpu": cpu, "n_steps": r.n_steps, "rss_mib": _rss_mib(),
                       "loop_wall": r.loop_wall, "loop_cpu": r.loop_cpu,
                       "rejected": r.rejected}
                if cmd.get("save"):
                    extra = {} if r.trace is None else {
                        f"trace_{k}": np.asarray(v) for k, v in r.trace.items()}
                    np.savez(cmd["save"], time=r.time, **extra,
                             **{k.replace(".", "__"): v for k, v in r.values.items()})
        except Exception as exc:  # noqa: BLE001 - reported to the driver, which names the runner
            out = {"failed": f"{type(exc).__name__}: {exc}"}
        proto.write(json.dumps(out) + "\n")
    return 0


def unzip_ssp(ssp, dest=None) -> Path:
    """Unpack the SSP archive into a folder (libcosim and the floor read the folder)."""
    from orchestrator.archive import safe_extract

    dest = Path(dest or tempfile.mkdtemp(prefix="newt_bench_ssp_"))
    safe_extract(ssp, dest)
    return dest


if __name__ == "__main__":
    sys.exit(worker_main())
