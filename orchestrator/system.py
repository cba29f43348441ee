"""The checked system model: SSD + FMU model descriptions + parameters, all resolved.

:func:`load_system` turns a parsed :class:`~orchestrator.ssp.SSD` into a :class:`System` in
which every connection points at an existing FMU variable of matching type, causality and
(convertible) unit, every parameter names a settable variable, and each FMU's output
dependencies (direct feedthrough) are known. Nothing is instantiated here.
"""

import dataclasses
import fnmatch
import math
import zipfile
import zlib
from pathlib import Path

import fmpy
from defusedxml import ElementTree as DET
from defusedxml.common import DefusedXmlException

from .archive import MAX_XML_BYTES, check_members, sha256_file
from .errors import ConnectionError_, FMUError, ParameterError, SSPError
from .loader import INT_RANGES, SSP_TYPES, binary_path, capabilities_of, check_loadable
from .ssv import read_ssv
from .units import BASE_UNITS, UnitDef

SOURCE_CAUSALITIES = ("output", "calculatedParameter")
SETTABLE_CAUSALITIES = ("parameter", "input")
NUMERIC_TYPES = ("Real", "Integer", "Boolean", "Enumeration")
LINK_TYPES = ("Real", "Integer", "Boolean", "Enumeration")   # what a connection can carry


class Variable:
    """An FMU variable as the system sees it: the fmpy ModelVariable with ``type`` its SSP 1.0
    connector type (``Real`` for FMI 3.0 Float32/Float64, ``Integer`` for Int8..UInt64, ...)
    and ``fmi_type`` the FMI type the instance reads and writes it as."""
    _COPIED = ("name", "valueReference", "causality", "variability", "initial", "unit",
               "declaredType", "description", "start", "nominal", "min", "max")
    __slots__ = ("_v", "type", "fmi_type", *_COPIED)

    def __init__(self, v):
        self._v, self.fmi_type, self.type = v, v.type, SSP_TYPES[v.type]
        for key in self._COPIED:             # the attributes the master reads, as fast as
            setattr(self, key, getattr(v, key, None))   # fmpy's own

    def __getattr__(self, key):
        return getattr(self._v, key)

    def __repr__(self):
        return f"Variable({self._v.name!r}, {self.fmi_type})"


@dataclasses.dataclass
class ComponentModel:
    """One FMU component of the system (not instantiated); ``capabilities``: what it can do
    (:mod:`orchestrator.component`), from its model description."""
    name: str
    index: int
    fmu_path: Path
    sha256: str
    model_description: object      # fmpy ModelDescription
    variables: dict                # name -> Variable
    feedthrough: dict              # output name -> set of input names it depends on directly
    capabilities: object = None    # orchestrator.component.Capabilities

    def __post_init__(self):
        if self.capabilities is None:
            self.capabilities = capabilities_of(self.model_description)

    @property
    def guid(self):
        return self.model_description.guid

    def inputs(self):
        return [v for v in self.variables.values() if v.causality == "input"]

    def outputs(self):
        return [v for v in self.variables.values() if v.causality == "output"]


@dataclasses.dataclass
class Link:
    """A resolved connection ``dst = gain * src + offset`` (gain/offset: units + transform)."""
    src: int            # component index
    src_var: object     # fmpy ModelVariable
    dst: int
    dst_var: object
    type: str
    gain: float = 1.0
    offset: float = 0.0
    label: str = ""


@dataclasses.dataclass
class AppliedParameter:
    component: str
    variable: str
    value: object
    source: str          # 'ssd:<file>', 'parameter-set:<file>', 'override'


@dataclasses.dataclass
class System:
    """The checked system. ``parameters`` maps 'Component.variable' -> AppliedParameter."""
    ssd: object
    components: list
    links: list
    parameters: dict
    unconnected_inputs: list     # 'Component.variable' names that keep their start value
    units: dict
    parameter_set: str | None = None

    def component(self, name):
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)

    def variable(self, qualified):
        """(ComponentModel, ModelVariable) of 'Component.variable'; ParameterError if unknown."""
        return _lookup(self.components, qualified, ParameterError)


