"""Table 3 of ``newt-cosim bench``: the error-controlled master (``--tolerance``) beside the best
fixed step at the same accuracy, and its error estimate against the true error per phase.

Per adaptive runner (:data:`ADAPTIVE`): the largest tolerance of the candidates that keeps
max |e(y_v)| within the table-2 limit (1 % of the reference's peak |y_v|; bisection over the
candidates, the error assumed monotone in the tolerance), timed ``repeats`` times; its
accepted and rejected macro steps, wall and CPU time; and the ratios to the cheapest fixed-step
run of ours in table 2 (steps: fixed steps / attempted adaptive steps, rejected ones included;
wall: adaptive / fixed).

Estimated against true error, per phase of the manoeuvre (standstill, acceleration, cruise,
pothole, braking): for every connection with a reference signal, the master's estimate of the
step's coupling error (the defect of the input, from the run's coupling trace) against the
same quantity from the reference: ``|u_held - mean of the reference signal over the step|``, or
for an input its FMU feeds straight through to an output, the largest distance of the held
value from the reference signal within the step; both the largest over the phase's steps.
The row shows the connection whose estimate is largest relative to its signal's peak (the one
that matters in that phase); the JSON has all of them.
"""

from __future__ import annotations

import math

import numpy as np

from newt_cosim.bench.runners import RUNNERS, SIGNALS

__all__ = ["ADAPTIVE", "DEFAULT_TOLERANCES", "adaptive_table", "format_adaptive", "phases"]

ADAPTIVE = ("ours-adaptive-jacobi-1", "ours-adaptive-gs-1")
DEFAULT_TOLERANCES = (1e-2, 5e-3, 3e-3, 2e-3, 1e-3, 5e-4)
FIXED = ("ours-jacobi-0", "ours-jacobi-2", "ours-gs-0", "ours-gs-2")
POTHOLE_WINDOW = (-0.01, 0.3)   # s around the pothole: the hit and the wheel's ring-down
TARGETS = {"steps_ratio": 4.0, "wall_ratio": 1.0 / 3.0, "estimate_factor": 3.0}


def phases(stop):
    """``{phase: (t0, t1)}`` of the default scenario, the pothole cut out of the cruise."""
    from newt_cosim.scenario import DEFAULT

    p = DEFAULT.phases
    tp = DEFAULT.pothole_time
    out = {"standstill": p["standstill"], "acceleration": p["acceleration"]}
    cruise = p["constant speed"]
    if tp is not None and cruise[0] < tp < cruise[1]:
        pot = (tp + POTHOLE_WINDOW[0], tp + POTHOLE_WINDOW[1])
        out["cruise"] = cruise[0], pot[0]
        out["pothole"] = pot
        out["cruise (after)"] = pot[1], cruise[1]
    else:
        out["cruise"] = cruise
    out["braking"] = p["deceleration"]
    return {k: (a, min(b, stop)) for k, (a, b) in out.items() if a < stop}


def _errors(d, ref, stop):
    """Max |error| of the compared signals against the reference, interpolated at the
    adaptive run's own output times."""
    t = d["time"]
    keep = t <= stop * (1 + 1e-12) + 1e-9
    out = {}
    for s in SIGNALS:
        key = s.split(".")[1]
        r = np.interp(t[keep], ref.time, ref.values[key])
        out[s] = float(np.max(np.abs(d[s.replace(".", "__")][keep] - r)))
    return out


def _yv_error_by_phase(d, ref, ph):
    t = d["time"]
    e = np.abs(d["QuarterCar__y_v"] - np.interp(t, ref.time, ref.values["y_v"]))
    return {k: float(np.max(e[(t >= a) & (t <= b)], initial=0.0)) for k, (a, b) in ph.items()}


def _true_errors(tr, y, t0, t1, given, feeds):
    """True error of each step's held input against the reference ``y(tr)``: its distance
    from the step mean, or for a direct-feedthrough input (whose FMU's outputs see the input
    at every instant) the largest distance from the signal within the step, as the estimate
    counts them."""
    C = np.concatenate(([0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(tr))))
    mean = (np.interp(t1, tr, C) - np.interp(t0, tr, C)) / (t1 - t0)
    if not feeds:
        return np.abs(given - mean)
    ya, yb = np.interp(t0, tr, y), np.interp(t1, tr, y)
    hi, lo = np.maximum(ya, yb), np.minimum(ya, yb)
    i0, i1 = np.searchsorted(tr, t0, "right"), np.searchsorted(tr, t1, "left")
    for n in np.flatnonzero(i1 > i0):
        seg = y[i0[n]:i1[n]]
        hi[n], lo[n] = max(hi[n], seg.max()), min(lo[n], seg.min())
    return np.maximum(np.abs(given - hi), np.abs(given - lo))


