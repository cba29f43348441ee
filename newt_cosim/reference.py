"""Monolithic reference of the Newt system and the co-simulation error table.

The same coupled equations as the five FMUs - TorqueProfile (the manoeuvre's torque table),
RigidLongitudinal, RoadProfile, FrontKinematics (anti-dive load split) and QuarterCar - written
as ONE ODE in the state ``[x, v, y_v, y_u, z_v, z_u]`` and solved with
``scipy.integrate.solve_ivp`` (DOP853) at tight tolerance. Every right-hand side term calls the
``newt_physics`` function the FMU calls; no equation is restated here.

Non-smooth points are integration boundaries, so the integrator never steps across them:
the torque table's knots (time), the road's edges (terminal events on x), the stop at the end
of braking (terminal event on v; the forward-only model then holds v = 0). Inside the road's
extent the step is limited to ``road_max_step`` because the enveloped pothole is a tabulated,
piecewise-linear profile and the tyre may lift off (kinks, no jumps).

:func:`error_table` runs the co-simulation for Jacobi / Gauss-Seidel x extrapolation 0/1/2 at
several macro steps and reports the max error of ``y_v``, the wheel travel and ``v`` against the
reference with the observed convergence order ``log(e(h1)/e(h2)) / log(h1/h2)``.
"""

from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Mapping, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from newt_cosim import scenario as _scenario
from newt_physics import antidive, kinematics, longitudinal, quarter_car, road
from newt_physics.parameters import parameter_set

__all__ = ["Reference", "reference", "error_table", "format_error_table", "ERROR_VARIABLES"]

#: compared variables: (label, co-simulation column, reference key)
ERROR_VARIABLES = (
    ("y_v", "QuarterCar.y_v", "y_v"),
    ("wheel_travel", "QuarterCar.wheel_travel", "wheel_travel"),
    ("v", "RigidLongitudinal.v", "v"),
)


class _Values(Mapping):
    """The states, and the coupled signals computed on first use (all of them at once: a
    Python loop over the output grid, which most callers never need)."""

    def __init__(self, states: dict, signal_names: Sequence[str],
                 signals: Callable[[], dict]):
        self._data = dict(states)
        self._names = tuple(signal_names)
        self._signals = signals

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._data and name in self._names:
            self._data.update(self._signals())
            self._names = ()
        return self._data[name]

    def __iter__(self) -> Iterator[str]:
        yield from self._data
        yield from (n for n in self._names if n not in self._data)

    def __len__(self) -> int:
        return len(set(self._data) | set(self._names))


@dataclass
class Reference:
    """Reference solution on the output grid ``time``; ``values`` name -> array."""

    time: np.ndarray
    values: Mapping
    info: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        return self.values[name]