# --------------------------------------------------------------------------- units

def unit_registry(*sources):
    """Merge unit definitions: dicts name->UnitDef and fmpy model descriptions (later win)."""
    reg = {}
    for src in sources:
        if isinstance(src, dict):
            reg.update(src)
            continue
        for u in getattr(src, "unitDefinitions", []) or []:
            b = u.baseUnit
            if b is None:
                reg.setdefault(u.name, UnitDef(u.name))
            else:
                reg.setdefault(u.name, UnitDef(u.name, tuple(getattr(b, k) for k in BASE_UNITS),
                                               float(b.factor), float(b.offset)))
    return reg


def unit_conversion(from_unit, to_unit, units):
    """(gain, offset) with ``value_to = gain * value_from + offset``, or None if unknown.

    Both units must be defined with equal SI exponents; ``value_SI = factor * v + offset``.
    """
    if from_unit == to_unit:
        return 1.0, 0.0
    a, b = units.get(from_unit), units.get(to_unit)
    if a is None or b is None or a.exponents != b.exponents:
        return None
    return a.factor / b.factor, (a.offset - b.offset) / b.factor


def variable_unit(var):
    if var.unit:
        return var.unit
    dt = var.declaredType
    return getattr(dt, "unit", None) if dt is not None else None


# --------------------------------------------------------------------------- FMUs

def read_fmu(path, name, display=None):
    """Read and check an FMU's model description (FMI 2.0 or 3.0, a kind of component this
    master runs (:func:`orchestrator.loader.check_loadable`), a binary for this platform, safe
    archive members).

    Nothing of the FMU is executed here; its binary runs when it is instantiated
    (:class:`~orchestrator.fmu_instance.FMUInstance`), as in any FMI tool.

    Parameters
    ----------
    path : path-like
        The .fmu file.
    name : str
        Component name, for messages.
    display : str, optional
        Name of the file in messages (default: the path).

    Raises
    ------
    FMUError, UnsafeArchiveError
    """
    path = Path(path)
    shown = display or str(path)
    md_name = f"{shown}!modelDescription.xml"
    if not path.is_file():
        raise FMUError("FMU file not found", file=shown, component=name)
    try:
        with zipfile.ZipFile(path) as zf:
            check_members(zf, shown)
            names = set(zf.namelist())
            xml = zf.read("modelDescription.xml")
    except KeyError:
        raise FMUError("FMU has no modelDescription.xml", file=shown, component=name) from None
    except (zipfile.BadZipFile, OSError, zlib.error, EOFError) as exc:
        raise FMUError(f"FMU is not a readable zip archive: {exc}", file=shown,
                       component=name) from None
    if len(xml) > MAX_XML_BYTES:
        raise FMUError(f"modelDescription.xml is {len(xml)} bytes > limit {MAX_XML_BYTES}",
                       file=md_name, component=name)
    try:  # refuse entity tricks before fmpy/lxml parses the file
        root = DET.fromstring(xml, forbid_dtd=False, forbid_entities=True,
                              forbid_external=True)
    except DefusedXmlException as exc:
        raise FMUError(f"forbidden XML construct ({type(exc).__name__}): entities and external "
                       "references are not allowed", file=md_name, component=name) from None
    except DET.ParseError as exc:
        raise FMUError(f"malformed XML: {exc}", file=md_name, component=name) from None
    version = root.get("fmiVersion")
    if version not in ("2.0", "3.0"):
        raise FMUError(f"FMI version {version!r} is not supported (FMI 2.0 or 3.0 required)",
                       file=md_name, component=name)
    if version == "3.0" and root.get("instantiationToken") is None:
        raise FMUError("fmiVersion is '3.0' but there is no instantiationToken (an FMI 2.0 "
                       "model description labelled 3.0?)", file=md_name, component=name)
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:
        raise FMUError(f"cannot read modelDescription.xml: {exc}", file=md_name,
                       component=name) from None
    check_loadable(md, md_name, name)
    if not md.guid:
        token = "instantiationToken" if version == "3.0" else "guid"
        raise FMUError(f"modelDescription.xml has no {token}", file=md_name, component=name)
    if md.coSimulation is None:
        check_model_exchange(md, md_name, name)
    binary = binary_path(md)
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names
                       if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]})
        src = any(n.startswith("sources/") and n.endswith(".c") for n in names)
        raise FMUError(f"no binary for this platform: {binary} is missing (binaries for: "
                       f"{', '.join(have) or 'none'}"
                       + ("; C sources are included, compile them for this platform" if src
                          else "") + ")", file=shown, component=name)
    return md


