"""Geometry optimisation of the front linkage (thesis sec. 5.5, eq. 5.53-5.59, Table 5.7).

Problem (as stated in the thesis): design variables ``DV = [L1, L2, L3, L4, phi, y0]``
(eq. 5.54) inside the Table 5.7 bounds; minimise ``f = max(ADR) - min(ADR)`` over the wheel
travel (eq. 5.53) subject to

* ``ADR_min <= min(ADR)`` and ``max(ADR) <= ADR_max`` (eq. 5.55, 5.56),
* ``max(gamma) <= gamma_max`` (eq. 5.57),
* ``max(Ax) - min(Ax) <= dWT_x`` (eq. 5.58),
* ``max(gamma) - min(gamma) <= dgamma_max`` (eq. 5.59),

plus, here, closure of the linkage over the whole travel with a small margin (``closure_margin``,
default 1 mm): the thesis's Matlab has no such guard; a geometry that cannot close has no ADR.

max/min are not differentiable where the arg-max changes, so the solver works on the smooth
epigraph form: auxiliary ``t_min <= ADR_i <= t_max`` (and the same for ``Ax_i`` and ``gamma_i``)
for every travel sample i, objective ``t_max - t_min``, and the limits become bounds on the
auxiliaries. This is exactly equivalent at any feasible point and gives the solver honest
gradients. Gradients of the kinematics are forward differences of the vectorised sweep.

Thesis numbers this module reproduces (see tests/physics/test_optimisation.py and the report):
appendix I used ``BR_front = 0.623`` (1 - eps_id with eps_id = 0.377; not 0.625), and the
fmincon interior-point run started from Table 5.7 with ``L2`` moved off its lower bound to
0.1725 m. fmincon stopped on its step-size tolerance at f = 0.21902 with no constraint active:
not a stationary point; a converged solver from the same start continues to a lower f.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
from scipy import optimize

from . import parameters as _par
from .antidive import _tan_xi_unchecked, adr_curve
from .errors import GeometryError, ParameterError, check_finite, check_positive
from .kinematics import Geometry, closure_margin, ride_height_pose, sweep, to_global

__all__ = [
    "DV_NAMES",
    "BR_FRONT_APPENDIX_I",
    "Limits",
    "ConstraintValue",
    "DesignEvaluation",
    "OptimisationResult",
    "evaluate_design",
    "optimise_geometry",
    "multi_start",
    "table_5_7_start",
    "appendix_i_start",
]

DV_NAMES = ("L1", "L2", "L3", "L4", "phi", "y0s")

#: Front brake ratio that reproduces appendix I (iteration 0 and the final f): 1 - 0.377.
#: eq. 5.49 with mu_t = 25/30 gives eps_id = 0.37693 (printed 0.375 in eq. 5.52).
BR_FRONT_APPENDIX_I = _par.OPTIMISATION["BR_front"]

_OPT = _par.OPTIMISATION


@dataclass(frozen=True)
class Limits:
    """Nonlinear constraint limits (Table 5.7), SI."""

    ADR_min: float = _OPT["ADR_min"]
    ADR_max: float = _OPT["ADR_max"]
    gamma_max: float = _OPT["gamma_max"]
    dWT_x: float = _OPT["dWT_x"]
    dgamma_max: float = _OPT["dgamma_max"]
    closure_margin: float = 1e-3

    def __post_init__(self):
        for name in ("ADR_min", "ADR_max", "gamma_max"):
            check_finite(name, getattr(self, name))
        check_positive("dWT_x", self.dWT_x, "m")
        check_positive("dgamma_max", self.dgamma_max, "rad")
        check_positive("closure_margin", self.closure_margin, "m", allow_zero=True)
        if self.ADR_max <= self.ADR_min:
            raise ParameterError("ADR_max", self.ADR_max, f"must be > ADR_min = {self.ADR_min}")


@dataclass(frozen=True)
class ConstraintValue:
    """One constraint ``value <= limit`` (or ``>=`` for ADR_min); ``margin >= 0`` = satisfied."""

    name: str
    equation: str
    value: float
    limit: float
    margin: float
    unit: str

    @property
    def satisfied(self) -> bool:
        return self.margin >= -1e-9

    def active(self, tol: float) -> bool:
        return abs(self.margin) <= tol


@dataclass(frozen=True)
class DesignEvaluation:
    """Objective and constraints of one geometry (eq. 5.53, 5.55-5.59)."""

    geometry: Geometry
    objective: float
    constraints: dict
    ADR: np.ndarray
    closes: bool

    @property
    def feasible(self) -> bool:
        return self.closes and all(c.satisfied for c in self.constraints.values())

    @property
    def max_violation(self) -> float:
        """Largest constraint violation (0 if feasible); fmincon's 'Feasibility' column."""
        return max([0.0] + [-c.margin for c in self.constraints.values()])


