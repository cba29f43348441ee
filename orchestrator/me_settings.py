"""How the user sets a Model Exchange component's integrator: its relative tolerance.

Precedence (later wins): the FMU's ``DefaultExperiment tolerance`` (else
:data:`DEFAULT_TOLERANCE`), the SSD's annotation on the component

.. code-block:: xml

    <ssd:Annotations><ssc:Annotation type="org.orchestrator.integrator">
      <Integrator relativeTolerance="1e-8"/>
    </ssc:Annotation></ssd:Annotations>

then ``simulate(integrator_tolerance=...)`` / ``--integrator-tolerance [C=]RTOL``. The absolute
tolerance of each state is the relative one times the state's nominal value.
"""

from .errors import ParameterError, SSPError

DEFAULT_TOLERANCE = 1e-6     # relative tolerance of the integrator (absolute: times nominal)

ANNOTATION_TYPE = "org.orchestrator.integrator"


def resolve_integrator_tolerance(system, value):
    """The integrator tolerance of each Model Exchange component, ``{name: rtol}`` or None.

    From the SSD's ``org.orchestrator.integrator`` annotations on components
    (``<Integrator relativeTolerance="1e-8"/>``), then ``value`` (``simulate`` /
    ``--integrator-tolerance``: a float for every ME component, a mapping, or a list of
    ``'C=RTOL'`` and bare ``'RTOL'`` items), which wins. Each in (0, 1), each name a Model
    Exchange component; a component left out takes its FMU's DefaultExperiment tolerance,
    else :data:`DEFAULT_TOLERANCE`."""
    me = sorted(c.name for c in system.components if c.model_description.coSimulation is None)
    out = {}
    for name, tol in ssd_tolerances(system.ssd).items():
        out[_me_name(name, me, system)] = tol
    if value is None:
        return out or None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [str(value)]
    if isinstance(value, str):
        value = [value]
    items = value.items() if isinstance(value, dict) else [_pair(v) for v in value]
    for name, tol in items:
        if name is None:            # a bare number: every ME component
            out.update(dict.fromkeys(me, _rtol(tol, "integrator tolerance")))
        else:
            out[_me_name(name, me, system)] = _rtol(tol, f"integrator tolerance for '{name}'")
    return out


def _me_name(name, me, system):
    if name not in me:
        known = {c.name for c in system.components}
        why = "is not a Model Exchange component" if name in known else "is not a component"
        raise ParameterError(f"integrator tolerance for '{name}': '{name}' {why} "
                             f"(Model Exchange components: {', '.join(me) or 'none'})",
                             component=name)
    return name


def ssd_tolerances(ssd):
    """``{component: rtol}`` from the SSD's ``org.orchestrator.integrator`` annotations."""

    from .multirate import _NS_SSC, _NS_SSD
    root = ssd.annotation_root()
    out = {}
    for comp in root.iter(f"{{{_NS_SSD}}}Component"):
        name = comp.get("name")
        for holder in (f"{{{_NS_SSD}}}Annotations", f"{{{_NS_SSC}}}Annotations"):
            for ann in comp.findall(f"{holder}/{{{_NS_SSC}}}Annotation"):
                if ann.get("type") != ANNOTATION_TYPE:
                    continue
                child = next((c for c in ann if c.tag.rpartition("}")[2] == "Integrator"), None)
                raw = None if child is None else child.get("relativeTolerance")
                where = f"Component '{name}', Annotation '{ANNOTATION_TYPE}'"
                try:
                    out[name] = _rtol(raw, "relativeTolerance")
                except ParameterError as exc:
                    raise SSPError(f"needs <Integrator relativeTolerance=\"RTOL\"/> with RTOL in "
                                   f"(0, 1), got {raw!r}", file=ssd.path, element=where,
                                   component=name) from exc
    return out


def _pair(item):
    name, eq, tol = str(item).partition("=")
    return (name.strip(), tol) if eq else (None, name)


def _rtol(value, what):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{what}: {value!r} is not a number") from None
    if not (0 < v < 1):
        raise ParameterError(f"{what}: {v:g} must be in (0, 1)")
    return v
