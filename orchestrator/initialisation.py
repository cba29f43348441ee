"""Initialisation of all FMUs of a system (FMI 2.0 initialisation mode).

Sequence: fmi2SetupExperiment -> set parameters and start values -> fmi2EnterInitializationMode
-> propagate outputs to inputs through the connections in dependency order, repeated until a
fixed point (needed where algebraic loops exist) -> fmi2ExitInitializationMode.

An FMU that fails here (an FMI call returns error/fatal, or it *logs* a message with status
error or fatal while returning OK, as FMUs that refuse out-of-range parameters at
initialisation and discard every later step do) raises
:class:`~orchestrator.errors.InitialisationError` naming the component and its own reason,
before the first step.
"""

import logging
import math

from .errors import ComponentCrashError, FMUError, InitialisationError, SimulationError
from .graph import gauss_seidel_order

log = logging.getLogger("orchestrator.initialisation")


def apply_parameters(system, instances):
    """Set every applied parameter / start value, batched per FMU and type."""
    per = {}
    for p in system.parameters.values():
        comp = system.component(p.component)
        per.setdefault(comp.index, ([], []))
        per[comp.index][0].append(comp.variables[p.variable])
        per[comp.index][1].append(p.value)
    for ci, (variables, values) in per.items():
        instances[ci].set_values(variables, values)


def initialise(system, instances, start_time, stop_time=None, tolerance=1e-10,
               max_iterations=100):
    """Bring all instances through initialisation mode with consistent connected inputs.

    Parameters
    ----------
    system : orchestrator.system.System
    instances : list of FMUInstance (instantiated, same order as ``system.components``)
    start_time, stop_time : float
    tolerance : float
        Fixed point reached when every propagated value changes by at most
        ``tolerance * (1 + |value|)`` between two sweeps.
    max_iterations : int
        Sweeps before giving up; non-convergence is reported (warning), not fatal.

    Returns
    -------
    dict
        ``iterations``, ``residual``, ``converged``, ``tolerance``, ``max_iterations``.
    """
    marks = [inst.n_logged for inst in instances]
    try:
        report = _initialise(system, instances, start_time, stop_time, tolerance,
                             max_iterations)
    except ComponentCrashError:
        raise                  # the child process of an isolated FMU died: not a refusal
    except FMUError as exc:
        err = InitialisationError(f"initialisation failed: {exc.message}", file=exc.file,
                                  component=exc.component, variable=exc.variable,
                                  time=start_time, status=exc.status)
        _raise_logged(instances, marks, start_time, fallback=err)
        raise err from None
    except SimulationError:
        _raise_logged(instances, marks, start_time)
        raise
    _raise_logged(instances, marks, start_time)
    return report


def _raise_logged(instances, marks, start_time, fallback=None):
    """Raise InitialisationError for the first FMU (SSD order) that logged an error."""
    failed = [(inst, errs) for inst, mark in zip(instances, marks, strict=True)
              if (errs := inst.errors_logged_since(mark))]
    if not failed:
        return
    inst, errs = failed[0]
    if fallback is not None and fallback.component == inst.name and fallback.status:
        status = fallback.status
    else:
        status = "error"
    others = [i.name for i, _ in failed[1:]]
    also = f" (also failed: {', '.join(others)})" if others else ""
    reason = inst.clean(errs[0])
    for prefix in ("initialisation failed: ", "initialization failed: "):
        if reason.lower().startswith(prefix):
            reason = reason[len(prefix):]
    raise InitialisationError(f"component '{inst.name}' failed to initialise: "
                              f"{reason}{also}", component=inst.name,
                              time=start_time, status=status)


def _initialise(system, instances, start_time, stop_time, tolerance, max_iterations):
    for inst in instances:
        inst.setup_experiment(start_time, stop_time)
    apply_parameters(system, instances)
    for inst in instances:
        inst.enter_initialization_mode()
    order, _ = gauss_seidel_order(system)
    links_to = {ci: [lk for lk in system.links if lk.dst == ci] for ci in order}
    reads = {}
    for lk in system.links:
        reads.setdefault(lk.src, [])
        if lk.src_var not in reads[lk.src]:
            reads[lk.src].append(lk.src_var)
    cache = {}
    for ci, variables in reads.items():
        for var, val in zip(variables, instances[ci].get_values(variables), strict=True):
            cache[(ci, var.name)] = val
    iterations, residual, converged = 0, 0.0, True
    if system.links:
        converged = False
        for iterations in range(1, max_iterations + 1):  # noqa: B007 (reported after the loop)
            residual = 0.0
            for ci in order:
                lks = links_to[ci]
                if lks:
                    vals = []
                    for lk in lks:
                        v = cache[(lk.src, lk.src_var.name)]
                        vals.append(lk.gain * v + lk.offset if lk.type == "Real" else v)
                    instances[ci].set_values([lk.dst_var for lk in lks], vals)
                if ci in reads:
                    new = instances[ci].get_values(reads[ci])
                    for var, val in zip(reads[ci], new, strict=True):
                        key = (ci, var.name)
                        old = cache[key]
                        if var.type == "Real":
                            if not math.isfinite(val):
                                raise SimulationError(
                                    f"component '{system.components[ci].name}' output "
                                    f"'{var.name}' is {val} during initialisation",
                                    component=system.components[ci].name, variable=var.name,
                                    time=start_time)
                            d = abs(val - old) / (1.0 + abs(val))
                        else:
                            d = 0.0 if val == old else math.inf
                        residual = max(residual, d)
                        cache[key] = val
            if residual <= tolerance:   # inputs set this sweep match the outputs read
                converged = True
                break
        if not converged:
            log.warning("initialisation did not reach a fixed point in %d sweeps "
                        "(residual %.3g > tolerance %.3g)", iterations, residual, tolerance)
    for inst in instances:
        inst.exit_initialization_mode()
    return {"iterations": iterations, "residual": residual, "converged": converged,
            "tolerance": tolerance, "max_iterations": max_iterations}
