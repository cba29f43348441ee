"""The one entry point for Python users: :func:`simulate`."""

import dataclasses
import logging
import math
import time as _time

import numpy as np

from . import __version__, step_kernel
from .adaptive import (
    DEFAULT_EXTRAPOLATION,
    check_settings,
    component_rates,
    rollback_support,
    ssd_error_control,
    step_quantum,
)
from .algorithms import Master
from .bonds import ssd_bonds
from .breadcrumbs import Breadcrumbs
from .errors import (
    ComponentTerminated,
    OrchestratorError,
    OutputError,
    SimulationError,
    SimulationInterrupted,
)
from .graph import algebraic_loops, gauss_seidel_order
from .initialisation import initialise
from .isolation import resolve as resolve_isolation
from .loader import instantiate
from .me_settings import resolve_integrator_tolerance
from .multirate import resolve_steps
from .observers import (
    Recorder,
    package_versions,
    write_csv,
    write_manifest,
    write_mat,
)
from .reuse import RunCache, give_back, take_instance
from .schema import check_schema
from .sources import make_sources
from .ssd import read_ssd
from .ssp import open_ssp
from .supervisor import Abandoned, Flusher, RunState, abandon, supervise
from .system import load_system, parse_overrides, select_variables, with_overrides

log = logging.getLogger("orchestrator")

CHUNK_S = 0.1   # s of wall time a call of the stepper may last (signals are seen between)


@dataclasses.dataclass
class SimulationResult:
    """Results of a run: ``time``, ``values`` (name -> array), ``manifest``, ``names``."""
    time: np.ndarray
    names: list
    data: np.ndarray
    manifest: dict
    out_dir: object = None
    steps: dict = None       # variable-step runs: the step history (orchestrator.adaptive)

    @property
    def values(self):
        return {n: self.data[:, j] for j, n in enumerate(self.names)}

    def __getitem__(self, name):
        if name == "time":
            return self.time
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"'{name}' was not recorded") from None

    @property
    def status(self):
        return self.manifest["status"]

    def to_csv(self, path):
        return write_csv(path, self.time, self.names, self.data)

    def to_mat(self, path):
        return write_mat(path, self.time, self.names, self.data)

    def write_manifest(self, path):
        return write_manifest(path, self.manifest)


@dataclasses.dataclass(frozen=True)
class RunSettings:
    """How a run steps, initialises and reports: what :func:`simulate` resolved and checked
    from its arguments and the SSD, handed to the run as one value.

    ``step_multiples``: communication step of each component in base steps, in component order
    (:func:`orchestrator.multirate.resolve_steps`). ``out_dir``, ``progress``,
    ``raise_on_failure`` and ``cache`` are as in :func:`simulate`.
    """
    start_time: float
    step: float                  # base (macro) step h, s
    n_steps: int
    algorithm: str = "jacobi"
    extrapolation: int = 0
    step_multiples: tuple = None
    init_tolerance: float = 1e-10
    init_max_iterations: int = 100
    out_dir: object = None
    progress: object = None
    raise_on_failure: bool = True
    cache: object = None
    adaptive: object = None      # orchestrator.adaptive.AdaptiveSettings of a variable-step
    rates: dict = None           # or iterative run, its components' own steps {index: s},
    quantum: float = None        # the step all of them divide, whether every FMU can roll
    rollback: bool = False       # back, and its stop time
    end_time: float = None
    isolate: dict = None         # {component: call timeout or None}: run in a child process
    integrator_tolerance: object = None   # Model Exchange components: float or {name: float}
    breadcrumbs: object = None   # path of the run's breadcrumb file (orchestrator.breadcrumbs)

    @property
    def stop_time(self):
        if self.end_time is not None:
            return self.end_time
        return self.start_time + self.n_steps * self.step


def _steps(start, stop, step):
    if not (step > 0 and math.isfinite(step)):
        raise SimulationError(f"step must be a positive finite number, not {step!r}")
    if not (math.isfinite(start) and math.isfinite(stop) and stop > start):
        raise SimulationError(f"stop time {stop!r} must be finite and > start time {start!r}")
    n = round((stop - start) / step)
    if n < 1 or abs(n * step - (stop - start)) > 1e-9 * max(1.0, abs(stop - start)):
        raise SimulationError(f"(stop - start) = {stop - start!r} is not a whole number of "
                              f"steps of {step!r}")
    return n


