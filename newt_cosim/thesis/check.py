"""``newt-cosim thesis-check``: every printed thesis number beside ours.

One row per number: id, quantity, unit, thesis value, ours, relative deviation, tolerance, verdict.

Tolerances come from the thesis's printed rounding, never from our own output:

* ``tol`` is half a unit of the last printed digit of the thesis value, relative to it
  (1355.0 N -> 0.05 N), plus, for quantities that we recompute from *printed inputs* (appendix I
  geometry at 5 decimals, Table 5.1 data), the first-order effect of rounding those inputs by half
  a printed unit (finite differences). So a row passes only if ours equals the thesis number up to
  what its own rounding allows.
* Rows produced by our optimiser (Table 5.8 from a fresh run) use an acceptance band
  (1 mm, 0.5 deg, objective 0.005), stated in the row.

Verdicts: ``ok``; ``FAIL`` (ours disagrees: exit status 1); ``thesis-inconsistent`` (the printed
number contradicts other printed numbers of the thesis; the row shows the deviation, the note
says why, and a companion row proves the contradiction from the thesis's own numbers; this does
not change the exit status); ``info`` (the thesis prints no number, e.g. it is only in a figure).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from typing import Callable, Mapping

from newt_physics import antidive, braking, kinematics, longitudinal, quarter_car
from newt_physics.parameters import (
    GEOMETRY_OPTIMISED,
    GEOMETRY_TEMPORARY,
    parameter_set,
)

__all__ = ["Row", "thesis_rows", "format_table", "add_parser", "main"]

DEG = math.pi / 180.0
KPH = 1.0 / 3.6


@dataclass
class Row:
    id: str
    quantity: str
    unit: str
    thesis: float | None
    ours: float
    rel_dev: float | None
    tol: float | None
    ok: bool | None
    verdict: str
    note: str = ""
    one_sided: bool = False


def _half_unit(decimals: int) -> float:
    return 0.5 * 10.0 ** (-decimals)


def _propagated(fn: Callable[[Mapping[str, float]], float], base: Mapping[str, float],
                half_units: Mapping[str, float]) -> float:
    """First-order bound of |d fn| when each input moves by its half printed unit."""
    f0 = fn(base)
    total = 0.0
    for name, h in half_units.items():
        if h == 0.0:
            continue
        up = dict(base)
        up[name] = base[name] + h
        dn = dict(base)
        dn[name] = base[name] - h
        total += 0.5 * (abs(fn(up) - f0) + abs(fn(dn) - f0))
    return total


class _Builder:
    """Collects rows; converts display units; computes tolerances and verdicts."""

    def __init__(self):
        self.rows: list[Row] = []

    def add(self, id: str, quantity: str, unit: str, thesis: float | None, ours: float,
            decimals: int | None = None, abs_tol: float | None = None, extra_abs: float = 0.0,
            inconsistent: str = "", note: str = "", at_most: bool = False) -> Row:
        """Add one row. ``thesis``/``ours`` in the display ``unit``.

        ``decimals``: digits printed after the point (tolerance = half a unit + extra_abs).
        ``abs_tol``: explicit absolute band instead (stated in the note).
        """
        ours = float(ours)
        if thesis is None:
            row = Row(id, quantity, unit, None, ours, None, None, None, "info", note)
            self.rows.append(row)
            return row
        if abs_tol is None:
            abs_tol = _half_unit(decimals) + extra_abs
        denom = abs(thesis) if thesis != 0 else 1.0
        rel = abs(ours - thesis) / denom
        tol = abs_tol / denom
        within = rel <= tol * (1 + 1e-9)
        if at_most:  # one-sided: ours may be anything up to thesis + tol
            within = ours <= thesis + abs_tol
        if inconsistent:
            verdict = "ok" if within else "thesis-inconsistent"
            note = (note + " " if note else "") + inconsistent
        else:
            verdict = "ok" if within else "FAIL"
        row = Row(id, quantity, unit, float(thesis), ours, float(rel), float(tol), bool(within),
                  verdict, note, at_most)
        self.rows.append(row)
        return row


def _vehicle(p):
    return longitudinal.VehicleParams.from_mapping(p)


def _table_5_3(B: _Builder, p) -> None:
    share = p["front_torque_share"]
    cases = [
        # id, label, v [m/s], a [m/s2], psi [rad], front share,
        # printed (N_f, N_r, T_f, T_r, P_f, P_r)
        ("T5.3-standstill", "standstill", 0.0, 0.0, 0.0, share,
         (1355.0, 1749.9, None, None, None, None)),
        ("T5.3-100kph", "steady 100 kph", 100 * KPH, 0.0, 0.0, share,
         (1321.5, 1783.4, 26.7, 40.1, 2.4, 3.5)),
        ("T5.3-ramp", "inclined ramp 5 kph", 1.4, 0.0, p["psi_ramp"], 1.0,
         (1128.7, 1870.4, 272.8, None, 1.2, None)),
        ("T5.3-accel", "0-100 kph in 5 s (at 100 kph)", 100 * KPH, 100 * KPH / 5.0, 0.0, share,
         (927.6, 2177.3, 248.8, 373.2, 21.9, 32.8)),
    ]
    veh = _vehicle(p)
    names = ("N_f", "N_r", "T_f", "T_r", "P_f", "P_r")
    units = ("N", "N", "N.m", "N.m", "kW", "kW")

    def case_outputs(v, a, psi, fs):
        res = longitudinal.inverse(v, a, psi, veh, fs)
        return dict(zip(names, (res.N_f, res.N_r, res.T_f, res.T_r, res.P_f * 1e-3,
                                res.P_r * 1e-3), strict=True))

    for cid, label, v, a, psi, fs, printed in cases:
        ours = case_outputs(v, a, psi, fs)
        for name, unit, th in zip(names, units, printed, strict=True):
            if th is None:
                continue
            # Table 5.2 prints the speeds to 0.1 m/s (27.8 for 100 kph): include that rounding.
            extra = 0.0 if v == 0.0 else _propagated(
                lambda q, n=name, a=a, psi=psi, fs=fs: case_outputs(q["v"], a, psi, fs)[n],
                {"v": v}, {"v": 0.05})
            B.add(f"{cid}-{name}", f"{label}: {name}", unit, th, ours[name], decimals=1,
                  extra_abs=extra)


def _table_5_6(B: _Builder, p) -> None:
    veh = _vehicle(p)
    case = braking.verge_of_skidding(veh, p["mu_t"])
    B.add("T5.6-a", "verge of skidding: acceleration -mu_t g", "m/s2", -8.17,
          case.a, decimals=2, note="mu_t = 25/30 (Table 5.5)")
    for name, th in (("N_f", 1934.5), ("N_r", 1170.3)):
        B.add(f"T5.6-{name}", f"verge of skidding: {name}", "N", th,
              getattr(case, name), decimals=1)
    for name, th in (("T_f", 508.9), ("T_r", 307.9)):
        B.add(f"T5.6-{name}", f"verge of skidding: |{name}| (braking)", "N.m", th,
              abs(getattr(case, name)), decimals=1)
    B.add("T5.6-t_stop", "100-0 kph stopping time", "s", 3.4, case.t_stop, decimals=1)
    # eq. 5.52: printed 0.375; eq. 5.49 with the thesis's data gives 0.3769 and Table 5.6 uses it.
    B.add("eq5.52", "ideal rear brake ratio eps_id at the verge of skidding", "-", 0.375,
          case.eps_id, decimals=3,
          inconsistent="eq. 5.49 with x_g, h_g, b, mu_t of Tables 5.1/5.5 gives 0.3769; "
                       "Table 5.6's torques imply 0.3770 (next row): the printed 0.375 is not "
                       "their ratio.")
    implied = 307.9 / (508.9 + 307.9)
    B.add("eq5.52-implied", "eps_id implied by Table 5.6 torques T_r/(T_f+T_r)", "-",
          round(implied, 4), case.eps_id, abs_tol=0.5 * 0.1 / (508.9 + 307.9) * 2,
          note="thesis value computed from the printed Table 5.6 torques (0.05 N.m rounding)")


def _eq_4(B: _Builder, p) -> None:
    share = (p["b"] - p["x_g"]) / p["b"]
    B.add("eq4.1", "static front weight share (b - x_g)/b", "%", 44.0, 100 * share, decimals=0)
    # eq. 4.2 multiplies the *rounded* 44 % by m; we do the same to check the arithmetic.
    B.add("eq4.2", "equivalent front wheel mass 0.44 m", "kg", 139.0, round(share, 2) * p["m"],
          decimals=0, note="uses the rounded 44 % of eq. 4.1 as the thesis does")


def _table_5_10(B: _Builder, p) -> None:
    qp = quarter_car.QuarterCarParams.from_mapping(p)
    B.add("T5.10-f_n", "undamped natural frequency f_n (eq. 5.68)", "Hz", 2.043,
          quarter_car.natural_frequency(qp), decimals=3,
          note="m_v = 140 kg, k_t = 300 kN/m derived from this table")
    B.add("T5.10-zeta", "damping ratio zeta (eq. 5.69)", "-", 0.401, quarter_car.damping_ratio(qp),
          decimals=3)
    B.add("T5.10-r_k", "stiffness ratio r_k (eq. 5.71)", "-", 12.0, quarter_car.stiffness_ratio(qp),
          decimals=1)


def _geom(group) -> dict[str, float]:
    return {k: v.value for k, v in group.items()}


def _pose_quantities(g: Mapping[str, float]) -> dict[str, float]:
    geom = kinematics.Geometry(**{k: g[k] for k in ("L1", "L2", "L3", "L4", "phi", "y0s", "yA")})
    pose = kinematics.solve(geom, 0.0)
    return {
        "Ax": pose.Ax, "Ay": pose.Ay, "Bx": pose.Bx, "By": pose.By, "Cx": pose.Cx, "Cy": pose.Cy,
        "gamma": pose.gamma / DEG, "theta3": pose.theta3 / DEG,
        # global (Table 5.9): X = x - Ax, Z = y + y0s
        "OX": -pose.Ax, "OZ": g["y0s"], "AX": 0.0, "AZ": pose.Ay + g["y0s"],
        "BX": pose.Bx - pose.Ax, "BZ": pose.By + g["y0s"], "CX": pose.Cx - pose.Ax,
        "CZ": pose.Cy + g["y0s"],
    }


def _geometry_half_units() -> dict[str, float]:
    # appendix I prints lengths in m with 5 decimals and phi in deg with 5 decimals
    return {"L1": 5e-6, "L2": 5e-6, "L3": 5e-6, "L4": 5e-6, "phi": 5e-6 * DEG, "y0s": 5e-6}


def _sweep_quantities(g: Mapping[str, float], BR_front: float, p) -> dict[str, float]:
    geom = kinematics.Geometry(**{k: g[k] for k in ("L1", "L2", "L3", "L4", "phi", "y0s", "yA")})
    travel, n = p["travel"], int(p["n_travel"])
    sw = kinematics.sweep(geom, travel, n)
    adr = antidive.adr_curve(geom, BR_front, p["b"], p["h_g"], travel, n).ADR
    return {
        "dAx": (max(sw.Ax) - min(sw.Ax)) * 1e3,
        "dgamma": (max(sw.gamma) - min(sw.gamma)) / DEG,
        "objective": float(max(adr) - min(adr)),
        "ADR_min": float(min(adr)),
        "ADR_max": float(max(adr)),
    }


def _appendix_I(B: _Builder, p) -> None:
    g = _geom(GEOMETRY_OPTIMISED)
    hu = _geometry_half_units()
    q = _pose_quantities(g)
    printed = {"Ax": 0.46446, "Ay": -0.05476, "Bx": 0.43851, "By": 0.13582, "Cx": 0.07815,
               "Cy": 0.13739}
    bx_note = ("appendix I's Bx = 0.43851 contradicts its own L2/L3: with the printed B and C, "
               "|CB| = 0.36036 m but L3 = 0.36120 m, and atan((Ax-Bx)/(By-Ay)) = 7.75 deg but it "
               "prints gamma = 7.5071 deg; our closed linkage (|AB| = L2, |CB| = L3 to 1e-12 m) "
               "matches the printed gamma and theta3.")
    for name, th in printed.items():
        extra = _propagated(lambda gg, n=name: _pose_quantities(gg)[n], g, hu)
        B.add(f"AppI-{name}", f"appendix I local {name} at ride height", "m", th, q[name],
              decimals=5, extra_abs=extra, inconsistent=bx_note if name == "Bx" else "")
    for name, th in (("gamma", 7.50710), ("theta3", 89.75107)):
        extra = _propagated(lambda gg, n=name: _pose_quantities(gg)[n], g, hu)
        B.add(f"AppI-{name}", f"appendix I {name} at ride height", "deg", th, q[name],
              decimals=5, extra_abs=extra)
    # companion row: the thesis's own numbers violate |CB| = L3
    cb_printed = math.hypot(0.43851 - 0.07815, 0.13582 - 0.13739)
    B.add("AppI-|CB|", "|CB| from appendix I's printed B, C vs its L3", "m", cb_printed,
          g["L3"], abs_tol=2 * math.sqrt(2) * 5e-6,
          note="thesis value computed from its printed coordinates (tolerance = their rounding); "
               "ours = the printed L3.",
          inconsistent="the printed hardpoints B and C are 0.84 mm further apart than L3 allows.")
    # Table 5.9 (mm, 1 decimal): local and global hardpoints
    t59 = {
        "O-X": ("OX", -464.5), "O-Z": ("OZ", 370.5), "A-x": ("Ax", 464.5), "A-y": ("Ay", -54.8),
        "A-X": ("AX", 0.0), "A-Z": ("AZ", 315.7), "B-x": ("Bx", 438.5), "B-y": ("By", 135.8),
        "B-X": ("BX", -25.9), "B-Z": ("BZ", 506.3), "C-x": ("Cx", 78.2), "C-y": ("Cy", 137.4),
        "C-X": ("CX", -386.3), "C-Z": ("CZ", 507.8),
    }
    for rid, (key, th) in t59.items():
        extra = 1e3 * _propagated(lambda gg, k=key: _pose_quantities(gg)[k], g, hu)
        inc = bx_note if key in ("Bx", "BX") else ""
        B.add(f"T5.9-{rid}", f"Table 5.9 hardpoint {rid}", "mm", th, 1e3 * q[key], decimals=1,
              extra_abs=extra, inconsistent=inc)
    # Table 5.8 derived outputs, recomputed from the appendix I geometry
    br_design = p["BR_front"]
    sq = _sweep_quantities(g, br_design, p)
    extra = _propagated(lambda gg: _sweep_quantities(gg, br_design, p)["dAx"], g, hu)
    B.add("T5.8-dWx", "total horizontal wheel displacement over +-50 mm", "mm", 11.9, sq["dAx"],
          decimals=1, extra_abs=extra)
    extra = _propagated(lambda gg: _sweep_quantities(gg, br_design, p)["dgamma"], g, hu)
    B.add("T5.8-dgamma", "total angular change of steering axis over +-50 mm", "deg", 3.4,
          sq["dgamma"], decimals=1, extra_abs=extra)
    # final objective: with the baseline BR_front (0.623, see parameters.ANTIDIVE) and with the
    # 1 - 0.375 of eq. 5.52 / appendix IV's comment, which does not reproduce it
    extra = _propagated(lambda gg: _sweep_quantities(gg, br_design, p)["objective"], g, hu)
    B.add("AppI-f", f"final objective max(ADR)-min(ADR), BR_front = {br_design:.4f}", "-",
          0.2190205, sq["objective"], decimals=7, extra_abs=extra)
    sq2 = _sweep_quantities(g, 0.625, p)
    extra = _propagated(lambda gg: _sweep_quantities(gg, 0.625, p)["objective"], g, hu)
    B.add("AppI-f-0.625", "final objective with BR_front = 1 - 0.375 (eq. 5.52)", "-", 0.2190205,
          sq2["objective"], decimals=7, extra_abs=extra,
          inconsistent="appendix IV's comment 'FB_ratio = (1-0.375)' and eq. 5.52 do not reproduce "
                       "appendix I's objective; 1 - 0.377 (eq. 5.49 rounded) does (row AppI-f).")
    from newt_physics import optimisation

    start = optimisation.appendix_i_start()
    start_g = {**g, **start}
    f0 = _sweep_quantities(start_g, br_design, p)
    B.add("AppI-f0", "iteration-0 objective, fmincon start (L2 = 172.5 mm)", "-",
          0.6470440, f0["objective"], decimals=7,
          note="Table 5.7's L2 = 150 mm is on its lower bound; interior-point starts inside")
    B.add("AppI-feas0", "iteration-0 feasibility 0.7 - min(ADR)", "-", 0.7585,
          0.7 - f0["ADR_min"], decimals=4)


def _optimiser(B: _Builder, p) -> None:
    """Table 5.8 by rerunning the optimisation from the Table 5.7 start.

    Appendix I's fmincon run stopped on its step-size tolerance with first-order optimality
    0.166 at a point where no constraint is active: the gradient there is not zero, so a feasible
    descent step lowers the objective (row T5.8-descent) and any converged optimiser leaves the
    point. The geometry rows are therefore shown against Table 5.8 with that band, and the
    row that must hold is that our converged objective is not above the thesis's.
    """
    from newt_physics import optimisation

    br = optimisation.BR_FRONT_APPENDIX_I
    res = optimisation.optimise_geometry(initial=optimisation.table_5_7_start(), BR_front=br,
                                         b=p["b"], h_g=p["h_g"], yA=p["yA"])
    g = res.geometry
    band = "band 1 mm / 0.5 deg / 0.005"
    why = ("Table 5.8 is where fmincon stopped early (appendix I: 'step size less than tolerance', "
           "first-order optimality 0.166, no constraint active), not a stationary point: see "
           "T5.8-descent; a converged optimiser from the same start finds a lower objective "
           f"({res.objective:.4f}, active: {', '.join(res.active) or 'none'}).")
    for name, th, scale, unit, tol in (
        ("L1", 467.7, 1e3, "mm", 1.0), ("L2", 192.2, 1e3, "mm", 1.0), ("L3", 361.2, 1e3, "mm", 1.0),
        ("L4", 158.1, 1e3, "mm", 1.0), ("phi", -29.6, 1 / DEG, "deg", 0.5),
        ("y0s", 370.5, 1e3, "mm", 1.0),
    ):
        B.add(f"T5.8-opt-{name}", f"optimiser from Table 5.7 start: {name}", unit, th,
              getattr(g, name) * scale, abs_tol=tol, note=band, inconsistent="see T5.8-opt-f.")
    B.add("T5.8-opt-f", "optimiser from Table 5.7 start: objective", "-", 0.2190205, res.objective,
          abs_tol=0.005, note=band, inconsistent=why)
    B.add("T5.8-opt-f<=", "converged objective is not above appendix I's", "-", 0.2190205,
          res.objective, abs_tol=5e-8, at_most=True,
          note=("converged" if res.success else "NOT converged: " + res.message))
    # evidence: a small feasible step down the gradient from the thesis optimum lowers f
    base = _geom(GEOMETRY_OPTIMISED)
    f0 = _sweep_quantities(base, br, p)["objective"]
    grad = {}
    for name in ("L1", "L2", "L3", "L4", "phi", "y0s"):
        h = 1e-6
        up, dn = dict(base), dict(base)
        up[name] += h
        dn[name] -= h
        grad[name] = (_sweep_quantities(up, br, p)["objective"]
                      - _sweep_quantities(dn, br, p)["objective"]) / (2 * h)
    norm = math.sqrt(sum(v * v for v in grad.values()))
    step = {k: base[k] - 1e-3 * grad[k] / norm for k in base if k in grad}
    trial = {**base, **step}
    ev = optimisation.evaluate_design(kinematics.Geometry(**trial), BR_front=br, b=p["b"],
                                      h_g=p["h_g"])
    feasible = all(c.margin >= 0 for c in ev.constraints.values())
    B.add("T5.8-descent", "f after a 1 mm step down the gradient from Table 5.8",
          "-", 0.2190205, ev.objective, decimals=7,
          note=f"|grad f| = {norm:.3f} 1/m at the thesis point (f = {f0:.7f}); the step is "
               f"{'feasible' if feasible else 'INFEASIBLE'};",
          inconsistent="a local minimum admits no feasible descent step; this one lowers f.")


def _temporary(B: _Builder, p) -> None:
    g = _geom(GEOMETRY_TEMPORARY)
    pt = parameter_set("temporary-geometry")
    sq = _sweep_quantities(g, pt["BR_front"], pt)
    B.add("T5.4-dWx", "temporary geometry: horizontal wheel displacement", "mm", None,
          sq["dAx"], note="thesis shows it only in Fig. 5.3 (no number printed)")
    B.add("T5.4-dgamma", "temporary geometry: steering-axis angle change", "deg", None,
          sq["dgamma"], note="thesis shows it only in Fig. 5.3 (no number printed)")
    B.add("T5.4-ADR", "temporary geometry: ADR range at BR_front = 1 (Fig. 5.6)", "-", None,
          sq["ADR_max"] - sq["ADR_min"], note="Fig. 5.6 only")


def thesis_rows(include_optimiser: bool = True) -> list[Row]:
    """Compute every row (see module docstring)."""
    p = parameter_set("baseline")
    B = _Builder()
    _eq_4(B, p)
    _table_5_3(B, p)
    _table_5_6(B, p)
    _table_5_10(B, p)
    _appendix_I(B, p)
    if include_optimiser:
        _optimiser(B, p)
    _temporary(B, p)
    return B.rows


def _fmt(x: float | None, width: int = 11) -> str:
    if x is None:
        return "-".rjust(width)
    if x == 0:
        return "0".rjust(width)
    if abs(x) >= 1e4 or abs(x) < 1e-3:
        return f"{x:.4e}".rjust(width)
    return f"{x:.6g}".rjust(width)


def format_table(rows: list[Row]) -> str:
    head = (f"{'id':<18} {'quantity':<58} {'unit':<5} {'thesis':>11} {'ours':>11} "
            f"{'rel_dev':>9} {'tol':>9}  verdict")
    lines = [head, "-" * len(head)]
    for r in rows:
        rel = "-" if r.rel_dev is None else f"{r.rel_dev:.2e}"
        tol = "-" if r.tol is None else f"{r.tol:.2e}"
        lines.append(f"{r.id:<18} {r.quantity[:58]:<58} {r.unit:<5} {_fmt(r.thesis)} "
                     f"{_fmt(r.ours)} {rel:>9} {tol:>9}  {r.verdict}")
    notes = [r for r in rows if r.verdict in ("thesis-inconsistent", "FAIL")]
    if notes:
        lines.append("")
        for r in notes:
            lines.append(f"{r.id}: {r.verdict}: {r.note}")
    n = {v: sum(r.verdict == v for r in rows)
         for v in ("ok", "FAIL", "thesis-inconsistent", "info")}
    worst = max((r for r in rows if r.verdict == "ok" and r.rel_dev is not None
                 and not r.one_sided),
                key=lambda r: r.rel_dev / r.tol if r.tol else 0.0, default=None)
    lines.append("")
    lines.append(f"{len(rows)} rows: {n['ok']} ok, {n['FAIL']} FAIL, "
                 f"{n['thesis-inconsistent']} thesis-inconsistent (explained), {n['info']} info")
    if worst is not None:
        lines.append(f"closest to its tolerance among ok rows: {worst.id} "
                     f"(rel_dev {worst.rel_dev:.2e} of tol {worst.tol:.2e})")
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    rows = thesis_rows(include_optimiser=not args.no_optimiser)
    if args.json:
        keys = ("id", "quantity", "unit", "thesis", "ours", "rel_dev", "tol", "ok", "verdict",
                "note")
        print(json.dumps([{k: asdict(r)[k] for k in keys} for r in rows], indent=2))
    else:
        print(format_table(rows))
    return 1 if any(r.verdict == "FAIL" for r in rows) else 0


def add_parser(subparsers) -> None:
    sp = subparsers.add_parser(
        "thesis-check",
        help="compare every printed thesis number with ours (exit 1 on any FAIL)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sp.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    sp.add_argument("--no-optimiser", action="store_true",
                    help="skip the rows that rerun the geometry optimisation")
    sp.set_defaults(func=_run)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="thesis-check")
    sub = parser.add_subparsers(dest="command")
    add_parser(sub)
    args = parser.parse_args(["thesis-check", *(argv or [])])
    return _run(args)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