def read_fmu_cached(path, sha256, name, display=None):
    """:func:`read_fmu` of the FMU whose file has SHA-256 ``sha256``, answered from the disk
    cache (:mod:`orchestrator.diskcache`) when this code has read and accepted that file
    before: the checks and the model description depend on the file's bytes alone."""
    from . import diskcache
    code = diskcache.code_key("system.py", "loader.py", "archive.py", extra=(fmpy.__version__,))
    key = f"{sha256}-{code}"
    md = diskcache.load("model-description", key)
    if md is None:
        md = read_fmu(path, name, display=display)
        diskcache.store("model-description", key, md)
    return md


# --------------------------------------------------------------------------- Model Exchange

# FMI 3.0 variable types a Model Exchange component exchanges, as the FMI 2.0 types the master
# works with (the FMI 3.0 co-simulation support carries the whole FMI 3.0 type system)
_FMI3_AS_FMI2 = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


def check_model_exchange(md, md_name, name):
    """Check a Model Exchange FMU's model description, and give the variables of an FMI 3.0
    one the FMI 2.0 type names of the master (``Float64`` -> ``Real``, ``Int32`` ->
    ``Integer``). Refuses, naming the variable, an exchanged variable (input, output,
    parameter) of another FMI 3.0 type or with dimensions."""
    if md.fmiVersion != "3.0":
        return
    for v in md.modelVariables:
        t = v.type
        exchanged = v.causality in ("input", "output", "parameter", "calculatedParameter")
        if getattr(v, "dimensions", None) and exchanged:
            raise FMUError(f"array variable '{v.name}' is not supported in a Model Exchange "
                           "component", file=md_name, component=name, variable=v.name)
        if t in _FMI3_AS_FMI2:
            v.type = _FMI3_AS_FMI2[t]
        elif exchanged:
            raise FMUError(f"variable '{v.name}' of FMI 3.0 type {t} is not supported in a "
                           f"Model Exchange component (supported: {', '.join(_FMI3_AS_FMI2)})",
                           file=md_name, component=name, variable=v.name)


def _feedthrough(md):
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    ft = {}
    declared = {u.variable.name: u for u in md.outputs}
    for v in md.modelVariables:
        if v.causality != "output":
            continue
        u = declared.get(v.name)
        if u is None or u.dependencies is None:
            ft[v.name] = set(inputs)       # FMI 2.0: no declaration = depends on everything
        else:
            ft[v.name] = {d.name for d in u.dependencies if d.name in inputs}
    return ft


# --------------------------------------------------------------------------- values

def _lookup(components, qualified, error):
    comp_name, dot, var_name = qualified.partition(".")
    if not dot or not var_name:
        raise error(f"'{qualified}' is not of the form Component.variable", variable=qualified)
    for c in components:
        if c.name == comp_name:
            if var_name not in c.variables:
                raise error(f"unknown variable '{var_name}' in component '{comp_name}'",
                            component=comp_name, variable=var_name)
            return c, c.variables[var_name]
    raise error(f"unknown component '{comp_name}' (in '{qualified}')", component=comp_name,
                variable=var_name)


