"""Design studies: parameter sweeps of an SSP system on Dask (``newt-cosim sweep SPEC --out DIR``).

The engine is generic (any SSP): it reads a TOML or YAML study spec, samples the varied
parameters (list, range, full grid, zipped lists or a seeded Latin hypercube), keys every run by
a hash of its inputs, runs the co-simulations on Dask worker processes (a ``LocalCluster``
with one thread per worker by default: pythonfmu FMUs share their process's interpreter; or an
existing cluster, ``--scheduler tcp://host:port``), computes the KPIs in the worker and
collects one table row per run. Everything application-specific (derived parameters, named scenarios, pre-steps, named
KPIs) comes from an *application* (:class:`Application`; the Newt one is
:mod:`newt_cosim.study_newt`). Spec format, KPIs and examples: ``docs/studies.md``.

Output folder::

    DIR/study.json        the resolved spec and the run list (keys, parameters)
    DIR/runs.jsonl        journal, one JSON row per finished run (resume reads it)
    DIR/results.csv       one row per run: parameters, pre-step columns, KPIs, status, error,
    DIR/results.parquet   notes, wall time, worker (fields: unit/description metadata)
    DIR/columns.csv       unit and description of every column
    DIR/runs/KEY/         full run folders (--keep-runs)
    DIR/plots/*.png       KPI vs parameter (1-D), heat maps (2-D grids)

A failing run is recorded with its error and does not stop the sweep; rerunning the study skips
runs whose key is already in the journal (``--retry-failed`` reruns failed ones).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import importlib
import itertools
import json
import math
import operator
import os
import platform
import re
import sys
import tempfile
import time
from pathlib import Path

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["StudyError", "ClusterError", "KPIUnavailable", "Axis", "Study", "RunPlan",
           "Application",
           "GenericApplication", "load_study", "study_from_dict", "sample", "run_key",
           "run_tasks", "execute_run", "run_study", "StudyResult", "read_table", "write_table",
           "generic_kpi", "select_run", "format_selection", "add_parser", "sweep_main",
           "APPLICATIONS"]

#: short names of applications -> module exposing ``APPLICATION``
APPLICATIONS = {"newt": "newt_cosim.study_newt", "generic": "newt_cosim.sweep"}
SAMPLING_METHODS = ("grid", "zip", "lhs")
STATUS_OK, STATUS_FAILED, STATUS_CRASHED = "ok", "failed", "crashed"
_SIM_KEYS = {"start_time", "stop_time", "step", "algorithm", "extrapolation", "record",
             "init_tolerance", "init_max_iterations"}
_STUDY_KEYS = {"name", "application", "system", "parameter_set", "scenario", "pre", "kpis",
               "description"}
_TOP_KEYS = {"study", "simulation", "fixed", "parameters", "sampling", "pre_options", "select"}


class StudyError(ValueError):
    """A bad study spec: names the file, the key and the value."""

    def __init__(self, message: str, file=None, key: str | None = None):
        self.file, self.key = file, key
        where = f"{file}: " if file else ""
        where += f"[{key}] " if key else ""
        super().__init__(where + message)


class ClusterError(RuntimeError):
    """The Dask cluster cannot be reached or started; names the scheduler address."""


class KPIUnavailable(Exception):
    """A KPI cannot be computed for this run (e.g. the vehicle never stopped): the table gets
    NaN and the reason goes into the row's ``notes``."""


# ------------------------------------------------------------------------------------ spec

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
            if not isinstance(v, (bool, int, float, str)) or (isinstance(v, float) and not math.isfinite(v)):
                raise StudyError(f"value {v!r} must be a finite number, a boolean or a string",
                                 file, key)
    elif "start" in spec or "stop" in spec:
        a, b = _num(spec.get("start"), file, key + ".start"), _num(spec.get("stop"), file, key + ".stop")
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
        low, high = _num(spec.get("low"), file, key + ".low"), _num(spec.get("high"), file, key + ".high")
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
        raise StudyError(f"unknown tables/keys {sorted(unknown)} (known: {sorted(_TOP_KEYS)})", file)
    st = d.get("study", {})
    if set(st) - _STUDY_KEYS:
        raise StudyError(f"unknown keys {sorted(set(st) - _STUDY_KEYS)}", file, "study")
    sim = d.get("simulation", {})
    if set(sim) - _SIM_KEYS:
        raise StudyError(f"unknown keys {sorted(set(sim) - _SIM_KEYS)} (known: {sorted(_SIM_KEYS)})",
                         file, "simulation")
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
              select=_parse_select(d.get("select"), file, kpis, axes))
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