def simulate(ssp_path, stop_time=None, step=None, algorithm="jacobi", extrapolation=None,
             parameter_set=None, overrides=None, start_time=None, record=None, out_dir=None,
             progress=None, inputs=None, init_tolerance=1e-10, init_max_iterations=100,
             raise_on_failure=True, component_steps=None, cache=None, tolerance=None,
             min_step=None, max_step=None, coupling="explicit", coupling_tolerance=1e-6,
             max_iterations=50, acceleration="anderson", power_bonds=None,
             trace_coupling=False, isolate=None, call_timeout=None,
             integrator_tolerance=None, breadcrumbs=None):
    """Run a co-simulation of the system in an SSP.

    Parameters
    ----------
    ssp_path : path-like
        ``.ssp`` archive, SSP folder or ``.ssd`` file.
    stop_time, start_time : float, optional
        Default: the SSD's DefaultExperiment (start 0 if absent); stop_time is required somewhere.
    step : float
        Fixed macro step; (stop - start) must be a whole number of steps.
    algorithm : {'jacobi', 'gauss-seidel'}
    extrapolation : {0, 1, 2}, optional
        Input extrapolation order (see :mod:`orchestrator.algorithms`). Default: 0 at a fixed
        step, :data:`orchestrator.adaptive.DEFAULT_EXTRAPOLATION` with a ``tolerance``.
    parameter_set : str or path, optional
        ``NAME`` -> ``resources/NAME.ssv`` next to the SSD (or ``NAME.ssv``), or a .ssv path.
    overrides : list of 'Component.variable=value' or mapping, optional
    record : None, 'all' or list of names/patterns
        None: all inputs and outputs; 'all': every numeric variable.
    out_dir : path-like, optional
        Run folder for results.csv / results.mat / manifest.json.
    progress : None, bool or callable
        None: tqdm bar shown only if the run lasts over a second; False: quiet;
        callable(fraction) is called about 100 times.
    inputs : mapping 'Component.input' -> callable / (t, v) / CSV path, optional
        Input manipulators (:mod:`orchestrator.sources`).
    raise_on_failure : bool
        If True (default) a failed run raises its OrchestratorError with ``.result`` attached
        (results up to the last good step); otherwise the result is returned with
        ``status == 'failed'``.
    component_steps : mapping 'Component' -> seconds or list of 'Component=seconds', optional
        Communication steps (whole multiples of ``step``) of components that step slower than
        the base step (multi-rate, :mod:`orchestrator.multirate`); wins over the SSD's
        annotation and a fixed-step FMU's own step (which it must then equal).
    cache : orchestrator.cache.ExtractionCache, optional
        Reuse the SSP's and FMUs' extracted folders across runs in this process (sweeps);
        results are identical, only extraction is skipped. Default: extract per run.
    tolerance : float, optional
        Relative tolerance of the estimated local coupling error of every connected input:
        variable macro steps in ``[min_step, max_step]`` (``step`` is then the first one),
        rejected and redone with rollback when every FMU can get and set its state
        (:mod:`orchestrator.adaptive`; the history is ``result.steps`` and ``steps.csv``).
        ``max_step`` defaults to the SSD's errorControl annotation, else a hundredth of the
        run; ``min_step`` to a soft floor four decades below (:func:`orchestrator.adaptive.
        check_settings`).
    coupling : {'explicit', 'iterative'}
        'iterative': every macro step repeated from saved FMU states until the inputs converge
        to ``coupling_tolerance`` (at most ``max_iterations``; ``acceleration`` 'anderson' =
        IQN-ILS or 'none' = plain fixed point).
    power_bonds : list of 'A.F:B.v', optional
        Force/velocity output pairs whose energy residual goes into the manifest (also from
        the SSD's ``org.orchestrator.powerBonds`` annotation; variable-step/iterative runs).
    trace_coupling : bool
        Variable-step/iterative runs: keep, per accepted step, the value every connected input
        was held at and its estimated defect (``result.steps['coupling']``; 16 bytes per
        connection and step, so off by default).
    isolate : list of component names or 'all', optional
        Run these FMUs in child processes (:mod:`orchestrator.isolation`; also the SSD's
        ``org.orchestrator.isolation`` annotations): a crash of one becomes a
        ``ComponentCrashError`` naming component, call, time and signal, results kept.
    call_timeout : float, optional
        Seconds an isolated component's FMI call may take before its process is killed.
    integrator_tolerance : float, mapping 'Component' -> float or list of 'Component=RTOL'
        Relative tolerance of the integrator of the Model Exchange components (all of them,
        or by name); default: each FMU's DefaultExperiment tolerance, else 1e-6
        (:mod:`orchestrator.model_exchange`).
    breadcrumbs : path-like, optional
        A small file that says at every moment what the run is doing (phase, component, FMI
        call, time; :mod:`orchestrator.breadcrumbs`), left behind if the process dies.

    Returns
    -------
    SimulationResult
    """
    wall0 = _time.perf_counter()
    with open_ssp(ssp_path, cache=cache) as pkg:
        ssd, system = _open_system(pkg, parameter_set, overrides, cache)
        isolated = resolve_isolation(system, isolate, call_timeout)
        t0 = start_time if start_time is not None else (ssd.start_time or 0.0)
        t1 = stop_time if stop_time is not None else ssd.stop_time
        if t1 is None:
            raise SimulationError("no stop time: give stop_time or a DefaultExperiment")
        adaptive = check_settings(tolerance, min_step, max_step, step, t0, t1, coupling,
                                  coupling_tolerance, max_iterations, acceleration,
                                  list(power_bonds or ()) + ssd_bonds(ssd),
                                  bonds_given=bool(power_bonds),
                                  default_max_step=ssd_error_control(ssd).get("max_step"))
        if extrapolation is None:
            controlled = adaptive is not None and adaptive.tolerance is not None
            extrapolation = DEFAULT_EXTRAPOLATION if controlled else 0
        integrator_tolerance = resolve_integrator_tolerance(system, integrator_tolerance)
        if adaptive is not None and trace_coupling:
            adaptive = dataclasses.replace(adaptive, trace=True)
        if adaptive is not None:
            return _simulate_adaptive(pkg, system, ssp_path, algorithm, extrapolation, t0, t1,
                                      overrides, parameter_set, record, inputs, out_dir,
                                      component_steps, adaptive, locals_=dict(
                                          init_tolerance=init_tolerance,
                                          init_max_iterations=init_max_iterations,
                                          progress=progress, cache=cache,
                                          raise_on_failure=raise_on_failure,
                                          isolate=isolated,
                                          integrator_tolerance=integrator_tolerance,
                                          breadcrumbs=breadcrumbs),
                                      wall0=wall0)
        if step is None:
            raise SimulationError("no macro step given")
        n_steps = _steps(float(t0), float(t1), float(step))
        multiples, comm_steps = resolve_steps(system, float(step), n_steps, component_steps)
        recorded = select_variables(system, record)
        sources = make_sources(system, inputs)
        if out_dir is not None:
            prepare_out_dir(out_dir)
        manifest = _base_manifest(pkg, system, ssp_path, algorithm, extrapolation, t0, t1, step,
                                  overrides, parameter_set, recorded, sources)
        manifest["settings"]["communication_steps"] = comm_steps
        settings = RunSettings(
            start_time=float(t0), step=float(step), n_steps=n_steps, algorithm=algorithm,
            extrapolation=extrapolation, step_multiples=tuple(multiples),
            init_tolerance=init_tolerance, init_max_iterations=init_max_iterations,
            out_dir=out_dir, progress=progress, raise_on_failure=raise_on_failure, cache=cache,
            isolate=isolated, integrator_tolerance=integrator_tolerance,
            breadcrumbs=breadcrumbs)
        return _run(system, pkg, manifest, recorded, sources, settings, wall0)


