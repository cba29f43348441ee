"""The Newt application of the study engine :mod:`newt_cosim.study`: ``[study] application =
"newt"`` (the name is registered by ``newt_cosim/__init__.py``), the default of
``newt-cosim sweep`` (:func:`add_parser`).

* **Names**: ``vehicle.SYMBOL`` is a physical parameter of ``newt_physics.parameters``
  (``vehicle.h_g``, ``vehicle.m``, ``vehicle.k_w``...), mapped to every FMU parameter it
  reaches, derived ones included (:mod:`newt_cosim.ssp.physics_params`: ``vehicle.h_g`` ->
  ``RigidLongitudinal.h_g`` and ``FrontKinematics.h_g``; ``vehicle.x_g`` ->
  ``RigidLongitudinal.x_g`` and ``QuarterCar.N_t0``).
  ``Component.variable`` sets that one FMU parameter only.
* **Scenarios** (``[study] scenario``): ``full`` (the default scenario: thesis manoeuvre with
  the pothole, 0-30 s), ``braking`` (from 1 s before the brake onset to 0.5 s after the brake
  release) and ``pothole`` (1 s before to 1.5 s after the pothole). A run that starts later than
  t = 0 starts at the forward model's position and speed at that time
  (:func:`newt_physics.manoeuvre.forward_state` with the run's vehicle and torque table).
* **Pre-step** ``optimize-geometry`` (``[study] pre``, or a varied parameter ``pre`` with values
  ``"none"`` / ``"optimize-geometry"``): re-optimise the anti-dive geometry for the run's
  parameters (:func:`newt_cosim.thesis.optimize_geometry.reoptimise`, options from
  ``[pre_options]``: ``start``, ``brake_ratio_mode``, ``method``, ``starts``, ``seed``) and
  simulate with it; its outputs go into the table as ``pre.*`` columns. An infeasible
  optimisation fails the run.
* **KPIs**: :data:`newt_cosim.study_newt.kpis.KPIS` plus the generic expressions of the engine.
"""

from __future__ import annotations

from newt_cosim import scenario as _scenario
from newt_cosim.ssp import generate, physics_params
from newt_cosim.study import cli as study_cli
from newt_cosim.study.application import Application, RunPlan
from newt_cosim.study.errors import StudyError
from newt_cosim.study.expressions import EXPRESSION_FORMS, is_expression
from newt_cosim.study_newt import kpis as _kpis
from newt_physics import longitudinal, manoeuvre
from newt_physics.errors import ParameterError

__all__ = ["NewtApplication", "APPLICATION", "SCENARIOS", "PRE_STEPS", "PreStepError",
           "scenario_times", "add_parser"]

SCENARIOS = ("full", "braking", "pothole")
PRE_STEPS = ("none", "optimize-geometry")
_PRE_OPTIONS = {"start", "brake_ratio_mode", "method", "starts", "seed"}


class PreStepError(RuntimeError):
    """A pre-step failed; ``columns`` keeps what it computed (e.g. the infeasible geometry)."""

    def __init__(self, message, columns=None):
        super().__init__(message)
        self.columns = dict(columns or {})


def scenario_times(name: str | None) -> dict:
    """``{start_time, stop_time}`` of a named scenario (empty for ``full``: the SSD's 0-30 s)."""
    sc = _scenario.DEFAULT
    ev = sc.man.events
    if name in (None, "full"):
        return {}
    if name == "braking":
        return {"start_time": ev["t_brake"] - 1.0, "stop_time": ev["t_release"] + 0.5}
    if name == "pothole":
        t = sc.pothole_time
        return {"start_time": t - 1.0, "stop_time": t + 1.5}
    raise StudyError(f"unknown scenario '{name}' (known: {', '.join(SCENARIOS)})",
                     key="study.scenario")


def _whole_steps(start: float, stop: float, step: float) -> float:
    n = max(1, round((stop - start) / step))
    return start + n * step


