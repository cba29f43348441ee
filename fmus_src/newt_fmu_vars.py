"""The declaration vocabulary of the Newt FMUs: one :class:`Var` per FMU variable and the
helpers that make them (``param``, ``physics_param``, ``cparam``, ``inp``, ``out``).

An FMU class lists its interface once, as ``VARIABLES`` of these. The PythonFMU runtime
(``newt_fmu_base``), the model description and documentation (``newt_fmu_xml``), the native
twins' generated header (``build_native.py``), ``docs/fmus.md`` and the SSD connectors are all
made from that list.

Copied into every FMU under a unique name by ``build_fmus.py`` (as ``newt_fmu_base`` and
``newt_fmu_xml``); it keeps no mutable module-level state and imports nothing of the project
but the unit table ``newt_physics.units``.
"""

from __future__ import annotations

import sys
from typing import Any, NamedTuple, Optional

from newt_physics.units import NOMINALS, UNITS

__all__ = ["Var", "param", "physics_param", "cparam", "inp", "out", "nominal_of", "variability",
           "POSITIVE", "UNITS", "NOMINALS"]

#: Declared ``min`` of a parameter that must be > 0. FMI's min is inclusive, so "> 0" is written
#: as the smallest positive normal double (C ``DBL_MIN``): 0 is outside it, and so are the
#: subnormal numbers, whose reciprocals overflow.
POSITIVE = sys.float_info.min


class Var(NamedTuple):
    """One FMU variable.

    Attributes
    ----------
    name : FMI name, also the Python attribute holding the value
    type : ``Real``, ``Integer``, ``Boolean`` or ``String``
    causality : ``parameter``, ``calculatedParameter``, ``input`` or ``output``
    unit : SI unit (a key of :data:`UNITS`), Real only
    start : start value (parameters and inputs)
    description : one line, what it is (thesis symbol/equation)
    min, max : physical bounds written to the model description (checked again at runtime)
    depends : names of the inputs an output depends on *directly* within a step
    nominal : FMI ``nominal`` of a Real input or output (default: :data:`NOMINALS` of its unit)
    """

    name: str
    type: str
    causality: str
    unit: str = ""
    start: Any = None
    description: str = ""
    min: Optional[float] = None
    max: Optional[float] = None
    depends: tuple = ()
    nominal: Optional[float] = None


def param(name, start, unit="", description="", min=None, max=None, type="Real") -> Var:
    """A fixed parameter (settable before initialisation only)."""
    return Var(name, type, "parameter", unit if type == "Real" else "", start, description,
               min, max)


def physics_param(name, table, note="", **kw) -> Var:
    """A fixed parameter taken whole from the physics parameter tables
    (``newt_physics.parameters``: a ``ParameterSet`` or a name -> ``Parameter`` mapping): start
    value, unit and description with its thesis source, so the FMU cannot drift from them;
    ``note`` adds what is specific to this FMU."""
    p = table.meta(name) if hasattr(table, "meta") else table[name]
    description = f"{p.description} ({p.source})" + (f"; {note}" if note else "")
    return param(name, p.value, p.unit, description, **kw)


def cparam(name, unit="", description="") -> Var:
    """A calculated parameter (computed from the parameters at initialisation)."""
    return Var(name, "Real", "calculatedParameter", unit, None, description)


def inp(name, start, unit="", description="", type="Real", nominal=None) -> Var:
    """A continuous (Real) or discrete input."""
    return Var(name, type, "input", unit if type == "Real" else "", start, description,
               nominal=nominal)


def out(name, unit="", description="", depends=(), type="Real", nominal=None) -> Var:
    """An output; ``depends`` lists the inputs it depends on directly (feedthrough)."""
    return Var(name, type, "output", unit if type == "Real" else "", None, description,
               depends=tuple(depends), nominal=nominal)


def nominal_of(v: Var) -> Optional[float]:
    """The declared FMI ``nominal`` of a Real input or output (its own, else its unit's), or
    None (parameters, other types, units without a typical scale)."""
    if v.type != "Real" or v.causality not in ("input", "output"):
        return None
    return v.nominal if v.nominal is not None else NOMINALS.get(v.unit)


def variability(v: Var) -> str:
    """FMI variability of a declared variable: parameters are fixed, Reals continuous."""
    if v.causality in ("parameter", "calculatedParameter"):
        return "fixed"
    return "continuous" if v.type == "Real" else "discrete"
