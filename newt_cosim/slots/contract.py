"""Component slots: machine-readable interface contracts for FMUs that other teams deliver.

A slot (``ssp/slots/<name>.json``, described in ``ssp/<name>_slot.md``) fixes what the Newt
system offers a foreign FMU and what it expects back: connector names, causality, type, SI unit,
required/optional, where each input comes from in the system (``source = "Component.connector"``)
and the communication rates. ``newt-cosim check-slot`` (:mod:`newt_cosim.slots.check`) tests a
candidate FMU against it; the SSP generator can take the variant's connections from
:func:`ssd_connections`.

Why JSON and not an SSP signal dictionary (``.ssb``): an SSB carries names, types and units only;
a slot also needs causality, required/optional, the system source of each input, allowed
variabilities and the step-size contract, which SSP 1.0 has no place for.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from orchestrator.units import BASE_UNITS

__all__ = ["SlotError", "Connector", "Slot", "SLOT_DIR", "slot_names", "load_slot",
           "ssd_connections"]

SLOT_DIR = Path(__file__).resolve().parents[2] / "ssp" / "slots"

_KINDS = ("input", "output")
_TYPES = ("Real", "Integer", "Boolean", "String")


class SlotError(ValueError):
    """The slot definition file is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class Connector:
    """One connector of a slot (see ``ssp/slots/*.json``)."""

    name: str
    kind: str            # "input" | "output" (seen from the slot's FMU)
    type: str            # "Real" | "Integer" | "Boolean" | "String"
    unit: str = ""       # SI unit name, Real only ("" = none)
    required: bool = True
    source: str | None = None   # "Component.connector" in the system feeding this input
    start: object = None
    description: str = ""


@dataclass(frozen=True)
class Slot:
    """A parsed slot definition."""

    name: str
    version: str
    title: str
    component: str
    fmi_version: str
    fmi_kind: str
    platform: str
    base_step: float
    typical_fixed_step: float
    max_step: float
    step_must_be_multiple_of_base: bool
    units: Mapping[str, Mapping[str, int]]
    connectors: tuple[Connector, ...]
    variability: Mapping[str, tuple[str, ...]]
    path: Path | None = None
    description: str = ""
    frame: str = ""
    isolation: Mapping[str, object] = field(default_factory=dict)   # how to run a candidate
    by_name: Mapping[str, Connector] = field(default_factory=dict, compare=False, repr=False)

    @property
    def inputs(self) -> list[Connector]:
        return [c for c in self.connectors if c.kind == "input"]

    @property
    def outputs(self) -> list[Connector]:
        return [c for c in self.connectors if c.kind == "output"]

    def connector(self, name: str) -> Connector:
        try:
            return self.by_name[name]
        except KeyError:
            raise KeyError(f"slot '{self.name}' has no connector '{name}'; known: "
                           f"{', '.join(self.by_name)}") from None


def slot_names() -> list[str]:
    """Names of the slots shipped in ``ssp/slots``."""
    return sorted(p.stem for p in SLOT_DIR.glob("*.json"))


def _need(d: Mapping, key: str, where: str, types):
    if key not in d:
        raise SlotError(f"{where}: missing field '{key}'")
    v = d[key]
    if not isinstance(v, types):
        raise SlotError(f"{where}: field '{key}' = {v!r} has the wrong type")
    return v


def _positive(d: Mapping, key: str, where: str) -> float:
    raw = _need(d, key, where, (int, float))
    v = float(raw)
    if isinstance(raw, bool) or not (math.isfinite(v) and v > 0.0):
        raise SlotError(f"{where}: field '{key}' = {v!r} must be a positive number (s)")
    return v