def evaluate_design(geom: Geometry, BR_front: float = BR_FRONT_APPENDIX_I,
                    b: float = _par.VEHICLE["b"].value, h_g: float = _par.VEHICLE["h_g"].value,
                    travel: float = 0.05, n: int = 501,
                    limits: Limits | None = None) -> DesignEvaluation:
    """Thesis objective and nonlinear constraints for ``geom`` (raises if it cannot close)."""
    lim = limits or Limits()
    curve = adr_curve(geom, BR_front, b, h_g, travel, n)
    sw = curve.sweep
    A, g = curve.ADR, sw.gamma
    cons = {
        "ADR_min": ConstraintValue("ADR_min", "5.55", float(A.min()), lim.ADR_min,
                                   float(A.min() - lim.ADR_min), "1"),
        "ADR_max": ConstraintValue("ADR_max", "5.56", float(A.max()), lim.ADR_max,
                                   float(lim.ADR_max - A.max()), "1"),
        "gamma_max": ConstraintValue("gamma_max", "5.57", float(g.max()), lim.gamma_max,
                                     float(lim.gamma_max - g.max()), "rad"),
        "dWT_x": ConstraintValue("dWT_x", "5.58", float(np.ptp(sw.Ax)), lim.dWT_x,
                                 float(lim.dWT_x - np.ptp(sw.Ax)), "m"),
        "dgamma_max": ConstraintValue("dgamma_max", "5.59", float(np.ptp(g)), lim.dgamma_max,
                                      float(lim.dgamma_max - np.ptp(g)), "rad"),
    }
    return DesignEvaluation(geom, float(np.ptp(A)), cons, A, True)


@dataclass
class OptimisationResult:
    """Outcome of :func:`optimise_geometry`.

    ``success`` is the solver's own verdict AND feasibility of the returned design; ``message``
    says which. ``active`` lists the constraints with |margin| <= 1e-4, ``at_bounds`` the design
    variables on a bound.
    """

    geometry: Geometry
    objective: float
    constraints: dict
    success: bool
    message: str
    nit: int
    nfev: int
    method: str
    start: dict
    ADR_range: tuple
    hardpoints_local: dict
    hardpoints_global: dict
    wheel_displacement: float
    steering_axis_change: float
    time_s: float
    active: list = field(default_factory=list)
    at_bounds: list = field(default_factory=list)

    def dv(self) -> dict:
        """Design variables, SI."""
        return {k: getattr(self.geometry, k) for k in DV_NAMES}

    def table_5_8(self) -> dict:
        """Table 5.8 quantities in the thesis's display units (mm, deg)."""
        d = {k: v * 1e3 for k, v in self.dv().items() if k != "phi"}
        d["phi"] = math.degrees(self.geometry.phi)
        d["steering_axis_change"] = math.degrees(self.steering_axis_change)
        d["wheel_displacement"] = self.wheel_displacement * 1e3
        return d

    def summary(self) -> str:
        t = self.table_5_8()
        return (f"{self.method}: f = {self.objective:.6f}, ADR {self.ADR_range[0]:.4f}.."
                f"{self.ADR_range[1]:.4f}, L1 {t['L1']:.1f} L2 {t['L2']:.1f} L3 {t['L3']:.1f} "
                f"L4 {t['L4']:.1f} mm, phi {t['phi']:.2f} deg, y0 {t['y0s']:.1f} mm, "
                f"dWT {t['wheel_displacement']:.2f} mm, dgamma "
                f"{t['steering_axis_change']:.2f} deg, active {self.active}, bounds "
                f"{self.at_bounds}, nit {self.nit}, nfev {self.nfev}, success {self.success}: "
                f"{self.message}")


def table_5_7_start() -> dict:
    """Table 5.7 initial guess (SI)."""
    return dict(_OPT["initial"])


def appendix_i_start() -> dict:
    """The start fmincon actually evaluated at iteration 0 (appendix I): Table 5.7 with L2 moved
    off its lower bound by the interior-point method, L2 = 0.1725 m (= lb + 0.45 (ub - lb)).
    Reproduces f0 = 0.647044 and feasibility 0.7585 with BR_front = 0.623."""
    d = table_5_7_start()
    d["L2"] = _OPT["L2_start_fmincon"]
    return d