_WHERE = re.compile(r"^\s*(\S+?)\s*(<=|>=|==|!=|<|>)\s*"
                    r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*$")
_OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt,
        "==": operator.eq, "!=": operator.ne}


def _parse_select(sel, file, kpis, axes) -> dict:
    """``[select]``: ``minimize`` or ``maximize`` = a KPI/parameter column, optional ``where`` =
    ["column <op> number", ...] with <op> in <= >= < > == !=. Returns {} if absent."""
    if sel is None:
        return {}
    if not isinstance(sel, dict) or set(sel) - {"minimize", "maximize", "where"}:
        raise StudyError("keys are minimize or maximize, and where", file, "select")
    goals = [k for k in ("minimize", "maximize") if k in sel]
    if len(goals) != 1:
        raise StudyError("give exactly one of minimize / maximize", file, "select")
    known = set(kpis) | {a.name for a in axes}

    def column(name, key):
        if not isinstance(name, str) or not (name in known or name.startswith("pre.")):
            raise StudyError(f"{name!r} is not a KPI or varied parameter of this study (known: "
                             f"{', '.join(sorted(known))}, pre.*)", file, key)
        return name

    goal = goals[0]
    out = {goal: column(sel[goal], f"select.{goal}"), "where": []}
    where = sel.get("where", [])
    if isinstance(where, str):
        where = [where]
    if not isinstance(where, list):
        raise StudyError(f"where = {where!r} must be a list of 'column <op> number'", file,
                         "select.where")
    for w in where:
        m = _WHERE.match(w) if isinstance(w, str) else None
        if m is None:
            raise StudyError(f"{w!r} is not 'column <op> number' (<op>: <= >= < > == !=)", file,
                             "select.where")
        out["where"].append((column(m.group(1), "select.where"), m.group(2), float(m.group(3))))
    return out


def select_run(study: Study, rows: list[dict]) -> dict:
    """The best ok run under ``study.select``: least (or largest) objective among the runs whose
    objective and constraint columns are finite numbers that meet every ``where``.

    Returns ``{goal, objective, where, candidates, runs, best}``; ``best`` is None when no run
    qualifies (then ``reason`` says why), else ``{run, key, value, parameters}``."""
    sel = study.select
    goal = "minimize" if "minimize" in sel else "maximize"
    obj = sel[goal]

    def num(r, c):
        v = r.get(c)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) \
            and math.isfinite(v) else None

    ok = [r for r in rows if r.get("status") == STATUS_OK and num(r, obj) is not None]
    cand = [r for r in ok if all(num(r, c) is not None and _OPS[op](num(r, c), x)
                                 for c, op, x in sel["where"])]
    out = {"goal": goal, "objective": obj,
           "where": [f"{c} {op} {x!r}" for c, op, x in sel["where"]],
           "runs": len(rows), "candidates": len(cand), "best": None}
    if not cand:
        out["reason"] = (f"none of the {len(ok)} ok runs with a value of {obj} meets "
                         + " and ".join(out["where"]) if ok else f"no ok run has a value of {obj}")
        return out
    best = (min if goal == "minimize" else max)(cand, key=lambda r: num(r, obj))
    out["best"] = {"run": best["run"], "key": best["key"], "value": num(best, obj),
                   "parameters": {a.name: best.get(a.name) for a in study.axes}}
    return out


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


def sample(study: Study) -> list[dict]:
    """The runs' varied values, ``[{axis name: value}, ...]`` in a fixed order.

    grid: full factorial, first axis slowest; zip: i-th values together; lhs: ``samples``
    points of a Latin hypercube (scipy.stats.qmc, ``seed``) scaled to low..high.
    """
    names = [a.name for a in study.axes]
    if study.sampling == "grid":
        return [dict(zip(names, combo)) for combo in itertools.product(*(a.values for a in study.axes))]
    if study.sampling == "zip":
        return [dict(zip(names, combo)) for combo in zip(*(a.values for a in study.axes))]
    from scipy.stats import qmc

    u = qmc.LatinHypercube(d=len(study.axes), seed=study.seed).random(study.samples)
    return [{a.name: float(a.low + u[i, j] * (a.high - a.low)) for j, a in enumerate(study.axes)}
            for i in range(study.samples)]


# ------------------------------------------------------------------------------------ keys

