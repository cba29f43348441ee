"""What a run is asked to do: :class:`Settings`, the one value :func:`orchestrator.simulate`
takes (the CLI and Python callers build it; keywords are a convenience that builds it through
:meth:`Settings.from_keywords`).

Grouped by job: the experiment (times, parameters, input manipulators), the algorithm
(fixed-step stepping and initialisation), error control, coupling, how the components are
hosted (isolation, the Model Exchange integrator), and the output. Each group is a frozen
dataclass; a value that is wrong by itself (an unknown algorithm name, a negative step) is
refused when the settings are made, with the field and the value named. What needs the SSD
(a step that must divide the run, a default max step) is checked when the run is resolved
against it (:func:`orchestrator.simulation.resolve`).
"""

import dataclasses
import math
import numbers

from .anderson import ACCELERATIONS
from .errors import SimulationError

ALGORITHMS = ("jacobi", "gauss-seidel")
COUPLINGS = ("explicit", "iterative")


def _bad(where, value, why):
    raise SimulationError(f"settings {where} = {value!r}: {why}")


def _positive(where, value, what):
    if value is None:
        return
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (v > 0 and math.isfinite(v)):
        _bad(where, value, f"{what} must be a positive finite number, not {value!r}")


def _integer(value):
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _count(where, value, what):
    if not (_integer(value) and value >= 1):
        _bad(where, value, f"{what} must be an integer >= 1, not {value!r}")


@dataclasses.dataclass(frozen=True)
class Experiment:
    """``start_time`` / ``stop_time``: default the SSD's DefaultExperiment (start 0);
    ``parameter_set``: ``NAME`` (``resources/NAME.ssv``) or a .ssv path; ``overrides``:
    'Component.variable=value' strings or a mapping; ``inputs``: input manipulators,
    'Component.input' -> callable / (t, v) / CSV path (:mod:`orchestrator.sources`)."""
    start_time: float = None
    stop_time: float = None
    parameter_set: object = None
    overrides: object = None
    inputs: object = None

    def __post_init__(self):
        for name in ("start_time", "stop_time"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, numbers.Real) and math.isfinite(v)):
                _bad(f"experiment.{name}", v, "must be a finite number of seconds")


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """``name``: 'jacobi' or 'gauss-seidel'; ``step``: the macro step (the first one with a
    tolerance); ``extrapolation``: input extrapolation order (default 0 at a fixed step,
    :data:`orchestrator.adaptive.DEFAULT_EXTRAPOLATION` with a tolerance);
    ``component_steps``: 'Component' -> s of components slower than the base step
    (:mod:`orchestrator.multirate`); ``init_tolerance`` / ``init_max_iterations``: the
    initialisation's fixed point (:mod:`orchestrator.initialisation`)."""
    name: str = "jacobi"
    step: float = None
    extrapolation: int = None
    component_steps: object = None
    init_tolerance: float = 1e-10
    init_max_iterations: int = 100

    def __post_init__(self):
        if self.name not in ALGORITHMS:
            _bad("algorithm.name", self.name,
                 f"unknown algorithm (use {', '.join(ALGORITHMS)})")
        _positive("algorithm.step", self.step, "step")
        e = self.extrapolation
        if e is not None and not (_integer(e) and e >= 0):
            _bad("algorithm.extrapolation", e, "extrapolation order must be an integer >= 0")
        _positive("algorithm.init_tolerance", self.init_tolerance, "init tolerance")
        _count("algorithm.init_max_iterations", self.init_max_iterations, "init max iterations")


@dataclasses.dataclass(frozen=True)
class ErrorControl:
    """``tolerance``: relative tolerance of the estimated local coupling error (None: fixed
    step); ``min_step`` / ``max_step``: the step's limits (defaults:
    :func:`orchestrator.adaptive.check_settings`)."""
    tolerance: float = None
    min_step: float = None
    max_step: float = None

    def __post_init__(self):
        _positive("error_control.tolerance", self.tolerance, "tolerance")
        _positive("error_control.min_step", self.min_step, "min step")
        _positive("error_control.max_step", self.max_step, "max step")


@dataclasses.dataclass(frozen=True)
class Coupling:
    """``mode``: 'explicit' or 'iterative' (every step repeated from saved states until the
    inputs converge to ``tolerance``, at most ``max_iterations``, ``acceleration``
    'anderson' or 'none'); ``power_bonds``: 'A.F:B.v' pairs whose energy residual is
    reported; ``trace``: keep the held inputs and defects of every step."""
    mode: str = "explicit"
    tolerance: float = 1e-6
    max_iterations: int = 50
    acceleration: str = "anderson"
    power_bonds: tuple = ()
    trace: bool = False

    def __post_init__(self):
        if self.mode not in COUPLINGS:
            _bad("coupling.mode", self.mode, f"unknown coupling (use {', '.join(COUPLINGS)})")
        if self.acceleration not in ACCELERATIONS:
            _bad("coupling.acceleration", self.acceleration,
                 f"unknown acceleration (use {', '.join(ACCELERATIONS)})")
        _positive("coupling.tolerance", self.tolerance, "coupling tolerance")
        _count("coupling.max_iterations", self.max_iterations, "max iterations")
        if isinstance(self.power_bonds, str):
            _bad("coupling.power_bonds", self.power_bonds, "must be a list of 'A.F:B.v'")