def coerce_value(value, var, comp, where):
    """Convert a value (python or string) to the Python type of an FMI variable."""
    t = var.type
    try:
        if isinstance(value, str):
            s = value.strip()
            if t == "Real":
                v = float(s)
            elif t in ("Integer", "Enumeration"):
                v = int(s)
            elif t == "Boolean":
                if s.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(s)
                v = s.lower() in ("true", "1")
            elif t == "Binary":
                v = bytes.fromhex(s)          # as FMI 3.0 writes Binary start values
            else:
                v = value
        else:
            if t == "Real":
                if isinstance(value, bool):
                    raise ValueError(value)
                v = float(value)
            elif t in ("Integer", "Enumeration"):
                if isinstance(value, bool) or float(value) != int(value):
                    raise ValueError(value)
                v = int(value)
            elif t == "Boolean":
                if value not in (True, False, 0, 1):
                    raise ValueError(value)
                v = bool(value)
            elif t == "Binary":
                v = bytes(value)
            else:
                v = str(value)
        lo_hi = INT_RANGES.get(getattr(var, "fmi_type", None)) if t == "Integer" else None
        if lo_hi is not None and not lo_hi[0] <= v <= lo_hi[1]:
            raise ParameterError(f"value {value!r} is out of the range {lo_hi[0]}..{lo_hi[1]} "
                                 f"of {var.fmi_type} '{comp}.{var.name}' ({where})",
                                 component=comp, variable=var.name)
    except (ValueError, TypeError, OverflowError):
        raise ParameterError(f"value {value!r} is not a valid {t} for '{comp}.{var.name}' "
                             f"({where})", component=comp, variable=var.name) from None
    if t == "Real" and not math.isfinite(v):
        raise ParameterError(f"{v} is not a valid value for '{comp}.{var.name}' ({where}): "
                             "must be finite", component=comp, variable=var.name)
    return v


def _check_settable(comp, var, where):
    ok = (var.variability != "constant"
          and (var.causality in SETTABLE_CAUSALITIES or var.initial in ("exact", "approx")))
    if not ok:
        raise ParameterError(
            f"'{comp}.{var.name}' (causality={var.causality}, variability={var.variability}) "
            f"cannot be set ({where})", component=comp, variable=var.name)


def parse_overrides(overrides):
    """``['C.v=1', ...]`` or ``{'C.v': 1}`` -> list of (name, value) (strings kept)."""
    if overrides is None:
        return []
    if isinstance(overrides, dict):
        return list(overrides.items())
    out = []
    for item in overrides:
        name, eq, value = str(item).partition("=")
        if not eq or not name.strip():
            raise ParameterError(f"override {item!r} is not of the form Component.variable=value")
        out.append((name.strip(), value.strip()))
    return out


def locate_parameter_set(package, name_or_path):
    """Find a parameter set: an existing .ssv path, else ``resources/NAME.ssv`` or ``NAME.ssv``
    next to the SSD.
    """
    p = Path(name_or_path)
    if p.suffix == ".ssv" and p.is_file():
        return p
    base = package.ssd_path.parent
    stem = p.name[:-4] if p.name.endswith(".ssv") else p.name
    for cand in (base / "resources" / f"{stem}.ssv", base / f"{stem}.ssv"):
        if cand.is_file():
            return cand
    avail = sorted(q.stem for q in list((base / "resources").glob("*.ssv"))
                   + list(base.glob("*.ssv")))
    raise ParameterError(f"parameter set '{name_or_path}' not found (available: "
                         f"{', '.join(avail) or 'none'})", file=name_or_path)


# --------------------------------------------------------------------------- loading