class _System:
    """The coupled right-hand side, built from a parameter set and scenario values."""

    def __init__(self, params: Mapping[str, float], values: Mapping[str, object], table):
        self.veh = longitudinal.VehicleParams.from_mapping(params)
        self.qc = quarter_car.QuarterCarParams.from_mapping(params)
        self.geom = kinematics.Geometry.from_mapping(params)
        self.N_t0 = float(values["QuarterCar.N_t0"])
        self.lift_off = bool(values["QuarterCar.tyre_lift_off"])
        rp = {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("RoadProfile.")}
        kind = rp.pop("kind", "flat")
        allowed = road.profile_parameters(kind)
        self.road = road.make_profile(kind, **{k: v for k, v in rp.items() if k in allowed})
        self.table = table
        self.x_lo, self.x_hi = -math.inf, math.inf  # current road piece (x clamped into it)

    def road_knots(self) -> list[float]:
        """x positions where y_g may jump or kink: the profile's extent and the pothole edges."""
        prof = self.road
        knots = set()
        if prof.extent is not None:
            knots.update(prof.extent)
        inner = getattr(prof, "profile", prof)  # an envelope wraps the geometric profile
        if isinstance(inner, road.Pothole) and inner is prof:
            knots.update((inner.x_start, inner.x_start + inner.length))
        return sorted(knots)

    def y_g(self, x: float) -> float:
        # evaluate inside the current piece: a step edge is taken exactly at the event
        eps = 1e-9
        return self.road(min(max(x, self.x_lo + eps), self.x_hi - eps))

    def signals(self, t: float, s) -> dict:
        """Every coupled signal at one instant (what the FMUs would output)."""
        x, v, y_v, y_u, z_v, z_u = s
        v = v if v > 0.0 else 0.0  # forward-only model; guards round-off after the stop event
        T_f, T_r = self.table(t)
        lo = longitudinal.outputs(x, v, T_f, T_r, 0.0, self.veh)
        wt = y_v - y_u
        pose = kinematics.solve(self.geom, wt)
        tan_xi = antidive.tan_xi_F(pose, self.geom.yA)
        dN_link, dN_spring, F_v, F_u = antidive.load_split(tan_xi, lo.F_f, lo.dN_f)
        yg = self.y_g(x)
        d = quarter_car.derived_outputs(self.qc, (y_v, y_u, z_v, z_u), (yg, F_v, F_u),
                                        self.lift_off, self.N_t0)
        return {"T_f": T_f, "T_r": T_r, "a": lo.a, "N_f": lo.N_f, "N_r": lo.N_r, "dN_f": lo.dN_f,
                "F_f": lo.F_f, "y_g": yg, "dN_link": dN_link, "dN_spring": dN_spring,
                "F_v": F_v, "F_u": F_u, "a_v": d.a_v, "a_u": d.a_u, "wheel_travel": wt,
                "F_t": d.F_t, "F_w": d.F_w, "F_c": d.F_c, "N_t": d.N_t}

    def rhs(self, t: float, s):
        x, v, y_v, y_u, z_v, z_u = s
        v = v if v > 0.0 else 0.0
        T_f, T_r = self.table(t)
        lo = longitudinal.outputs(x, v, T_f, T_r, 0.0, self.veh)
        pose = kinematics.solve(self.geom, y_v - y_u)
        tan_xi = antidive.tan_xi_F(pose, self.geom.yA)
        _, _, F_v, F_u = antidive.load_split(tan_xi, lo.F_f, lo.dN_f)
        d = quarter_car.derived_outputs(self.qc, (y_v, y_u, z_v, z_u), (self.y_g(x), F_v, F_u),
                                        self.lift_off, self.N_t0)
        return (v, lo.a, z_v, z_u, d.a_v, d.a_u)