def estimate_vs_true(d, ref, ph):
    """Per phase and connection: (largest estimated defect, largest true error of the held
    input), in the input's unit, from the coupling trace of a saved run."""
    labels = [str(x) for x in d["trace_labels"]]
    t0, H = d["trace_time"], d["trace_step"]
    given, defect = d["trace_given"], d["trace_defect"]
    gain, offset, feeds = d["trace_gain"], d["trace_offset"], d["trace_feedthrough"]
    out = {}
    for j, lab in enumerate(labels):
        key = lab.split(" -> ")[0].split(".", 1)[1]
        if key not in ref.values:
            continue
        y = gain[j] * np.asarray(ref.values[key]) + offset[j]
        true = _true_errors(ref.time, y, t0, t0 + H, given[:, j], bool(feeds[j]))
        peak = float(np.max(np.abs(y))) or 1.0
        for k, (a, b) in ph.items():
            m = (t0 >= a) & (t0 < b)
            if not m.any():
                continue
            out.setdefault(k, {})[lab] = {"estimate": float(defect[m, j].max()),
                                          "true": float(true[m].max()), "peak": peak}
    return out


def _pick(conns):
    """The connection whose estimate is largest relative to its signal's peak."""
    lab = max(conns, key=lambda c: conns[c]["estimate"] / conns[c]["peak"])
    x = conns[lab]
    ratio = x["estimate"] / x["true"] if x["true"] > 0 else math.inf
    return {"connection": lab, **x, "ratio": ratio}


def adaptive_table(workers, runners, ref, stop, tolerances, limit, repeats, work, table2,
                   say, table1=()):
    """Table 3 (see the module docstring); ``table2``: the fixed-step accuracy rows,
    ``table1``: the fixed-step rows at the benchmark's step (their stepping-loop times)."""
    tols = sorted(tolerances, reverse=True)          # cheapest first
    ph = phases(stop)
    fixed = [r for r in table2["rows"] if r["runner"] in FIXED and r["wall_s"]]
    best = min(fixed, key=lambda r: r["wall_s"]) if fixed else None
    rows = []
    for r in runners:
        known = {}

        def evaluate(tol, r=r, known=known):
            save = str(work / f"{r}_tol{tol:g}.npz")
            out = workers[r].call(op="run", step=tol, stop=stop, save=save)
            if "failed" in out:
                known[tol] = {"error_y_v": math.inf, "failed": out["failed"]}
            else:
                d = np.load(save)
                known[tol] = {"error_y_v": _errors(d, ref, stop)["QuarterCar.y_v"],
                              "wall": out["wall"], "cpu": out["cpu"],
                              "loop": out.get("loop_wall"),
                              "accepted": out["n_steps"], "rejected": out["rejected"],
                              "save": save}
            say(f"  adaptive {r} tol {tol:g}: e(y_v) = {known[tol]['error_y_v']:.3e} m, "
                f"{known[tol].get('accepted')} + {known[tol].get('rejected')} steps")
            return known[tol]["error_y_v"] <= limit

        lo, hi, pick = 0, len(tols) - 1, None
        while lo <= hi:
            mid = (lo + hi) // 2            # lower middle: larger tolerances are cheaper
            if evaluate(tols[mid]):
                pick, hi = mid, mid - 1
            else:
                lo = mid + 1
        row = {"runner": r, "label": RUNNERS[r][0],
               "tried": {f"{t:g}": k["error_y_v"] for t, k in sorted(known.items())}}
        if pick is None:
            rows.append({**row, "tolerance": None})
            continue
        tol = tols[pick]
        k = known[tol]
        walls, cpus, loops = [k["wall"]], [k["cpu"]], [k["loop"]]
        for _ in range(max(repeats - 1, 0)):
            out = workers[r].call(op="run", step=tol, stop=stop)
            walls.append(out.get("wall", math.nan))
            cpus.append(out.get("cpu", math.nan))
            loops.append(out.get("loop_wall"))
        loops = [x for x in loops if x is not None]
        d = np.load(k["save"])
        est = estimate_vs_true(d, ref, ph)
        row.update({"tolerance": tol, "error_y_v": k["error_y_v"], "accepted": k["accepted"],
                    "rejected": k["rejected"], "walls": walls, "cpus": cpus,
                    "wall_s": float(np.median(walls)), "cpu_s": float(np.median(cpus)),
                    "loop_s": float(np.median(loops)) if loops else None,
                    "error_y_v_by_phase": _yv_error_by_phase(d, ref, ph),
                    "estimate_vs_true": est,
                    "by_phase": {p: _pick(c) for p, c in est.items()}})
        if best is not None:
            n_fixed = round(stop / best["step"])
            t1row = next((x for x in table1 if x["runner"] == best["runner"]
                          and x.get("n_steps") == n_fixed), None)
            fixed_loop = float(np.nanmedian(t1row["loop_walls"])) \
                if t1row and t1row.get("loop_walls") else None
            row["vs_fixed"] = {"runner": best["runner"], "step": best["step"],
                               "steps": n_fixed, "wall_s": best["wall_s"],
                               "steps_ratio": n_fixed / (k["accepted"] + k["rejected"]),
                               "accepted_steps_ratio": n_fixed / k["accepted"],
                               "wall_ratio": row["wall_s"] / best["wall_s"],
                               "loop_s": fixed_loop,
                               "loop_ratio": (row["loop_s"] / fixed_loop
                                              if fixed_loop and row["loop_s"] else None)}
        rows.append(row)
    return {"limit_y_v": limit, "tolerances": tols, "phases": ph, "targets": TARGETS,
            "rows": rows, "note": "loop: the stepping loop alone (setup and teardown out)"}


