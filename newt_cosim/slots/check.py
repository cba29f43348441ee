"""``newt-cosim check-slot FMU --slot gyro [--mapping FILE]``: is a foreign FMU a drop-in?

Reads the candidate's ``modelDescription.xml`` without executing or extracting anything (archive
members and XML checked first, under the master's policy: :mod:`orchestrator.archive`,
:mod:`orchestrator.xmlparse`) and compares it with the slot definition
(:mod:`newt_cosim.slots.contract`):
FMI version, co-simulation support, binary for this platform, every connector's presence,
causality, type, variability, unit (with the conversion factor if the FMU declares a convertible
unit), input start values, and the step-size contract (variable step support, or a fixed
``DefaultExperiment/stepSize`` that is a multiple of the system's base step and not above the
slot's ``max_step``).

Every problem is listed, not only the first. Levels:

* ``MISMATCH`` - the FMU cannot be dropped into the slot as is (exit status 1);
* ``WARNING``  - works, but check it (e.g. no unit declared, extra input left at its start value);
* ``NOTE``     - information (fixed-step FMU needs multi-rate stepping, no state get/set...).

A mapping file (JSON object ``{"candidate name": "slot name", ...}``, keys starting with ``_`` are
comments) renames the candidate's variables; the same renaming goes into the SSD connections
(:func:`newt_cosim.slots.contract.ssd_connections`).
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import sys
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Mapping

import fmpy

from newt_cosim.slots.contract import Slot, SlotError, load_slot
from orchestrator.archive import check_members, read_member
from orchestrator.errors import OrchestratorError
from orchestrator.loader import FMI_VERSIONS, SSP_TYPES, capabilities_of, check_loadable, kind_of
from orchestrator.units import BASE_UNITS
from orchestrator.xmlparse import parse_xml, parse_xml_bytes

__all__ = ["Finding", "CheckReport", "CandidateError", "read_model_description",
           "load_mapping", "check_candidate", "add_parser", "main"]

# Common unit strings a foreign FMU may use without declaring them in UnitDefinitions:
# name -> (SI base exponents, factor, offset); value_SI = factor * value + offset
# (FMI 2.0 sec 2.2.2).
_RPM = 2.0 * math.pi / 60.0
_DEG = math.pi / 180.0
KNOWN_UNITS: dict[str, tuple[dict, float, float]] = {
    "1": ({}, 1.0, 0.0), "-": ({}, 1.0, 0.0),
    "m": ({"m": 1}, 1.0, 0.0), "mm": ({"m": 1}, 1e-3, 0.0), "cm": ({"m": 1}, 1e-2, 0.0),
    "km": ({"m": 1}, 1e3, 0.0),
    "s": ({"s": 1}, 1.0, 0.0), "ms": ({"s": 1}, 1e-3, 0.0),
    "kg": ({"kg": 1}, 1.0, 0.0),
    "m/s": ({"m": 1, "s": -1}, 1.0, 0.0), "km/h": ({"m": 1, "s": -1}, 1 / 3.6, 0.0),
    "mm/s": ({"m": 1, "s": -1}, 1e-3, 0.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0, 0.0), "m/s^2": ({"m": 1, "s": -2}, 1.0, 0.0),
    "rad": ({"rad": 1}, 1.0, 0.0), "deg": ({"rad": 1}, _DEG, 0.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0, 0.0), "deg/s": ({"rad": 1, "s": -1}, _DEG, 0.0),
    "rpm": ({"rad": 1, "s": -1}, _RPM, 0.0), "1/s": ({"s": -1}, 1.0, 0.0),
    "Hz": ({"s": -1}, 1.0, 0.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0, 0.0), "kN": ({"kg": 1, "m": 1, "s": -2}, 1e3, 0.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0), "Nm": ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0),
    "N*m": ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0), "N.m.s": ({"kg": 1, "m": 2, "s": -1}, 1.0, 0.0),
}
# FMI 3.0 names the binary folders by platform tuple (FMI 3.0 sec. 2.5.1.1)
FMI3_PLATFORMS = {"linux64": "x86_64-linux", "win64": "x86_64-windows",
                  "darwin64": "x86_64-darwin", "linux32": "x86-linux", "win32": "x86-windows"}
_SIMULINK_HINTS = {
    "causality": "in Simulink a slot input is a root Inport, a slot output a root Outport "
                 "(not a tunable parameter or an internal signal)",
    "type": "in Simulink set the port's data type (double = Real, int32 = Integer, "
            "boolean = Boolean)",
}


class CandidateError(ValueError):
    """The candidate cannot be read at all (missing file, unsafe or broken archive, bad XML)."""


@dataclass
class Finding:
    level: str      # "mismatch" | "warning" | "note"
    # file, fmi, platform, step, variable, causality, type, variability, unit, start, mapping
    topic: str
    subject: str    # variable name or "" for the FMU as a whole
    message: str

    def line(self) -> str:
        subj = f"'{self.subject}': " if self.subject else ""
        return f"[{self.topic}] {subj}{self.message}"


@dataclass
class CheckReport:
    candidate: str
    slot: str
    slot_file: str
    mapping_file: str | None
    model_name: str = ""
    summary: str = ""
    findings: list[Finding] = field(default_factory=list)

    @property
    def mismatches(self) -> list[Finding]:
        return [f for f in self.findings if f.level == "mismatch"]

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.level == "warning"]

    @property
    def notes(self) -> list[Finding]:
        return [f for f in self.findings if f.level == "note"]

    @property
    def compatible(self) -> bool:
        return not self.mismatches

    def add(self, level, topic, subject, message):
        self.findings.append(Finding(level, topic, subject, message))

    def format(self) -> str:
        lines = [f"check-slot: {self.candidate}",
                 f"  slot     : {self.slot} ({self.slot_file})",
                 f"  mapping  : {self.mapping_file or 'none'}"]
        if self.summary:
            lines.append(f"  candidate: {self.summary}")
        for title, items in (("MISMATCHES", self.mismatches), ("WARNINGS", self.warnings),
                             ("NOTES", self.notes)):
            if items:
                lines.append(f"{title} ({len(items)}):")
                lines += [f"  {i}. {f.line()}" for i, f in enumerate(items, 1)]
        if self.compatible:
            lines.append(f"RESULT: COMPATIBLE with slot '{self.slot}'"
                         + (f" ({len(self.warnings)} warnings)" if self.warnings else ""))
        else:
            lines.append(f"RESULT: NOT COMPATIBLE with slot '{self.slot}' "
                         f"({len(self.mismatches)} mismatches)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["compatible"] = self.compatible
        return d


# ---------------------------------------------------------------------------------- reading
def read_model_description(path: str | Path) -> tuple[object, list[str], str]:
    """Return ``(xml_root, member_names, kind)`` of an .fmu, an unpacked FMU folder or a
    ``modelDescription.xml``; ``kind`` is ``fmu``, ``dir`` or ``xml``.

    The archive and the XML are read under the master's one policy (member checks and limits of
    :mod:`orchestrator.archive`, defusedxml parsing of :mod:`orchestrator.xmlparse`), so what
    check-slot refuses the master refuses too, with the same message.

    Raises
    ------
    CandidateError
        the file is missing, not a zip, has an unsafe member (``..``, absolute path, backslash,
        duplicate, symlink, size or compression-ratio limit), no or a too large
        modelDescription.xml, or XML that is malformed or declares entities.
    """
    p = Path(path)
    if not p.exists():
        raise CandidateError(f"'{p}' does not exist")
    try:
        if p.is_dir():
            md = p / "modelDescription.xml"
            if not md.is_file():
                raise CandidateError(f"folder '{p}' has no modelDescription.xml")
            members = sorted(q.relative_to(p).as_posix() for q in p.rglob("*") if q.is_file())
            return parse_xml(md), members, "dir"
        if p.name == "modelDescription.xml" or p.suffix.lower() == ".xml":
            return parse_xml(p), [], "xml"
        root, members = _read_fmu_archive(p)
        return root, members, "fmu"
    except OrchestratorError as exc:
        raise CandidateError(str(exc)) from None


def _read_fmu_archive(p: Path) -> tuple[object, list[str]]:
    if not zipfile.is_zipfile(p):
        raise CandidateError(f"'{p}' is not a zip archive (an .fmu must be one)")
    try:
        with zipfile.ZipFile(p) as zf:
            names = [info.filename for info in check_members(zf, str(p))]
            try:
                data = read_member(zf, "modelDescription.xml", str(p))
            except KeyError:
                more = " ..." if len(names) > 8 else ""
                raise CandidateError(f"'{p}' has no modelDescription.xml at the archive root "
                                     f"(members: {', '.join(names[:8])}{more})") from None
    except zipfile.BadZipFile as exc:
        raise CandidateError(f"'{p}': broken zip archive: {exc}") from None
    return parse_xml_bytes(data, f"{p}!modelDescription.xml"), names


def load_mapping(path: str | Path | None) -> dict[str, str]:
    """Read a mapping file ``{"candidate name": "slot name"}``; raise CandidateError if bad."""
    if path is None:
        return {}
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise CandidateError(f"cannot read mapping file '{p}': {exc}") from None
    except json.JSONDecodeError as exc:
        raise CandidateError(f"mapping file '{p}' is not valid JSON: {exc}") from None
    if isinstance(data, dict) and isinstance(data.get("map"), dict):
        data = data["map"]
    if not isinstance(data, dict):
        raise CandidateError(f"mapping file '{p}' must be a JSON object "
                             "{\"candidate name\": \"slot name\", ...}")
    out = {}
    for k, v in data.items():
        if k.startswith("_"):
            continue
        if not isinstance(v, str):
            raise CandidateError(f"mapping file '{p}': value of '{k}' must be a slot connector "
                                 f"name, got {v!r}")
        out[k] = v
    return out


@dataclass
class _Var:
    name: str
    causality: str
    variability: str
    type: str
    unit: str
    start: str | None
    declared_unit: bool


def _variables(root, report: CheckReport) -> dict[str, _Var]:
    simple = {}
    td = root.find("TypeDefinitions")
    if td is not None:
        for st in td.findall("SimpleType"):
            for child in st:
                simple[st.get("name")] = child.get("unit", "")
        for st in td:                    # FMI 3.0: <Float64Type name=... unit=...>
            if st.tag != "SimpleType":
                simple[st.get("name")] = st.get("unit", "")
    out: dict[str, _Var] = {}
    mv = root.find("ModelVariables")
    if mv is None:
        report.add("mismatch", "fmi", "", "modelDescription.xml has no ModelVariables")
        return out
    if root.get("fmiVersion") == "3.0":
        return _variables3(mv, simple, report)
    for sv in mv.findall("ScalarVariable"):
        name = sv.get("name", "")
        children = [c for c in sv
                    if c.tag in ("Real", "Integer", "Boolean", "String", "Enumeration")]
        if not children:
            report.add("mismatch", "fmi", name, "ScalarVariable without a type element")
            continue
        t = children[0]
        unit = t.get("unit")
        declared = unit is not None
        if unit is None and t.get("declaredType") in simple:
            unit = simple[t.get("declaredType")]
            declared = bool(unit)
        if name in out:
            report.add("mismatch", "fmi", name,
                       "variable name defined twice in modelDescription.xml")
        out[name] = _Var(name, sv.get("causality", "local"), sv.get("variability", "continuous"),
                         t.tag, unit or "", t.get("start"), declared)
    return out


def _variables3(mv, simple: dict, report: CheckReport) -> dict[str, _Var]:
    """FMI 3.0 variables (one element per variable, its FMI type as the tag), each with its
    SSP 1.0 connector type (``Real`` for Float32/Float64, ``Integer`` for Int8..UInt64)."""
    out: dict[str, _Var] = {}
    for el in mv:
        name = el.get("name", "")
        if el.tag not in SSP_TYPES:
            continue                         # clocks etc.: refused by the kind check
        unit = el.get("unit")
        declared = unit is not None
        if unit is None and el.get("declaredType") in simple:
            unit = simple[el.get("declaredType")]
            declared = bool(unit)
        if name in out:
            report.add("mismatch", "fmi", name,
                       "variable name defined twice in modelDescription.xml")
        start = el.get("start")
        if start is None and el.find("Start") is not None:      # String, Binary
            start = el.find("Start").get("value")
        out[name] = _Var(name, el.get("causality", "local"), el.get("variability", "continuous"),
                         SSP_TYPES[el.tag], unit or "", start, declared)
    return out


def _unit_definitions(root) -> dict[str, tuple[dict, float, float]]:
    defs = {}
    ud = root.find("UnitDefinitions")
    if ud is None:
        return defs
    for u in ud.findall("Unit"):
        bu = u.find("BaseUnit")
        if bu is None:
            continue
        try:
            exps = {k: int(bu.get(k)) for k in BASE_UNITS if bu.get(k) not in (None, "0")}
            defs[u.get("name", "")] = (exps, float(bu.get("factor", "1")),
                                       float(bu.get("offset", "0")))
        except ValueError:
            continue
    return defs


def _fmt_exps(e: Mapping[str, int]) -> str:
    return ".".join(f"{k}^{v}" if v != 1 else k for k, v in sorted(e.items())) or "1"


# ---------------------------------------------------------------------------------- checks
def check_candidate(path: str | Path, slot: Slot | str = "gyro",
                    mapping: Mapping[str, str] | None = None, mapping_file: str | None = None,
                    allow_unit_conversion: bool = False) -> CheckReport:
    """Check candidate FMU ``path`` against ``slot``; never raises for a bad candidate.

    ``mapping`` renames candidate variables to slot connectors (candidate -> slot). Convertible
    units (same dimension, factor/offset != 1/0) are mismatches unless ``allow_unit_conversion``
    (then warnings): the SSD connection must then carry the conversion.
    """
    if not isinstance(slot, Slot):
        slot = load_slot(slot)
    report = CheckReport(str(path), slot.name, str(slot.path), mapping_file)
    try:
        root, members, kind = read_model_description(path)
    except CandidateError as exc:
        report.add("mismatch", "file", "", str(exc))
        return report
    if root.tag != "fmiModelDescription":
        report.add("mismatch", "fmi", "",
                   f"root element is <{root.tag}>, not <fmiModelDescription>")
        return report
    version = root.get("fmiVersion", "")
    report.model_name = root.get("modelName", "")
    cs = root.find("CoSimulation")
    me = root.find("ModelExchange")
    kinds = [k for k, e in (("CoSimulation", cs), ("ModelExchange", me)) if e is not None]
    report.summary = (f"model '{report.model_name}', FMI {version or '?'}, "
                      f"{' + '.join(kinds) or 'no interface'}, generated by "
                      f"'{root.get('generationTool', '?')}'")
    caps = _capabilities(path, root, version, report)
    if caps is not None:
        iface = cs if caps.kind.endswith("-cs") else me
        _check_interface(iface, root, members, kind, slot, report, caps)
    variables = _variables(root, report)
    _check_variables(variables, _unit_definitions(root), slot, dict(mapping or {}), report,
                     allow_unit_conversion)
    if slot.isolation.get("recommended") and caps is not None:   # any kind can be isolated
        t = slot.isolation.get("call_timeout")
        report.add("note", "isolation", "", f"run it isolated: --isolate {slot.component}"
                   + (f" --call-timeout {t:g}" if t else "") + " (or the SSD annotation "
                   "org.orchestrator.isolation): a crash or hang of the FMU then ends the run "
                   "with a clear error, results kept")
    return report


def _capabilities(path, root, version, report: CheckReport):
    """The candidate's :class:`orchestrator.component.Capabilities`, by the master's own rules
    (:mod:`orchestrator.loader`), or None after a mismatch: the kind of component the master
    can run decides, not the FMI version."""
    if version not in FMI_VERSIONS:
        report.add("mismatch", "fmi", "", f"fmiVersion is '{version}': the master runs FMI "
                   f"{' and '.join(FMI_VERSIONS)} FMUs (export as FMI 2.0 or 3.0)")
        return None
    if version == "3.0" and root.get("instantiationToken") is None:
        report.add("mismatch", "fmi", "", "fmiVersion is '3.0' but there is no "
                   "instantiationToken (an FMI 2.0 model description labelled 3.0?)")
        return None
    try:
        md = fmpy.read_model_description(str(path), validate=False)
        check_loadable(md, str(path), report.slot)
    except OrchestratorError as exc:
        report.add("mismatch", "fmi", exc.variable or "", exc.message)
        return None
    except Exception as exc:   # noqa: BLE001 - any parse problem is one clear finding
        report.add("mismatch", "fmi", "", f"modelDescription.xml cannot be read: {exc}")
        return None
    if kind_of(md) is None:
        report.add("mismatch", "fmi", "", "neither a co-simulation nor a Model Exchange FMU")
        return None
    return capabilities_of(md)


def _check_interface(cs, root, members, kind, slot: Slot, report: CheckReport, caps):
    tag = cs.tag
    mid = cs.get("modelIdentifier", "")
    if not mid:
        report.add("mismatch", "fmi", "", f"{tag} element has no modelIdentifier")
    if kind in ("fmu", "dir") and mid:
        platform = slot.platform if not caps.kind.startswith("fmi3") \
            else FMI3_PLATFORMS.get(slot.platform, slot.platform)
        binary = f"binaries/{platform}/{mid}.so"
        if binary not in members:
            found = sorted({m.split("/")[1] for m in members
                            if m.startswith("binaries/") and m.count("/") >= 2})
            has_src = any(m.startswith("sources/") for m in members)
            hint = (" The FMU ships sources/: compile them for linux64 "
                    "(e.g. fmpy.util.compile_platform_binary)." if has_src
                    else " Export on Linux, or include the generated C sources in the FMU.")
            report.add("mismatch", "platform", "", f"no binary '{binary}' for this platform "
                       f"(binaries found: {', '.join(found) or 'none'}).{hint}")
    elif kind == "xml":
        report.add("note", "platform", "",
                   "only a modelDescription.xml was given: binaries not checked")
    if cs.get("needsExecutionTool", "false") == "true":
        report.add("warning", "fmi", "", "needsExecutionTool = true: the FMU needs an installed "
                   "tool (Python for PythonFMU, MATLAB for a Simulink 'tool-coupling' export) at "
                   "run time")
    report.add("note", "fmi", "", f"component kind {caps.kind}"
               + ("" if caps.c_entry_points else
                  " (stepped by the master's Python loops, not its C kernels)"))
    variable = caps.variable_step
    de = root.find("DefaultExperiment")
    step_txt = de.get("stepSize") if de is not None else None
    step = None
    if step_txt is not None:
        try:
            step = float(step_txt)
        except ValueError:
            report.add("mismatch", "step", "",
                       f"DefaultExperiment stepSize = '{step_txt}' is not a number")
    base = slot.base_step
    if variable:
        report.add("note", "step", "", f"accepts variable communication steps: steps with the "
                   f"system's base step {base:g} s")
    else:
        if step is None:
            report.add("mismatch", "step", "", "canHandleVariableCommunicationStepSize = false "
                       "but no DefaultExperiment stepSize: the master cannot know the fixed step "
                       "the FMU was generated for (Simulink writes the fixed-step size there)")
        elif not (math.isfinite(step) and step > 0.0):
            report.add("mismatch", "step", "", f"DefaultExperiment stepSize = {step!r} must be > 0")
        else:
            k = step / base
            if slot.step_must_be_multiple_of_base and abs(k - round(k)) > 1e-9 * max(1.0, k):
                report.add("mismatch", "step", "", f"fixed step {step:g} s is not an integer "
                           f"multiple of the system's base step {base:g} s (ratio {k:.6g}); "
                           f"choose e.g. {max(1, round(k)) * base:g} s in the Simulink solver "
                           f"settings")
            if step > slot.max_step * (1 + 1e-12):
                report.add("mismatch", "step", "", f"fixed step {step:g} s exceeds the slot's "
                           f"max_step {slot.max_step:g} s (balance control needs >= "
                           f"{1 / slot.max_step:g} Hz)")
            if abs(k - round(k)) <= 1e-9 * max(1.0, k) and step <= slot.max_step * (1 + 1e-12):
                report.add("note", "step", "", f"fixed-step FMU ({step:g} s = {round(k)} x base "
                           f"step {base:g} s): needs the master's multi-rate stepping (one doStep "
                           f"every {round(k)} base steps, inputs held)")
    if not caps.rollback:
        report.add("note", "fmi", "", "canGetAndSetFMUstate = false: no rollback/step retry "
                   "(optional for the slot; the non-iterative master does not need it)")


def _check_variables(variables: dict, units: dict, slot: Slot, mapping: dict, report: CheckReport,
                     allow_conv: bool):
    # mapping sanity
    targets = {}
    for cand, target in mapping.items():
        if cand not in variables:
            close = difflib.get_close_matches(cand, variables, n=3)
            report.add("mismatch", "mapping", cand, "the mapping file names this variable but "
                       "the FMU has none by that name"
                       + (f" (close: {', '.join(close)})" if close else ""))
        if target not in slot.by_name:
            report.add("mismatch", "mapping", cand, f"maps to '{target}', which is not a "
                       f"connector of slot '{slot.name}' (connectors: {', '.join(slot.by_name)})")
        if target in targets:
            report.add("mismatch", "mapping", cand, f"maps to '{target}', already mapped from "
                       f"'{targets[target]}'")
        targets.setdefault(target, cand)
    slot_of = {}          # candidate name -> slot name
    for name in variables:
        if name in mapping:
            slot_of[name] = mapping[name]
        elif name in slot.by_name and name not in targets:
            slot_of[name] = name
    cand_of = {s: c for c, s in slot_of.items()}
    unmapped = [n for n in variables if n not in slot_of]

    for c in slot.connectors:
        label = f"slot {c.kind} {c.type}{' [' + c.unit + ']' if c.unit else ''}"
        if c.name not in cand_of:
            if c.required:
                close = _suggest(c, unmapped, variables, units, slot)
                report.add("mismatch", "variable", c.name, f"missing ({label}, required"
                           f"{', from ' + c.source if c.source else ''})"
                           + (f"; could be: {', '.join(close)} (map it with --mapping)"
                              if close else ""))
            else:
                report.add("note", "variable", c.name, f"optional {label} not provided")
            continue
        v = variables[cand_of[c.name]]
        subj = c.name if v.name == c.name else f"{c.name}' <- '{v.name}"
        if v.causality != c.kind:
            report.add("mismatch", "causality", subj, f"causality is '{v.causality}', the slot "
                       f"needs '{c.kind}'; {_SIMULINK_HINTS['causality']}")
        if v.type != c.type:
            report.add("mismatch", "type", subj, f"type is {v.type}, the slot needs {c.type}; "
                       f"{_SIMULINK_HINTS['type']}")
        allowed = slot.variability.get(c.type, ())
        if v.variability not in allowed and v.causality == c.kind:
            report.add("mismatch", "variability", subj, f"variability is '{v.variability}', "
                       f"the slot accepts {', '.join(allowed)} for a {c.type} {c.kind}")
        if c.kind == "input" and v.causality == "input" and v.start is None:
            report.add("warning", "start", subj, "input without a start value (FMI 2.0 requires "
                       "one); it is undefined until connected")
        if c.type == "Real" and v.type == "Real":
            _check_unit(c, v, subj, units, slot, report, allow_conv)
    for name in unmapped:
        v = variables[name]
        if v.causality == "input":
            report.add("warning", "variable", name, f"input not offered by slot '{slot.name}': "
                       f"it stays at its start value "
                       f"{v.start if v.start is not None else '(none)'}")


def _dimension(unit: str, units: dict):
    if unit in units:
        return units[unit][0]
    if unit in KNOWN_UNITS:
        return KNOWN_UNITS[unit][0]
    return None


def _suggest(c, unmapped: list, variables: dict, units: dict, slot: Slot) -> list[str]:
    """Unmapped candidate variables that could be connector ``c``: similar name first, then
    those with the same causality, type and physical dimension."""
    names = difflib.get_close_matches(c.name, unmapped, n=3, cutoff=0.5)
    want = slot.units.get(c.unit) if c.type == "Real" else None
    for n in unmapped:
        v = variables[n]
        if n in names or v.causality != c.kind or v.type != c.type:
            continue
        if c.type == "Real" and v.unit and _dimension(v.unit, units) != want:
            continue
        names.append(n)
    return names[:4]


def _check_unit(c, v: _Var, subj: str, units: dict, slot: Slot, report: CheckReport,
                allow_conv: bool):
    want = slot.units[c.unit]
    if not v.declared_unit or v.unit == "":
        if want:
            report.add("warning", "unit", subj, f"no unit declared; the slot expects '{c.unit}': "
                       f"make sure the signal is in {c.unit} (set the port unit in Simulink to "
                       f"export it)")
        return
    if v.unit in units:
        exps, factor, offset = units[v.unit]
        src = "UnitDefinitions"
    elif v.unit in KNOWN_UNITS:
        exps, factor, offset = KNOWN_UNITS[v.unit]
        src = "common units"
    else:
        report.add("mismatch", "unit", subj, f"unit '{v.unit}' is neither declared in the FMU's "
                   f"UnitDefinitions nor a known unit; the slot needs '{c.unit}'")
        return
    if dict(exps) != dict(want):
        report.add("mismatch", "unit", subj, f"unit '{v.unit}' ({_fmt_exps(exps)}) has another "
                   f"dimension than the slot's '{c.unit}' ({_fmt_exps(want)})")
        return
    if abs(factor - 1.0) > 1e-12 or offset != 0.0:
        # FMI: value_SI = factor * value + offset. Towards the FMU (input) the inverse applies.
        if c.kind == "output":
            conv = f"slot value = {factor:.9g} * FMU value" + (f" + {offset:.9g}" if offset else "")
        else:
            conv = (f"FMU value = slot value / {factor:.9g}"
                    + (f" - {offset / factor:.9g}" if offset else ""))
        report.add("warning" if allow_conv else "mismatch", "unit", subj,
                   f"unit '{v.unit}' (from {src}) converts to the slot's '{c.unit}': {conv}. The "
                   f"SSD connection needs an ssc:LinearTransformation (factor/offset), or "
                   f"re-export in {c.unit}"
                   + ("" if allow_conv else " (--allow-unit-conversion accepts it)"))
    elif v.unit != c.unit:
        report.add("note", "unit", subj,
                   f"unit '{v.unit}' is the slot's '{c.unit}' under another name")


# ---------------------------------------------------------------------------------- CLI
def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``check-slot`` on a ``newt-cosim`` subparsers object."""
    p = subparsers.add_parser(
        "check-slot", help="check a foreign FMU against a component slot (e.g. the gyro model)",
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("fmu", help="candidate .fmu, unpacked FMU folder or modelDescription.xml")
    p.add_argument("--slot", default="gyro",
                   help="slot name (ssp/slots/NAME.json) or slot .json path [gyro]")
    p.add_argument("--mapping", metavar="FILE", help="JSON {\"candidate name\": \"slot name\"}")
    p.add_argument("--allow-unit-conversion", action="store_true",
                   help="accept convertible units (same dimension, other factor) as warnings")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    try:
        slot = load_slot(args.slot)
    except SlotError as exc:
        print(f"check-slot: {exc}", file=sys.stderr)
        return 1
    try:
        mapping = load_mapping(args.mapping)
    except CandidateError as exc:
        report = CheckReport(args.fmu, slot.name, str(slot.path), args.mapping)
        report.add("mismatch", "mapping", "", str(exc))
    else:
        report = check_candidate(args.fmu, slot, mapping, args.mapping, args.allow_unit_conversion)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(report.format())
    return 0 if report.compatible else 1


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(prog="check_slot")
    add_parser(_parser.add_subparsers(dest="command", required=True))
    _a = _parser.parse_args(["check-slot", *sys.argv[1:]])
    sys.exit(_a.func(_a))
