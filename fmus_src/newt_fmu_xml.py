"""What a Newt FMU says about itself, made from its declaration (``VARIABLES`` and the class
metadata): the FMI 2.0 ``modelDescription.xml`` (:func:`model_description`), its GUID
(:func:`fmu_guid`), the variable table (:func:`variable_rows`, also ``docs/fmus.md``) and
``documentation/index.html`` (:func:`documentation_html`).

One generator for both twins: the PythonFMU build (``NewtFmuBase.to_xml``) and the native C build
(``build_native.py``) differ only in the arguments. Copied into every FMU under a unique name by
``build_fmus.py``; no mutable module-level state, imports nothing of the project but
``newt_fmu_vars``.
"""

from __future__ import annotations

import html
import math
import uuid
from typing import Sequence
from xml.etree.ElementTree import Element, SubElement

from newt_fmu_vars import POSITIVE, UNITS, nominal_of, variability

__all__ = ["model_description", "fmu_guid", "variable_rows", "documentation_html"]

# display units a tool may offer (name, factor, offset): value_display = factor * value_SI
_DISPLAY_UNITS = {
    "m": [("mm", 1000.0)],
    "rad": [("deg", 180.0 / math.pi)],
    "m/s": [("km/h", 3.6)],
    "N/m": [("kN/m", 1e-3)],
    "W": [("kW", 1e-3)],
}


def _fmt(value, vtype: str) -> str:
    if vtype == "Real":
        return repr(float(value))  # shortest round-trip representation
    if vtype == "Boolean":
        return "true" if value else "false"
    if vtype == "Integer":
        return str(int(value))
    return str(value)


def fmu_guid(model: str, build_id: str, flavour: str = "") -> str:
    """GUID of a build: a name-based UUID of the model, the build id and the flavour
    (``""`` = PythonFMU, ``"native"`` = the C twin), so a rebuild of unchanged sources keeps it."""
    key = (f"newt-fmu:{model}:{build_id}" if not flavour
           else f"newt-fmu:{flavour}:{model}:{build_id}")
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, key)) + "}"