def _sha256_file(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def format_selection(sel: dict) -> str:
    """One line for :func:`select_run`'s answer."""
    cond = f" with {' and '.join(sel['where'])}" if sel["where"] else ""
    head = f"{sel['goal']} {sel['objective']}{cond}: "
    b = sel["best"]
    if b is None:
        return head + sel["reason"]
    params = ", ".join(f"{k} = {v}" for k, v in b["parameters"].items())
    unit = f" {sel['unit']}" if sel.get("unit") else ""
    return (head + f"run {b['run']} ({params}), {sel['objective']} = {b['value']:.6g}{unit}; "
            f"{sel['candidates']} of {sel['runs']} runs qualify")


def run_inputs(study: Study, params: dict, system_sha256: str, pset_sha256: str | None) -> dict:
    """Everything that determines one run's results (hashed into its key)."""
    return {"application": study.application, "system_sha256": system_sha256,
            "parameter_set": study.parameter_set, "parameter_set_sha256": pset_sha256,
            "scenario": study.scenario, "pre": study.pre, "pre_options": study.pre_options,
            "simulation": study.simulation, "fixed": study.fixed, "params": params}


def run_key(inputs: dict) -> str:
    """16 hex digits of the SHA-256 of the canonical JSON of a run's inputs (floats by repr)."""
    return hashlib.sha256(_canonical(inputs).encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------ applications

@dataclasses.dataclass
class RunPlan:
    """What an application makes of one run: ``simulate`` keyword arguments, extra table
    columns (pre-step outputs) and a context handed to its KPI functions."""

    simulate: dict
    columns: dict = dataclasses.field(default_factory=dict)
    context: dict = dataclasses.field(default_factory=dict)


class Application:
    """Hooks of an application (subclass and expose an instance as ``APPLICATION``).

    ``expand`` runs in the worker (pre-steps are parallel too). The generic behaviour: every
    varied/fixed name is a ``Component.variable`` override, no scenarios, no pre-steps, only
    expression KPIs (:func:`generic_kpi`).
    """

    name = "generic"

    def default_system(self):
        return None

    def check(self, study: Study) -> None:
        """Raise :class:`StudyError` for spec entries the application cannot handle."""
        if study.scenario is not None:
            raise StudyError(f"application '{self.name}' has no scenarios", study.path, "study")
        if study.pre is not None or any(a.name == "pre" for a in study.axes):
            raise StudyError(f"application '{self.name}' has no pre-steps", study.path, "study")
        for k in study.kpis:
            if self.kpi(k) is None and not _KPI_EXPR.match(k):
                raise StudyError(f"unknown KPI '{k}' (expressions: max|min|ptp|mean|absmax|"
                                 f"initial|final(C.v[, t0, t1]))", study.path, "study.kpis")

    def expand(self, run: dict) -> RunPlan:
        sim = {k: v for k, v in run["simulation"].items()}
        overrides = {**run["fixed"], **run["params"]}
        return RunPlan(simulate={**sim, "parameter_set": run["parameter_set"],
                                 "overrides": overrides})

    def kpi(self, name: str):
        """The KPI function ``f(result, context) -> float`` called ``name``, or None."""
        return None

    def kpi_names(self) -> list[str]:
        return []

    def kpi_unit(self, name: str) -> str | None:
        """SI unit of KPI ``name`` for tables and plot axes, or None if unknown."""
        return None

    def column_info(self, name: str, variables: dict) -> tuple[str | None, str]:
        """``(unit, description)`` of a results-table column: a varied or fixed parameter
        ``Component.variable``, a KPI or a pre-step column. ``variables``: the system's
        :func:`orchestrator.simulation.describe_variables` (empty if it could not be read).
        The generic answer knows SSP variables and KPI expressions."""
        var = variables.get(name)
        if var is not None:
            return var["unit"], var["description"]
        m = _KPI_EXPR.match(name)
        if m:
            fn, target, t0, t1 = m.groups()
            var = variables.get(target, {})
            where = f" for {t0} s <= t <= {t1} s" if t0 is not None else " over the run"
            desc = f"{_KPI_WORDS[fn]} of {target}{where}"
            if var.get("description"):
                desc += f" ({var['description']})"
            return var.get("unit"), desc
        return self.kpi_unit(name), ""


GenericApplication = Application
APPLICATION = Application()


def load_application(name: str) -> Application:
    """``'newt'``, ``'generic'`` or ``'package.module'`` (exposing ``APPLICATION``)."""
    modname = APPLICATIONS.get(name, name)
    try:
        mod = importlib.import_module(modname)
    except ImportError as exc:
        raise StudyError(f"application '{name}' cannot be imported: {exc}", key="study") from None
    app = getattr(mod, "APPLICATION", None)
    if app is None:
        raise StudyError(f"module '{modname}' has no APPLICATION", key="study")
    return app


# ------------------------------------------------------------------------------------ KPIs

_KPI_EXPR = re.compile(r"^\s*(max|min|ptp|mean|absmax|initial|final)\(\s*([^,()\s]+)\s*"
                       r"(?:,\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*)?\)\s*$")


_KPI_WORDS = {"max": "maximum", "min": "minimum", "ptp": "max - min", "mean": "mean of the samples",
              "absmax": "largest |value|", "initial": "first sample", "final": "last sample"}


def generic_kpi(expr: str, res) -> float:
    """``fn(C.v)`` or ``fn(C.v, t0, t1)`` over the recorded samples (t0 <= time <= t1);
    fn in max, min, ptp, mean, absmax, initial, final."""
    import numpy as np

    m = _KPI_EXPR.match(expr)
    if not m:
        raise KPIUnavailable(f"'{expr}' is not a KPI expression")
    fn, name, t0, t1 = m.groups()
    y = np.asarray(res[name], dtype=float)
    if t0 is not None:
        t = np.asarray(res["time"])
        y = y[(t >= float(t0)) & (t <= float(t1))]
    if y.size == 0:
        raise KPIUnavailable(f"{expr}: no samples in the window")
    return float({"max": np.max, "min": np.min, "ptp": np.ptp, "mean": np.mean,
                  "absmax": lambda a: np.max(np.abs(a)), "initial": lambda a: a[0],
                  "final": lambda a: a[-1]}[fn](y))


# ------------------------------------------------------------------------------------ worker

_SSP_CACHE: dict[str, str] = {}
# this process's extracted SSP/FMU folders, reused by every run of a study (created by the
# first run, removed by close_worker_cache at the end of the study)
_EXTRACTION: list = []


def _extraction_cache():
    from orchestrator import ExtractionCache

    if not _EXTRACTION or _EXTRACTION[0].closed:
        _EXTRACTION[:] = [ExtractionCache()]
    return _EXTRACTION[0]


def close_worker_cache() -> int:
    """Delete this process's extracted folders (Dask ``client.run`` at the end of a study);
    returns how many runs reused them."""
    if not _EXTRACTION:
        return 0
    cache = _EXTRACTION.pop()
    cache.close()
    return cache.reuses


def _local_system(task, data):
    """Path of the SSP on this worker: the task's path, or the scattered bytes cached once."""
    if data is None:
        return task["system"]
    sha = task["system_sha256"]
    path = _SSP_CACHE.get(sha)
    if path is None or not os.path.exists(path):
        path = os.path.join(tempfile.gettempdir(), f"newt-sweep-{sha[:16]}.ssp")
        if not os.path.exists(path) or _sha256_file(path) != sha:
            tmp = path + f".{os.getpid()}"
            with open(tmp, "wb") as fh:
                fh.write(data)
            os.replace(tmp, path)
        _SSP_CACHE[sha] = path
    return path


def execute_run(task: dict, system_data: bytes | None = None) -> dict:
    """Run one co-simulation and its KPIs; never raises (errors go into the row).

    ``task``: ``application``, ``system`` (path), ``system_sha256``, ``run`` (parameter_set,
    scenario, pre, pre_options, simulation, fixed, params), ``kpis``, ``key``, ``index``,
    ``run_dir`` (None unless --keep-runs). ``system_data``: the SSP bytes for workers that do
    not share the client's file system.
    """
    import logging

    from orchestrator import simulate

    t0 = time.perf_counter()
    row = {"run": task["index"], "key": task["key"], **task["run"]["params"], "status": STATUS_OK,
           "error": "", "notes": "", "worker": f"{platform.node()}:{os.getpid()}"}
    kpis = {k: math.nan for k in task["kpis"]}
    logging.getLogger("orchestrator").setLevel(logging.CRITICAL)  # errors go into the row
    try:
        app = load_application(task["application"])
        plan = app.expand(task["run"])
        row.update({f"pre.{k}": v for k, v in plan.columns.items()})
        res = simulate(_local_system(task, system_data), progress=False, raise_on_failure=False,
                       out_dir=task.get("run_dir"), cache=_extraction_cache(), **plan.simulate)
        if res.status != "ok":
            f = res.manifest.get("failure") or {}
            row["status"] = STATUS_FAILED
            row["error"] = f"{f.get('type', 'error')}: {f.get('message', res.status)}"
        else:
            ctx = {**plan.context, "parameters": {k: v["value"] for k, v in
                                                  res.manifest["parameters"].items()},
                   "run": task["run"]}
            notes = []
            for name in task["kpis"]:
                fn = app.kpi(name)
                try:
                    kpis[name] = float(fn(res, ctx) if fn is not None else generic_kpi(name, res))
                except KPIUnavailable as exc:
                    notes.append(f"{name}: {exc}")
            row["notes"] = "; ".join(notes)
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, not the end of the sweep
        row.update({f"pre.{k}": v for k, v in (getattr(exc, "columns", None) or {}).items()})
        row["status"] = STATUS_FAILED
        row["error"] = f"{type(exc).__name__}: {exc}"
    row.update(kpis)
    row["wall_time_s"] = round(time.perf_counter() - t0, 6)
    return row


# ------------------------------------------------------------------------------------ dispatch

#: Dask settings for the LocalCluster's workers. A run is one long CPU-bound task in the
#: worker's compute thread; every wake-up of the worker's other threads takes the GIL from it.
#: Nobody reads the statistical profiler (a 10 ms stack sampler) or the 500 ms system monitor
#: during a sweep, and a 20 ms event-loop tick is far finer than needed for tasks of
#: 0.1-10 s. Measured on the 2-core machine: runs 4-7 % faster in the worker
#: (benchmarks/bench_sweep.py). Memory monitoring and heartbeats keep their defaults.
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.tick.interval": "500ms",
}


def _local_cluster(n_workers: int):
    import logging

    import dask
    from dask.distributed import LocalCluster

    # ":0": the scheduler's HTTP server (and dashboard, if bokeh is installed) on a free port;
    # None would still bind 8787 and warn when two sweeps run on one machine
    with dask.config.set(WORKER_CONFIG):   # the nannies hand this config to their workers
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0", silence_logs=logging.ERROR)


def warm_up(application: str) -> str:
    """Import the orchestrator and the application in a worker (Dask ``client.run``), so the
    first run of every worker does not pay the imports inside the sweep; returns the pid."""
    import orchestrator  # noqa: F401

    load_application(application)
    return f"{platform.node()}:{os.getpid()}"


def _connect(scheduler: str, timeout: float):
    from dask.distributed import Client

    try:
        return Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"cannot connect to the Dask scheduler at {scheduler} within "
                           f"{timeout:g} s ({exc}); is 'dask scheduler' running there and the "
                           f"port reachable?") from None
    except (ValueError, TypeError) as exc:
        raise ClusterError(f"bad Dask scheduler address {scheduler!r} ({exc}); expected "
                           f"tcp://host:port") from None