def _bounds_arrays(bounds):
    if bounds is None:
        lo, hi = _OPT["lower"], _OPT["upper"]
    else:
        lo, hi = bounds
    lb = np.array([float(lo[k]) for k in DV_NAMES])
    ub = np.array([float(hi[k]) for k in DV_NAMES])
    for k, a, c in zip(DV_NAMES, lb, ub, strict=True):
        if not (np.isfinite(a) and np.isfinite(c) and c > a):
            raise ParameterError(f"bounds[{k}]", (a, c), "need finite lower < upper")
    return lb, ub


class _Problem:
    """Epigraph form in scaled variables: z (6, unit box) + 6 auxiliaries.

    Auxiliaries: ``t_min, t_max`` (ADR), ``a_min, a_max`` (Ax / dWT_x), ``g_min, g_max``
    (gamma / dgamma_max). All constraints are ``c(w) >= 0``.
    """

    def __init__(self, lb, ub, yA, BR, b, h_g, wt, lim: Limits):
        self.lb, self.ub, self.yA = lb, ub, yA
        self.BR, self.b, self.h = BR, b, h_g + wt
        self.wt, self.lim = wt, lim
        self.n = len(wt)
        self.nfev = 0
        self._cache = {}

    def x_of(self, z):
        return self.lb + np.asarray(z) * (self.ub - self.lb)

    def geom(self, z):
        x = self.x_of(z)
        return Geometry(x[0], x[1], x[2], x[3], x[4], x[5], self.yA)

    def curves(self, z):
        """(ADR, Ax/dWT, gamma/dgamma, closure/scale) for scaled z; never raises."""
        key = tuple(np.round(z, 15))
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        self.nfev += 1
        x = self.x_of(z)
        if np.any(x[:4] <= 0.0):
            x = x.copy()
            x[:4] = np.maximum(x[:4], 1e-6)
        g = Geometry(x[0], x[1], x[2], x[3], x[4], x[5], self.yA)
        sw = sweep(g, wheel_travel=self.wt, check=False)
        adr = self.BR * _tan_xi_unchecked(sw, self.yA) * self.b / self.h
        out = (adr, sw.Ax / self.lim.dWT_x, sw.gamma / self.lim.dgamma_max,
               (closure_margin(sw, g) - self.lim.closure_margin) / 0.01)
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key] = out
        return out

    def jac_curves(self, z, hstep=1e-7):
        base = self.curves(z)
        J = [np.empty((self.n, 6)) for _ in base]
        for k in range(6):
            zk = np.array(z, dtype=float)
            step = hstep if zk[k] + hstep <= 1.0 + 1e-12 else -hstep
            zk[k] += step
            pert = self.curves(zk)
            for j in range(4):
                J[j][:, k] = (pert[j] - base[j]) / step
        return base, J

    # --- epigraph functions, w = [z(6), t_min, t_max, a_min, a_max, g_min, g_max]
    def f(self, w):
        return w[7] - w[6]

    def df(self, w):
        d = np.zeros(12)
        d[6], d[7] = -1.0, 1.0
        return d

    def c(self, w):
        z = w[:6]
        adr, ax, ga, cl = self.curves(z)
        t0, t1, a0, a1, g0, g1 = w[6:]
        lim = self.lim
        return np.concatenate([
            adr - t0, t1 - adr, ax - a0, a1 - ax, ga - g0, g1 - ga, cl,
            [t0 - lim.ADR_min, lim.ADR_max - t1,
             lim.gamma_max / lim.dgamma_max - g1,
             1.0 - (a1 - a0),
             1.0 - (g1 - g0)]])

    def dc(self, w):
        z = w[:6]
        n = self.n
        _, (Ja, Jx, Jg, Jc) = self.jac_curves(z)
        J = np.zeros((7 * n + 5, 12))
        blocks = [(Ja, 6, 1.0), (Ja, 7, -1.0), (Jx, 8, 1.0), (Jx, 9, -1.0), (Jg, 10, 1.0),
                  (Jg, 11, -1.0)]
        for i, (Jb, aux, sgn) in enumerate(blocks):
            rows = slice(i * n, (i + 1) * n)
            J[rows, :6] = sgn * Jb
            J[rows, aux] = -sgn
        J[6 * n:7 * n, :6] = Jc
        r = 7 * n
        J[r, 6] = 1.0
        J[r + 1, 7] = -1.0
        J[r + 2, 11] = -1.0
        J[r + 3, 8], J[r + 3, 9] = 1.0, -1.0
        J[r + 4, 10], J[r + 4, 11] = 1.0, -1.0
        return J

    def tight_aux(self, z):
        adr, ax, ga, _ = self.curves(z)
        return np.array([adr.min(), adr.max(), ax.min(), ax.max(), ga.min(), ga.max()])


