"""The one entry point for Python users: :func:`simulate`; the settings resolved against the
SSD into the run's plan (:func:`resolve`), which the execution runs
(:mod:`orchestrator.execution`)."""

import dataclasses
import math
import time as _time

import numpy as np

from . import __version__
from .adaptive import (
    DEFAULT_EXTRAPOLATION,
    check_settings,
    component_rates,
    rollback_support,
    ssd_error_control,
    step_quantum,
)
from .bonds import ssd_bonds
from .diskcache import process_cache
from .errors import OutputError, SimulationError
from .graph import algebraic_loops, gauss_seidel_order
from .isolation import resolve as resolve_isolation
from .me_settings import resolve_integrator_tolerance
from .multirate import resolve_steps
from .observers import package_versions, write_csv, write_manifest, write_mat
from .reuse import RunCache
from .schema import check_schema
from .settings import Settings
from .sources import make_sources
from .ssd import read_ssd
from .ssp import open_ssp
from .system import load_system, parse_overrides, select_variables, with_overrides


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
class RunPlan:
    """How a run steps, initialises and reports: the :class:`~orchestrator.settings.Settings`
    resolved against the SSD and checked, the one value the execution and its algorithm get.

    ``step``: the base (macro) step h, the first one of a variable-step run; ``n_steps``: the
    fixed-step run's steps (0: variable step); ``step_multiples``: communication step of each
    component in base steps (:func:`orchestrator.multirate.resolve_steps`); ``adaptive``: the
    :class:`~orchestrator.adaptive.AdaptiveSettings` of a variable-step or iterative run (None:
    fixed step), with its components' own steps ``rates`` {index: s}, the step ``quantum``
    all of them divide and whether every FMU can roll back; ``isolate``: {component: call
    timeout or None} run in child processes; ``integrator_tolerance``: of the Model Exchange
    components; ``observers``: the caller's, fed beside the results' recorder.
    """
    start_time: float
    stop_time: float
    step: float
    n_steps: int = 0
    algorithm: str = "jacobi"
    extrapolation: int = 0
    step_multiples: tuple = None
    init_tolerance: float = 1e-10
    init_max_iterations: int = 100
    adaptive: object = None
    rates: dict = None
    quantum: float = None
    rollback: bool = False
    isolate: dict = None
    integrator_tolerance: object = None
    out_dir: object = None
    progress: object = None
    raise_on_failure: bool = True
    breadcrumbs: object = None
    cache: object = None
    observers: tuple = ()
    communication_steps: dict = None     # for the manifest: {component: {step, source}}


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


def simulate(ssp_path, settings=None, **keywords):
    """Run a co-simulation of the system in an SSP.

    ``settings`` (:class:`~orchestrator.settings.Settings`) says what to run; the keywords
    below are a convenience: each sets the field of ``settings`` (or of the defaults) that
    :data:`orchestrator.settings.KEYWORDS` names, and the resulting settings are the one
    thing passed on.

    Parameters
    ----------
    ssp_path : path-like
        ``.ssp`` archive, SSP folder or ``.ssd`` file.
    settings : orchestrator.settings.Settings, optional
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
        results are identical, only extraction is skipped. Default: the per-user disk cache
        shared by processes (:func:`orchestrator.diskcache.process_cache`; temporary folders
        per run with ``ORCHESTRATOR_CACHE=off``).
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
    observers : list of orchestrator.observers.Observer, optional
        Fed with every accepted point and every rollback, beside the results' recorder.

    Returns
    -------
    SimulationResult
    """
    from .execution import Execution
    if settings is not None and not isinstance(settings, Settings):
        raise TypeError(f"simulate()'s second argument is an orchestrator.Settings, not "
                        f"{settings!r} (give stop_time=, step=, ... as keywords)")
    s = Settings.from_keywords(**keywords) if settings is None else settings.replace(**keywords)
    wall0 = _time.perf_counter()
    if s.output.cache is None:
        s = s.replace(cache=process_cache())
    with open_ssp(ssp_path, cache=s.output.cache) as pkg:
        ex = s.experiment
        ssd, system = _open_system(pkg, ex.parameter_set, ex.overrides, s.output.cache)
        plan = resolve(s, ssd, system)
        recorded = select_variables(system, s.output.record)
        sources = make_sources(system, ex.inputs)
        if plan.out_dir is not None:
            prepare_out_dir(plan.out_dir)
        manifest = _manifest(pkg, system, ssp_path, s, plan, recorded, sources)
        return Execution(system, pkg, manifest, recorded, sources, plan, wall0).run()