def run_tasks(tasks: list[dict], on_result, scheduler: str | None = None,
              max_workers: int | None = None, serial: bool = False, client=None,
              progress: bool = True, connect_timeout: float = 30.0) -> dict:
    """Execute ``tasks`` with :func:`execute_run` and pass each row to ``on_result``.

    ``serial``: in this process, one after the other. Otherwise a Dask ``client`` (given), a
    scheduler address, or a new LocalCluster of ``max_workers`` (default: CPU count) worker
    processes with one thread each. A worker that dies (e.g. a segfault in an FMU) gives a
    ``crashed`` row after Dask's retries. Returns timing info: ``cluster_start_s`` (cluster
    started or connected, workers warmed up by :func:`warm_up`), ``run_s``, ``workers``.

    Raises
    ------
    ClusterError
        The scheduler cannot be reached within ``connect_timeout`` s, its address is malformed,
        it has no workers, or the LocalCluster cannot start. No run has started then.
    """
    info = {"cluster_start_s": 0.0, "run_s": 0.0, "workers": 1}
    bar = None
    try:
        if serial:
            bar = _bar(len(tasks), progress)
            t = time.perf_counter()
            try:
                for task in tasks:
                    on_result(execute_run(task))
                    bar and bar.update(1)
            finally:
                close_worker_cache()
            info["run_s"] = time.perf_counter() - t
            return info
        from dask.distributed import Client, as_completed

        t = time.perf_counter()
        own_cluster = cluster = None
        if client is None:
            if scheduler:
                client = _connect(scheduler, connect_timeout)
            else:
                n = max_workers or os.cpu_count() or 1
                try:
                    own_cluster = cluster = _local_cluster(n)
                except Exception as exc:  # noqa: BLE001 - spawn/port failures of all kinds
                    raise ClusterError(f"cannot start a LocalCluster of {n} workers: "
                                       f"{type(exc).__name__}: {exc}") from None
                client = Client(cluster)
        own_client = own_cluster is not None or scheduler is not None
        try:
            remote = scheduler is not None
            if remote and tasks and not client.scheduler_info().get("workers"):
                try:    # a scheduler without workers would hold the tasks forever
                    client.wait_for_workers(1, timeout=connect_timeout)
                except (TimeoutError, OSError):
                    raise ClusterError(f"the Dask scheduler at {scheduler} has no workers "
                                       f"(waited {connect_timeout:g} s); start some with "
                                       f"'dask worker {scheduler} --nthreads 1'") from None
            info["workers"] = len(client.scheduler_info().get("workers", {}))
            if tasks:   # best effort: an import error shows up in every run's row anyway
                try:
                    client.run(warm_up, tasks[0]["application"])
                except Exception:  # noqa: BLE001
                    pass
            info["cluster_start_s"] = time.perf_counter() - t
            bar = _bar(len(tasks), progress)     # after the cluster is there
            t = time.perf_counter()
            data = None
            if remote and tasks:   # workers may not see our files: ship the SSP once
                with open(tasks[0]["system"], "rb") as fh:
                    data = client.scatter(fh.read(), broadcast=True)
            limit = max_workers if (remote and max_workers) else len(tasks)
            pending = iter(tasks)
            by_future = {}

            def submit(task):
                fut = client.submit(execute_run, task, data, pure=False, key=f"run-{task['key']}")
                by_future[fut.key] = task
                return fut

            ac = as_completed([submit(tk) for tk in itertools.islice(pending, limit)])
            for fut in ac:
                task = by_future.pop(fut.key)
                try:
                    row = fut.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker and friends
                    row = {"run": task["index"], "key": task["key"], **task["run"]["params"],
                           "status": STATUS_CRASHED, "error": f"{type(exc).__name__}: {exc}",
                           "notes": "", "worker": "", "wall_time_s": math.nan,
                           **{k: math.nan for k in task["kpis"]}}
                on_result(row)
                bar and bar.update(1)
                nxt = next(pending, None)
                if nxt is not None:
                    ac.add(submit(nxt))
            info["run_s"] = time.perf_counter() - t
        finally:
            try:   # the workers' extracted folders; best effort (a worker may be gone)
                client.run(close_worker_cache)
            except Exception:  # noqa: BLE001
                pass
            if own_client:
                client.close()
            if own_cluster is not None:
                own_cluster.close()
        return info
    finally:
        if bar:
            bar.close()


