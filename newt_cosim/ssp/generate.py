"""Generate the Newt SSP sources (``ssp/SystemStructure.ssd`` and ``ssp/*.ssv``) from the FMU
declarations and the physics package.

Each FMU interface is declared once, in its FMU class (``fmus_src/newt_fmu_*.py``, ``VARIABLES``):
the SSD connectors (name, kind, type, unit) are read from there. ``newt_physics.parameters`` is
the single source of truth for every number; this module maps the physics symbols onto the FMU
parameters (``Component.variable``) and writes SSP 1.0 XML.
The default scenario (:data:`BOUND_SET`) is bound to each component by a component-level
``ssd:ParameterBinding`` to ``resources/baseline/<Component>.ssv`` (plain variable names), the
one binding form every SSP tool we know applies (libcosim does; it ignores system-level bindings
and ``prefix``). The named sets ``resources/<set>.ssv`` (names ``Component.variable``) are packed
too, unbound, for ``--parameter-set``.

Usage::

    python -m newt_cosim.ssp.generate            # (re)write ssp/
    python -m newt_cosim.ssp.generate --check    # exit 1 if the committed files differ

``ssp/`` is that of the source checkout (:mod:`newt_cosim.paths`), or ``--dir``.
"""

from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

from newt_cosim import paths, scenario
from newt_fmu_front_kinematics import FrontKinematics
from newt_fmu_quarter_car import QuarterCar
from newt_fmu_rigid_longitudinal import RigidLongitudinal
from newt_fmu_road_profile import RoadProfile
from newt_fmu_torque_profile import TorqueProfile
from newt_physics import parameters as P
from newt_physics.units import UNITS  # the FMUs' unit table too
from orchestrator.units import BASE_UNITS  # SSP/FMI BaseUnit attribute order

__all__ = [
    "FMU_CLASSES",
    "COMPONENTS",
    "connectors",
    "CONNECTIONS",
    "UNITS",
    "PARAMETER_SET_NAMES",
    "component_parameters",
    "ssd_text",
    "ssv_text",
    "component_ssv_text",
    "component_ssv_name",
    "variant_ssd_text",
    "variant_components",
    "variant_connections",
    "gyro_gust_ssv_text",
    "generated_files",
    "write",
    "check",
    "main",
]

# -- FMU interfaces: (name, kind, type, unit) from the FMU class declarations -------------------
# kind: SSP connector kind (= FMI causality); type: Real/Integer/Boolean/String; unit: SI unit of
# a Real ("1" = dimensionless), None otherwise
_p, _in, _out = "parameter", "input", "output"

# the Newt system's components, in SSD order; component name = FMU class name = model name
FMU_CLASSES = (TorqueProfile, RigidLongitudinal, RoadProfile, FrontKinematics, QuarterCar)


def connectors(cls) -> list[tuple[str, str, str, str | None]]:
    """SSD connectors of FMU class ``cls``: one per declared variable, in declaration order (so in
    valueReference order), kind = causality, unit for Reals."""
    return [(v.name, v.causality, v.type, v.unit if v.type == "Real" else None)
            for v in cls.VARIABLES]


COMPONENTS: dict[str, list[tuple[str, str, str, str | None]]] = {
    cls.__name__: connectors(cls) for cls in FMU_CLASSES}

# (startElement, startConnector, endElement, endConnector), docs/architecture.md
CONNECTIONS: list[tuple[str, str, str, str]] = [
    ("TorqueProfile", "T_f", "RigidLongitudinal", "T_f"),
    ("TorqueProfile", "T_r", "RigidLongitudinal", "T_r"),
    ("RigidLongitudinal", "x", "RoadProfile", "x"),
    ("RoadProfile", "y_g", "QuarterCar", "y_g"),
    ("RigidLongitudinal", "F_f", "FrontKinematics", "F_f"),
    ("RigidLongitudinal", "dN_f", "FrontKinematics", "dN_f"),
    ("FrontKinematics", "F_v", "QuarterCar", "F_v"),
    ("FrontKinematics", "F_u", "QuarterCar", "F_u"),
    ("QuarterCar", "wheel_travel", "FrontKinematics", "wheel_travel"),
]


# SSP parameter sets written to ssp/ (name -> physics parameter set)
PARAMETER_SET_NAMES = {"baseline": "baseline", "temporary-geometry": "temporary-geometry"}