def optimise_geometry(initial: Mapping[str, float] | None = None,
                      bounds: tuple[Mapping[str, float], Mapping[str, float]] | None = None,
                      limits: Limits | None = None, BR_front: float = BR_FRONT_APPENDIX_I,
                      b: float = _par.VEHICLE["b"].value, h_g: float = _par.VEHICLE["h_g"].value,
                      yA: float = _par.GEOMETRY_OPTIMISED["yA"].value, travel: float = 0.05,
                      n: int = 501, method: str = "SLSQP", maxiter: int = 300,
                      tol: float = 1e-10) -> OptimisationResult:
    """Solve the sec. 5.5 problem from ``initial`` (default: Table 5.7).

    Parameters
    ----------
    initial : mapping with L1, L2, L3, L4, phi, y0s (SI); Table 5.7 by default
    bounds : (lower, upper) mappings over the same names; Table 5.7 by default
    limits : :class:`Limits` (Table 5.7 by default)
    BR_front, b, h_g, yA : anti-dive data (eq. 5.28); BR_front defaults to 0.623, the value
        that reproduces appendix I (see module docstring)
    travel, n : wheel travel +-travel in n samples (appendix IV: 0.05 m, 501)
    method : ``"SLSQP"`` (smooth epigraph form, analytic structure + finite-difference
        kinematics Jacobian) or ``"trust-constr"`` (scipy's interior point on the compact
        max-min form, fmincon-like; slower)
    maxiter, tol : solver limits

    Returns
    -------
    OptimisationResult
        Always returned, also when the solver fails; ``success`` and ``message`` say so. A
        start that cannot close is first moved to a closing geometry (maximum closure slack),
        then the closure constraint keeps every iterate assembled.
    """
    t_start = time.perf_counter()
    lim = limits or Limits()
    lb, ub = _bounds_arrays(bounds)
    start = dict(initial) if initial is not None else table_5_7_start()
    try:
        x0 = np.array([float(start[k]) for k in DV_NAMES])
    except KeyError as e:
        raise ParameterError(f"initial[{e.args[0]}]", None, "missing design variable") from None
    if method not in ("SLSQP", "trust-constr"):
        raise ParameterError("method", method, "must be 'SLSQP' or 'trust-constr'")
    BR_front = check_finite("BR_front", BR_front)
    travel = check_positive("travel", travel, "m")
    wt = np.linspace(-travel, travel, int(n))
    prob = _Problem(lb, ub, yA, BR_front, b, h_g, wt, lim)
    z0 = np.clip((x0 - lb) / (ub - lb), 0.0, 1.0)
    if prob.curves(z0)[3].min() < 0.0:
        z0 = _restore_closure(prob, z0)
    w0 = np.concatenate([z0, prob.tight_aux(z0)])
    wbounds = [(0.0, 1.0)] * 6 + [(None, None)] * 6
    if method == "SLSQP":
        res = optimize.minimize(prob.f, w0, jac=prob.df, method="SLSQP", bounds=wbounds,
                                constraints=[{"type": "ineq", "fun": prob.c, "jac": prob.dc}],
                                options={"maxiter": maxiter, "ftol": tol})
        nit = int(res.nit)
    else:
        # The interior-point solver does not scale to the ~3500 epigraph rows (dense KKT
        # systems), so it gets the thesis's own compact form: f = max - min with the five
        # constraints (+ closure) as six smooth-almost-everywhere functions, 2-point gradients.
        # On this problem the extrema sit at the travel ends, so f is smooth where it matters.
        def compact(z):
            adr, ax, ga, cl = prob.curves(z)
            return np.array([adr.max() - adr.min(), adr.min() - lim.ADR_min,
                             lim.ADR_max - adr.max(), lim.gamma_max / lim.dgamma_max - ga.max(),
                             1.0 - np.ptp(ax), 1.0 - np.ptp(ga), cl.min()])

        nlc = optimize.NonlinearConstraint(lambda z: compact(z)[1:], 0.0, np.inf)
        res = optimize.minimize(lambda z: compact(z)[0], z0, method="trust-constr",
                                bounds=optimize.Bounds(0.0, 1.0), constraints=[nlc],
                                options={"maxiter": maxiter, "gtol": tol, "xtol": tol})
        nit = int(res.nit)
    z = np.clip(res.x[:6], 0.0, 1.0)
    return _result(prob, z, res, nit, method, start, lim, BR_front, b, h_g, travel, n,
                   time.perf_counter() - t_start)