def _bar(total, progress):
    if not progress or total == 0:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, unit="run", desc="sweep", dynamic_ncols=True)


# ------------------------------------------------------------------------------------ table

def _columns(study: Study, rows: list[dict]) -> list[str]:
    head = ["run", "key"] + [a.name for a in study.axes]
    pre = sorted({k for r in rows for k in r if k.startswith("pre.")})
    tail = ["status", "error", "notes", "wall_time_s", "worker"]
    return head + pre + list(study.kpis) + tail


#: the engine's own columns: (unit, description)
ENGINE_COLUMNS = {
    "run": (None, "run index, in the order of the study's sampling"),
    "key": (None, "run key: 16 hex digits of the SHA-256 of everything that determines the run"),
    "status": (None, "ok | failed (error recorded) | crashed (the worker process died)"),
    "error": (None, "why the run failed"),
    "notes": (None, "why a KPI is NaN (it does not apply to this run)"),
    "wall_time_s": ("s", "wall time of the run (pre-step, co-simulation, KPIs) in its worker"),
    "worker": (None, "host:pid of the process that ran it"),
}


def describe_columns(study: Study, cols: list[str], app: Application | None = None) -> dict:
    """``{column: {"unit": str, "description": str}}`` for the results table ("" if unknown).

    Parameters and KPI expressions get the unit and description of the SSP variable they name,
    read once from the system's model descriptions; the application adds its own names."""
    app = app or load_application(study.application)
    try:
        from orchestrator.simulation import check_system

        variables = check_system(_resolve_system(study, app))["variables"]
    except Exception:  # noqa: BLE001 - metadata must not fail a finished sweep
        variables = {}
    out = {}
    for c in cols:
        unit, desc = ENGINE_COLUMNS.get(c) or app.column_info(c, variables)
        out[c] = {"unit": unit or "", "description": desc or ""}
    return out