SSD_NAME = "NewtFrontSuspension"
# the set bound to the components in the SSD (the default scenario); its per-component files are
# ssp/<BOUND_SET>/<Component>.ssv, packed as resources/<BOUND_SET>/<Component>.ssv
BOUND_SET = "baseline"


def component_parameters(
        set_name: str = "baseline") -> dict[str, tuple[str, object, str | None, str]]:
    """All SSP parameter values of one parameter set.

    Parameters
    ----------
    set_name : a ``newt_physics.parameters`` set name (``baseline``, ``temporary-geometry``)

    Returns
    -------
    dict ``"Component.variable" -> (type, value, unit, source)``, in interface order. Values come
    from the physics parameter set; ``QuarterCar.N_t0`` is the rigid model's static front load
    N_f0; the road, initial state, torque table and tyre model come from
    :mod:`newt_cosim.scenario`. Parameters found in neither stay at the FMU default.
    """
    ps = P.parameter_set(set_name)
    extra = scenario.component_values(ps)  # scenario-owned and derived values
    known = {f"{c}.{n}" for c, cs in COMPONENTS.items() for n, k, *_ in cs if k == _p}
    unknown = set(extra) - known
    if unknown:
        raise KeyError(f"scenario sets unknown parameters: {sorted(unknown)}")
    out: dict[str, tuple[str, object, str | None, str]] = {}
    for comp, conns in COMPONENTS.items():
        for name, kind, typ, unit in conns:
            if kind != _p:
                continue
            key = f"{comp}.{name}"
            if key in extra:
                src = _SCENARIO_SOURCES.get(key, "scenario (newt_cosim/scenario.py)")
                out[key] = (typ, extra[key], unit, src)
            elif name in ps:
                meta = ps.meta(name)
                if meta.unit != unit:  # the interface table and the physics table must agree
                    raise ValueError(f"unit mismatch for {key}: interface '{unit}', "
                                     f"newt_physics.parameters '{meta.unit}'")
                out[key] = (typ, ps[name], unit, meta.source)
    return out


_SCENARIO_SOURCES = {
    "QuarterCar.N_t0": "rigid model static front load N_f0 (eq. 5.8, Table 5.3)",
    "RoadProfile.x_start": "scenario: mid-cruise position of the forward model",
    "RoadProfile.length": "sec. 6.2 pothole",
    "RoadProfile.depth": "sec. 6.2 pothole",
    "RoadProfile.envelope_radius": "scenario: unloaded tyre radius r (Table 5.1)",
}


def _fmt(typ: str, value) -> str:
    if typ == "Real":
        return repr(float(value))
    if typ == "Integer":
        return str(int(value))
    if typ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _units_xml(prefix: str, names, indent: str) -> list[str]:
    lines = [f"{indent}<{prefix}:Units>"]
    for u in sorted(names):
        exps = UNITS[u]
        attrs = "".join(f' {b}="{exps[b]}"' for b in BASE_UNITS if exps.get(b))
        lines += [f"{indent}  <ssc:Unit name={quoteattr(u)}>",
                  f"{indent}    <ssc:BaseUnit{attrs}/>",
                  f"{indent}  </ssc:Unit>"]
    lines.append(f"{indent}</{prefix}:Units>")
    return lines


_HEADER = ('<?xml version="1.0" encoding="UTF-8"?>\n'
           "<!-- generated by newt_cosim/ssp/generate.py from newt_physics.parameters: "
           "do not edit -->\n")

_SSP1 = "http://ssp-standard.org/SSP1/"
_NAMESPACES = {"ssc": "SystemStructureCommon", "ssd": "SystemStructureDescription",
               "ssv": "SystemStructureParameterValues", "ssb": "SystemStructureSignalDictionary"}


def _xmlns(prefix: str) -> str:
    return f'xmlns:{prefix}="{_SSP1}{_NAMESPACES[prefix]}"'


def _ssv_xml(set_name: str, values) -> str:
    """``.ssv`` XML of ``{parameter name: (type, value, unit, source)}`` (source as a comment)."""
    pad = " " * len("<ssv:ParameterSet ")
    lines = [
        f'<ssv:ParameterSet {_xmlns("ssc")}',
        f'{pad}{_xmlns("ssv")}',
        f'{pad}version="1.0" name={quoteattr(set_name)}>',
        "  <ssv:Parameters>",
    ]
    for key, (typ, value, unit, src) in values.items():
        unit_attr = f" unit={quoteattr(unit)}" if typ == "Real" and unit else ""
        comment = src.replace("--", "-")
        lines.append(f'    <ssv:Parameter name={quoteattr(key)}>'
                     f'<ssv:{typ} value={quoteattr(_fmt(typ, value))}{unit_attr}/>'
                     f'</ssv:Parameter> <!-- {comment} -->')
    lines.append("  </ssv:Parameters>")
    used = {u for typ, _, u, _ in values.values() if typ == "Real" and u}
    if used:
        lines += _units_xml("ssv", used, "  ")
    lines.append("</ssv:ParameterSet>")
    return _HEADER + "\n".join(lines) + "\n"


