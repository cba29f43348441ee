"""The study spec: TOML or YAML file -> :class:`Study` (checked; see ``docs/studies.md``)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .errors import StudyError
from .select import parse_select

SAMPLING_METHODS = ("grid", "zip", "lhs")
_SIM_KEYS = {"start_time", "stop_time", "step", "algorithm", "extrapolation", "record",
             "init_tolerance", "init_max_iterations",
             # the error-controlled master (orchestrator.adaptive): checked here, before any run
             "tolerance", "min_step", "max_step", "coupling", "coupling_tolerance",
             "max_iterations", "acceleration",
             # components run in child processes (orchestrator.isolation)
             "isolate", "call_timeout"}
_POSITIVE_SIM_KEYS = ("tolerance", "min_step", "max_step", "coupling_tolerance", "call_timeout")
_STUDY_KEYS = {"name", "application", "system", "parameter_set", "scenario", "pre", "kpis",
               "description"}
_TOP_KEYS = {"study", "simulation", "fixed", "parameters", "sampling", "pre_options", "select"}


def _check_adaptive(sim: dict, file) -> None:
    """The error-controlled master's settings: positive finite numbers, min <= max."""
    for key in _POSITIVE_SIM_KEYS:
        if key in sim:
            v = sim[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise StudyError(f"{key} = {v!r} must be a positive finite number", file,
                                 "simulation")
    if "min_step" in sim and "max_step" in sim and sim["min_step"] > sim["max_step"]:
        raise StudyError(f"min_step = {sim['min_step']!r} is larger than max_step = "
                         f"{sim['max_step']!r}", file, "simulation")
    if ("min_step" in sim or "max_step" in sim) and "tolerance" not in sim:
        raise StudyError("min_step/max_step need a tolerance", file, "simulation")
    iso = sim.get("isolate")
    if iso is not None and not (iso == "all" or (
            isinstance(iso, list) and all(isinstance(n, str) and n for n in iso))):
        raise StudyError(f"isolate = {iso!r} must be \"all\" or a list of component names",
                         file, "simulation")
    if "call_timeout" in sim and not iso:
        raise StudyError("call_timeout needs isolate (an in-process FMU call cannot be "
                         "stopped)", file, "simulation")


@dataclasses.dataclass(frozen=True)
class Axis:
    """One varied parameter: explicit ``values`` and/or LHS bounds ``low``..``high``."""

    name: str
    values: tuple | None = None
    low: float | None = None
    high: float | None = None

    @property
    def numeric(self) -> bool:
        vals = self.values or ()
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


@dataclasses.dataclass
class Study:
    """A parsed study spec (see ``docs/studies.md``)."""

    name: str
    application: str = "generic"
    system: str | None = None
    parameter_set: str | None = None
    scenario: str | None = None
    pre: str | None = None
    pre_options: dict = dataclasses.field(default_factory=dict)
    simulation: dict = dataclasses.field(default_factory=dict)
    fixed: dict = dataclasses.field(default_factory=dict)
    axes: list = dataclasses.field(default_factory=list)
    sampling: str = "grid"
    samples: int | None = None
    seed: int | None = None
    kpis: list = dataclasses.field(default_factory=list)
    description: str = ""
    path: Path | None = None
    select: dict = dataclasses.field(default_factory=dict)   # {"minimize"|"maximize": col,
                                                              #  "where": [(col, op, number)]}

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["path"] = None if self.path is None else str(self.path)
        d["axes"] = [dataclasses.asdict(a) for a in self.axes]
        return d


def _num(x, file, key):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise StudyError(f"{x!r} must be a finite number", file, key)
    return x


def _axis(name, spec, file) -> Axis:
    key = f"parameters.{name}"
    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict):
        raise StudyError(f"must be a list of values or a table (values / start, stop, num / "
                         f"start, stop, step / low, high), not {spec!r}", file, key)
    unknown = set(spec) - {"values", "start", "stop", "num", "step", "low", "high"}
    if unknown:
        raise StudyError(f"unknown keys {sorted(unknown)}", file, key)
    values = None
    if "values" in spec:
        values = tuple(spec["values"])
        if not values:
            raise StudyError("values is empty", file, key)
        for v in values:
            if not isinstance(v, (bool, int, float, str)) or (
                    isinstance(v, float) and not math.isfinite(v)):
                raise StudyError(f"value {v!r} must be a finite number, a boolean or a string",
                                 file, key)
    elif "start" in spec or "stop" in spec:
        a = _num(spec.get("start"), file, key + ".start")
        b = _num(spec.get("stop"), file, key + ".stop")
        if "num" in spec:
            n = spec["num"]
            if not isinstance(n, int) or isinstance(n, bool) or n < 1:
                raise StudyError(f"num = {n!r} must be an integer >= 1", file, key)
            values = tuple(a + (b - a) * i / (n - 1) for i in range(n)) if n > 1 else (a,)
        elif "step" in spec:
            h = _num(spec["step"], file, key + ".step")
            if h == 0 or (b - a) / h < 0:
                raise StudyError(f"step = {h!r} does not lead from {a!r} to {b!r}", file, key)
            n = int(math.floor((b - a) / h + 1e-9)) + 1
            values = tuple(a + i * h for i in range(n))
        else:
            raise StudyError("a range needs num or step", file, key)
    low = high = None
    if "low" in spec or "high" in spec:
        low = _num(spec.get("low"), file, key + ".low")
        high = _num(spec.get("high"), file, key + ".high")
        if not high > low:
            raise StudyError(f"high = {high!r} must be > low = {low!r}", file, key)
    if values is None and low is None:
        raise StudyError("give values, a range (start, stop, num|step) or bounds (low, high)",
                         file, key)
    return Axis(name, values, low, high)