def write_table(study: Study, rows: list[dict], out_dir,
                columns: dict | None = None) -> tuple[Path, Path]:
    """Write ``results.csv`` and ``results.parquet`` (one row per run, spec order) and
    ``columns.csv`` (name, unit, description of every column; also the Parquet fields'
    ``unit``/``description`` metadata). ``columns``: :func:`describe_columns` (computed if
    None)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out_dir = Path(out_dir)
    cols = _columns(study, rows)
    info = columns if columns is not None else describe_columns(study, cols)
    info = {c: info.get(c, {"unit": "", "description": ""}) for c in cols}
    csv_path, pq_path = out_dir / "results.csv", out_dir / "results.parquet"
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([_csv_cell(r.get(c)) for c in cols])
    with open(out_dir / "columns.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["column", "unit", "description"])
        for c in cols:
            w.writerow([c, info[c]["unit"], info[c]["description"]])
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        if any(isinstance(v, str) for v in vals) and not all(
                v is None or isinstance(v, str) for v in vals):
            vals = [None if v is None else str(v) for v in vals]   # mixed column -> text
        data[c] = vals
    table = pa.table(data)
    schema = pa.schema([f.with_metadata({"unit": info[f.name]["unit"],
                                         "description": info[f.name]["description"]})
                        for f in table.schema])
    pq.write_table(table.cast(schema), pq_path)
    return csv_path, pq_path


def _csv_cell(v):
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if v != v else repr(v))
    return "" if v is None else v


def read_table(out_dir) -> list[dict]:
    """Rows of ``results.parquet`` as dicts."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out_dir) / "results.parquet").to_pylist()