def _simulate_adaptive(pkg, system, ssp_path, algorithm, extrapolation, t0, t1, overrides,
                       parameter_set, record, inputs, out_dir, component_steps, adaptive,
                       locals_, wall0):
    """:func:`simulate` with a tolerance or iterative coupling: checks, then :func:`_run`."""
    t0, t1 = float(t0), float(t1)
    rates = component_rates(system, component_steps)
    names = [system.components[i].name for i in rates]
    q = step_quantum(rates, t1 - t0, names)
    if q is not None and adaptive.max_step < q * (1 - 1e-9):
        raise SimulationError(f"max step {adaptive.max_step:g} s is shorter than the common "
                              f"communication step {q:g} s of {', '.join(names)}")
    if adaptive.tolerance is None:
        _steps(t0, t1, adaptive.initial_step)  # refuses a step that does not fit the run
        if q is not None and abs(adaptive.initial_step / q - round(adaptive.initial_step / q))\
                > 1e-9:
            raise SimulationError(f"step {adaptive.initial_step:g} s is not a whole multiple "
                                  f"of the common communication step {q:g} s")
    rollback, cannot = rollback_support(system)
    if adaptive.coupling == "iterative" and not rollback:
        raise SimulationError("iterative coupling repeats steps from saved FMU states, but "
                              f"{', '.join(cannot)} cannot get and set its state "
                              "(canGetAndSetFMUstate=false)", component=cannot[0])
    recorded = select_variables(system, record)
    sources = make_sources(system, inputs)
    if out_dir is not None:
        prepare_out_dir(out_dir)
    manifest = _base_manifest(pkg, system, ssp_path, algorithm, extrapolation, t0, t1,
                              adaptive.initial_step, overrides, parameter_set, recorded, sources)
    manifest["settings"]["communication_steps"] = {
        system.components[i].name: {"step": r, "source": "component"} for i, r in rates.items()}
    manifest["settings"]["step"] = None if adaptive.tolerance is not None \
        else adaptive.initial_step
    manifest["adaptive"] = {"rollback": rollback, "cannot_roll_back": cannot,
                            "rejection": rollback and adaptive.tolerance is not None}
    settings = RunSettings(start_time=t0, step=adaptive.initial_step, n_steps=0,
                           algorithm=algorithm, extrapolation=extrapolation,
                           out_dir=out_dir, adaptive=adaptive, rates=rates, quantum=q,
                           rollback=rollback, end_time=t1, **locals_)
    return _run(system, pkg, manifest, recorded, sources, settings, wall0)