def study_from_dict(d: dict, path=None, default_application: str = "generic") -> Study:
    """Build a :class:`Study` from a parsed TOML or YAML document (``path``: for messages and
    relative ``system`` paths; ``default_application`` when ``[study] application`` is absent)."""
    file = path
    unknown = set(d) - _TOP_KEYS
    if unknown:
        raise StudyError(f"unknown tables/keys {sorted(unknown)} (known: {sorted(_TOP_KEYS)})",
                         file)
    st = d.get("study", {})
    if set(st) - _STUDY_KEYS:
        raise StudyError(f"unknown keys {sorted(set(st) - _STUDY_KEYS)}", file, "study")
    sim = d.get("simulation", {})
    if set(sim) - _SIM_KEYS:
        raise StudyError(f"unknown keys {sorted(set(sim) - _SIM_KEYS)} "
                         f"(known: {sorted(_SIM_KEYS)})", file, "simulation")
    _check_adaptive(sim, file)
    smp = d.get("sampling", {})
    if set(smp) - {"method", "samples", "seed"}:
        raise StudyError(f"unknown keys {sorted(set(smp) - {'method', 'samples', 'seed'})}", file,
                         "sampling")
    method = smp.get("method", "grid")
    if method not in SAMPLING_METHODS:
        raise StudyError(f"method = {method!r} must be one of {SAMPLING_METHODS}", file, "sampling")
    axes = [_axis(k, v, file) for k, v in d.get("parameters", {}).items()]
    if not axes:
        raise StudyError("no varied parameters", file, "parameters")
    kpis = st.get("kpis", [])
    if not isinstance(kpis, list) or not all(isinstance(k, str) for k in kpis):
        raise StudyError(f"kpis = {kpis!r} must be a list of names", file, "study")
    system = st.get("system")
    if system is not None and path is not None and not Path(system).is_absolute():
        system = str((Path(path).parent / system).resolve())
    pset = st.get("parameter_set")
    if pset is not None and path is not None and pset.endswith(".ssv") \
            and not Path(pset).is_absolute():
        pset = str((Path(path).parent / pset).resolve())
    s = Study(name=st.get("name", Path(path).stem if path else "study"),
              application=st.get("application", default_application), system=system,
              parameter_set=pset, scenario=st.get("scenario"), pre=st.get("pre"),
              pre_options=dict(d.get("pre_options", {})), simulation=dict(sim),
              fixed=dict(d.get("fixed", {})), axes=axes, sampling=method,
              samples=smp.get("samples"), seed=smp.get("seed"), kpis=list(kpis),
              description=st.get("description", ""), path=None if path is None else Path(path),
              select=parse_select(d.get("select"), file, kpis, axes))
    if method == "lhs":
        if not isinstance(s.samples, int) or s.samples < 1:
            raise StudyError(f"samples = {s.samples!r} must be an integer >= 1 for lhs", file,
                             "sampling")
        for a in axes:
            if a.low is None:
                raise StudyError("lhs needs low and high", file, f"parameters.{a.name}")
    else:
        for a in axes:
            if a.values is None:
                raise StudyError(f"{method} needs values or a range (low/high is for lhs)", file,
                                 f"parameters.{a.name}")
        if method == "zip" and len({len(a.values) for a in axes}) > 1:
            raise StudyError("zip needs equally long value lists: " + ", ".join(
                f"{a.name}: {len(a.values)}" for a in axes), file, "parameters")
    return s


def _yaml_loader():
    """A safe YAML loader that reads numbers and booleans as TOML (and YAML 1.2) do: ``20e3`` is
    a float (PyYAML's YAML 1.1 makes it a string), only true/false are booleans (not yes/no/
    on/off), and a key given twice is an error (PyYAML keeps the last silently)."""
    import yaml

    bool_tag, float_tag = "tag:yaml.org,2002:bool", "tag:yaml.org,2002:float"

    class SpecLoader(yaml.SafeLoader):
        yaml_implicit_resolvers = {
            k: [(tag, rx) for tag, rx in v if tag not in (bool_tag, float_tag)]
            for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}

        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} is given twice", key_node.start_mark)
                seen.add(key)
            return super().construct_mapping(node, deep)

    SpecLoader.add_implicit_resolver(
        bool_tag, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
    SpecLoader.add_implicit_resolver(float_tag, re.compile(
        r"^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)"
        r"|[-+]?(?:[0-9][0-9_]*)\.[0-9_]*|[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?"
        r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"), list("-+0123456789."))
    return yaml, SpecLoader


def load_study(path, default_application: str = "generic") -> Study:
    """Read and check a study spec: TOML, or YAML for ``.yaml``/``.yml`` files (same tables and
    keys, see docs/studies.md)."""
    path = Path(path)
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            yaml, loader = _yaml_loader()
            with open(path, "rb") as fh:
                try:
                    d = yaml.load(fh, Loader=loader)
                except yaml.YAMLError as exc:
                    raise StudyError(f"invalid YAML: {' '.join(str(exc).split())}", path) from None
            if not isinstance(d, dict):
                raise StudyError("a study spec is a mapping of tables (study, parameters, ...), "
                                 f"not a {type(d).__name__}", path)
        else:
            with open(path, "rb") as fh:
                d = tomllib.load(fh)
    except FileNotFoundError:
        raise StudyError("study spec not found", path) from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"invalid TOML: {exc}", path) from None
    return study_from_dict(d, path, default_application)