def _read_journal(path: Path) -> dict[str, dict]:
    done = {}
    if path.is_file():
        with open(path) as fh:
            for line in fh:
                line = line.strip()
                if not line:
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue   # a line cut by a crash: that run reruns
                done[row["key"]] = row
    return done


def _json_row(row: dict) -> str:
    return json.dumps({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                       for k, v in row.items()}, sort_keys=True)


def _from_json_row(row: dict, kpis) -> dict:
    return {k: (math.nan if v is None and (k in kpis or k == "wall_time_s") else v)
            for k, v in row.items()}


# ------------------------------------------------------------------------------------ study

@dataclasses.dataclass
class StudyResult:
    """Outcome of :func:`run_study`: ``rows`` in spec order, how many ran/were skipped, paths."""

    study: Study
    rows: list
    executed: int
    skipped: int
    out_dir: Path
    csv: Path
    parquet: Path
    timing: dict
    plots: list = dataclasses.field(default_factory=list)
    selection: dict | None = None      # select_run() when the spec has [select]

    @property
    def failed(self) -> list:
        return [r for r in self.rows if r["status"] != STATUS_OK]


def _resolve_system(study: Study, app: Application) -> Path:
    system = study.system or app.default_system()
    if system is None:
        raise StudyError("no system: set [study] system = 'path/to/system.ssp'", study.path, "study")
    p = Path(system)
    if not p.exists():
        raise StudyError(f"system '{system}' not found", study.path, "study.system")
    return p


def plan_runs(study: Study, out_dir=None, keep_runs: bool = False) -> list[dict]:
    """The tasks of a study (one per sample), keyed; checks the spec against the application."""
    app = load_application(study.application)
    app.check(study)
    system = _resolve_system(study, app)
    sha = _sha256_file(system) if system.is_file() else hashlib.sha256(
        str(system.resolve()).encode()).hexdigest()
    pset = study.parameter_set
    pset_sha = _sha256_file(pset) if pset and Path(pset).is_file() else None
    tasks, seen = [], {}
    for i, params in enumerate(sample(study)):
        run = {"parameter_set": pset, "scenario": study.scenario, "pre": study.pre,
               "pre_options": study.pre_options, "simulation": study.simulation,
               "fixed": study.fixed, "params": params}
        key = run_key(run_inputs(study, params, sha, pset_sha))
        if key in seen:
            raise StudyError(f"runs {seen[key]} and {i} have identical inputs {params}", study.path,
                             "parameters")
        seen[key] = i
        tasks.append({"application": study.application, "system": str(system),
                      "system_sha256": sha, "run": run, "kpis": list(study.kpis), "key": key,
                      "index": i,
                      "run_dir": str(Path(out_dir) / "runs" / key) if keep_runs and out_dir else None})
    return tasks