@dataclasses.dataclass(frozen=True)
class Components:
    """How the components are hosted: ``isolate``: names or 'all' to run in child processes
    (:mod:`orchestrator.isolation`), ``call_timeout``: s an isolated FMI call may take;
    ``integrator_tolerance``: the Model Exchange integrator's relative tolerance, one float or
    'Component' -> float (:mod:`orchestrator.me_settings`)."""
    isolate: object = None
    call_timeout: float = None
    integrator_tolerance: object = None


@dataclasses.dataclass(frozen=True)
class Output:
    """``record``: None (inputs and outputs), 'all' or names/patterns; ``out_dir``: run folder;
    ``progress``: None (a bar after a second), False, or callable(fraction);
    ``raise_on_failure``: raise the run's error (result attached) or return the result with
    status 'failed'; ``breadcrumbs``: file saying what the run is doing
    (:mod:`orchestrator.breadcrumbs`); ``cache``: an :class:`~orchestrator.cache.
    ExtractionCache` reused across runs (None: the per-user disk cache,
    :func:`orchestrator.diskcache.process_cache`); ``observers``: more
    :class:`~orchestrator.observers.Observer` objects fed beside the results' recorder."""
    record: object = None
    out_dir: object = None
    progress: object = None
    raise_on_failure: bool = True
    breadcrumbs: object = None
    cache: object = None
    observers: tuple = ()

    def __post_init__(self):
        from .observers import Observer
        for o in self.observers:
            if not isinstance(o, Observer):
                _bad("output.observers", o, "is not an orchestrator.observers.Observer")


#: ``simulate()``'s keywords -> (group, field) of :class:`Settings`
KEYWORDS = {
    "start_time": ("experiment", "start_time"), "stop_time": ("experiment", "stop_time"),
    "parameter_set": ("experiment", "parameter_set"), "overrides": ("experiment", "overrides"),
    "inputs": ("experiment", "inputs"),
    "algorithm": ("algorithm", "name"), "step": ("algorithm", "step"),
    "extrapolation": ("algorithm", "extrapolation"),
    "component_steps": ("algorithm", "component_steps"),
    "init_tolerance": ("algorithm", "init_tolerance"),
    "init_max_iterations": ("algorithm", "init_max_iterations"),
    "tolerance": ("error_control", "tolerance"), "min_step": ("error_control", "min_step"),
    "max_step": ("error_control", "max_step"),
    "coupling": ("coupling", "mode"), "coupling_tolerance": ("coupling", "tolerance"),
    "max_iterations": ("coupling", "max_iterations"),
    "acceleration": ("coupling", "acceleration"), "power_bonds": ("coupling", "power_bonds"),
    "trace_coupling": ("coupling", "trace"),
    "isolate": ("components", "isolate"), "call_timeout": ("components", "call_timeout"),
    "integrator_tolerance": ("components", "integrator_tolerance"),
    "record": ("output", "record"), "out_dir": ("output", "out_dir"),
    "progress": ("output", "progress"), "raise_on_failure": ("output", "raise_on_failure"),
    "breadcrumbs": ("output", "breadcrumbs"), "cache": ("output", "cache"),
    "observers": ("output", "observers"),
}


@dataclasses.dataclass(frozen=True)
class Settings:
    """Everything a run is asked to do, grouped (each group's fields: its class)."""
    experiment: Experiment = Experiment()
    algorithm: Algorithm = Algorithm()
    error_control: ErrorControl = ErrorControl()
    coupling: Coupling = Coupling()
    components: Components = Components()
    output: Output = Output()

    @classmethod
    def from_keywords(cls, **keywords):
        """Settings from :func:`orchestrator.simulate`'s flat keywords (:data:`KEYWORDS`)."""
        return cls().replace(**keywords)

    def replace(self, **keywords):
        """A copy with the flat keywords of :data:`KEYWORDS` changed."""
        groups = {}
        for key, value in keywords.items():
            if key not in KEYWORDS:
                raise TypeError(f"simulate() got an unexpected keyword argument {key!r}")
            group, field = KEYWORDS[key]
            if key in ("power_bonds", "observers"):
                value = tuple(value or ())
            groups.setdefault(group, {})[field] = value
        return dataclasses.replace(self, **{
            g: dataclasses.replace(getattr(self, g), **fields) for g, fields in groups.items()})
