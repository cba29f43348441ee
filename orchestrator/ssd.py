"""Read an SSP System Structure Description (``SystemStructure.ssd``) into an :class:`SSD`.

Only the flat subset of SSP 1.0 that a fixed-step FMI 2.0 master needs is read:
components of type ``application/x-fmu-sharedlibrary``, their connectors (kind, type, unit),
connections (with ``ssc:LinearTransformation`` and ``suppressUnitConversion``),
``ssc:Units``, ``ParameterBindings`` (external ``.ssv`` or inline), ``DefaultExperiment``
and annotations. Nested systems, signal dictionaries and parameter mappings are refused
with an :class:`~orchestrator.errors.SSPError`. The XML is parsed with
:func:`~orchestrator.xmlparse.parse_xml` (defusedxml, source lines kept).
"""

import dataclasses
import math
from pathlib import Path

from .errors import SSPError
from .units import BASE_UNITS, UnitDef
from .xmlparse import line_of, parse_xml

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}
FMU_TYPE = "application/x-fmu-sharedlibrary"
CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


# --------------------------------------------------------------------------- data model

@dataclasses.dataclass
class Connector:
    name: str
    kind: str                 # input, output, parameter, calculatedParameter, inout
    type: str | None = None   # Real, Integer, ... (None: not declared in the SSD)
    unit: str | None = None
    line: int | None = None   # source line, for messages


@dataclasses.dataclass
class ParameterValue:
    name: str
    type: str
    value: object
    unit: str | None = None
    line: int | None = None


@dataclasses.dataclass
class ParameterBinding:
    """A ``ssd:ParameterBinding``: values from ``source`` (a .ssv path) or inline values."""
    source: str | None
    prefix: str = ""
    inline: list | None = None     # list[ParameterValue] for inline ssv:ParameterSet
    element: str = ""              # where it was declared, for messages
    line: int | None = None


@dataclasses.dataclass
class Component:
    name: str
    source: str
    type: str = FMU_TYPE
    connectors: dict = dataclasses.field(default_factory=dict)   # name -> Connector
    parameter_bindings: list = dataclasses.field(default_factory=list)
    annotations: list = dataclasses.field(default_factory=list)
    line: int | None = None


@dataclasses.dataclass
class Connection:
    start_element: str | None
    start_connector: str
    end_element: str | None
    end_connector: str
    factor: float | None = None     # ssc:LinearTransformation, None if absent
    offset: float | None = None
    suppress_unit_conversion: bool = False
    line: int | None = None

    @property
    def label(self):
        return (f"{self.start_element}.{self.start_connector} -> "
                f"{self.end_element}.{self.end_connector}")


@dataclasses.dataclass
class SSD:
    """The parsed SystemStructure.ssd (flat system)."""
    path: Path
    name: str
    version: str
    system_name: str
    components: dict          # name -> Component, in document order
    connections: list
    units: dict               # name -> UnitDef
    parameter_bindings: list  # system-level bindings (names 'Component.variable')
    start_time: float | None = None
    stop_time: float | None = None
    annotations: list = dataclasses.field(default_factory=list)
    # (type, element) of the ssd:DefaultExperiment's annotations: a run's default settings
    experiment_annotations: list = dataclasses.field(default_factory=list)
    _root: object = dataclasses.field(default=None, repr=False, compare=False)

    def annotation_root(self):
        """The SSD's XML root (defused) for the readers of its ``org.orchestrator.*``
        annotations; parsed once per SSD, so a system kept between runs
        (:mod:`orchestrator.reuse`) does not parse its file again."""
        if self._root is None:
            from defusedxml import ElementTree as DET

            try:
                self._root = DET.parse(str(self.path), forbid_dtd=True).getroot()
            except (OSError, DET.ParseError) as exc:   # read_ssd parsed it already: unlikely
                raise SSPError(f"cannot re-read the SSD for annotations: {exc}",
                               file=self.path) from None
        return self._root


def _err(message, path, el=None, where=None, cls=SSPError):
    return cls(message, file=path, element=where, line=line_of(el) if el is not None else None)


def _float(el, attr, default, path, where):
    raw = el.get(attr)
    if raw is None:
        return default
    try:
        v = float(raw)
    except ValueError:
        raise _err(f"attribute {attr}={raw!r} is not a number", path, el, where) from None
    if not math.isfinite(v):
        raise _err(f"attribute {attr}={raw!r} is not finite", path, el, where)
    return v