def reference(params: Mapping[str, float] | None = None, sc: _scenario.Scenario | None = None,
              stop_time: float | None = None, step: float | None = None,
              overrides: Mapping[str, object] | None = None, rtol: float = 1e-10,
              max_step: float = 0.01, road_max_step: float = 2e-5) -> Reference:
    """Solve the coupled system as one ODE.

    Parameters
    ----------
    params : physics parameter set (default ``parameter_set('baseline')``)
    sc : scenario (default :data:`newt_cosim.scenario.DEFAULT`)
    stop_time, step : end time and output grid spacing, s (default the scenario's)
    overrides : ``{"Component.variable": value}`` replacing scenario values (road, tyre...)
    rtol : relative tolerance; absolute tolerances are scaled per state
    max_step : largest integrator step, s; ``road_max_step`` inside the road's extent

    Returns
    -------
    Reference with ``time`` (0, step, ..., stop_time) and values ``x, v, y_v, y_u, z_v, z_u``
    plus every coupled signal of :meth:`_System.signals`.
    """
    params = parameter_set("baseline") if params is None else params
    sc = _scenario.DEFAULT if sc is None else sc
    stop_time = sc.stop_time if stop_time is None else float(stop_time)
    step = sc.step if step is None else float(step)
    values = dict(sc.component_values(params))
    values.update(overrides or {})
    table = sc.man.table.scaled(float(values["TorqueProfile.torque_scale"]),
                                float(values["TorqueProfile.time_scale"]))
    sysm = _System(params, values, table)
    n = int(round(stop_time / step))
    t_out = step * np.arange(n + 1)
    t_knots = [tk for tk in table.breakpoints() if 0.0 < tk < stop_time] + [stop_time]
    x_knots = sysm.road_knots()
    atol = np.array([1e-9, 1e-11, 1e-12, 1e-12, 1e-10, 1e-10])
    s = np.array([float(values["RigidLongitudinal.x0"]), float(values["RigidLongitudinal.v0"]),
                  0.0, 0.0, 0.0, 0.0])
    states = np.full((n + 1, 6), np.nan)
    t = 0.0
    k = 0  # next output index
    ti = 0  # next torque knot
    n_rhs = 0
    wall0 = _time.perf_counter()
    while t < stop_time:
        j = int(np.searchsorted(x_knots, s[0], side="right"))
        sysm.x_lo = x_knots[j - 1] if j > 0 else -math.inf
        sysm.x_hi = x_knots[j] if j < len(x_knots) else math.inf
        while t_knots[ti] <= t:
            ti += 1
        t_end = t_knots[ti]
        in_road = bool(x_knots) and x_knots[0] <= s[0] < x_knots[-1]
        events, kinds = [], []
        if math.isfinite(sysm.x_hi):
            ev_x = (lambda hi: (lambda tt, y: y[0] - hi))(sysm.x_hi)
            ev_x.terminal, ev_x.direction = True, 1.0
            events.append(ev_x)
            kinds.append("road")
        if s[1] > 0.0:
            def ev_stop(tt, y):
                return y[1]
            ev_stop.terminal, ev_stop.direction = True, -1.0
            events.append(ev_stop)
            kinds.append("stop")
        sol = solve_ivp(sysm.rhs, (t, t_end), s, method="DOP853", rtol=rtol, atol=atol,
                        max_step=road_max_step if in_road else max_step, events=events or None,
                        dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"reference integration failed at t = {t:.6f} s: {sol.message}")
        n_rhs += sol.nfev
        t_new = float(sol.t[-1])
        # outputs in [t, t_new) (and the last point at the very end)
        k_end = int(np.searchsorted(t_out, t_new, side="left"))
        if t_new >= stop_time:
            k_end = n + 1
        if k_end > k:
            states[k:k_end] = sol.sol(np.clip(t_out[k:k_end], t, t_new)).T
            k = k_end
        s = sol.y[:, -1].copy()
        hit = ([kd for kd, te in zip(kinds, sol.t_events or [], strict=True) if te.size]
               if sol.status == 1 else [])
        if "stop" in hit:
            s[1] = 0.0  # stopped: the forward-only model holds it from here
        if "road" in hit:
            s[0] = max(s[0], sysm.x_hi)  # at the knot: the next segment uses the next road piece
        t = t_new
    states[:, 1] = np.maximum(states[:, 1], 0.0)
    vals = {name: states[:, i] for i, name in enumerate(("x", "v", "y_v", "y_u", "z_v", "z_u"))}

    def signals() -> dict:
        sig = {}
        for i in range(n + 1):
            st = states[i]
            j = int(np.searchsorted(x_knots, st[0], side="right"))
            sysm.x_lo = x_knots[j - 1] if j > 0 else -math.inf
            sysm.x_hi = x_knots[j] if j < len(x_knots) else math.inf
            for key, val in sysm.signals(t_out[i], st).items():
                sig.setdefault(key, np.empty(n + 1))[i] = val
        return sig

    info = {"method": "DOP853", "rtol": rtol, "max_step": max_step, "road_max_step": road_max_step,
            "n_rhs": n_rhs, "wall_s": _time.perf_counter() - wall0, "road": repr(sysm.road),
            "tyre_lift_off": sysm.lift_off}
    names = sysm.signals(t_out[0], states[0]).keys()
    return Reference(t_out, _Values(vals, names, signals), info)


def _max_err(res, ref: Reference, column: str, key: str) -> float:
    t = np.asarray(res["time"], dtype=float)
    idx = np.rint(t / (ref.time[1] - ref.time[0])).astype(int)
    on_grid = np.isclose(ref.time[np.clip(idx, 0, len(ref.time) - 1)], t, rtol=0, atol=1e-9)
    ok = (idx >= 0) & (idx < len(ref.time)) & on_grid
    if not ok.all():
        raise ValueError("co-simulation output times are not on the reference grid")
    return float(np.max(np.abs(np.asarray(res[column], dtype=float) - ref.values[key][idx])))