def _open_system(pkg, parameter_set, overrides, cache=None):
    """Parse (defused XML), schema-check and resolve the system of an opened SSP; with a
    :class:`~orchestrator.reuse.RunCache`, the checked system of an earlier run of this
    process, with this run's overrides."""
    def load():
        shown = pkg.display(pkg.ssd_path)
        check_schema(pkg.ssd_path, "ssd", display=shown)
        ssd = read_ssd(pkg.ssd_path, display=shown)
        return ssd, load_system(ssd, pkg, parameter_set)

    if isinstance(cache, RunCache):
        ssd, system = cache.system(pkg, parameter_set, load)
    else:
        ssd, system = load()
    return ssd, with_overrides(system, overrides)


def prepare_out_dir(out_dir):
    """Create the run folder and prove it writable, before any FMU is loaded.

    Raises
    ------
    OutputError
    """
    from pathlib import Path
    out = Path(out_dir)
    try:
        if out.exists() and not out.is_dir():
            raise OutputError("output folder is an existing file", file=out)
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".orchestrator_write_test"
        probe.write_bytes(b"")
        probe.unlink()
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"output folder cannot be written: {exc.strerror or exc}",
                          file=out) from None
    return out


def _base_manifest(pkg, system, ssp_path, algorithm, extrapolation, t0, t1, step, overrides,
                   parameter_set, recorded, sources):
    return {
        "orchestrator_version": __version__,
        "ssp": {"path": str(ssp_path), "sha256": pkg.sha256, "ssd": system.ssd.name},
        "fmus": {c.name: {"file": c.fmu_path.name, "sha256": c.sha256, "guid": c.guid,
                          "model_name": c.model_description.modelName,
                          "kind": c.capabilities.kind}
                 for c in system.components},
        "parameters": {k: {"value": p.value.hex() if isinstance(p.value, bytes) else p.value,
                           "source": p.source}        # Binary: hex digits, as FMI 3.0 writes
                       for k, p in system.parameters.items()},
        "parameter_set": None if parameter_set is None else str(parameter_set),
        "overrides": [f"{k}={v}" for k, v in parse_overrides(overrides)],
        "settings": {"algorithm": algorithm, "extrapolation": extrapolation, "start_time": t0,
                     "stop_time": t1, "step": step},
        "connections": [{"connection": lk.label, "gain": lk.gain, "offset": lk.offset}
                        for lk in system.links],
        "unconnected_inputs": system.unconnected_inputs,
        "input_manipulators": [s.label for s in sources],
        "recorded": len(recorded),
        "package_versions": package_versions(),
        "status": "incomplete",
    }