def read_units(units_el, path):
    """``ssc:Units`` -> dict name -> UnitDef."""
    units = {}
    if units_el is None:
        return units
    for u in units_el.findall(_q("ssc", "Unit")):
        name = u.get("name")
        b = u.find(_q("ssc", "BaseUnit"))
        where = f"Unit '{name}'"
        if name is None or b is None:
            raise _err("Unit needs a name and a BaseUnit", path, u, where)
        exps = []
        for k in BASE_UNITS:
            try:
                exps.append(int(b.get(k, "0")))
            except ValueError:
                raise _err(f"BaseUnit exponent {k}={b.get(k)!r} is not an integer", path, b,
                           where) from None
        factor = _float(b, "factor", 1.0, path, where)
        if factor == 0.0:
            raise _err("BaseUnit factor must not be 0", path, b, where)
        units[name] = UnitDef(name, tuple(exps), factor, _float(b, "offset", 0.0, path, where))
    return units


def read_parameter_values(params_el, path, where):
    """``ssv:Parameters`` children -> list[ParameterValue] (shared by SSD inline and .ssv)."""
    out = []
    for p in params_el.findall(_q("ssv", "Parameter")):
        name = p.get("name")
        if not name:
            raise _err("Parameter without name", path, p, where)
        pwhere = f"Parameter '{name}'"
        typed = [c for c in p if c.tag.startswith("{" + NS["ssv"] + "}")]
        if len(typed) != 1:
            raise _err(f"Parameter '{name}' needs exactly one typed value element", path, p,
                       pwhere)
        t = typed[0]
        kind = t.tag.split("}")[1]
        raw = t.get("value")
        if raw is None:
            raise _err(f"Parameter '{name}' has no value", path, t, pwhere)
        try:
            if kind == "Real":
                value = float(raw)
                if not math.isfinite(value):
                    raise ValueError(raw)
            elif kind in ("Integer", "Enumeration"):
                value = int(raw) if kind == "Integer" else raw
            elif kind == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    raise ValueError(raw)
                value = raw in ("true", "1")
            elif kind in ("String", "Binary"):   # Binary: hex digits, as in FMI 3.0
                value = raw
            else:
                raise _err(f"Parameter '{name}': unsupported type {kind}", path, t, pwhere)
        except ValueError:
            raise _err(f"Parameter '{name}': {raw!r} is not a valid {kind}"
                       + (" (must be finite)" if kind == "Real" else ""), path, t,
                       pwhere) from None
        out.append(ParameterValue(name, kind, value, t.get("unit"), line_of(p)))
    return out


def _bindings(el, path, where):
    out = []
    pbs = el.find(_q("ssd", "ParameterBindings"))
    if pbs is None:
        return out
    for pb in pbs.findall(_q("ssd", "ParameterBinding")):
        if pb.find(_q("ssd", "ParameterMapping")) is not None:
            raise _err("ParameterMapping is not supported", path, pb, where)
        src = pb.get("source")
        inline = None
        values = pb.find(_q("ssd", "ParameterValues"))
        if values is not None:
            ps = values.find(_q("ssv", "ParameterSet"))
            params = None if ps is None else ps.find(_q("ssv", "Parameters"))
            inline = [] if params is None else read_parameter_values(params, path, where)
        if src is None and inline is None:
            raise _err("ParameterBinding without source or ParameterValues", path, pb, where)
        out.append(ParameterBinding(src, pb.get("prefix", ""), inline, where, line_of(pb)))
    return out


def _annotations(el):
    # SSP 1.0 puts an element's annotations in ssd:Annotations holding ssc:Annotation items;
    # ssc:Annotations is accepted too (seen in other tools' files).
    ann = el.find(_q("ssd", "Annotations"))
    if ann is None:
        ann = el.find(_q("ssc", "Annotations"))
    if ann is None:
        return []
    return [(a.get("type"), a) for a in ann.findall(_q("ssc", "Annotation"))]


def read_ssd(path, display=None):
    """Parse a SystemStructure.ssd into an :class:`SSD`.

    Parameters
    ----------
    path : path-like
    display : str, optional
        Name of the file in messages (e.g. ``archive.ssp!SystemStructure.ssd``).

    Raises
    ------
    SSPError
        Malformed XML, forbidden constructs, missing required attributes, unsupported features
        (nested systems, non-FMU components, signal dictionaries), duplicate names. The
        message names the file, line and element.
    """
    path = Path(path)
    name = display or path
    root = parse_xml(path, name)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise _err(f"root element is {root.tag!r}, expected ssd:SystemStructureDescription",
                   name, root)
    system = _flat_system(root, name)
    sys_name = system.get("name", "")
    # read in document order, so the first problem in the file is the one reported
    components = _components(system, name)
    connections = [_connection(c, name) for c in _children(system, "Connections", "Connection")]
    start, stop = _default_experiment(root, name)
    return SSD(path=path, name=root.get("name", ""), version=root.get("version", ""),
               system_name=sys_name, components=components, connections=connections,
               units=read_units(root.find(_q("ssd", "Units")), name),
               parameter_bindings=_bindings(system, name, f"System '{sys_name}'"),
               start_time=start, stop_time=stop, annotations=_annotations(root),
               experiment_annotations=_experiment_annotations(root))


