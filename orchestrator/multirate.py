"""Communication step of each component (multi-rate): where it comes from and its checks.

A component's communication step is an integer multiple ``m`` of the base (macro) step ``h``
(stepping semantics: :mod:`orchestrator.algorithms`). It is taken from, first to last:

1. the caller (``simulate(component_steps={"C": 0.005})``, CLI ``--component-step C=0.005``);
2. the SSD: an annotation on the component (schema-valid ``ssd:Annotations`` in the
   ``ssd:Component``)::

       <ssd:Annotations>
         <ssc:Annotation type="org.orchestrator.communicationStep">
           <CommunicationStep stepSize="0.005"/>
         </ssc:Annotation>
       </ssd:Annotations>

3. a fixed-step FMU (``canHandleVariableCommunicationStepSize="false"``) with a
   ``DefaultExperiment stepSize``: that step (such FMUs, e.g. Simulink exports, refuse others);
4. otherwise the base step (m = 1).

Checked before anything is instantiated (clear error naming the component): every step must be
a positive whole multiple of ``h``; a fixed-step FMU's step must equal its declared
``stepSize`` (a different explicit step is refused, not silently run); the run length must be a
whole number of every component's steps.
"""

import math

from .errors import ParameterError, SimulationError, SSPError
from .loader import capabilities_of

ANNOTATION_TYPE = "org.orchestrator.communicationStep"
_NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
_NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
_REL = 1e-9


def fixed_step(component):
    """The step a fixed-step component (a ComponentModel, or a model description) requires,
    or None if it accepts any step.

    Not ``capabilities.variable_step`` (co-simulation: ``canHandleVariableCommunicationStepSize
    ="false"``, the FMI default) with a ``DefaultExperiment stepSize``; without a stepSize the
    FMU only needs a constant step.
    """
    md = getattr(component, "model_description", component)
    caps = getattr(component, "capabilities", None) or capabilities_of(md)
    if caps.variable_step:
        return None
    de = md.defaultExperiment
    if de is None or de.stepSize in (None, ""):
        return None
    return float(de.stepSize)


def ssd_steps(ssd):
    """``{component name: step in s}`` from the SSD's communicationStep annotations."""
    root = ssd.annotation_root()
    out = {}
    for comp in root.iter(f"{{{_NS_SSD}}}Component"):
        name = comp.get("name")
        for holder in (f"{{{_NS_SSD}}}Annotations", f"{{{_NS_SSC}}}Annotations"):
            for ann in comp.findall(f"{holder}/{{{_NS_SSC}}}Annotation"):
                if ann.get("type") != ANNOTATION_TYPE:
                    continue
                where = f"Component '{name}', Annotation '{ANNOTATION_TYPE}'"
                child = next((c for c in ann if c.tag.rpartition("}")[2] == "CommunicationStep"),
                             None)
                raw = None if child is None else child.get("stepSize")
                try:
                    value = float(raw)
                except (TypeError, ValueError):
                    raise SSPError(f"needs <CommunicationStep stepSize=\"seconds\"/>, got "
                                   f"stepSize={raw!r}", file=ssd.path, element=where,
                                   component=name) from None
                if not (value > 0 and math.isfinite(value)):
                    raise SSPError(f"stepSize {raw!r} must be a positive number of seconds",
                                   file=ssd.path, element=where, component=name)
                out[name] = value
    return out


def parse_component_steps(items):
    """``['C=0.005', ...]`` or ``{'C': 0.005}`` -> ``{'C': 0.005}`` (ParameterError if bad)."""
    if not items:
        return {}
    pairs = items.items() if isinstance(items, dict) else \
        [str(i).partition("=")[::2] for i in items]
    out = {}
    for name, value in pairs:
        name = str(name).strip()
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not name or not (v > 0 and math.isfinite(v)):
            raise ParameterError(f"component step {name}={value!r} must be Component=seconds "
                                 "with a positive step", component=name or None)
        out[name] = v
    return out


def own_steps(system, component_steps=None):
    """``[(component, step or None, source, fixed step or None)]`` in component order: the
    communication step each component has of its own (the caller's, else the SSD annotation's,
    else a fixed-step FMU's), checked against a fixed-step FMU's own step.

    Raises
    ------
    ParameterError
        unknown component name in ``component_steps``.
    SimulationError
        a fixed-step FMU given another step.
    """
    given = parse_component_steps(component_steps)
    names = [c.name for c in system.components]
    for name in given:
        if name not in names:
            raise ParameterError(f"--component-step: unknown component '{name}' (components: "
                                 f"{', '.join(names)})", component=name)
    declared = ssd_steps(system.ssd)
    out = []
    for c in system.components:
        fixed = fixed_step(c)
        if c.name in given:
            step, source = given[c.name], "argument"
        elif c.name in declared:
            step, source = declared[c.name], "ssd-annotation"
        elif fixed is not None:
            step, source = fixed, "fmu-fixed-step"
        else:
            step, source = None, None
        if step is not None and fixed is not None and abs(step - fixed) > _REL * fixed:
            raise SimulationError(
                f"component '{c.name}' is a fixed-step FMU (canHandleVariableCommunicationStep"
                f"Size=false, DefaultExperiment stepSize={fixed:g} s) and cannot be stepped at "
                f"{step:g} s ({source})", component=c.name)
        out.append((c, step, source, fixed))
    return out


def resolve_steps(system, h, n_steps, component_steps=None):
    """Step multiple of every component, checked.

    Parameters
    ----------
    system : orchestrator.system.System
    h : float
        Base (macro) step in s.
    n_steps : int
        Number of base steps of the run.
    component_steps : mapping or list of 'C=seconds', optional
        Explicit communication steps (win over the SSD and the FMU).

    Returns
    -------
    (multiples, report)
        ``multiples``: list of int in component order; ``report``: ``{name: {"step",
        "multiple", "source"}}`` for the manifest.

    Raises
    ------
    ParameterError
        unknown component name in ``component_steps``.
    SimulationError
        a step that is not a whole multiple of ``h``, a fixed-step FMU run at another step
        (or whose step is not a multiple of ``h``), or a run length that is not a whole number
        of a component's steps.
    """
    multiples, report = [], {}
    for c, step, source, _ in own_steps(system, component_steps):
        if step is None:
            step, source = h, "base-step"
        m = round(step / h)
        if m < 1 or abs(m * h - step) > _REL * step:
            what = "fixed step of the FMU" if source == "fmu-fixed-step" else f"step ({source})"
            raise SimulationError(
                f"component '{c.name}': communication {what} {step:g} s is not a whole "
                f"multiple of the base step {h:g} s", component=c.name)
        if n_steps % m:
            raise SimulationError(
                f"component '{c.name}': the run ({n_steps} base steps of {h:g} s) is not a "
                f"whole number of its communication steps of {m * h:g} s ({m} base steps)",
                component=c.name)
        multiples.append(m)
        report[c.name] = {"step": m * h, "multiple": m, "source": source}
    return multiples, report