def _run(system, pkg, manifest, recorded, sources, settings, wall0):
    """Load, initialise and step the system in a supervised worker thread
    (:mod:`orchestrator.supervisor`); free every FMU and keep the results up to the last good
    step also after a failure or an interrupt, and write them while the run goes on
    (docs/orchestrator.md)."""
    out_dir = settings.out_dir
    run = RunState(Breadcrumbs(settings.breadcrumbs))
    flusher = Flusher(out_dir, run, manifest)
    try:
        supervise(lambda: _execute(system, manifest, recorded, sources, settings, run),
                  run.stop, flusher)
    except Abandoned:
        abandon(run, settings.start_time)
    rec, adaptive_rec, error, n_done = run.rec, run.adaptive_rec, run.error, run.n_done
    if run.abandoned and rec is not None:
        t, data = rec.data(0, rec.completed())
        names = rec.names
    elif rec is not None and not run.abandoned:
        t, data = rec.data()
        names = rec.names
    else:
        t, data, names = np.zeros(0), np.zeros((0, len(recorded))), []
    if adaptive_rec is not None and not run.abandoned:
        n_done = adaptive_rec.n_done
        manifest["adaptive"].update(adaptive_rec.report())
    logs, ended, early = run.logs, run.ended, run.early
    manifest["steps_completed"] = n_done
    manifest["wall_time_s"] = round(_time.perf_counter() - wall0, 6)
    manifest["fmu_log"] = {k: v for k, v in logs.items() if v}
    if early:   # doSteps that returned before the communication point and were continued
        manifest["early_returns"] = early
    if error is None:
        manifest["status"] = "ok"
        if ended is not None:
            manifest["ended_by"] = {
                "component": ended.component, "time": ended.time,
                "end_time": float(t[-1]) if len(t) else None,
                "message": ended.message}
            log.info("%s; results up to t=%s", ended.message,
                     manifest["ended_by"]["end_time"])
    else:
        pkg.relocate(error)   # name archive members, not the temporary extraction folder
        manifest["status"] = ("interrupted" if isinstance(error, SimulationInterrupted)
                              else "failed")
        failure = error.to_dict()
        if error.component and error.component in logs:
            failure["fmu_log"] = logs[error.component][-20:]
        manifest["failure"] = failure
        manifest["last_good_time"] = float(t[-1]) if len(t) else None
    steps = None
    if adaptive_rec is not None and not run.abandoned:
        steps = adaptive_rec.history.columns()
        if settings.adaptive.trace:
            steps["coupling"] = adaptive_rec.coupling_trace()
    result = SimulationResult(t, names, data, manifest, out_dir, steps)
    if not run.abandoned:
        run.crumbs.close()
    if out_dir is not None:
        try:
            if adaptive_rec is not None and not run.abandoned:
                from pathlib import Path
                adaptive_rec.history.write_csv(Path(out_dir) / "steps.csv")
            flusher.writer().finish(t, names, data, manifest)
        except OSError as exc:
            out_err = OutputError(f"cannot write the run folder: {exc.strerror or exc}",
                                  file=out_dir)
            if error is None:
                raise out_err from None
            log.error("%s (the run itself %s: %s)", out_err, manifest["status"], error)
    if error is not None:
        # the exception (or the returned status) is the report; the CLI prints it once
        log.info("run %s: %s", manifest["status"], error)
        if settings.raise_on_failure:
            error.result = result
            raise error
    return result


