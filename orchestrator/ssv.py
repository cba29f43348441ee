"""Read and write SSP 1.0 parameter value files (``.ssv``)."""

import dataclasses
from pathlib import Path

from .errors import SSPError
from .schema import check_schema
from .ssd import NS, ParameterValue, _q, read_parameter_values, read_units
from .units import BASE_UNITS
from .xmlparse import line_of, parse_xml


@dataclasses.dataclass
class ParameterSet:
    """Contents of one .ssv file: ``parameters`` (list of ParameterValue) and ``units``."""
    name: str
    path: Path | None
    parameters: list
    units: dict

    def as_dict(self):
        """Mapping parameter name -> value (later entries win)."""
        return {p.name: p.value for p in self.parameters}


def read_ssv(path, display=None, validate=False):
    """Parse an ``.ssv`` file.

    Parameters
    ----------
    path : path-like
    display : str, optional
        Name of the file in messages (e.g. ``archive.ssp!resources/baseline.ssv``).
    validate : bool
        Also check it against the SSP 1.0 ParameterValues schema.

    Raises
    ------
    SSPError
        Missing file, malformed XML, schema problem, wrong root element, ill-typed value
        (naming file, line and parameter).
    """
    path = Path(path)
    name = display or path
    if not path.is_file():
        raise SSPError("parameter set file not found", file=name)
    if validate:
        check_schema(path, "ssv", display=name)
    root = parse_xml(path, name)
    if root.tag != _q("ssv", "ParameterSet"):
        raise SSPError(f"root element is {root.tag!r}, expected ssv:ParameterSet", file=name,
                       line=line_of(root))
    params = root.find(_q("ssv", "Parameters"))
    values = [] if params is None else read_parameter_values(params, name, "Parameters")
    return ParameterSet(root.get("name", path.stem), path, values,
                        read_units(root.find(_q("ssv", "Units")), name))


def _fmt(value, kind):
    if kind == "Real":
        return repr(float(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return str(value)


def _kind(value):
    if isinstance(value, bool):
        return "Boolean"
    if isinstance(value, int):
        return "Integer"
    if isinstance(value, float):
        return "Real"
    if isinstance(value, str):
        return "String"
    raise SSPError(f"cannot write value {value!r} of type {type(value).__name__} to .ssv")


def write_ssv(path, parameters, name=None, units=None):
    """Write parameters to an ``.ssv`` file.

    Parameters
    ----------
    path : path-like
        Output file.
    parameters : mapping or iterable
        ``{name: value}`` or ``{name: (value, unit)}`` or ParameterValue objects. The type is
        taken from the Python value (bool, int, float, str); numpy scalars count as float/int.
    name : str, optional
        ParameterSet name (default: file stem).
    units : mapping name -> UnitDef, optional
        Unit definitions written into ``ssc:Units``.
    """
    from xml.sax.saxutils import quoteattr  # imports urllib, http, email: writers only
    path = Path(path)
    items = []
    if isinstance(parameters, dict):
        for k, v in parameters.items():
            value, unit = v if isinstance(v, tuple) else (v, None)
            if hasattr(value, "item"):          # numpy scalar -> python
                value = value.item()
            items.append(ParameterValue(k, _kind(value), value, unit))
    else:
        items = list(parameters)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssv:ParameterSet xmlns:ssv="{NS["ssv"]}" xmlns:ssc="{NS["ssc"]}" '
             f'version="1.0" name={quoteattr(name or path.stem)}>',
             "  <ssv:Parameters>"]
    for p in items:
        unit = f" unit={quoteattr(p.unit)}" if p.unit else ""
        lines.append(f"    <ssv:Parameter name={quoteattr(p.name)}>"
                     f"<ssv:{p.type} value={quoteattr(_fmt(p.value, p.type))}{unit}/>"
                     "</ssv:Parameter>")
    lines.append("  </ssv:Parameters>")
    if units:
        lines.append("  <ssv:Units>")
        for u in units.values():
            exps = " ".join(f'{k}="{e}"' for k, e in zip(BASE_UNITS, u.exponents, strict=True) if e)
            lines.append(f"    <ssc:Unit name={quoteattr(u.name)}><ssc:BaseUnit {exps} "
                         f'factor="{u.factor!r}" offset="{u.offset!r}"/></ssc:Unit>')
        lines.append("  </ssv:Units>")
    lines.append("</ssv:ParameterSet>")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