def _g(x, fmt):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, fmt)


def format_adaptive(t3) -> list[str]:
    """The table's lines."""
    tg = t3["targets"]
    L = ["", f"Accuracy per cost, error-controlled macro step (max step 10 ms, rollback): "
             f"largest tolerance of {', '.join(format(t, 'g') for t in t3['tolerances'])} "
             f"with max |e(y_v)| <= {1e3 * t3['limit_y_v']:.4f} mm, against the cheapest "
             "fixed step of ours in the table above (targets: >= "
             f"{tg['steps_ratio']:g}x fewer macro steps, <= {tg['wall_ratio']:.2f} x its wall)",
         f"{'runner':<27} {'tol':>6} {'steps':>6} {'rej':>5} {'e(y_v) mm':>9} {'wall s':>7} "
         f"{'cpu s':>6} {'loop s':>6}  vs fixed: {'steps':>5} {'wall':>5} {'loop':>5}"]
    for r in t3["rows"]:
        if r.get("tolerance") is None:
            L.append(f"{r['label']:<27} no tolerance met the limit (tried {r['tried']})")
            continue
        v = r.get("vs_fixed") or {}
        L.append(f"{r['label']:<27} {r['tolerance']:6.0e} {r['accepted']:6d} {r['rejected']:5d} "
                 f"{1e3 * r['error_y_v']:9.4f} {r['wall_s']:7.2f} {r['cpu_s']:6.2f} "
                 f"{_g(r.get('loop_s'), '6.3f')}  "
                 f"{'':10}{_g(v.get('steps_ratio'), '5.1f')}x {_g(v.get('wall_ratio'), '5.2f')}x "
                 f"{_g(v.get('loop_ratio'), '5.2f')}x"
                 + (f"  (fixed: {v['runner']} at {1e3 * v['step']:g} ms, {v['steps']} steps, "
                    f"{v['wall_s']:.2f} s)" if v else ""))
    for r in t3["rows"]:
        if not r.get("by_phase"):
            continue
        L += ["", f"{r['label']} at tolerance {r['tolerance']:g}: estimated vs true coupling "
                  "error per phase (the connection with the largest estimate relative to its "
                  f"signal's peak; target: within a factor {tg['estimate_factor']:g})",
              f"  {'phase':<15} {'connection':<52} {'estimate':>10} {'true':>10} {'ratio':>6} "
              f"{'e(y_v) mm':>9}"]
        for p, x in r["by_phase"].items():
            L.append(f"  {p:<15} {x['connection']:<52} {x['estimate']:10.3e} {x['true']:10.3e} "
                     f"{_g(x['ratio'], '6.2f')} {1e3 * r['error_y_v_by_phase'][p]:9.4f}")
    return L