def _execute(system, manifest, recorded, sources, settings, run):
    """The run itself, in the worker thread: load, instantiate, initialise, step; every FMU
    freed at the end. The outcome goes into ``run`` (the error, steps done, FMU logs)."""
    t0, h, n_steps = settings.start_time, settings.step, settings.n_steps
    instances, stop, crumbs = run.instances, run.stop, run.crumbs
    error, bar, n_done = None, None, 0
    try:
        manifest["settings"]["isolated"] = settings.isolate or {}
        for c in system.components:
            crumbs.mark("loading", c.name)
            inst = take_instance(c, settings.cache, settings.isolate,
                                 settings.integrator_tolerance, load=instantiate)
            inst.breadcrumbs = crumbs
            instances.append(inst)
            stop.check(t0)
        for inst in instances:
            if not inst.instantiated:      # a kept instance (orchestrator.reuse) already is
                crumbs.mark("instantiating", inst.name, "fmi2Instantiate")
                inst.instantiate()
        stop.check(t0)
        if settings.adaptive is not None:
            crumbs.mark("initialising")
            rec = _run_adaptive(system, instances, recorded, sources, settings, manifest, stop)
            run.rec = run.adaptive_rec = rec
            crumbs.mark("stepping")
            rec.run(t0, settings.stop_time, settings.quantum, stop, _fraction_tick(settings))
            n_done = rec.n_done
            raise _Done
        master = Master(system, instances, settings.algorithm, settings.extrapolation,
                        recorded, sources, settings.step_multiples)
        manifest["settings"].update(master.describe())
        if master.loops:
            log.warning("algebraic loop(s): %s", "; ".join(" -> ".join(lp)
                                                          for lp in master.loops))
        crumbs.mark("initialising")
        manifest["initialisation"] = initialise(system, instances, t0, settings.stop_time,
                                                settings.init_tolerance,
                                                settings.init_max_iterations)
        crumbs.mark("reading the outputs after initialisation", time=t0)
        master.read_outputs()
        rec = Recorder(master, recorded, n_steps + 1, t0, h)
        rec.record(0, 0)
        stop.check(t0)
        bar, tick, every = _progress(settings.progress, n_steps)
        crumbs.mark("stepping", time=t0)
        run_steps = _stepper(master, rec, t0, h, manifest, crumbs)
        run.rec = rec
        # chunks of at most `every` steps and about CHUNK_S of wall time (a signal is seen
        # between two), a progress tick every `every` steps
        chunk, next_tick = min(every, 16), every
        while n_done < n_steps:
            n1 = min(n_done + chunk, next_tick, n_steps)
            wall = _time.perf_counter()
            n_done = run_steps(n_done, n1)
            wall = _time.perf_counter() - wall
            if stop.signal:
                raise SimulationInterrupted(f"interrupted by {stop.signal}",
                                            time=t0 + n_done * h)
            if n_done == next_tick:
                if tick:
                    tick(n_done)
                next_tick += every
            if wall > CHUNK_S:
                chunk = max(1, int(chunk * CHUNK_S / wall))
            elif wall < CHUNK_S / 4:
                chunk = min(every, 2 * chunk)
        if stop.signal:
            raise SimulationInterrupted(f"interrupted by {stop.signal}", time=t0 + n_done * h)
    except _Done:
        pass
    except ComponentTerminated as exc:      # an FMU asked to end: the run is complete
        run.ended = exc
        n_done = _steps_done(run.rec, run.adaptive_rec, n_done)
    except OrchestratorError as exc:
        error = exc
        n_done = _steps_done(run.rec, run.adaptive_rec, n_done)
    except KeyboardInterrupt:
        n_done = _steps_done(run.rec, run.adaptive_rec, n_done)
        error = SimulationInterrupted("interrupted by SIGINT", time=_now(run.adaptive_rec, t0,
                                                                            n_done, h))
    except Exception as exc:   # a bug must not lose the steps already computed either
        n_done = _steps_done(run.rec, run.adaptive_rec, n_done)
        log.debug("internal error during the run", exc_info=True)
        error = OrchestratorError(f"internal error: {type(exc).__name__}: {exc}",
                                  time=_now(run.adaptive_rec, t0, n_done, h))
    finally:
        if run.adaptive_rec is not None:
            run.adaptive_rec.close()
        if bar is not None:
            bar.close()
        logs = {inst.name: list(inst.log_lines) for inst in instances}
        me = {inst.name: inst.report() for inst in instances if hasattr(inst, "report")}
        if me:
            manifest["model_exchange"] = me
        run.early = {inst.name: inst.early_returns for inst in instances
                     if getattr(inst, "early_returns", 0)}
        clean = error is None and run.ended is None and not run.abandoned
        for inst in instances:
            crumbs.mark("freeing", inst.name)
            give_back(inst, settings.cache, clean, failed=error is not None)
        crumbs.mark("finished")
        if not run.abandoned:
            run.error, run.n_done, run.logs = error, n_done, logs


def _stepper(master, rec, t0, h, manifest, crumbs=None):
    """``run(n0, n1)``: steps n0 <= n < n1, each recorded, by the C step kernel when it can
    run this master (:mod:`orchestrator.step_kernel`), else by the Python loop; returns n1.
    On a failure the steps before it are done and recorded (``rec.rows``)."""
    kernel, label = step_kernel.runner(master, rec, t0, h, crumbs)
    manifest["settings"]["step_kernel"] = label
    if kernel is not None:
        return kernel.run
    step, record = master.step, rec.record

    def run(n0, n1):
        for n in range(n0, n1):
            step(n, t0 + n * h, h)
            record(n + 1, n + 1)
        return n1
    return run