def ssv_text(set_name: str) -> str:
    """The ``.ssv`` XML of one parameter set (names ``Component.variable``)."""
    return _ssv_xml(set_name, component_parameters(PARAMETER_SET_NAMES[set_name]))


def component_ssv_name(component: str, set_name: str = BOUND_SET) -> str:
    """Path of a component's share of a set, relative to ``ssp/`` and to the archive's
    ``resources/``: ``baseline/QuarterCar.ssv``."""
    return f"{set_name}/{component}.ssv"


def component_ssv_text(component: str, set_name: str = BOUND_SET) -> str:
    """One component's share of a parameter set, names relative to the FMU (``k_w``, not
    ``QuarterCar.k_w``), for a component-level ``ssd:ParameterBinding``.

    The same values, types, units and sources as :func:`ssv_text` (both come from
    :func:`component_parameters`); the set keeps its name, so a tool that selects bindings by
    parameter-set name finds ``baseline`` on every component.
    """
    if component not in COMPONENTS:
        raise KeyError(f"unknown component '{component}' (known: {', '.join(COMPONENTS)})")
    prefix = component + "."
    values = {k[len(prefix):]: v
              for k, v in component_parameters(PARAMETER_SET_NAMES[set_name]).items()
              if k.startswith(prefix)}
    return _ssv_xml(set_name, values)


def _check_connections(components, connections):
    def kind(comp, name):
        for c in components[comp]:
            if c[0] == name:
                return c[1]
        raise KeyError(f"component '{comp}' has no connector '{name}'")

    for a, ac, b, bc, *_ in connections:  # endpoints exist, output -> input
        if kind(a, ac) != _out or kind(b, bc) != _in:
            raise ValueError(f"connection {a}.{ac} -> {b}.{bc} must go from an output to an input")


def _ssd_text(name: str, description: str, components, connections, sources=None,
              component_bindings=None) -> str:
    """SSD XML of a flat system (``sources``: component -> FMU resource, default
    ``resources/<component>.fmu``; ``component_bindings``: component -> .ssv resource of its
    component-level parameter binding). No system-level binding: see :func:`ssd_text`."""
    _check_connections(components, connections)
    sources = sources or {}
    component_bindings = component_bindings or {}
    sc = scenario.DEFAULT
    pad = " " * len("<ssd:SystemStructureDescription ")
    lines = [
        f'<ssd:SystemStructureDescription {_xmlns("ssc")}',
        *(f"{pad}{_xmlns(prefix)}" for prefix in ("ssd", "ssv", "ssb")),
        f'{pad}version="1.0" name="{name}"',
        f'{pad}generationTool="newt_cosim.ssp.generate">',
        f'  <ssd:System name="Newt" description={quoteattr(description)}>',
        "    <ssd:Elements>",
    ]
    for comp, conns in components.items():
        src = sources.get(comp, f"resources/{comp}.fmu")
        lines.append(f'      <ssd:Component name="{comp}" type="application/x-fmu-sharedlibrary" '
                     f'source={quoteattr(src)}>')
        lines.append("        <ssd:Connectors>")
        for cname, kind, typ, unit in conns:
            unit_attr = f' unit="{unit}"' if typ == "Real" and unit else ""
            lines.append(f'          <ssd:Connector name="{cname}" kind="{kind}">'
                         f"<ssc:{typ}{unit_attr}/></ssd:Connector>")
        lines.append("        </ssd:Connectors>")
        if comp in component_bindings:
            lines += ["        <ssd:ParameterBindings>",
                      "          <ssd:ParameterBinding "
                      f"source={quoteattr(component_bindings[comp])}/>",
                      "        </ssd:ParameterBindings>"]
        lines.append("      </ssd:Component>")
    lines.append("    </ssd:Elements>")
    lines.append("    <ssd:Connections>")
    for a, ac, b, bc, *lt in connections:  # optional 5th item: (factor, offset)
        head = (f'      <ssd:Connection startElement="{a}" startConnector="{ac}" '
                f'endElement="{b}" endConnector="{bc}"')
        if not lt:
            lines.append(head + "/>")
            continue
        factor, offset = lt[0]
        lines += [head + ">", f'        <ssc:LinearTransformation factor="{factor!r}" '
                  f'offset="{offset!r}"/>', "      </ssd:Connection>"]
    lines.append("    </ssd:Connections>")
    lines.append("  </ssd:System>")
    used = {u for conns in components.values() for _, _, typ, u in conns if typ == "Real" and u}
    lines += _units_xml("ssd", used, "  ")
    # the error-controlled master's largest step (orchestrator.adaptive's errorControl
    # annotation): the scenario's reason for it is at scenario.ADAPTIVE_MAX_STEP
    lines += [f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{sc.stop_time!r}">',
              "    <ssd:Annotations>",
              '      <ssc:Annotation type="org.orchestrator.errorControl">',
              f'        <ErrorControl maxStep="{scenario.ADAPTIVE_MAX_STEP!r}"/>',
              "      </ssc:Annotation>",
              "    </ssd:Annotations>",
              "  </ssd:DefaultExperiment>"]
    lines.append("</ssd:SystemStructureDescription>")
    return _HEADER + "\n".join(lines) + "\n"


