"""Error-controlled macro steps and iterative (strong) coupling (docs/orchestrator.md).

The fixed-step hot loop of :mod:`orchestrator.algorithms` stays as it is; a run with a
tolerance or with ``coupling='iterative'`` is stepped by :mod:`.adaptive_master`, one macro
step of variable length ``H`` at a time (its explicit loop with rollback in the C kernel of
:mod:`.adaptive_kernel`, the rest in Python/numpy; the point is to take far fewer steps).

Every connected Real input ``u`` of a step is held at the mean over the step of the polynomial
through the newest samples of its source (extrapolation order k, Jacobi or Gauss-Seidel, as the
fixed-step master, but on a non-uniform time grid). After the step the source's end-of-step
sample is known, so the mean over the step of the polynomial through one more sample, the new
one, is the better estimate of what the input should have been. Their difference, the
*extrapolation defect* ``d = |u_given - u_true|``, is ``O(H^(k+1))`` for smooth signals and is
the estimated local coupling error of that input. It is scaled by ``rtol * max(|u|, floor)``
(``floor``: the larger of the input's declared scale (its nominal, else the width of its
declared min..max range, else FMI's default nominal 1) and the largest magnitude it has had so
far); the step's error ``E`` is the largest scaled defect (its connection is the
*limiting connection*). ``E <= 1`` accepts the step; the next one is
``H * clip(0.9 * E^(-1/(k+1)), 0.2, 2)`` within ``[min_step, max_step]``. ``E > 1`` rejects it
when every FMU can get and set its state (rollback), else it is kept and only the next step
shrinks (no rejection: the manifest says ``rollback: false``). These decisions are written
once, in :mod:`orchestrator.controller`, which the Python loop calls and the C kernel is
generated from.
"""

import dataclasses
import math
from fractions import Fraction

from .anderson import ACCELERATIONS
from .errors import SimulationError, SSPError
from .multirate import own_steps

COUPLINGS = ("explicit", "iterative")
#: Input extrapolation order of an error-controlled run unless the caller sets one. Order 1
#: makes the estimated defect O(H^2), so the step grows where the inputs are smooth and the
#: error falls with the tolerance faster than the step count grows; order 0 (the fixed-step
#: default) has an O(H) defect that buys accuracy only linearly with steps, and order 2 echoes
#: a jump for one more step at no gain in accuracy.
DEFAULT_EXTRAPOLATION = 1
#: Decades between the largest and the smallest default step: below ``max_step / 1e4`` the
#: master's own cost dominates. The default floor is soft: a step over the tolerance there (a
#: jump, or a steep edge no affordable step resolves) is taken and marked in the step history
#: (``over tolerance at min step``) instead of ending the run, so ``--tolerance X`` alone always
#: completes; an explicit ``min_step`` is a hard floor (a long run of such steps ends the run).
MIN_STEP_DECADES = 4
#: SSD annotation giving a system's default error-control settings, in ``ssd:DefaultExperiment``
#: (``<ErrorControl maxStep="0.01"/>``): the system's author knows how short an event can be
#: that no communication point may skip (a co-simulation master sees inputs only there).
ANNOTATION_TYPE = "org.orchestrator.errorControl"
STEP_COLUMNS = ("time", "step", "error", "accepted", "limiting", "iterations", "note")


@dataclasses.dataclass(frozen=True)
class AdaptiveSettings:
    """What a variable-step or iterative run adds to :class:`~orchestrator.simulation.
    RunPlan` (checked by :func:`check_settings` before anything is loaded)."""
    tolerance: float = None          # relative; None: fixed step (iterative coupling only)
    min_step: float = None
    max_step: float = None
    initial_step: float = None
    coupling: str = "explicit"
    coupling_tolerance: float = 1e-6
    max_iterations: int = 50
    acceleration: str = "anderson"
    power_bonds: tuple = ()
    trace: bool = False              # keep the held inputs and defects of every step
    hard_floor: bool = True          # min_step given: over tolerance there ends the run


def _positive(name, value, allow_none=True):
    if value is None and allow_none:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (v > 0 and math.isfinite(v)):
        raise SimulationError(f"{name} must be a positive finite number, not {value!r}")
    return v


def ssd_error_control(ssd):
    """``{"max_step": s}`` from the SSD's errorControl annotation ({} without one)."""
    out = {}
    for kind, ann in getattr(ssd, "experiment_annotations", ()):
        if kind != ANNOTATION_TYPE:
            continue
        where = f"DefaultExperiment, Annotation '{ANNOTATION_TYPE}'"
        child = next((c for c in ann if c.tag.rpartition("}")[2] == "ErrorControl"), None)
        raw = None if child is None else child.get("maxStep")
        try:
            value = float(raw)
        except (TypeError, ValueError):
            value = math.nan
        if not (value > 0 and math.isfinite(value)):
            raise SSPError(f"needs <ErrorControl maxStep=\"seconds > 0\"/>, got maxStep={raw!r}",
                           file=ssd.path, element=where)
        out["max_step"] = value
    return out