class _Done(Exception):
    """The variable-step run finished (leaves the fixed-step loop of :func:`_run`)."""


def _steps_done(rec, adaptive_rec, n_done):
    """Steps completed and recorded when a run stops (the fixed-step Recorder's rows, or the
    variable-step master's count)."""
    if adaptive_rec is not None:
        return adaptive_rec.n_done
    return max(rec.rows - 1, 0) if rec is not None else n_done


def _now(adaptive_rec, t0, n_done, h):
    return adaptive_rec.t if adaptive_rec is not None and adaptive_rec.t is not None \
        else t0 + n_done * h


def _run_adaptive(system, instances, recorded, sources, settings, manifest, stop):
    """Build the variable-step master, initialise, read the first sample."""
    from .adaptive_master import AdaptiveMaster
    drv = AdaptiveMaster(system, instances, settings.algorithm, settings.extrapolation,
                         recorded, sources, settings.adaptive, settings.rates,
                         settings.rollback)
    order = [system.components[i].name for i in drv.order]
    manifest["settings"].update({"algorithm": settings.algorithm,
                                 "extrapolation": settings.extrapolation, "order": order,
                                 "algebraic_loops": algebraic_loops(system)})
    manifest["initialisation"] = initialise(system, instances, settings.start_time,
                                            settings.stop_time, settings.init_tolerance,
                                            settings.init_max_iterations)
    drv.read_outputs(settings.start_time)
    stop.check(settings.start_time)
    return drv


def _fraction_tick(settings):
    """A callable ``progress`` gets the completed fraction (no tqdm bar here: a variable-step
    run does not know its step count)."""
    p = settings.progress
    return p if callable(p) and p is not True else None


def _progress(progress, n_steps):
    """(bar, tick(n), every): tick called every ``every`` steps."""
    every = max(1, n_steps // 100)
    if progress is False:
        return None, None, every
    if callable(progress) and progress is not True:
        return None, lambda n: progress(n / n_steps), every
    bar = _LateBar(n_steps)
    return bar, bar.tick, every


class _LateBar:
    """A tqdm bar made only once the run has lasted ``delay`` seconds: a short run never
    imports tqdm (and the multiprocessing lock it creates), and a long one shows the same bar
    as ``tqdm(delay=...)``."""

    def __init__(self, total, delay=1.0):
        self.total, self.bar = total, None
        self.shown_after = _time.perf_counter() + delay

    def tick(self, n):
        if self.bar is None:
            if _time.perf_counter() < self.shown_after:
                return
            try:
                from tqdm import tqdm
            except ImportError:  # pragma: no cover
                self.shown_after = math.inf
                return
            self.bar = tqdm(total=self.total, unit="step", leave=False)
        self.bar.update(n - self.bar.n)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def describe_variables(system):
    """``{'Component.variable': {type, causality, variability, unit, description}}`` of every
    variable of every component, in model-description order (unit: the variable's or its
    declared type's, None if it has none)."""
    from .system import variable_unit
    return {f"{c.name}.{v.name}": {"type": v.type, "causality": v.causality,
                                   "variability": v.variability, "unit": variable_unit(v),
                                   "description": v.description or ""}
            for c in system.components for v in c.variables.values()}


def check_system(ssp_path, parameter_set=None, overrides=None):
    """Load and check a system without running it; returns a JSON-ready report (components,
    connections, parameters, loops, Gauss-Seidel order, default experiment and ``variables``,
    see :func:`describe_variables`)."""
    with open_ssp(ssp_path) as pkg:
        ssd, system = _open_system(pkg, parameter_set, overrides)
        order, broken = gauss_seidel_order(system)
        return {
            "components": [c.name for c in system.components],
            "connections": [lk.label for lk in system.links],
            "unconnected_inputs": system.unconnected_inputs,
            "parameters": {k: p.value.hex() if isinstance(p.value, bytes) else p.value
                           for k, p in system.parameters.items()},
            "algebraic_loops": algebraic_loops(system),
            "gauss_seidel_order": [system.components[i].name for i in order],
            "gauss_seidel_broken_connections": broken,
            "default_experiment": {"start": ssd.start_time, "stop": ssd.stop_time},
            "variables": describe_variables(system),
        }