def _children(el, container, tag):
    """``ssd:<tag>`` items of the ``ssd:<container>`` child of ``el`` ([] if absent)."""
    box = el.find(_q("ssd", container))
    return [] if box is None else box.findall(_q("ssd", tag))


def _flat_system(root, name):
    """The ``ssd:System`` element, refusing what a flat system cannot have."""
    system = root.find(_q("ssd", "System"))
    if system is None:
        raise _err("no ssd:System element", name, root)
    swhere = f"System '{system.get('name', '')}'"
    dictionaries = system.find(_q("ssd", "SignalDictionaries"))
    if dictionaries is not None:
        raise _err("SignalDictionaries are not supported", name, dictionaries, swhere)
    sys_conns = system.find(_q("ssd", "Connectors"))
    if sys_conns is not None and len(sys_conns):
        raise _err("system-level connectors are not supported (flat systems only)", name,
                   sys_conns, swhere)
    return system


def _components(system, name):
    """``ssd:Elements`` -> dict name -> Component (document order); only FMU components."""
    components = {}
    elements = system.find(_q("ssd", "Elements"))
    for el in ([] if elements is None else list(elements)):
        tag = el.tag.split("}")[1]
        cname = el.get("name")
        where = f"{tag} '{cname}'"
        if tag == "System":
            raise _err("nested systems are not supported", name, el, where)
        if tag != "Component":
            raise _err(f"element type {tag} is not supported", name, el, where)
        if not cname:
            raise _err("Component without name", name, el, tag)
        if cname in components:
            raise _err(f"duplicate component name '{cname}'", name, el, where)
        components[cname] = _component(el, cname, name, where)
    return components


def _component(el, cname, name, where):
    ctype = el.get("type", FMU_TYPE)
    if ctype != FMU_TYPE:
        raise _err(f"component type {ctype!r} is not supported (only FMUs)", name, el, where)
    source = el.get("source")
    if not source:
        raise _err("Component without source", name, el, where)
    comp = Component(name=cname, source=source, type=ctype, line=line_of(el))
    for c in _children(el, "Connectors", "Connector"):
        connector = _connector(c, cname, name)
        if connector.name in comp.connectors:
            raise _err(f"duplicate connector '{connector.name}'", name, c,
                       f"Connector '{cname}.{connector.name}'")
        comp.connectors[connector.name] = connector
    comp.parameter_bindings = _bindings(el, name, where)
    comp.annotations = _annotations(el)
    return comp


def _connector(c, cname, name):
    kname, kind = c.get("name"), c.get("kind")
    if not kname or not kind:
        raise _err("Connector needs name and kind", name, c, f"Connector '{cname}.{kname}'")
    typ = unit = None
    for t in CONNECTOR_TYPES:
        te = c.find(_q("ssc", t))
        if te is not None:
            typ, unit = t, te.get("unit")
    return Connector(kname, kind, typ, unit, line_of(c))


def _connection(c, name):
    sc, ec = c.get("startConnector"), c.get("endConnector")
    con = Connection(c.get("startElement"), sc, c.get("endElement"), ec, line=line_of(c))
    where = f"Connection '{con.label}'"
    if not sc or not ec:
        raise _err("Connection needs startConnector and endConnector", name, c, where)
    if con.start_element is None or con.end_element is None:
        raise _err("connections to system connectors are not supported", name, c, where)
    con.suppress_unit_conversion = c.get("suppressUnitConversion", "false") == "true"
    lt = c.find(_q("ssc", "LinearTransformation"))
    if lt is not None:
        con.factor = _float(lt, "factor", 1.0, name, where)
        con.offset = _float(lt, "offset", 0.0, name, where)
    elif any(x.tag.startswith("{" + NS["ssc"] + "}") and x.tag.endswith("Transformation")
             for x in c):
        raise _err("only ssc:LinearTransformation is supported on connections", name, c,
                   where)
    return con


def _experiment_annotations(root):
    de = root.find(_q("ssd", "DefaultExperiment"))
    return [] if de is None else _annotations(de)


def _default_experiment(root, name):
    """(startTime, stopTime) of ``ssd:DefaultExperiment``; None where not given."""
    de = root.find(_q("ssd", "DefaultExperiment"))
    if de is None:
        return None, None
    return (_float(de, "startTime", None, name, "DefaultExperiment"),
            _float(de, "stopTime", None, name, "DefaultExperiment"))