def run_study(study: Study, out_dir, scheduler: str | None = None, max_workers: int | None = None,
              keep_runs: bool = False, serial: bool = False, retry_failed: bool = False,
              progress: bool = True, plots: bool = True, client=None,
              connect_timeout: float = 30.0) -> StudyResult:
    """Run (or resume) a study into ``out_dir``; see the module docstring for the layout."""
    out_dir = Path(out_dir)
    tasks = plan_runs(study, out_dir, keep_runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "study.json").write_text(json.dumps(
        {"study": study.as_dict(), "runs": [{"run": t["index"], "key": t["key"],
                                             "params": t["run"]["params"]} for t in tasks]},
        indent=2, sort_keys=True, default=str))
    journal = out_dir / "runs.jsonl"
    done = _read_journal(journal)

    def finished(task):
        row = done.get(task["key"])
        if row is None or not all(k in row for k in task["kpis"]):
            return False
        if keep_runs and row["status"] == STATUS_OK and not (out_dir / "runs" / task["key"]).is_dir():
            return False
        return row["status"] == STATUS_OK or (row["status"] == STATUS_FAILED and not retry_failed)

    todo = [t for t in tasks if not finished(t)]
    with open(journal, "a") as fh:
        def on_result(row):
            done[row["key"]] = json.loads(_json_row(row))
            fh.write(_json_row(row) + "\n")
            fh.flush()

        timing = run_tasks(todo, on_result, scheduler=scheduler, max_workers=max_workers,
                           serial=serial, client=client, progress=progress,
                           connect_timeout=connect_timeout) if todo else {}
    rows = []
    for t in tasks:
        r = _from_json_row(done[t["key"]], t["kpis"])
        r["run"] = t["index"]
        rows.append(r)
    columns = describe_columns(study, _columns(study, rows))
    csv_path, pq_path = write_table(study, rows, out_dir, columns)
    res = StudyResult(study, rows, len(todo), len(tasks) - len(todo), out_dir, csv_path, pq_path,
                      timing)
    if study.select:
        res.selection = select_run(study, rows)
        res.selection["unit"] = columns.get(res.selection["objective"], {}).get("unit", "")
        (out_dir / "selection.json").write_text(json.dumps(res.selection, indent=2, default=str))
    if plots:
        from newt_cosim import study_plots

        units = {k: v["unit"] for k, v in columns.items() if v["unit"]}
        res.plots = study_plots.plot_study(study, rows, out_dir / "plots", units=units)
    return res


# ------------------------------------------------------------------------------------ CLI

def sweep_main(args) -> int:
    """``newt-cosim sweep SPEC --out DIR``: exit 0 all runs ok, 1 some failed, 2 bad spec,
    3 the Dask cluster cannot be reached or started."""
    try:
        study = load_study(args.spec, args.default_application)
        if args.application:
            study.application = args.application
        t = time.perf_counter()
        res = run_study(study, args.out, scheduler=args.scheduler, max_workers=args.max_workers,
                        keep_runs=args.keep_runs, serial=args.serial,
                        retry_failed=args.retry_failed, progress=not args.quiet,
                        plots=not args.no_plots, connect_timeout=args.connect_timeout)
    except (StudyError, ValueError) as exc:
        print(f"error[{type(exc).__name__}]: {exc}", file=sys.stderr)
        return 2
    except ClusterError as exc:
        print(f"error[ClusterError]: {exc} (finished runs are kept in {args.out}/runs.jsonl)",
              file=sys.stderr)
        return 3
    wall = time.perf_counter() - t
    if not args.quiet:
        print(f"{study.name}: {len(res.rows)} runs ({res.executed} run, {res.skipped} already "
              f"done), {len(res.failed)} not ok, {wall:.1f} s")
        for r in res.failed:
            print(f"  run {r['run']} {r['key']} {r['status']}: {r['error']}")
        if res.selection is not None:
            print(format_selection(res.selection))
        print(f"table: {res.csv} , {res.parquet}")
        for p in res.plots:
            print(f"plot: {p}")
    return 1 if res.failed else 0


def add_parser(subparsers, default_application: str = "newt") -> None:
    """Register ``sweep`` (``newt_cosim.cli`` SUBCOMMAND_MODULES entry ``sweep``)."""
    p = subparsers.add_parser(
        "sweep", help="run a design study (parameter sweep) on Dask",
        description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", help="study spec (TOML, or YAML for .yaml/.yml), see docs/studies.md")
    p.add_argument("--out", required=True, metavar="DIR", help="study folder (resumable)")
    p.add_argument("--scheduler", default=None, metavar="tcp://host:port",
                   help="use an existing Dask cluster instead of a LocalCluster")
    p.add_argument("--connect-timeout", type=float, default=30.0, metavar="S",
                   help="with --scheduler: seconds to wait for the scheduler and its first "
                        "worker (default 30)")
    p.add_argument("--max-workers", type=int, default=None, metavar="N",
                   help="LocalCluster worker processes (default: CPU count); with --scheduler: "
                        "at most N runs in flight")
    p.add_argument("--serial", action="store_true", help="no Dask: run in this process")
    p.add_argument("--keep-runs", action="store_true", help="keep every run folder in DIR/runs/")
    p.add_argument("--retry-failed", action="store_true", help="rerun failed runs on resume")
    p.add_argument("--application", default=None,
                   help="override [study] application (newt, generic, or a module)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=sweep_main, default_application=default_application)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m newt_cosim.sweep")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