def load_system(ssd, package, parameter_set=None, overrides=None):
    """Resolve and check a system.

    Parameters
    ----------
    ssd : orchestrator.ssp.SSD
        Parsed SSD.
    package : orchestrator.ssp.SSPPackage
        The opened SSP (for resource paths).
    parameter_set : str or path, optional
        Name of ``resources/NAME.ssv`` next to the SSD, or a path to an .ssv file. Names in it
        are 'Component.variable'; applied after the SSD's own ParameterBindings.
    overrides : list of 'C.v=value' strings or mapping, optional
        Applied last.

    Returns
    -------
    System

    Raises
    ------
    SSPError, FMUError, ConnectionError_, ParameterError
    """
    comps = []
    for i, sc in enumerate(ssd.components.values()):
        path = _resource(package, sc.source)
        if path is None:
            raise SSPError(f"FMU resource {sc.source!r} of component '{sc.name}' not found",
                           file=ssd.path, line=sc.line, element=f"Component '{sc.name}'",
                           component=sc.name)
        sha256 = sha256_file(path)
        md = read_fmu_cached(path, sha256, sc.name, display=package.display(path))
        variables = {v.name: Variable(v) for v in md.modelVariables}
        comps.append(ComponentModel(sc.name, i, path, sha256, md, variables,
                                    _feedthrough(md)))
        for con in sc.connectors.values():
            where = f"Connector '{sc.name}.{con.name}'"
            v = variables.get(con.name)
            if v is None:
                raise ConnectionError_(f"connector '{con.name}' of component '{sc.name}' has no "
                                       "variable in the FMU", file=ssd.path,
                                       line=con.line, element=where,
                                       component=sc.name, variable=con.name)
            if con.type is not None and con.type != v.type:
                raise ConnectionError_(f"connector type {con.type} differs from FMU variable "
                                       f"type {_typename(v)}", file=ssd.path,
                                       line=con.line, element=where,
                                       component=sc.name, variable=con.name)
            kind_ok = con.kind == v.causality or (con.kind == "inout" and
                                                  v.causality in ("input", "output"))
            if not kind_ok:
                raise ConnectionError_(f"connector kind '{con.kind}' differs from FMU causality "
                                       f"'{v.causality}'", file=ssd.path,
                                       line=con.line, element=where,
                                       component=sc.name, variable=con.name)
            fu = variable_unit(v)
            if con.unit and fu and con.unit != fu:
                raise ConnectionError_(f"connector unit '{con.unit}' differs from FMU variable "
                                       f"unit '{fu}'", file=ssd.path, line=con.line, element=where,
                                       component=sc.name, variable=con.name)
    units = unit_registry(*[c.model_description for c in comps], ssd.units)
    links = _resolve_connections(ssd, comps, units)
    driven = {(lk.dst, lk.dst_var.name) for lk in links}
    unconnected = [f"{c.name}.{v.name}" for c in comps for v in c.inputs()
                   if (c.index, v.name) not in driven]
    params = _collect_parameters(ssd, package, comps, units, parameter_set)
    return with_overrides(System(ssd, comps, links, params, unconnected, units,
                                 None if parameter_set is None else str(parameter_set)),
                          overrides)


def with_overrides(system, overrides):
    """A copy of a checked system with ``overrides`` ('C.v=value' strings or a mapping)
    applied last, each checked (settable, type, range); ``system`` itself is not changed.
    :func:`load_system` applies its overrides here; a system kept between runs
    (:mod:`orchestrator.reuse`) takes each run's."""
    pairs = parse_overrides(overrides)
    if not pairs:
        return system
    params = dict(system.parameters)
    for name, value in pairs:
        _apply(params, system.components, system.units, name, value, None, "override",
               f"override '{name}'")
    return dataclasses.replace(system, parameters=params)


def _resource(package, uri):
    """Path of a resource, or None if it does not exist (or is not a file)."""
    try:
        return package.resolve(uri)
    except SSPError:
        return None