def resolve(settings, ssd, system):
    """The run's :class:`RunPlan`: ``settings`` checked against the SSD's experiment and the
    components (one path for every algorithm); raises SimulationError before anything is
    loaded."""
    ex, alg, ec, cp = (settings.experiment, settings.algorithm, settings.error_control,
                       settings.coupling)
    out, comps = settings.output, settings.components
    t0 = ex.start_time if ex.start_time is not None else (ssd.start_time or 0.0)
    t1 = ex.stop_time if ex.stop_time is not None else ssd.stop_time
    isolated = resolve_isolation(system, comps.isolate, comps.call_timeout)
    if t1 is None:
        raise SimulationError("no stop time: give stop_time or a DefaultExperiment")
    step = alg.step
    adaptive = check_settings(ec.tolerance, ec.min_step, ec.max_step, step, t0, t1, cp.mode,
                              cp.tolerance, cp.max_iterations, cp.acceleration,
                              list(cp.power_bonds or ()) + ssd_bonds(ssd),
                              bonds_given=bool(cp.power_bonds),
                              default_max_step=ssd_error_control(ssd).get("max_step"))
    extrapolation = alg.extrapolation
    if extrapolation is None:
        controlled = adaptive is not None and adaptive.tolerance is not None
        extrapolation = DEFAULT_EXTRAPOLATION if controlled else 0
    if adaptive is not None and cp.trace:
        adaptive = dataclasses.replace(adaptive, trace=True)
    common = dict(
        algorithm=alg.name, extrapolation=extrapolation, init_tolerance=alg.init_tolerance,
        init_max_iterations=alg.init_max_iterations, isolate=isolated,
        integrator_tolerance=resolve_integrator_tolerance(system, comps.integrator_tolerance),
        out_dir=out.out_dir, progress=out.progress, raise_on_failure=out.raise_on_failure,
        breadcrumbs=out.breadcrumbs, cache=out.cache, observers=tuple(out.observers))
    t0, t1 = float(t0), float(t1)
    if adaptive is None:
        if step is None:
            raise SimulationError("no macro step given")
        n_steps = _steps(t0, t1, float(step))
        multiples, comm_steps = resolve_steps(system, float(step), n_steps,
                                              alg.component_steps)
        return RunPlan(start_time=t0, stop_time=t1, step=float(step), n_steps=n_steps,
                       step_multiples=tuple(multiples), communication_steps=comm_steps,
                       **common)
    rates = component_rates(system, alg.component_steps)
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
    comm_steps = {system.components[i].name: {"step": r, "source": "component"}
                  for i, r in rates.items()}
    return RunPlan(start_time=t0, stop_time=t1, step=adaptive.initial_step, adaptive=adaptive,
                   rates=rates, quantum=q, rollback=rollback, communication_steps=comm_steps,
                   **common)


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


def _manifest(pkg, system, ssp_path, settings, plan, recorded, sources):
    """The run's manifest as it starts (status 'incomplete'; the execution completes it)."""
    ex = settings.experiment
    a = plan.adaptive
    m = _base_manifest(pkg, system, ssp_path, plan.algorithm, plan.extrapolation,
                       plan.start_time, plan.stop_time, plan.step, ex.overrides,
                       ex.parameter_set, recorded, sources)
    m["settings"]["communication_steps"] = plan.communication_steps
    if a is not None:
        m["settings"]["step"] = None if a.tolerance is not None else a.initial_step
        m["adaptive"] = {"rollback": plan.rollback,
                         "cannot_roll_back": rollback_support(system)[1],
                         "rejection": plan.rollback and a.tolerance is not None}
    return m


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