def model_description(cls, *, guid: str, generation_tool: str, needs_execution_tool: bool,
                      log_categories: dict, source_files: Sequence[str] = (),
                      model_exchange: bool = False) -> Element:
    """The FMI 2.0 CS ``modelDescription.xml`` element of FMU class ``cls``, from its declaration
    (``VARIABLES``, ``DESCRIPTION``, ``DEFAULT_STEP``/``DEFAULT_STOP``, metadata).

    One generator for both twins: the PythonFMU build (``to_xml``) and the native C build
    (``source_files`` lists the C files of ``sources/``) differ only in the arguments.
    ``model_exchange``: the ``ModelExchange`` interface beside ``CoSimulation`` (the native
    twins), with the continuous states and their derivatives of ``STATES`` and
    ``EVENT_INDICATORS`` event indicators.
    """
    variables = list(cls.VARIABLES)
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    pairs = list(cls.STATES) if model_exchange else []
    derivative_of = {d: index[s] for s, d in pairs}  # derivative -> its state's index
    state_index = [index[s] for s, _ in pairs]
    root = Element("fmiModelDescription", dict(
        fmiVersion="2.0",
        modelName=cls.__name__,
        guid=guid,
        description=cls.DESCRIPTION,
        author=cls.author,
        version=cls.MODEL_VERSION,
        copyright=cls.copyright,
        license=cls.license,
        generationTool=generation_tool,
        variableNamingConvention="flat",
        numberOfEventIndicators=str(len(cls.EVENT_INDICATORS) if model_exchange else 0),
    ))
    options = dict(
        modelIdentifier=cls.__name__,
        needsExecutionTool="true" if needs_execution_tool else "false",
        canHandleVariableCommunicationStepSize="true",
        canInterpolateInputs="false",
        maxOutputDerivativeOrder="0",
        canRunAsynchronuously="false",
        canBeInstantiatedOnlyOncePerProcess="false",
        canNotUseMemoryManagementFunctions="true",
        canGetAndSetFMUstate="true",
        canSerializeFMUstate="true",
        providesDirectionalDerivative="false",
    )
    if model_exchange:
        me = SubElement(root, "ModelExchange", {
            k: options[k] for k in ("modelIdentifier", "needsExecutionTool",
                                    "canBeInstantiatedOnlyOncePerProcess",
                                    "canNotUseMemoryManagementFunctions", "canGetAndSetFMUstate",
                                    "canSerializeFMUstate", "providesDirectionalDerivative")})
        me.set("completedIntegratorStepNotNeeded", "true")
    cs = SubElement(root, "CoSimulation", options)
    for element in ([me] if model_exchange else []) + [cs]:
        if source_files:
            files = SubElement(element, "SourceFiles")
            for name in source_files:
                SubElement(files, "File", {"name": name})

    used = sorted({v.unit for v in variables if v.type == "Real"})
    units = SubElement(root, "UnitDefinitions")
    for u in used:
        unit = SubElement(units, "Unit", {"name": u})
        SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[u].items()})
        for dname, factor in _DISPLAY_UNITS.get(u, ()):
            SubElement(unit, "DisplayUnit", {"name": dname, "factor": repr(factor)})

    cats = SubElement(root, "LogCategories")
    for name, desc in log_categories.items():
        SubElement(cats, "Category", {"name": name, "description": desc})

    SubElement(root, "DefaultExperiment", dict(startTime="0.0", stopTime=repr(cls.DEFAULT_STOP),
                                               stepSize=repr(cls.DEFAULT_STEP)))

    mv = SubElement(root, "ModelVariables")
    for i, v in enumerate(variables):
        attrib = dict(name=v.name, valueReference=str(i))
        if v.description:
            attrib["description"] = v.description
        attrib["causality"] = v.causality
        attrib["variability"] = variability(v)
        if v.causality != "input":  # FMI 2.0: inputs must not declare initial
            attrib["initial"] = "exact" if v.causality == "parameter" else "calculated"
        sv = SubElement(mv, "ScalarVariable", attrib)
        tattr = {}
        if v.type == "Real":
            tattr["unit"] = v.unit
        if v.min is not None:
            tattr["min"] = _fmt(v.min, v.type)
        if v.max is not None:
            tattr["max"] = _fmt(v.max, v.type)
        nominal = nominal_of(v)
        if nominal is not None:
            tattr["nominal"] = repr(float(nominal))
        if v.causality in ("parameter", "input"):
            tattr["start"] = _fmt(v.start, v.type)
        if v.name in derivative_of:
            tattr["derivative"] = str(derivative_of[v.name])
        SubElement(sv, v.type, tattr)

    ms = SubElement(root, "ModelStructure")
    inputs = {v.name for v in variables if v.causality == "input"}
    params = [index[v.name] for v in variables if v.causality == "parameter"]
    outs = SubElement(ms, "Outputs")
    for v in variables:
        if v.causality != "output":
            continue
        bad = set(v.depends) - inputs
        if bad:
            raise ValueError(f"{cls.__name__}.{v.name} depends on non-inputs {sorted(bad)}")
        deps = sorted(index[d] for d in v.depends)
        if pairs:  # Model Exchange: the continuous states are knowns too
            own = [index[v.name]] if index[v.name] in state_index else state_index
            deps = sorted(set(deps) | set(own))
        SubElement(outs, "Unknown", {"index": str(index[v.name]),
                                     "dependencies": " ".join(map(str, deps))})
    if pairs:
        ders = SubElement(ms, "Derivatives")
        for _, d in pairs:  # depends on the states and inputs: all knowns (no attribute)
            SubElement(ders, "Unknown", {"index": str(index[d])})
    iu = SubElement(ms, "InitialUnknowns")
    for v in variables:
        if v.causality in ("output", "calculatedParameter"):
            deps = sorted(set(params) | {index[d] for d in v.depends})
            SubElement(iu, "Unknown", {"index": str(index[v.name]),
                                       "dependencies": " ".join(map(str, deps))})
    return root