def _restore_closure(prob: _Problem, z0):
    """Move a start that cannot close (over the whole travel, with the margin) to the nearest
    one that does: maximise the smallest scaled closure slack s up to 0.5 (5 mm beyond the
    margin). Returns z0 unchanged if this fails; the closure constraint then still applies."""
    n = prob.n

    def c(w):
        return prob.curves(w[:6])[3] - w[6]

    def dc(w):
        _, J = prob.jac_curves(w[:6])
        return np.hstack([J[3], -np.ones((n, 1))])

    w0 = np.append(z0, prob.curves(z0)[3].min())
    res = optimize.minimize(lambda w: -w[6], w0, jac=lambda w: np.r_[np.zeros(6), -1.0],
                            method="SLSQP", bounds=[(0.0, 1.0)] * 6 + [(None, 0.5)],
                            constraints=[{"type": "ineq", "fun": c, "jac": dc}],
                            options={"maxiter": 100})
    z = np.clip(res.x[:6], 0.0, 1.0)
    return z if prob.curves(z)[3].min() >= 0.0 else z0


def _result(prob, z, res, nit, method, start, lim, BR, b, h_g, travel, n, dt):
    geom = prob.geom(z)
    solver_ok = bool(res.success)
    try:
        ev = evaluate_design(geom, BR, b, h_g, travel, n, lim)
    except GeometryError as e:
        return OptimisationResult(geom, math.nan, {}, False,
                                  f"solver ended on a geometry that cannot close: {e}", nit,
                                  prob.nfev, method, start, (math.nan, math.nan), {}, {},
                                  math.nan, math.nan, dt)
    closes_ok = bool(np.all(closure_margin(sweep(geom, travel, n), geom) >= lim.closure_margin
                            - 1e-9))
    feasible = ev.feasible and closes_ok
    tol_active = 1e-4
    active = [k for k, c in ev.constraints.items() if c.active(tol_active)]
    x = prob.x_of(z)
    at_bounds = [k for k, xi, lo, hi in zip(DV_NAMES, x, prob.lb, prob.ub, strict=True)
                 if abs(xi - lo) <= 1e-4 * (hi - lo) or abs(xi - hi) <= 1e-4 * (hi - lo)]
    msg = f"solver: {res.message}"
    if not feasible:
        msg += f"; design INFEASIBLE (max violation {ev.max_violation:.3g})"
    sw = sweep(geom, travel, n)
    p0 = ride_height_pose(geom)
    gl = to_global(p0, geom)
    local = {"O": (0.0, 0.0), "A": (p0.Ax, p0.Ay), "B": (p0.Bx, p0.By), "C": (p0.Cx, p0.Cy)}
    glob = {k: (float(v[0]), float(v[1])) for k, v in gl._asdict().items()}
    return OptimisationResult(
        geometry=geom, objective=ev.objective, constraints=ev.constraints,
        success=solver_ok and feasible, message=msg, nit=nit, nfev=prob.nfev, method=method,
        start=dict(start), ADR_range=(float(ev.ADR.min()), float(ev.ADR.max())),
        hardpoints_local=local, hardpoints_global=glob,
        wheel_displacement=float(np.ptp(sw.Ax)), steering_axis_change=float(np.ptp(sw.gamma)),
        time_s=dt, active=active, at_bounds=at_bounds)


def multi_start(n_starts: int = 8, seed: int = 0, include_table_5_7: bool = True,
                **kwargs) -> list[OptimisationResult]:
    """Run :func:`optimise_geometry` from several starts; results sorted by objective (feasible
    and successful first).

    Starts: Table 5.7 (optional) plus uniform random points in the bounds, keeping only
    geometries that close over the travel.
    """
    lb, ub = _bounds_arrays(kwargs.get("bounds"))
    rng = np.random.default_rng(seed)
    starts = [table_5_7_start()] if include_table_5_7 else []
    yA = kwargs.get("yA", _par.GEOMETRY_OPTIMISED["yA"].value)
    travel = kwargs.get("travel", 0.05)
    tries = 0
    while len(starts) < n_starts + int(include_table_5_7) and tries < 50 * n_starts:
        tries += 1
        u = rng.random(6)
        x = lb + u * (ub - lb)
        g = Geometry(*x, yA)
        try:
            sweep(g, travel, 51)
        except GeometryError:
            continue
        starts.append(dict(zip(DV_NAMES, map(float, x), strict=True)))
    results = [optimise_geometry(initial=s, **kwargs) for s in starts]
    return sorted(results, key=lambda r: (not r.success, r.objective))