def check_settings(tolerance, min_step, max_step, step, t0, t1, coupling="explicit",
                   coupling_tolerance=1e-6, max_iterations=50, acceleration="anderson",
                   power_bonds=(), bonds_given=False, default_max_step=None):
    """Refuse nonsensical settings before any FMU is loaded; return AdaptiveSettings or None
    (plain fixed-step run). ``bonds_given``: power bonds were asked for explicitly, so a
    fixed-step run takes this master (which measures them) at its fixed step.

    Defaults: ``max_step`` = ``default_max_step`` (the SSD's errorControl annotation), else
    ``(stop - start) / 100`` (a plot of at least 100 points, and no input event shorter than a
    few percent of the run skipped unseen); ``min_step = max_step / 10**MIN_STEP_DECADES``, a
    soft floor (see :data:`MIN_STEP_DECADES`); first step ``step`` if given, else
    ``min(max_step, 100 * min_step)``.
    """
    if coupling not in COUPLINGS:
        raise SimulationError(f"unknown coupling {coupling!r} (use {', '.join(COUPLINGS)})")
    if acceleration not in ACCELERATIONS:
        raise SimulationError(f"unknown acceleration {acceleration!r} (use "
                              f"{', '.join(ACCELERATIONS)})")
    if tolerance is None and coupling == "explicit":
        if min_step is not None or max_step is not None:
            raise SimulationError("--min-step/--max-step need --tolerance")
        if not bonds_given:
            return None
    tol = _positive("tolerance", tolerance)
    ctol = _positive("coupling tolerance", coupling_tolerance, allow_none=False)
    if not (isinstance(max_iterations, int) and max_iterations >= 1):
        raise SimulationError(f"max iterations must be an integer >= 1, not {max_iterations!r}")
    span = float(t1) - float(t0)
    hmin = _positive("min step", min_step)
    hmax = _positive("max step", max_step)
    h0 = _positive("step", step)
    if tol is None:
        if h0 is None:
            raise SimulationError(f"{coupling} coupling without --tolerance needs --step")
        return AdaptiveSettings(None, h0, h0, h0, coupling, ctol, max_iterations,
                                acceleration, tuple(power_bonds))
    if hmax is None:
        hmax = _positive("default max step", default_max_step) or span / 100
        if hmin is not None:
            hmax = max(hmax, hmin)
    if hmin is None:
        hmin = hmax / 10 ** MIN_STEP_DECADES
    if hmin > hmax:
        raise SimulationError(f"min step {hmin:g} s is larger than max step {hmax:g} s")
    if hmin > span:
        raise SimulationError(f"min step {hmin:g} s is longer than the run ({span:g} s)")
    if h0 is None:
        h0 = min(hmax, 100 * hmin)
    h0 = min(max(h0, hmin), hmax)
    return AdaptiveSettings(tol, hmin, hmax, h0, coupling, ctol, max_iterations,
                            acceleration, tuple(power_bonds), hard_floor=min_step is not None)


def over_limit(settings, k, n_components, quantum=None):
    """Steps in a row over the tolerance at the minimum step after which the run fails: a jump
    in a source echoes for ``k`` steps plus one per component it crosses by direct
    feedthrough, so only a longer run means the tolerance cannot be met. Never with the soft
    default floor (:data:`MIN_STEP_DECADES`); always when the floor is an explicit min step or
    the common communication step ``quantum`` of components with their own rate (a step the
    FMUs impose, which the user must hear of). One rule for the Python loop and the C kernel."""
    if settings.hard_floor or quantum is not None:
        return k + 1 + n_components
    return 2 ** 62


def rollback_support(system):
    """``(all can roll back, [components that cannot])`` from their capabilities."""
    cannot = [c.name for c in system.components if not c.capabilities.rollback]
    return not cannot, cannot


def component_rates(system, component_steps=None):
    """``{component index: step in s}`` of the components with their own step (caller, SSD
    annotation or a fixed-step FMU, as :func:`orchestrator.multirate.resolve_steps`)."""
    return {c.index: step for c, step, _, _ in own_steps(system, component_steps)
            if step is not None}