def variable_rows(cls) -> list[dict]:
    """(name, type, causality, unit, start, description, min, max, nominal, depends) per
    variable; a min of ``POSITIVE`` (declared as DBL_MIN: FMI's min is inclusive) reads
    "> 0"."""
    rows = []
    for i, v in enumerate(cls.VARIABLES):
        start = "" if v.start is None else _fmt(v.start, v.type)
        rows.append(dict(vr=i, name=v.name, type=v.type, causality=v.causality,
                         unit=v.unit, start=start, description=v.description,
                         min=("" if v.min is None else "> 0" if v.min == POSITIVE
                              else _fmt(v.min, v.type)),
                         max="" if v.max is None else _fmt(v.max, v.type),
                         nominal="" if nominal_of(v) is None else _fmt(nominal_of(v), "Real"),
                         depends=", ".join(v.depends)))
    return rows

def documentation_html(cls) -> str:
    """``documentation/index.html``: variables, equations (thesis sections), conventions."""
    e = html.escape
    rows = "\n".join(
        f"<tr><td>{r['vr']}</td><td><code>{e(r['name'])}</code></td><td>{r['type']}</td>"
        f"<td>{r['causality']}</td><td>{e(r['unit'])}</td><td>{e(r['start'])}</td>"
        f"<td>{e(r['min'])}</td><td>{e(r['max'])}</td><td>{e(r['nominal'])}</td>"
        f"<td>{e(r['depends'])}</td>"
        f"<td>{e(r['description'])}</td></tr>" for r in variable_rows(cls))
    eqs = "\n".join(f"<li><b>{e(ref)}</b>: <code>{e(txt)}</code></li>"
                    for ref, txt in cls.EQUATIONS)
    conv = "\n".join(f"<li>{e(c)}</li>" for c in cls.CONVENTIONS)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{cls.__name__} FMU</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:auto}}
td,th{{border:1px solid #ccc;padding:2px 6px}}
table{{border-collapse:collapse}}</style></head><body>
<h1>{cls.__name__}</h1>
<p>{e(cls.DESCRIPTION)}</p>
<p>FMI 2.0 co-simulation FMU built with PythonFMU; needs CPython with numpy and scipy on the
importing machine. Source of the physics: Lange, <i>Development of front suspension for an
electric two-wheeled amphibious vehicle</i>, KTH 2015. All values SI.</p>
<h2>Equations</h2><ul>{eqs}</ul>
<h2>Sign conventions</h2><ul>{conv}</ul>
<h2>Variables</h2>
<p>"depends on" lists the inputs an output depends on directly within a communication step
(ModelStructure/Outputs dependencies); empty = depends on the state only.</p>
<table><tr><th>vr</th><th>name</th><th>type</th><th>causality</th><th>unit</th><th>start</th>
<th>min</th><th>max</th><th>nominal</th><th>depends on</th><th>description</th></tr>
{rows}
</table>
<h2>Status codes</h2><ul>
<li>Invalid parameter (including a value outside the declared min/max, or not finite):
fmi2ExitInitializationMode logs an error naming the parameter and value; every following
fmi2DoStep returns fmi2Discard (repeating the reason). The call itself returns OK: PythonFMU can
signal an error only through a Python exception, which it reports as fmi2Fatal and which leaves
the instance unusable.</li>
<li>A call the FMI 2.0 co-simulation state table forbids (e.g. fmi2GetReal before
fmi2EnterInitializationMode, fmi2DoStep after fmi2Terminate), a step size that is not finite and
&gt; 0, a step past the stopTime, an invalid value reference: logged with status Error and
latched like that (PythonFMU returns OK, fmi2Discard for fmi2DoStep).</li>
<li>A step that cannot be computed, would give a non-finite output or needs more work than one
step may take: error logged (naming the output and the inputs, or the limit), fmi2DoStep
returns fmi2Discard; state and outputs stay as before the step.</li>
<li>A failed output evaluation after fmi2SetReal: error logged, the previous (finite) outputs are
kept, the next fmi2DoStep returns fmi2Discard. Restoring an FMU state from before clears it, and
so does fmi2Reset.</li>
<li>FMU states can be saved and restored in every state, exactly.</li>
<li>No NaN or Inf computed by the FMU ever leaves it.</li></ul>
</body></html>
"""