_NEWT_DESCRIPTION = ("Newt front end: rigid longitudinal model, road, front four-bar anti-dive "
                     "kinematics and front quarter car (Lange, KTH 2015)")


def _bound_set_bindings() -> dict[str, str]:
    """component -> ``resources/baseline/<component>.ssv`` (its component-level binding)."""
    return {c: f"resources/{component_ssv_name(c)}" for c in COMPONENTS}


def ssd_text() -> str:
    """The ``SystemStructure.ssd`` XML: five FMUs, typed connectors, connections, units, and on
    each component a binding to its share of :data:`BOUND_SET`.

    Only component-level bindings: libcosim and FMPy do not apply a system-level one, and a
    second, system-level copy of the same values would let an edited archive run differently in
    our orchestrator (which applies system bindings after component ones) and in those tools.
    """
    return _ssd_text(SSD_NAME, _NEWT_DESCRIPTION, COMPONENTS, CONNECTIONS,
                     component_bindings=_bound_set_bindings())


# -- the variant NewtWithGyro (ssp/gyro_slot.md) -----------------------------------------------
VARIANT_DIR = "NewtWithGyro"          # its sources: ssp/NewtWithGyro/
VARIANT_SSD_NAME = "NewtWithGyro"
GYRO = "GyroStabilizer"
GYRO_GUST_SSV = "gyro_gust.ssv"
# demo disturbance of the stand-in (its own parameters, not slot connectors): a 300 N.m, 0.2 s
# roll-moment pulse at t = 1 s, during the standstill phase (0-5 s) so the response is clean
GYRO_GUST: dict[str, tuple[float, str]] = {"M_pulse": (300.0, "N.m"), "t_pulse": (1.0, "s"),
                                           "T_pulse": (0.2, "s")}


def gyro_slot():
    """The gyro slot definition (``ssp/slots/gyro.json``)."""
    from newt_cosim.slots import contract

    return contract.load_slot("gyro")


def variant_components() -> dict[str, list[tuple[str, str, str, str | None]]]:
    """The five Newt components plus GyroStabilizer with the slot's *required* connectors only
    (a candidate may leave the optional ones out, so the SSD fits every compatible FMU)."""
    slot = gyro_slot()
    gyro = [(c.name, c.kind, c.type, c.unit or None) for c in slot.connectors if c.required]
    return {**COMPONENTS, slot.component: gyro}


def variant_connections() -> list[tuple[str, str, str, str]]:
    """Newt connections plus the slot's (``newt_cosim.slots.contract.ssd_connections``)."""
    from newt_cosim.slots import contract

    return CONNECTIONS + contract.ssd_connections(gyro_slot())


def variant_ssd_text(gyro_source: str = f"resources/{GYRO}.fmu", stand_in_gust: bool = True) -> str:
    """``NewtWithGyro`` SSD.

    Parameters
    ----------
    gyro_source : FMU resource of the GyroStabilizer component (another compatible FMU: only
        this differs)
    stand_in_gust : bind ``resources/gyro_gust.ssv`` (:data:`GYRO_GUST`) to the component; those
        parameters exist only in the stand-in, so a replacement FMU drops this binding and gets
        its disturbance through the slot input ``M_dist``

    The five Newt components carry the same bindings as in :func:`ssd_text`.
    """
    bindings = _bound_set_bindings()
    if stand_in_gust:
        bindings[GYRO] = f"resources/{GYRO_GUST_SSV}"
    return _ssd_text(VARIANT_SSD_NAME,
                     _NEWT_DESCRIPTION + ", with the gyroscopic balancing unit of the gyro slot",
                     variant_components(), variant_connections(), {GYRO: gyro_source}, bindings)