def _resolve_connections(ssd, comps, units):
    by_name = {c.name: c for c in comps}
    links = []
    drivers = {}
    for con in ssd.connections:
        where = f"Connection '{con.label}'"
        ends = []
        for elem, cname, role in ((con.start_element, con.start_connector, "start"),
                                  (con.end_element, con.end_connector, "end")):
            comp = by_name.get(elem)
            if comp is None:
                raise ConnectionError_(f"{role} element '{elem}' is not a component",
                                       file=ssd.path, line=con.line, element=where, component=elem)
            sc = ssd.components[elem]
            if sc.connectors and cname not in sc.connectors:
                raise ConnectionError_(f"{role} connector '{cname}' is not declared on "
                                       f"component '{elem}'", file=ssd.path,
                                       line=con.line, element=where,
                                       component=elem, variable=cname)
            var = comp.variables.get(cname)
            if var is None:
                raise ConnectionError_(f"{role} connector '{cname}' has no variable in the FMU "
                                       f"of '{elem}'", file=ssd.path, line=con.line, element=where,
                                       component=elem, variable=cname)
            ends.append((comp, var, sc.connectors.get(cname)))
        (sc_, sv, scon), (dc, dv, dcon) = ends
        if sv.causality not in SOURCE_CAUSALITIES:
            raise ConnectionError_(f"start '{sc_.name}.{sv.name}' has causality "
                                   f"'{sv.causality}', must be output", file=ssd.path,
                                   line=con.line, element=where, component=sc_.name,
                                   variable=sv.name)
        if dv.causality != "input":
            raise ConnectionError_(f"end '{dc.name}.{dv.name}' has causality "
                                   f"'{dv.causality}', must be input", file=ssd.path, line=con.line,
                                   element=where, component=dc.name, variable=dv.name)
        if sv.type != dv.type:
            raise ConnectionError_(f"type mismatch: {_typename(sv)} -> {_typename(dv)}",
                                   file=ssd.path, line=con.line, element=where,
                                   component=dc.name, variable=dv.name)
        if sv.type not in LINK_TYPES:
            raise ConnectionError_(f"{sv.type} connections are not supported (set the input "
                                   "as a parameter instead)", file=ssd.path, line=con.line,
                                   element=where, component=dc.name, variable=dv.name)
        key = (dc.index, dv.name)
        if key in drivers:
            raise ConnectionError_(f"input '{dc.name}.{dv.name}' is driven by two sources: "
                                   f"'{drivers[key]}' and '{sc_.name}.{sv.name}'",
                                   file=ssd.path, line=con.line, element=where, component=dc.name,
                                   variable=dv.name)
        drivers[key] = f"{sc_.name}.{sv.name}"
        gain, offset = 1.0, 0.0
        if sv.type == "Real":
            su = (scon.unit if scon and scon.unit else None) or variable_unit(sv)
            du = (dcon.unit if dcon and dcon.unit else None) or variable_unit(dv)
            if su and du and su != du and not con.suppress_unit_conversion:
                conv = unit_conversion(su, du, units)
                if conv is None and con.factor is None:
                    raise ConnectionError_(f"unit mismatch '{su}' -> '{du}' without a unit "
                                           "conversion (define both units in ssc:Units with "
                                           "equal base units, or add ssc:LinearTransformation)",
                                           file=ssd.path,
                                           line=con.line, element=where, component=dc.name,
                                           variable=dv.name)
                if conv is not None:
                    gain, offset = conv
            if con.factor is not None:   # SSP: unit conversion first, then the transformation
                gain, offset = con.factor * gain, con.factor * offset + con.offset
        elif con.factor is not None:
            raise ConnectionError_("LinearTransformation on a non-Real connection",
                                   file=ssd.path, line=con.line, element=where)
        links.append(Link(sc_.index, sv, dc.index, dv, sv.type, gain, offset, con.label))
    return links


def _typename(var):
    """'Real' or 'Real (Float32)': the SSP type, with the FMI type where it differs."""
    ft = getattr(var, "fmi_type", var.type)
    return var.type if ft == var.type else f"{var.type} ({ft})"