def _pre_column(name: str, base) -> tuple[str | None, str]:
    """(unit, description) of an ``optimize-geometry`` output column ``pre.<name>``."""
    from newt_physics import optimisation as _opt

    if name in _opt.DV_NAMES:
        meta = base.meta(name)
        return meta.unit, f"re-optimised {meta.description} (sec. 5.5)"
    fixed = {"objective": ("1", "optimisation objective: ADR range over the travel (eq. 5.53)"),
             "ADR_min": ("1", "least ADR of the re-optimised geometry over the travel"),
             "ADR_max": ("1", "largest ADR of the re-optimised geometry over the travel"),
             "BR_front": ("1", "front brake ratio the ADR curve was optimised for"),
             "success": (None, "the optimiser converged to a feasible geometry")}
    if name in fixed:
        return fixed[name]
    if name.startswith("margin_"):
        con = _opt.evaluate_design(_opt.Geometry.from_mapping(base)).constraints.get(name[7:])
        if con is not None:
            return con.unit, (f"margin of constraint {con.name} (eq. {con.equation}); >= 0 is "
                              f"satisfied")
    return None, ""


class NewtApplication(Application):
    """Derived parameters, scenarios, the geometry pre-step and the Newt KPIs."""

    name = "newt"

    def default_system(self):
        from newt_cosim.run import ensure_ssp

        return str(ensure_ssp())

    # ------------------------------------------------------------------ checks (client side)
    def check(self, study) -> None:
        file = study.path
        scenario_times(study.scenario)
        pres = {study.pre} | {v for a in study.axes if a.name == "pre" for v in (a.values or ())}
        for p in pres - {None}:
            if p not in PRE_STEPS:
                raise StudyError(f"unknown pre-step '{p}' (known: {', '.join(PRE_STEPS)})", file,
                                 "study.pre")
        if set(study.pre_options) - _PRE_OPTIONS:
            raise StudyError(f"unknown options {sorted(set(study.pre_options) - _PRE_OPTIONS)} "
                             f"(known: {sorted(_PRE_OPTIONS)})", file, "pre_options")
        base = physics_params.base_physics(study.parameter_set)
        names = [(a.name, "parameters") for a in study.axes] + [(k, "fixed") for k in study.fixed]
        for name, table in names:
            if name == "pre" and table == "parameters":
                continue
            if name.startswith(physics_params.PHYSICS_PREFIX):
                sym = name[len(physics_params.PHYSICS_PREFIX):]
                if sym not in base:
                    raise StudyError(f"'{name}': '{sym}' is not a physics parameter (known: "
                                     f"{', '.join(sorted(base))})", file, f"{table}.{name}")
                continue
            comp, dot, var = name.partition(".")
            if not dot or comp not in generate.COMPONENTS:
                raise StudyError(f"'{name}' is neither vehicle.SYMBOL nor Component.variable of "
                                 f"{', '.join(generate.COMPONENTS)}", file, f"{table}.{name}")
        for k in study.kpis:
            if self.kpi(k) is None and not is_expression(k):
                raise StudyError(f"unknown KPI '{k}' (Newt KPIs: {', '.join(self.kpi_names())}; "
                                 f"or {EXPRESSION_FORMS})", file, "study.kpis")

    # ------------------------------------------------------------------ one run (worker side)
    def expand(self, run: dict) -> RunPlan:
        pset = run["parameter_set"] or "baseline"
        base = physics_params.base_physics(pset)
        values = {**run["fixed"], **run["params"]}
        pre = values.pop("pre", run["pre"])
        pre = None if pre in (None, "", "none") else pre
        prefix = physics_params.PHYSICS_PREFIX
        physical = [(k, v) for k, v in values.items() if k.startswith(prefix)]
        direct = {k: v for k, v in values.items() if not k.startswith(prefix)}
        ps, changes = physics_params.apply_assignments(base, physical)
        columns = {}
        if pre == "optimize-geometry":
            from newt_cosim.thesis.optimize_geometry import reoptimise

            gs = reoptimise(ps, changes=changes, **run["pre_options"])
            columns = gs.columns()
            if not gs.success:
                raise PreStepError(f"geometry optimisation for h_g = {ps['h_g']!r} m: "
                                   f"{gs.result.message}", columns)
            ps = gs.params
        elif pre is not None:
            raise StudyError(f"unknown pre-step '{pre}' (known: {', '.join(PRE_STEPS)})")
        if pset in generate.PARAMETER_SET_NAMES or pset.endswith(".ssv"):
            parameter_set = pset     # the SSP's own set (or the file) is the base
            overrides = physics_params.changed_component_values(
                base, ps, touched=changes, require_effect=pre is None)
        else:                        # a physics set the SSP does not carry: set everything
            parameter_set = None
            overrides = physics_params.component_values(ps)
        sim = dict(run["simulation"])
        times = scenario_times(run["scenario"])
        for k, v in times.items():
            sim.setdefault(k, v)
        sim.setdefault("step", _scenario.DEFAULT.step)
        if "start_time" in sim and "stop_time" in sim:
            sim["stop_time"] = _whole_steps(sim["start_time"], sim["stop_time"], sim["step"])
        overrides.update(direct)
        t0 = float(sim.get("start_time", 0.0))
        if t0 > 0.0 and not ({"RigidLongitudinal.x0", "RigidLongitudinal.v0"} & set(direct)):
            overrides.update(self._initial_state(ps, overrides, t0))
        return RunPlan(simulate={**sim, "parameter_set": parameter_set, "overrides": overrides},
                       columns=columns, context={"physics": ps})

    @staticmethod
    def _initial_state(ps, overrides, t0) -> dict:
        """Forward-model position and speed at ``t0`` with the run's vehicle and torque table."""
        comp = physics_params.component_values(ps)
        comp.update(overrides)
        if comp.get("TorqueProfile.table_file") != _scenario.TORQUE_TABLE_FILE:
            raise ParameterError("TorqueProfile.table_file", comp.get("TorqueProfile.table_file"),
                                 "a run starting after t = 0 needs the bundled thesis table "
                                 "(its initial state comes from the forward model)")
        table = _scenario.DEFAULT.man.table.scaled(float(comp["TorqueProfile.torque_scale"]),
                                                   float(comp["TorqueProfile.time_scale"]))
        veh = longitudinal.VehicleParams.from_mapping(
            {**ps, **{k.split(".", 1)[1]: float(v) for k, v in comp.items()
                      if k.startswith("RigidLongitudinal.")}})
        x, v = manoeuvre.forward_state(table, veh, t0)
        return {"RigidLongitudinal.x0": float(x), "RigidLongitudinal.v0": float(v)}

    def kpi(self, name: str):
        return _kpis.kpi(name)

    def kpi_names(self) -> list[str]:
        return sorted(_kpis.KPIS)

    def kpi_unit(self, name: str) -> str | None:
        return _kpis.KPI_UNITS.get(name)

    def column_info(self, name: str, variables: dict) -> tuple[str | None, str]:
        """Units and descriptions of ``vehicle.*`` (the physics parameter table), ``pre`` and
        ``pre.*`` (the optimisation's design variables and constraints) and the Newt KPIs (their
        docstrings); the rest as the generic engine."""
        base = physics_params.base_physics(None)
        if name.startswith(physics_params.PHYSICS_PREFIX):
            sym = name[len(physics_params.PHYSICS_PREFIX):]
            if sym in base:
                meta = base.meta(sym)
                return meta.unit, f"{meta.description} (physics parameter {sym})"
        if name == "pre":
            return None, f"pre-step before the co-simulation: {' | '.join(PRE_STEPS)}"
        if name.startswith("pre."):
            return _pre_column(name[4:], base)
        fn = _kpis.kpi(name)
        if fn is not None:
            return self.kpi_unit(name), " ".join((fn.__doc__ or "").split())
        return super().column_info(name, variables)


APPLICATION = NewtApplication()


def add_parser(subparsers) -> None:
    """Register ``newt-cosim sweep``: the study engine's command, with the Newt application
    for specs that name none."""
    study_cli.add_parser(subparsers, default_application="newt")