def step_quantum(rates, span, names):
    """The smallest step every rate divides (lcm of the rates), or None; checks the run
    length is a whole number of it."""
    if not rates:
        return None
    fr = [Fraction(r).limit_denominator(10 ** 9) for r in rates.values()]
    num = math.lcm(*[f.numerator * (math.lcm(*[g.denominator for g in fr]) // f.denominator)
                     for f in fr])
    q = num / math.lcm(*[g.denominator for g in fr])
    n = round(span / q)
    if n < 1 or abs(n * q - span) > 1e-9 * max(span, 1.0):
        raise SimulationError(f"the run ({span:g} s) is not a whole number of the common "
                              f"communication step {q:g} s of {', '.join(names)}")
    return q


def mean_weights(nodes, H):
    """``w`` with ``w @ y`` = mean over ``[0, H]`` of the polynomial through ``(nodes, y)``.

    The integrals over [0, 1] of the Lagrange basis polynomials through ``nodes / H``, each
    expanded by multiplying its factors in, in a fixed order of operations: the adaptive C
    kernel (``_adaptive_kernel.c``) repeats it bit for bit."""
    s = [x / H for x in nodes]
    n = len(s)
    w = []
    for j in range(n):
        c, den = [1.0], 1.0            # coefficients of prod_{i != j} (x - s_i), ascending
        for i in range(n):
            if i == j:
                continue
            nc = [0.0] * (len(c) + 1)
            for q, cq in enumerate(c):
                nc[q] = nc[q] - cq * s[i]
                nc[q + 1] = nc[q + 1] + cq
            c = nc
            den = den * (s[j] - s[i])
        integral = 0.0
        for q, cq in enumerate(c):
            integral = integral + cq / float(q + 1)
        w.append(integral / den)
    return w


def _floor(var, gain):
    """Absolute scale of a signal from its declaration (nominal, else range), or None."""
    nominal = getattr(var, "nominal", None)
    if nominal not in (None, ""):
        v = abs(float(nominal)) * gain
        if v > 0 and math.isfinite(v):
            return v
    lo, hi = getattr(var, "min", None), getattr(var, "max", None)
    if lo not in (None, "") and hi not in (None, ""):
        v = (float(hi) - float(lo)) * gain
        if v > 0 and math.isfinite(v):
            return v
    return None


class _Discarded(Exception):
    def __init__(self, inst, t, status):
        self.inst, self.t, self.status = inst, t, status


class StepHistory:
    """Every attempted macro step (accepted or not), for steps.csv and the manifest."""

    def __init__(self):
        self.rows = []

    def add(self, t, H, err, accepted, limiting, iterations=0, note=""):
        self.rows.append((t, H, err, accepted, limiting, iterations, note))

    def columns(self):
        cols = list(zip(*self.rows, strict=True)) if self.rows else [[] for _ in STEP_COLUMNS]
        return dict(zip(STEP_COLUMNS, cols, strict=True))

    def write_csv(self, path):
        with open(path, "w", encoding="utf-8", newline="\n") as f:
            f.write(",".join(STEP_COLUMNS) + "\n")
            for t, H, e, a, lim, it, note in self.rows:
                f.write(f"{t!r},{H!r},{e!r},{int(a)},{lim},{it},{note}\n")
        return path


def format_report(report) -> str:
    """The manifest's ``adaptive`` section as a text table: per connection its largest
    estimated error (x the tolerance) and when, the steps it limited and rejected, and its
    defect integral (the input's unit x s); then the power bonds' energy residuals."""
    conns = report.get("connections") or {}
    tol = report.get("tolerance")
    head = (f"tolerance {tol:g}" if tol is not None else f"fixed step {report['min_step']:g} s")
    L = [f"Coupling error per connection ({head}, {report.get('coupling', 'explicit')} coupling; "
         f"{report.get('steps_accepted', 0)} steps accepted, "
         f"{report.get('steps_rejected', 0)} rejected)",
         f"  {'connection':<56} {'max error':>9} {'at t s':>8} {'limited':>7} {'rejected':>8} "
         f"{'defect integral':>15}"]
    for name, c in sorted(conns.items(), key=lambda kv: -kv[1]["max_error"]):
        L.append(f"  {name:<56} {c['max_error']:9.3g} {c['max_error_time']:8.3f} "
                 f"{c['limiting_steps']:7d} {c['rejections']:8d} {c['defect_integral']:15.4g}")
    L.append("  max error: the largest estimated local coupling error of the input, in units of "
             "its tolerance (<= 1: within it); limited: steps whose size it set; defect integral: "
             "the integral over time of its estimated defect (the input's unit x s)")
    bonds = report.get("power_bonds") or {}
    if bonds:
        L.append(f"  {'power bond':<56} {'energy residual J':>17} {'|residual| J':>12} "
                 f"{'transferred J':>13}")
        for name, b in bonds.items():
            L.append(f"  {name:<56} {b['energy_residual_J']:17.4g} "
                     f"{b['abs_energy_residual_J']:12.4g} {b['energy_transferred_J']:13.4g}")
    return "\n".join(L)
