"""FMI 3.0 ``modelDescription.xml`` and ``sources/buildDescription.xml`` of a native twin.

The FMI 3.0 description is a translation of the FMI 2.0 one that ``newt_fmu_xml.model_description``
generates from the FMU declaration (``VARIABLES`` & co.): one generator of the interface facts
(names, value references, causality, variability, units, nominal, min/max, start, descriptions,
dependencies, default experiment, log categories), two spellings of them. The translation:

* ``guid`` -> ``instantiationToken`` (the same GUID: both twins are one build of one model);
* the independent variable ``time`` (FMI 3.0 requires one) after the declared variables, value
  reference = their number (the layer reads it as the FMU's time);
* ``ScalarVariable`` + ``Real``/``Integer``/``Boolean``/``String`` -> ``Float64``/``Int32``/
  ``Boolean``/``String`` with the attributes on the element; a String start becomes a
  ``<Start value=.../>`` child;
* ``ModelStructure`` ``Unknown index`` (1-based indices) -> ``Output``/``InitialUnknown``
  ``valueReference`` with the dependencies as value references;
* the ``CoSimulation`` capabilities in FMI 3.0 names (``canGetAndSetFMUState``, ...; no event
  mode, no intermediate update, no early return); the C files move to ``buildDescription.xml``;
* ``ModelExchange`` likewise; a state's ``derivative`` index -> the state's value reference,
  ``Derivatives`` -> ``ContinuousStateDerivative``; FMI 3.0 names every event indicator by a
  variable: each of ``event_indicators`` (name, unit, description) is a local continuous
  Float64 after ``time`` (value references n + 1, n + 2, ...; the layer reads the indicator
  there) and an ``EventIndicator`` of the ModelStructure.

API: ``model_description(fmi2_root, event_indicators=()) -> Element``,
``build_description(model_identifier, c_files) -> Element``.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

__all__ = ["model_description", "build_description", "TYPES"]

#: FMI 2.0 type element -> FMI 3.0 variable element
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}

_ROOT_KEEP = ("modelName", "description", "author", "version", "copyright", "license",
              "generationTool", "variableNamingConvention")
_CS_FMI2_TO_FMI3 = {
    "modelIdentifier": "modelIdentifier",
    "needsExecutionTool": "needsExecutionTool",
    "canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
    "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
    "canGetAndSetFMUstate": "canGetAndSetFMUState",
    "canSerializeFMUstate": "canSerializeFMUState",
    "providesDirectionalDerivative": "providesDirectionalDerivatives",
    "maxOutputDerivativeOrder": "maxOutputDerivativeOrder",
}
# what the FMI 3.0 layer (fmus_native/fmi/newt_fmi3.c) does not offer
_CS_FMI3_ONLY = {
    "providesAdjointDerivatives": "false",
    "providesPerElementDependencies": "false",
    "providesIntermediateUpdate": "false",
    "mightReturnEarlyFromDoStep": "false",
    "canReturnEarlyAfterIntermediateUpdate": "false",
    "hasEventMode": "false",
    "providesEvaluateDiscreteStates": "false",
}


def _one(parent: Element, tag: str) -> Element:
    found = parent.find(tag)
    if found is None:
        raise ValueError(f"FMI 2.0 modelDescription has no <{tag}>")
    return found


_ME_FMI2_TO_FMI3 = {k: v for k, v in _CS_FMI2_TO_FMI3.items()
                    if k not in ("canHandleVariableCommunicationStepSize",
                                 "maxOutputDerivativeOrder")}


def model_description(fmi2: Element, event_indicators=()) -> Element:
    """The FMI 3.0 ``fmiModelDescription`` of the FMI 2.0 element ``fmi2``
    (``newt_fmu_xml.model_description``); ``event_indicators``: (name, unit, description) of
    each of its ``numberOfEventIndicators`` (Model Exchange)."""
    if fmi2.get("fmiVersion") != "2.0":
        raise ValueError(f"expected an FMI 2.0 modelDescription, got {fmi2.get('fmiVersion')}")
    attrib = {"fmiVersion": "3.0"}
    for key in _ROOT_KEEP[:2]:
        attrib[key] = fmi2.get(key)
    attrib["instantiationToken"] = fmi2.get("guid")
    for key in _ROOT_KEEP[2:]:
        if fmi2.get(key) is not None:
            attrib[key] = fmi2.get(key)
    root = Element("fmiModelDescription", {k: v for k, v in attrib.items() if v is not None})

    me2 = fmi2.find("ModelExchange")
    if len(event_indicators) != int(fmi2.get("numberOfEventIndicators") or 0):
        raise ValueError(f"{len(event_indicators)} event indicators named, the FMI 2.0 "
                         f"description has {fmi2.get('numberOfEventIndicators')}")
    if me2 is not None:
        me = {new: me2.get(old) for old, new in _ME_FMI2_TO_FMI3.items()
              if me2.get(old) is not None}
        me.update(needsCompletedIntegratorStep="false", providesAdjointDerivatives="false",
                  providesPerElementDependencies="false",
                  providesEvaluateDiscreteStates="false")
        SubElement(root, "ModelExchange", me)
    cs2 = _one(fmi2, "CoSimulation")
    cs = {new: cs2.get(old) for old, new in _CS_FMI2_TO_FMI3.items() if cs2.get(old) is not None}
    cs.update(_CS_FMI3_ONLY)
    SubElement(root, "CoSimulation", cs)

    units = SubElement(root, "UnitDefinitions")
    found = fmi2.find("UnitDefinitions")
    units2 = list(found) if found is not None else []
    if not any(u.get("name") == "s" for u in units2):  # the unit of time
        second = Element("Unit", {"name": "s"})
        SubElement(second, "BaseUnit", {"s": "1"})
        units2 = sorted(units2 + [second], key=lambda u: u.get("name"))
    for unit2 in units2:
        unit = SubElement(units, "Unit", dict(unit2.attrib))
        for child in unit2:  # BaseUnit, DisplayUnit: the same attributes in FMI 3.0
            SubElement(unit, child.tag, dict(child.attrib))

    cats2 = fmi2.find("LogCategories")
    if cats2 is not None and len(cats2):
        cats = SubElement(root, "LogCategories")
        for cat in cats2:
            SubElement(cats, "Category", dict(cat.attrib))

    SubElement(root, "DefaultExperiment", dict(_one(fmi2, "DefaultExperiment").attrib))

    mv = SubElement(root, "ModelVariables")
    # FMI 2.0 index (1-based) - 1 -> value reference
    vrs = [sv.get("valueReference") for sv in _one(fmi2, "ModelVariables")]
    n_vars = len(vrs)
    SubElement(mv, "Float64", {"name": "time", "valueReference": str(n_vars),
                               "description": "simulation time (the independent variable)",
                               "causality": "independent", "variability": "continuous",
                               "unit": "s"})
    for sv in _one(fmi2, "ModelVariables"):
        (typed,) = list(sv)
        if typed.tag not in TYPES:
            raise ValueError(f"{sv.get('name')}: FMI 2.0 type {typed.tag} has no FMI 3.0 twin")
        attrib = {k: sv.get(k) for k in ("name", "valueReference", "description", "causality",
                                         "variability", "initial") if sv.get(k) is not None}
        start = typed.get("start")
        for key in ("unit", "nominal", "min", "max"):
            if typed.get(key) is not None:
                attrib[key] = typed.get(key)
        if start is not None and typed.tag != "String":
            attrib["start"] = start
        if typed.get("derivative") is not None:
            attrib["derivative"] = vrs[int(typed.get("derivative")) - 1]
        var = SubElement(mv, TYPES[typed.tag], attrib)
        if start is not None and typed.tag == "String":
            SubElement(var, "Start", {"value": start})

    def refs(deps: str | None) -> dict:
        if deps is None:
            return {}
        return {"dependencies": " ".join(vrs[int(i) - 1] for i in deps.split())}

    indicator_vrs = []
    for k, (name, unit, description) in enumerate(event_indicators):
        indicator_vrs.append(str(n_vars + 1 + k))
        SubElement(mv, "Float64", {"name": name, "valueReference": indicator_vrs[-1],
                                   "description": description, "causality": "local",
                                   "variability": "continuous", "initial": "calculated",
                                   "unit": unit})

    ms = SubElement(root, "ModelStructure")
    ms2 = _one(fmi2, "ModelStructure")
    for section, tag in (("Outputs", "Output"), ("Derivatives", "ContinuousStateDerivative"),
                         ("InitialUnknowns", "InitialUnknown")):
        part = ms2.find(section)
        for unknown in (part if part is not None else ()):
            SubElement(ms, tag, {"valueReference": vrs[int(unknown.get("index")) - 1],
                                 **refs(unknown.get("dependencies"))})
    for vr in indicator_vrs:
        SubElement(ms, "EventIndicator", {"valueReference": vr})
    return root


def build_description(model_identifier: str, c_files, compiler_options: str = "") -> Element:
    """``sources/buildDescription.xml`` (FMI 3.0, section 2.5.1.2): one C99 source file set of
    ``c_files`` (file names in ``sources/``), the C math library."""
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    attrib = {"language": "C99"}
    if compiler_options:
        attrib["compilerOptions"] = compiler_options
    files = SubElement(config, "SourceFileSet", attrib)
    for name in c_files:
        SubElement(files, "SourceFile", {"name": name})
    SubElement(config, "Library", {"name": "m", "external": "true",
                                   "description": "the C math library (libm; in the C "
                                                  "runtime on Windows)"})
    return root