def gyro_gust_ssv_text() -> str:
    """Component-level parameter set of the stand-in's demo gust (names relative to it)."""
    pad = " " * len("<ssv:ParameterSet ")
    lines = [
        f'<ssv:ParameterSet {_xmlns("ssc")}',
        f'{pad}{_xmlns("ssv")}',
        f'{pad}version="1.0" name="gyro_gust">',
        "  <ssv:Parameters>",
    ]
    for key, (value, unit) in GYRO_GUST.items():
        lines.append(f'    <ssv:Parameter name={quoteattr(key)}>'
                     f'<ssv:Real value={quoteattr(_fmt("Real", value))} '
                     f'unit={quoteattr(unit)}/></ssv:Parameter>')
    lines.append("  </ssv:Parameters>")
    lines += _units_xml("ssv", {u for _, u in GYRO_GUST.values()}, "  ")
    lines.append("</ssv:ParameterSet>")
    header = _HEADER.replace("from newt_physics.parameters", "(stand-in demo gust)")
    return header + "\n".join(lines) + "\n"


def generated_files() -> dict[str, str]:
    """``{file name in ssp/: text}`` of everything this module generates."""
    files = {"SystemStructure.ssd": ssd_text()}
    for name in PARAMETER_SET_NAMES:
        files[f"{name}.ssv"] = ssv_text(name)
    for comp in COMPONENTS:
        files[component_ssv_name(comp)] = component_ssv_text(comp)
    files[f"{VARIANT_DIR}/SystemStructure.ssd"] = variant_ssd_text()
    files[f"{VARIANT_DIR}/{GYRO_GUST_SSV}"] = gyro_gust_ssv_text()
    from newt_cosim.ssp import (
        half as ssp_half,  # the half-vehicle variant, built on this module
    )

    files.update(ssp_half.generated_files())
    return files


def write(ssp_dir: Path | None = None) -> list[Path]:
    """Write the generated files into ``ssp_dir`` (default: the checkout's ``ssp/``); return
    their paths."""
    ssp_dir = Path(ssp_dir) if ssp_dir is not None else paths.ssp_dir("writing ssp/")
    ssp_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in generated_files().items():
        path = ssp_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def check(ssp_dir: Path | None = None) -> list[str]:
    """Differences between the files in ``ssp_dir`` (default: the checkout's ``ssp/``) and
    freshly generated ones (empty list = up to date)."""
    ssp_dir = Path(ssp_dir) if ssp_dir is not None else paths.ssp_dir("checking ssp/")
    problems = []
    files = generated_files()
    # a stale per-component file (e.g. of a removed component) would still be packed
    for path in sorted((ssp_dir / BOUND_SET).glob("*.ssv")):
        if f"{BOUND_SET}/{path.name}" not in files:
            problems.append(f"{path}: not generated any more (delete it)")
    for name, text in files.items():
        path = ssp_dir / name
        if not path.exists():
            problems.append(f"{path}: missing (run python -m newt_cosim.ssp.generate)")
            continue
        old = path.read_text(encoding="utf-8")
        if old != text:
            diff = "".join(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                                 f"{path} (committed)", f"{name} (generated)", n=1))
            problems.append(diff)
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m newt_cosim.ssp.generate",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="fail if ssp/ differs from the generated files")
    parser.add_argument("--dir", type=Path, default=None,
                        help="SSP source folder (default: ssp/ of the source checkout)")
    args = parser.parse_args(argv)
    try:
        if args.dir is None:
            args.dir = paths.ssp_dir("python -m newt_cosim.ssp.generate")
    except paths.SourceCheckoutError as exc:
        print(f"error[checkout]: {exc}", file=sys.stderr)
        return 2
    if args.check:
        problems = check(args.dir)
        for p in problems:
            print(p, file=sys.stderr)
        if problems:
            print("ssp/ is out of date: run python -m newt_cosim.ssp.generate", file=sys.stderr)
            return 1
        print(f"{args.dir}: up to date")
        return 0
    for path in write(args.dir):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