def _apply(params, comps, units, qualified, value, unit, source, where, file=None, line=None):
    try:
        _apply_checked(params, comps, units, qualified, value, unit, source, where)
    except ParameterError as exc:
        if exc.file is None and file is not None:   # name the .ssv / .ssd and its line
            exc.file, exc.line = str(file), line
        raise


def _apply_checked(params, comps, units, qualified, value, unit, source, where):
    comp, var = _lookup(comps, qualified, ParameterError)
    _check_settable(comp.name, var, where)
    v = coerce_value(value, var, comp.name, where)
    fu = variable_unit(var)
    if unit and var.type == "Real" and fu and unit != fu:
        conv = unit_conversion(unit, fu, units)
        if conv is None:
            raise ParameterError(f"value for '{qualified}' is in '{unit}', variable is in "
                                 f"'{fu}' and no conversion is defined ({where})",
                                 component=comp.name, variable=var.name)
        v = conv[0] * v + conv[1]
    params[qualified] = AppliedParameter(comp.name, var.name, v, source)


def _binding_values(binding, package, ssd, where, read):
    """(values, units, source label, file) of a ParameterBinding; ``read``: {path: the
    ParameterSet read}, so that a file bound by several components is parsed once."""
    if binding.inline is not None:
        return binding.inline, {}, f"ssd:{where}", ssd.path
    path = package.resolve(binding.source, element=where, line=binding.line)
    if path not in read:
        read[path] = read_ssv(path, display=package.display(path), validate=True)
    ps = read[path]
    return ps.parameters, ps.units, f"ssd:{binding.source}", path


def _collect_parameters(ssd, package, comps, units, parameter_set):
    params, read = {}, {}
    for sc in ssd.components.values():
        for b in sc.parameter_bindings:
            values, u2, label, src = _binding_values(b, package, ssd, b.element, read)
            reg = {**units, **u2}
            for p in values:
                name = p.name[len(b.prefix):] if b.prefix and p.name.startswith(b.prefix) \
                    else p.name
                _apply(params, comps, reg, f"{sc.name}.{name}", p.value, p.unit, label,
                       f"{label}, parameter '{p.name}'", src, p.line)
    for b in ssd.parameter_bindings:
        values, u2, label, src = _binding_values(b, package, ssd, b.element, read)
        reg = {**units, **u2}
        for p in values:
            name = p.name[len(b.prefix):] if b.prefix and p.name.startswith(b.prefix) else p.name
            _apply(params, comps, reg, name, p.value, p.unit, label,
                   f"{label}, parameter '{p.name}'", src, p.line)
    if parameter_set is not None:
        path = locate_parameter_set(package, parameter_set)
        ps = read_ssv(path, display=package.display(path), validate=True)
        reg = {**units, **ps.units}
        label = f"parameter-set:{path.name}"
        for p in ps.parameters:
            _apply(params, comps, reg, p.name, p.value, p.unit, label,
                   f"{path.name}, parameter '{p.name}'", path, p.line)
    return params


def select_variables(system, patterns):
    """Expand record patterns ('C.v', 'C.*', '*') into (component index, ModelVariable) pairs.

    ``None`` selects every input and output; ``'all'`` every non-String variable.
    """
    picked = []
    for c in system.components:
        for v in c.variables.values():
            if v.type not in NUMERIC_TYPES:
                continue
            q = f"{c.name}.{v.name}"
            if patterns is None:
                ok = v.causality in ("input", "output")
            elif patterns == "all":
                ok = True
            else:
                ok = any(fnmatch.fnmatchcase(q, p) for p in patterns)
            if ok:
                picked.append((c.index, v))
    if patterns not in (None, "all"):
        for p in patterns:
            if not any(fnmatch.fnmatchcase(f"{system.components[i].name}.{v.name}", p)
                       for i, v in picked):
                _lookup(system.components, p, ParameterError)   # names the unknown part
                raise ParameterError(f"record pattern '{p}' matches no numeric variable",
                                     variable=p)
    return picked