def error_table(ssp_path, steps: Sequence[float] = (0.010, 0.005, 0.002, 0.001),
                algorithms: Sequence[str] = ("jacobi", "gauss-seidel"),
                extrapolations: Sequence[int] = (0, 1, 2), stop_time: float | None = None,
                parameter_set_name: str = "baseline", ref: Reference | None = None,
                overrides: Mapping[str, object] | None = None, progress=None) -> dict:
    """Co-simulation error against the monolithic reference, with observed convergence orders.

    Parameters
    ----------
    ssp_path : the Newt SSP
    steps : macro steps, s (each a multiple of the reference's output grid)
    algorithms, extrapolations : orchestrator settings to compare
    stop_time : s (default the scenario's 30 s)
    parameter_set_name : SSP parameter set / physics set
    ref : a precomputed reference (else computed on the gcd of the steps)
    overrides : ``Component.variable -> value`` applied to both the co-simulation and the reference

    Returns
    -------
    dict with ``rows`` (algorithm, extrapolation, step, wall_s, errors{var}, order{var}) and
    ``reference`` info; JSON-serialisable.
    """
    from orchestrator import simulate

    sc = _scenario.DEFAULT
    stop_time = sc.stop_time if stop_time is None else float(stop_time)
    steps = sorted((float(h) for h in steps), reverse=True)
    params = parameter_set(parameter_set_name)
    if ref is None:  # grid: the largest step dividing all steps (on a 1 us lattice)
        grid = math.gcd(*(int(round(h * 1e6)) for h in steps)) * 1e-6
        ref = reference(params, sc, stop_time=stop_time, step=grid, overrides=overrides)
    grid = float(ref.time[1] - ref.time[0])
    for h in steps:
        if abs(round(h / grid) * grid - h) > 1e-12:
            raise ValueError(f"step {h} s is not a multiple of the reference grid {grid} s")
    ov = [f"{k}={str(v).lower() if isinstance(v, bool) else v}"
          for k, v in (overrides or {}).items()]
    rows = []
    for alg in algorithms:
        for ex in extrapolations:
            prev = None
            for h in steps:
                w0 = _time.perf_counter()
                res = simulate(ssp_path, stop_time=stop_time, step=h, algorithm=alg,
                               extrapolation=ex, parameter_set=parameter_set_name,
                               overrides=ov or None, progress=False,
                               record=[c for _, c, _ in ERROR_VARIABLES])
                wall = _time.perf_counter() - w0
                errs = {lab: _max_err(res, ref, col, key) for lab, col, key in ERROR_VARIABLES}
                order = {}
                if prev is not None:
                    for lab in errs:
                        e1, e2 = prev[1][lab], errs[lab]
                        order[lab] = (math.log(e1 / e2) / math.log(prev[0] / h)
                                      if e1 > 0 and e2 > 0 else math.nan)
                rows.append({"algorithm": alg, "extrapolation": ex, "step": h, "wall_s": wall,
                             "errors": errs, "order": order})
                if progress:
                    progress(rows[-1])
                prev = (h, errs)
    return {"stop_time": stop_time, "parameter_set": parameter_set_name, "rows": rows,
            "reference": ref.info, "variables": [lab for lab, _, _ in ERROR_VARIABLES]}


def format_error_table(table: dict) -> str:
    """Printable table: max |error| per variable and observed order vs the next larger step."""
    labs = table["variables"]
    units = {"y_v": ("mm", 1e3), "wheel_travel": ("mm", 1e3), "v": ("mm/s", 1e3)}
    head = f"{'algorithm':<13} {'ex':>2} {'step':>7} " + " ".join(
        f"{('max|e| ' + lab + ' [' + units[lab][0] + ']'):>26} {'p':>5}" for lab in labs
    ) + f" {'wall':>7}"
    L = [f"Co-simulation error vs monolithic reference (0-{table['stop_time']:g} s, "
         f"parameter set {table['parameter_set']}; p = observed order)", head]
    for r in table["rows"]:
        cells = []
        for lab in labs:
            p = r["order"].get(lab)
            ptxt = "" if p is None or not math.isfinite(p) else f"{p:5.2f}"
            cells.append(f"{units[lab][1] * r['errors'][lab]:26.3e} {ptxt:>5}")
        L.append(f"{r['algorithm']:<13} {r['extrapolation']:>2} {1e3 * r['step']:5.1f}ms "
                 + " ".join(cells) + f" {r['wall_s']:6.1f}s")
    ri = table["reference"]
    L.append(f"reference: solve_ivp {ri['method']} rtol={ri['rtol']:g}, "
             f"max_step {ri['max_step']:g} s "
             f"({ri['road_max_step']:g} s on the road event), {ri['n_rhs']} rhs calls, "
             f"{ri['wall_s']:.1f} s; road {ri['road']}, tyre_lift_off={ri['tyre_lift_off']}")
    return "\n".join(L)


def write_json(table: dict, path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(table, indent=2, allow_nan=True))
    return path