def load_slot(name_or_path: str | Path) -> Slot:
    """Load a slot by name (``gyro`` -> ``ssp/slots/gyro.json``) or from a JSON file path.

    Raises
    ------
    SlotError
        unknown slot name, unreadable file or malformed field (named).
    """
    p = Path(name_or_path)
    if p.suffix.lower() != ".json" and not p.exists():
        p = SLOT_DIR / f"{name_or_path}.json"
        if not p.exists():
            raise SlotError(f"unknown slot '{name_or_path}'; known: "
                            f"{', '.join(slot_names()) or 'none'} "
                            f"(or give the path of a slot .json file)")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SlotError(f"cannot read slot file {p}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise SlotError(f"slot file {p} is not valid JSON: {exc}") from None
    where = str(p)
    if not isinstance(data, dict):
        raise SlotError(f"{where}: top level must be a JSON object")
    rates = _need(data, "rates", where, dict)
    units = _need(data, "units", where, dict)
    for u, exps in units.items():
        if not isinstance(exps, dict) or any(k not in BASE_UNITS or not isinstance(e, int)
                                             for k, e in exps.items()):
            raise SlotError(f"{where}: unit '{u}' must map SI base units {BASE_UNITS} to "
                            f"integer exponents")
    variability = {t: tuple(v) for t, v in _need(data, "variability", where, dict).items()}
    conns = []
    seen = set()
    for i, c in enumerate(_need(data, "connectors", where, list)):
        cw = f"{where}: connectors[{i}]"
        if not isinstance(c, dict):
            raise SlotError(f"{cw} must be an object")
        name = _need(c, "name", cw, str)
        cw = f"{where}: connector '{name}'"
        if name in seen:
            raise SlotError(f"{cw} is defined twice")
        seen.add(name)
        kind = _need(c, "kind", cw, str)
        if kind not in _KINDS:
            raise SlotError(f"{cw}: kind '{kind}' must be one of {_KINDS}")
        vtype = _need(c, "type", cw, str)
        if vtype not in _TYPES:
            raise SlotError(f"{cw}: type '{vtype}' must be one of {_TYPES}")
        unit = c.get("unit", "")
        if vtype == "Real" and unit not in units:
            raise SlotError(f"{cw}: unit '{unit}' is not defined in the slot's 'units'")
        if vtype not in variability:
            raise SlotError(f"{where}: 'variability' has no entry for type {vtype}")
        source = c.get("source")
        if source is not None and (not isinstance(source, str) or source.count(".") != 1):
            raise SlotError(f"{cw}: source {source!r} must be 'Component.connector' or null")
        if kind == "output" and source is not None:
            raise SlotError(f"{cw}: an output has no source")
        conns.append(Connector(name, kind, vtype, unit, bool(c.get("required", True)), source,
                               c.get("start"), str(c.get("description", ""))))
    slot = Slot(
        name=_need(data, "slot", where, str),
        version=str(data.get("slot_version", "")),
        title=str(data.get("title", "")),
        component=_need(data, "component", where, str),
        fmi_version=_need(data, "fmi_version", where, str),
        fmi_kind=_need(data, "fmi_kind", where, str),
        platform=str(data.get("platform", "linux64")),
        base_step=_positive(rates, "base_step", where + ": rates"),
        typical_fixed_step=_positive(rates, "typical_fixed_step", where + ": rates"),
        max_step=_positive(rates, "max_step", where + ": rates"),
        step_must_be_multiple_of_base=bool(rates.get("step_must_be_multiple_of_base", True)),
        units=units,
        connectors=tuple(conns),
        variability=variability,
        path=p,
        description=str(data.get("description", "")),
        frame=str(data.get("frame", "")),
        isolation=_isolation(data.get("isolation", {}), where),
        by_name={c.name: c for c in conns},
    )
    if slot.max_step < slot.base_step:
        raise SlotError(f"{where}: rates: max_step {slot.max_step} < base_step {slot.base_step}")
    return slot


def _isolation(value, where):
    """The slot's advice on isolating a candidate: ``recommended`` (bool), ``call_timeout``
    (s, optional), ``why``."""
    if not isinstance(value, dict):
        raise SlotError(f"{where}: 'isolation' must be an object")
    t = value.get("call_timeout")
    if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float))
                          or not (math.isfinite(t) and t > 0)):
        raise SlotError(f"{where}: isolation.call_timeout {t!r} must be a positive number of s")
    return {"recommended": bool(value.get("recommended", False)), "call_timeout": t,
            "why": str(value.get("why", ""))}


def ssd_connections(slot: Slot, component: str | None = None,
                    mapping: Mapping[str, str] | None = None) -> list[tuple[str, str, str, str]]:
    """SSD connections ``(startElement, startConnector, endElement, endConnector)`` the slot needs.

    One per input with a ``source``, from the system's component to the slot's component.
    ``mapping`` (candidate name -> slot name, as for check-slot) renames the slot side, so an FMU
    with different connector names is wired without changing it.
    """
    comp = component or slot.component
    rename = {s: c for c, s in (mapping or {}).items()}
    out = []
    for c in slot.inputs:
        if c.source:
            elem, conn = c.source.split(".")
            out.append((elem, conn, comp, rename.get(c.name, c.name)))
    return out
