"""``newt-cosim bench``: our master against FMPy's and libcosim's on the same SSP, and the FMI
floor.

Runs the default scenario (30 s of the thesis manoeuvre with the pothole) at a 1 ms macro step
with every runner of :mod:`newt_cosim.bench.runners` - our master (Jacobi / Gauss-Seidel,
extrapolation 0 / 2), FMPy's ``simulate_ssp``, libcosim, the bare FMI-call floor and the
monolithic scipy reference - and prints two tables (also written as JSON):

1. per runner: wall time (median over interleaved rounds after a warm-up), setup time (a 10-step
   run), us per macro step, master overhead per step against the floor measured in the same
   rounds (total, and with both setups taken out), real-time factor, max error of the sprung
   displacement ``y_v`` and the wheel travel against the reference, peak memory (RSS);
2. accuracy per cost: per runner the largest candidate macro step that keeps the ``y_v`` error
   under 1 % of its peak (bisection over the candidates, the error assumed monotone in the step)
   and the wall time at that step;
3. the same for the error-controlled master (:mod:`newt_cosim.bench.adaptive`): the largest
   tolerance meeting that accuracy, its macro steps and wall time against the cheapest fixed
   step of table 2, and its error estimate against the true error per phase.

Each runner lives in its own worker process (clean peak RSS, and one FMU crash cannot take the
benchmark down); the rounds interleave the runners in a rotating order so that the load of a
shared machine hits all of them alike. The load average is reported next to the figures.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from newt_cosim.bench.adaptive import ADAPTIVE, DEFAULT_TOLERANCES, adaptive_table, format_adaptive
from newt_cosim.bench.runners import RUNNERS, SIGNALS, unzip_ssp

__all__ = ["add_parser", "main", "run_benchmark", "format_tables"]

PEERS = ("fmpy", "libcosim")
OURS = ("ours-jacobi-0", "ours-jacobi-2", "ours-gs-0", "ours-gs-2")
DEFAULT_CANDIDATES_MS = (0.25, 0.5, 1.0, 2.0, 2.5, 5.0, 10.0)
SETUP_PROBE_STEPS = 10
_SRC_ROOT = Path(__file__).resolve().parents[2]


class Worker:
    """One runner's worker process (``python -m newt_cosim.bench.runners NAME SSP DIR``)."""

    def __init__(self, name, ssp, ssp_dir, log_dir):
        self.name, self.args = name, (str(ssp), str(ssp_dir))
        self.log_path = Path(log_dir) / f"{name}.log"
        self.restarts = 0
        self._start()

    def _start(self):
        self._log = open(self.log_path, "a")
        env = dict(os.environ)  # the workers import the same source tree as this driver
        env["PYTHONPATH"] = os.pathsep.join([str(_SRC_ROOT)]
                                            + [p for p in [env.get("PYTHONPATH")] if p])
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "newt_cosim.bench.runners", self.name, *self.args],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._log, text=True, bufsize=1,
            env=env)
        self.ready = None

    def wait_ready(self):
        if self.ready is None:
            line = self.proc.stdout.readline()
            if not line:
                raise RuntimeError(f"bench worker '{self.name}' did not start "
                                   f"(see {self.log_path})")
            self.ready = json.loads(line)
        return self.ready

    def call(self, **cmd):
        """Send one command; a crashed worker is restarted once and the command reported failed."""
        self.wait_ready()
        try:
            self.proc.stdin.write(json.dumps(cmd) + "\n")
            self.proc.stdin.flush()
            line = self.proc.stdout.readline()
        except BrokenPipeError:
            line = ""
        if line:
            return json.loads(line)
        code = self.proc.wait()
        self._log.close()
        self.restarts += 1
        if self.restarts <= 2:
            self._start()
        return {"failed": f"worker '{self.name}' died (exit code {code}); see {self.log_path}"}

    def close(self):
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=60)
        except Exception:  # noqa: BLE001 - best effort at the end
            self.proc.kill()
        self._log.close()


def _steps_ok(stop, h):
    n = round(stop / h)
    return n >= 1 and abs(n * h - stop) <= 1e-9 * stop


def _grid(steps):
    """Largest step (on a 1 us lattice) dividing every step: the reference's output grid."""
    return math.gcd(*(int(round(h * 1e6)) for h in steps)) * 1e-6


def _errors(path, ref, grid, stop):
    """Max |error| of the compared signals against the reference (on the reference grid)."""
    d = np.load(path)
    t = d["time"]
    idx = np.rint(t / grid).astype(int)
    keep = (idx >= 0) & (idx < len(ref.time)) & (t <= stop * (1 + 1e-12) + 1e-9)
    if not np.allclose(ref.time[idx[keep]], t[keep], rtol=0, atol=1e-7):
        raise ValueError(f"{path}: output times are not on the reference grid {grid} s")
    out = {}
    for s in SIGNALS:
        key = s.split(".")[1]
        out[s] = float(np.max(np.abs(d[s.replace(".", "__")][keep] - ref.values[key][idx[keep]])))
    return out


def _num(x):
    return math.nan if x is None else float(x)


def _median(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return statistics.median(xs) if xs else math.nan


def _say(quiet, *a):
    if not quiet:
        print(*a, file=sys.stderr, flush=True)


def run_benchmark(ssp, step=1e-3, stop=30.0, repeats=5, runners=None,
                  candidates_ms=DEFAULT_CANDIDATES_MS, accuracy_repeats=3, threshold=0.01,
                  accuracy=True, fmpy_as_is_stop=6.0, pairs=12, pair_stop=6.0, quiet=False,
                  work_dir=None, tolerances=DEFAULT_TOLERANCES) -> dict:
    """Run both benchmark tables; returns the JSON-ready result (see :func:`format_tables`).

    Parameters
    ----------
    ssp : the Newt ``.ssp`` archive
    step, stop : macro step and stop time of table 1, s
    repeats : timed rounds of table 1 (after one warm-up round)
    runners : names from :data:`newt_cosim.bench.runners.RUNNERS` (default all)
    candidates_ms : macro steps searched for table 2, ms (each must divide ``stop``)
    accuracy_repeats : timed runs per runner at its table-2 step (the search run counts as one)
    threshold : table-2 criterion, max |e(y_v)| < threshold * max |y_v| of the reference
    accuracy : False skips tables 2 and 3
    tolerances : candidate tolerances of table 3 (the adaptive runners)
    fmpy_as_is_stop : s simulated by the unmodified-FMPy check (0 skips it)
    pairs, pair_stop : back-to-back (floor, ours) pairs per configuration of ours and their
        simulated time, s, for the paired loop-overhead figures (0 pairs skips them)
    """
    from newt_cosim.reference import reference

    t_start = time.perf_counter()
    runners = list(runners or RUNNERS)
    unknown = [r for r in runners if r not in RUNNERS]
    if unknown:
        raise ValueError(f"unknown runner(s) {unknown}; known: {list(RUNNERS)}")
    adaptive = [r for r in runners if r in ADAPTIVE]    # table 3 only: they take a tolerance
    runners = [r for r in runners if r not in ADAPTIVE]
    if not _steps_ok(stop, step):
        raise ValueError(f"stop time {stop} s is not a whole number of {step} s steps")
    cands = sorted(h * 1e-3 for h in candidates_ms if _steps_ok(stop, h * 1e-3))
    work = Path(work_dir or tempfile.mkdtemp(prefix="newt_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    # a private copy: a rebuild of build/ssp while the benchmark runs cannot mix two versions
    src_ssp, ssp = Path(ssp), work / "NewtFrontSuspension.ssp"
    shutil.copyfile(src_ssp, ssp)
    sha = hashlib.sha256(ssp.read_bytes()).hexdigest()
    ssp_dir = unzip_ssp(ssp, work / "ssp")
    load0 = os.getloadavg()
    workers = {r: Worker(r, ssp, ssp_dir, work) for r in runners + adaptive}  # start, then wait
    result = {"settings": {"ssp": str(src_ssp), "ssp_sha256": sha, "step": step,
                           "stop_time": stop, "repeats": repeats,
                           "accuracy_repeats": accuracy_repeats, "threshold": threshold,
                           "candidates_ms": [1e3 * h for h in cands],
                           "setup_probe_steps": SETUP_PROBE_STEPS},
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                          "platform": platform.platform()},
              "notes": {}}
    try:
        base_rss = {r: w.wait_ready()["rss_mib"] for r, w in workers.items()}
        if adaptive and not accuracy:
            _say(quiet, "table 3 (adaptive runners) needs the accuracy tables: skipped")
        grid = _grid([step] + (cands if accuracy else []))
        _say(quiet, f"reference on a {1e3 * grid:g} ms grid ...")
        ref = reference(stop_time=stop, step=grid)
        peak = float(np.max(np.abs(ref["y_v"])))
        result["reference"] = {**ref.info, "grid": grid, "peak_y_v": peak,
                               "peak_wheel_travel": float(np.max(np.abs(ref["wheel_travel"])))}

        if "fmpy" in workers and fmpy_as_is_stop > 0:
            _say(quiet, "FMPy simulate_ssp unmodified on our SSP ...")
            out = workers["fmpy"].call(op="as_is", stop=min(fmpy_as_is_stop, stop))
            result["notes"]["fmpy_as_is"] = out.get("error", out)

        # ---- warm-up and setup probe
        setup, setup_cpu = {}, {}
        warm = min(stop, 1.0) if _steps_ok(min(stop, 1.0), step) else stop
        for r in adaptive:
            workers[r].call(op="run", step=DEFAULT_TOLERANCES[0], stop=warm)
        for r in runners:
            w = workers[r]
            w.call(op="run", step=step, stop=warm)
            p = w.call(op="run", step=step, stop=SETUP_PROBE_STEPS * step)
            setup[r], setup_cpu[r] = p.get("wall", math.nan), p.get("cpu", math.nan)
        # ---- table 1: interleaved rounds
        walls = {r: [] for r in runners}
        cpus = {r: [] for r in runners}
        loops = {r: [] for r in runners}       # stepping loop alone, wall
        loop_cpus = {r: [] for r in runners}   # stepping loop alone, CPU
        n_steps, failures = {}, {}
        saved = {}
        for k in range(repeats):
            order = runners[k % len(runners):] + runners[:k % len(runners)]
            for r in order:
                save = str(work / f"{r}_main.npz") if k == 0 else None
                out = workers[r].call(op="run", step=step, stop=stop, save=save)
                if "failed" in out:
                    failures[r] = out["failed"]
                    for lst in (walls, cpus, loops, loop_cpus):
                        lst[r].append(math.nan)
                    continue
                walls[r].append(out["wall"])
                cpus[r].append(out["cpu"])
                loops[r].append(_num(out.get("loop_wall")))
                loop_cpus[r].append(_num(out.get("loop_cpu")))
                n_steps[r] = out["n_steps"]
                if save:
                    saved[r] = save
            _say(quiet, f"round {k + 1}/{repeats}: " + ", ".join(
                f"{r} {walls[r][-1]:.2f}s" for r in runners))
        peak_rss = {r: workers[r].call(op="rss").get("rss_mib", math.nan) for r in runners}
        errors = {r: _errors(p, ref, grid, stop) for r, p in saved.items()}
        n_ref = int(round(stop / step))
        rows = []
        floor, floor_cpu = walls.get("floor"), cpus.get("floor")
        for r in runners:
            wl = walls[r]
            med = _median(wl)
            n = n_steps.get(r, n_ref)
            row = {"runner": r, "label": RUNNERS[r][0], "walls": wl, "wall_s": med,
                   "cpus": cpus[r], "cpu_s": _median(cpus[r]),
                   "loop_walls": loops[r], "loop_cpus": loop_cpus[r],
                   "loop_us_per_step": 1e6 * _median(loops[r]) / n if n else math.nan,
                   "setup_s": setup[r], "setup_cpu_s": setup_cpu[r], "n_steps": n,
                   "us_per_step": 1e6 * med / n if n else math.nan,
                   "real_time_factor": stop / med if med else math.nan,
                   "errors": errors.get(r), "failed": failures.get(r),
                   "peak_rss_mib": peak_rss[r], "base_rss_mib": base_rss[r]}
            if floor and r != "reference":
                fs = setup.get("floor", math.nan)
                pw = [(a, b) for a, b in zip(wl, floor, strict=True)
                      if math.isfinite(a) and math.isfinite(b)]
                row["overhead_us_per_step"] = 1e6 * _median([a - b for a, b in pw]) / n
                row["overhead_pct_of_floor"] = 100 * _median([a / b - 1 for a, b in pw])
                # loop only: each run's own setup (10-step probe) taken out
                row["loop_overhead_pct_of_floor"] = 100 * _median(
                    [(a - setup[r]) / (b - fs) - 1 for a, b in pw])
                # the same on CPU time: time lost to other processes on a shared machine drops out
                pc = [(a, b) for a, b in zip(cpus[r], floor_cpu, strict=True)
                      if math.isfinite(a) and math.isfinite(b)]
                fsc = setup_cpu.get("floor", math.nan)
                row["cpu_overhead_us_per_step"] = 1e6 * _median([a - b for a, b in pc]) / n
                row["cpu_overhead_pct_of_floor"] = 100 * _median([a / b - 1 for a, b in pc])
                row["cpu_setupfree_overhead_pct_of_floor"] = 100 * _median(
                    [(a - setup_cpu[r]) / (b - fsc) - 1 for a, b in pc])
                # measured stepping loops (setup and teardown excluded), CPU time
                lc = [(a, b) for a, b in zip(loop_cpus[r], loop_cpus["floor"], strict=True)
                      if math.isfinite(a) and math.isfinite(b)]
                row["cpu_loop_overhead_pct_of_floor"] = 100 * _median([a / b - 1 for a, b in lc])
                row["cpu_loop_overhead_us_per_step"] = 1e6 * _median([a - b for a, b in lc]) / n
            rows.append(row)
        result["table1"] = rows

        # ---- paired loops: floor and each of ours back to back, ratio per pair (noise cancels)
        if pairs and "floor" in workers:
            result["paired"] = _paired(workers, [r for r in OURS if r in workers], step,
                                       min(pair_stop, stop), pairs, quiet)

        # ---- table 2: accuracy per cost
        if accuracy:
            result["table2"] = _accuracy(workers, [r for r in runners if r != "reference"], ref,
                                         grid, stop, step, cands, errors, walls, cpus,
                                         threshold * peak, accuracy_repeats, work, quiet)
            if adaptive:
                result["table3"] = adaptive_table(
                    workers, adaptive, ref, stop, tolerances, threshold * peak,
                    accuracy_repeats, work, result["table2"], lambda m: _say(quiet, m),
                    result["table1"])
        result["targets"] = _targets(result)
    finally:
        for w in workers.values():
            w.close()
        result["load_average"] = {"start": list(load0), "end": list(os.getloadavg())}
        result["benchmark_wall_s"] = time.perf_counter() - t_start
        if work_dir is None:
            shutil.rmtree(work, ignore_errors=True)
    return result


def _paired(workers, ours, step, stop, pairs, quiet):
    """Floor and each of ours run back to back (order alternating); loop CPU ratio per pair."""
    out = {}
    for r in ours:
        ratios, wratios, diffs = [], [], []
        for k in range(pairs):
            order = ("floor", r) if k % 2 == 0 else (r, "floor")
            res = {x: workers[x].call(op="run", step=step, stop=stop) for x in order}
            a, b = res[r], res["floor"]
            if "failed" in a or "failed" in b or a.get("loop_cpu") is None:
                continue
            ratios.append(a["loop_cpu"] / b["loop_cpu"] - 1)
            wratios.append(a["loop_wall"] / b["loop_wall"] - 1)
            diffs.append((a["loop_cpu"] - b["loop_cpu"]) / a["n_steps"])
        out[r] = {"pairs": len(ratios), "stop_time": stop,
                  "cpu_loop_overhead_pct_of_floor": 100 * _median(ratios),
                  "cpu_loop_overhead_pct_min_max": ([100 * min(ratios), 100 * max(ratios)]
                                                    if ratios else None),
                  "wall_loop_overhead_pct_of_floor": 100 * _median(wratios),
                  "cpu_loop_overhead_us_per_step": 1e6 * _median(diffs)}
        _say(quiet, f"paired {r}: loop overhead {out[r]['cpu_loop_overhead_pct_of_floor']:.1f} % "
                    f"of the floor (CPU)")
    return out


def _accuracy(workers, runners, ref, grid, stop, step, cands, errors, walls, cpus, limit,
              repeats, work, quiet):
    """Bisection per runner over the candidate steps; then interleaved timing at the found step."""
    known = {}  # (runner, h) -> (error y_v, wall, cpu)
    for r in runners:
        if r in errors:
            known[(r, step)] = (errors[r]["QuarterCar.y_v"], _median(walls[r]), _median(cpus[r]))

    def evaluate(r, h):
        if (r, h) not in known:
            save = str(work / f"{r}_{int(round(h * 1e6))}us.npz")
            out = workers[r].call(op="run", step=h, stop=stop, save=save)
            if "failed" in out:
                known[(r, h)] = (math.inf, math.nan, math.nan)
            else:
                known[(r, h)] = (_errors(save, ref, grid, stop)["QuarterCar.y_v"], out["wall"],
                                 out["cpu"])
            _say(quiet, f"  accuracy {r} h = {1e3 * h:g} ms: e(y_v) = {known[(r, h)][0]:.3e} m "
                        f"({known[(r, h)][1]:.2f} s)")
        return known[(r, h)][0] <= limit

    chosen = {}
    for r in runners:
        lo, hi, best = 0, len(cands) - 1, None
        for i, hc in enumerate(cands):  # table 1 already gave the error at its step
            if (r, hc) in known:
                if known[(r, hc)][0] <= limit:
                    lo, best = max(lo, i + 1), max(best or 0, i)
                else:
                    hi = min(hi, i - 1)
        while lo <= hi:
            mid = (lo + hi + 1) // 2  # upper middle: larger steps are the cheaper runs
            if evaluate(r, cands[mid]):
                best, lo = mid, mid + 1
            else:
                hi = mid - 1
        chosen[r] = cands[best] if best is not None else None
    times = {r: ([known[(r, chosen[r])][1]] if chosen[r] is not None else []) for r in runners}
    ctimes = {r: ([known[(r, chosen[r])][2]] if chosen[r] is not None else []) for r in runners}
    for k in range(max(repeats - 1, 0)):
        order = runners[k % len(runners):] + runners[:k % len(runners)]
        for r in order:
            if chosen[r] is None:
                continue
            if chosen[r] == step and len(walls.get(r, [])) >= repeats:
                continue  # the table-1 rounds already timed this step
            out = workers[r].call(op="run", step=chosen[r], stop=stop)
            times[r].append(out.get("wall", math.nan))
            ctimes[r].append(out.get("cpu", math.nan))
    rows = []
    for r in runners:
        h = chosen[r]
        if h is not None and h == step and len(walls.get(r, [])) >= repeats:
            ts, cs = walls[r], cpus[r]
        else:
            ts, cs = times[r], ctimes[r]
        rows.append({"runner": r, "label": RUNNERS[r][0], "step": h,
                     "error_y_v": known[(r, h)][0] if h is not None else None,
                     "wall_s": _median(ts) if ts else None, "walls": ts,
                     "cpu_s": _median(cs) if cs else None, "cpus": cs,
                     "tried": {f"{1e3 * hh:g}": e for (rr, hh), (e, _, _) in sorted(known.items())
                               if rr == r}})
    return {"limit_y_v": limit, "rows": rows}


def _targets(res):
    """The benchmark's four targets (docs/benchmarks.md), as figures (not only pass/fail);
    wall and CPU time."""
    t1 = {r["runner"]: r for r in res["table1"]}
    out = {}

    def fastest(rows, key):
        xs = [rows[p][key] for p in PEERS if p in rows and rows[p].get(key) is not None
              and math.isfinite(rows[p][key])]
        return min(xs) if xs else None

    peer_wall, peer_cpu = fastest(t1, "wall_s"), fastest(t1, "cpu_s")
    for r in OURS:
        if r not in t1:
            continue
        row = t1[r]
        out[r] = {"overhead_pct_of_floor": row.get("overhead_pct_of_floor"),
                  "cpu_overhead_pct_of_floor": row.get("cpu_overhead_pct_of_floor"),
                  "cpu_loop_overhead_pct_of_floor": row.get("cpu_loop_overhead_pct_of_floor"),
                  "paired_cpu_loop_overhead_pct_of_floor": res.get("paired", {}).get(r, {}).get(
                      "cpu_loop_overhead_pct_of_floor"),
                  "wall_over_fastest_peer": row["wall_s"] / peer_wall if peer_wall else None,
                  "cpu_over_fastest_peer": row["cpu_s"] / peer_cpu if peer_cpu else None,
                  "real_time_factor": row["real_time_factor"]}
    if "table2" in res:
        t2 = {r["runner"]: r for r in res["table2"]["rows"]}
        for key, name in (("wall_s", "equal_accuracy_speedup_vs_faster_peer"),
                          ("cpu_s", "equal_accuracy_cpu_speedup_vs_faster_peer")):
            ours = [t2[r][key] for r in OURS if r in t2 and t2[r][key]]
            peer = fastest(t2, key)
            if ours and peer:
                out[name] = peer / min(ours)
    out["limits"] = {"overhead_pct_of_floor": 15.0, "wall_over_fastest_peer": 0.7,
                     "equal_accuracy_speedup_vs_faster_peer": 3.0, "real_time_factor": 10.0}
    return out


def _f(x, fmt, scale=1.0):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        width = "".join(ch for ch in fmt.split(".")[0] if ch.isdigit())
        return "-".rjust(int(width) if width else 1)
    return format(x * scale, fmt)


def format_tables(res) -> str:
    """Both tables, the targets and the notes as text."""
    s = res["settings"]
    la = res["load_average"]
    L = [f"Newt default scenario, 0-{s['stop_time']:g} s at {1e3 * s['step']:g} ms; "
         f"median of {s['repeats']} interleaved rounds after a warm-up; "
         f"{res['machine']['cpus']} CPUs, load average (1/5/15 min) "
         f"{'/'.join(f'{x:.2f}' for x in la['start'])} at start, "
         f"{'/'.join(f'{x:.2f}' for x in la['end'])} at end",
         "",
         f"{'runner':<27} {'wall s':>6} {'cpu s':>6} {'setup':>5} {'us/step':>7} {'loop us':>7} "
         f"{'ovh us':>6} {'ovh %':>6} {'cpu %':>6} {'loop %':>6} {'RTF':>5} {'e(y_v) mm':>9} "
         f"{'e(wt) mm':>8} {'RSS MiB':>7}"]
    for r in res["table1"]:
        e = r["errors"] or {}
        L.append(f"{r['label']:<27} {_f(r['wall_s'], '6.2f')} {_f(r['cpu_s'], '6.2f')} "
                 f"{_f(r['setup_s'], '5.2f')} {_f(r['us_per_step'], '7.1f')} "
                 f"{_f(r.get('loop_us_per_step'), '7.1f')} "
                 f"{_f(r.get('overhead_us_per_step'), '6.1f')} "
                 f"{_f(r.get('overhead_pct_of_floor'), '6.1f')} "
                 f"{_f(r.get('cpu_overhead_pct_of_floor'), '6.1f')} "
                 f"{_f(r.get('cpu_loop_overhead_pct_of_floor'), '6.1f')} "
                 f"{_f(r['real_time_factor'], '5.1f')} "
                 f"{_f(e.get('QuarterCar.y_v'), '9.4f', 1e3)} "
                 f"{_f(e.get('QuarterCar.wheel_travel'), '8.4f', 1e3)} "
                 f"{_f(r['peak_rss_mib'], '7.0f')}"
                 + (f"  FAILED: {r['failed']}" if r["failed"] else ""))
    L.append("wall/cpu s: medians (cpu = process CPU time, all threads); setup = wall of a "
             f"{s['setup_probe_steps']}-step run; us/step = wall / steps; loop us = the stepping "
             "loop alone (wall, where measurable), per step; ovh = wall - floor wall of the same "
             "round, per step and in % of the floor; cpu % = the same on CPU time; loop % = CPU "
             "time of the loops alone vs the floor's loop; RTF = simulated / wall time; RSS = peak "
             "resident set (VmHWM) of the runner's worker process; e = max |error| vs the "
             "monolithic reference")
    pr = res.get("paired")
    if pr:
        any_r = next(iter(pr.values()))
        L += ["", f"Paired loops (floor and ours back to back, order alternating, "
                  f"{any_r['pairs']} pairs of {any_r['stop_time']:g} s): master overhead of the "
                  "stepping loop in % of the floor's loop, CPU time (median, min..max), and us "
                  "per step"]
        for r, x in pr.items():
            mm = x["cpu_loop_overhead_pct_min_max"] or [math.nan, math.nan]
            L.append(f"  {RUNNERS[r][0]:<24} {_f(x['cpu_loop_overhead_pct_of_floor'], '6.1f')} % "
                     f"({_f(mm[0], '.1f')} .. {_f(mm[1], '.1f')}), "
                     f"{_f(x['cpu_loop_overhead_us_per_step'], '.1f')} us/step; wall "
                     f"{_f(x['wall_loop_overhead_pct_of_floor'], '.1f')} %")
    if "table2" in res:
        t2 = res["table2"]
        L += ["", f"Accuracy per cost: largest step with max |e(y_v)| <= "
                  f"{100 * s['threshold']:g} % of peak |y_v| ({1e3 * t2['limit_y_v']:.4f} mm); "
                  f"candidates {', '.join(format(c, 'g') for c in s['candidates_ms'])} ms",
              f"{'runner':<27} {'step ms':>7} {'e(y_v) mm':>9} {'wall s':>7} {'cpu s':>7}  "
              f"tried (ms: e mm)"]
        for r in t2["rows"]:
            tried = ", ".join(f"{k}: {1e3 * v:.4f}" for k, v in
                              sorted(r["tried"].items(), key=lambda kv: float(kv[0])))
            L.append(f"{r['label']:<27} {_f(r['step'], '7.2f', 1e3)} "
                     f"{_f(r['error_y_v'], '9.4f', 1e3)} {_f(r['wall_s'], '7.2f')} "
                     f"{_f(r.get('cpu_s'), '7.2f')}  {tried}")
    if "table3" in res:
        L += format_adaptive(res["table3"])
    tg = res.get("targets", {})
    lim = tg.get("limits", {})
    if tg:
        L += ["", "Targets (overhead <= 15 % of the floor; wall <= 0.7 x the faster peer; >= 3x "
                  "faster than the faster peer at equal accuracy; RTF >= 10):"]
        for r in OURS:
            if r in tg:
                x = tg[r]
                L.append(f"  {RUNNERS[r][0]:<22} overhead "
                         f"{_f(x['overhead_pct_of_floor'], '.1f')} % wall, "
                         f"{_f(x['cpu_overhead_pct_of_floor'], '.1f')} % cpu "
                         f"(loop {_f(x['cpu_loop_overhead_pct_of_floor'], '.1f')} %, paired "
                         f"{_f(x['paired_cpu_loop_overhead_pct_of_floor'], '.1f')} %); "
                         f"vs faster peer {_f(x['wall_over_fastest_peer'], '.3f')} x wall, "
                         f"{_f(x['cpu_over_fastest_peer'], '.3f')} x cpu; "
                         f"RTF {_f(x['real_time_factor'], '.1f')}")
        if "equal_accuracy_speedup_vs_faster_peer" in tg:
            L.append(f"  equal accuracy: best of ours "
                     f"{tg['equal_accuracy_speedup_vs_faster_peer']:.2f}x "
                     f"faster (wall) than the faster peer, "
                     f"{_f(tg.get('equal_accuracy_cpu_speedup_vs_faster_peer'), '.2f')}x (cpu); "
                     f"limit {lim.get('equal_accuracy_speedup_vs_faster_peer')}x")
    notes = res.get("notes", {})
    if "fmpy_as_is" in notes:
        L += ["", "FMPy simulate_ssp unmodified on this SSP (the benchmark row patches both, "
                  "setup-time only):"]
        for k, v in notes["fmpy_as_is"].items():
            L.append(f"  {k}: {v or 'ran'}")
    ri = res.get("reference")
    if ri:
        L.append(f"reference: solve_ivp {ri['method']} rtol {ri['rtol']:g} on a "
                 f"{1e3 * ri['grid']:g} ms grid, peak |y_v| {1e3 * ri['peak_y_v']:.3f} mm; "
                 "benchmark took "
                 f"{res['benchmark_wall_s']:.0f} s")
    return "\n".join(L)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o))


def bench_main(args) -> int:
    from newt_cosim.run import ensure_ssp

    ssp = Path(args.ssp) if args.ssp else ensure_ssp()
    if args.quick:
        args.stop_time = args.stop_time or 0.05
        args.repeats = 1
        args.accuracy_repeats = 1
        args.candidates = args.candidates or "1,2.5,5"
        args.fmpy_as_is_stop = 0.005
        args.pairs = 1
    res = run_benchmark(
        ssp, step=args.step * 1e-3, stop=args.stop_time or 30.0, repeats=args.repeats,
        runners=args.runners.split(",") if args.runners else None,
        candidates_ms=[float(c) for c in (args.candidates or ",".join(
            format(c, "g") for c in DEFAULT_CANDIDATES_MS)).split(",")],
        accuracy_repeats=args.accuracy_repeats, threshold=args.threshold,
        accuracy=not args.no_accuracy, fmpy_as_is_stop=args.fmpy_as_is_stop, pairs=args.pairs,
        pair_stop=args.pair_stop, quiet=args.quiet,
        work_dir=args.keep, tolerances=[float(x) for x in args.tolerances.split(",")])
    print(format_tables(res))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=2, default=_json_default))
        print(f"written: {args.json}")
    failed = [r["runner"] for r in res["table1"] if r["failed"]]
    return 1 if failed else 0


def add_parser(subparsers) -> None:
    """Register ``bench`` (``newt_cosim.cli`` SUBCOMMAND_MODULES entry ``bench``)."""
    from newt_cosim import paths

    p = subparsers.add_parser("bench",
                              help="benchmark our master vs FMPy, libcosim and the FMI floor",
                              description=__doc__.split("\n\n")[1],
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("ssp", nargs="?", default=None, help="Newt SSP (default: the built one)")
    p.add_argument("--step", type=float, default=1.0, help="macro step of table 1, ms (default 1)")
    p.add_argument("--stop-time", type=float, default=None, help="s (default 30)")
    p.add_argument("--repeats", type=int, default=5, help="timed rounds of table 1 (default 5)")
    p.add_argument("--accuracy-repeats", type=int, default=3,
                   help="timed runs per runner at its table-2 step (default 3)")
    p.add_argument("--candidates", default=None,
                   help="table-2 candidate steps, ms (default 0.25,0.5,1,2,2.5,5,10)")
    p.add_argument("--threshold", type=float, default=0.01,
                   help="table-2 criterion: e(y_v) < threshold * peak |y_v| (default 0.01)")
    p.add_argument("--runners", default=None, help=f"comma list of {','.join(RUNNERS)}")
    p.add_argument("--tolerances", default=",".join(format(t, "g") for t in DEFAULT_TOLERANCES),
                   help="table-3 candidate tolerances of the adaptive runners "
                        "(default %(default)s)")
    p.add_argument("--no-accuracy", action="store_true", help="skip table 2")
    p.add_argument("--fmpy-as-is-stop", type=float, default=6.0,
                   help="s simulated by the unmodified-FMPy check (0 = skip; default 6)")
    p.add_argument("--pairs", type=int, default=12,
                   help="back-to-back (floor, ours) pairs per configuration (default 12; 0 = none)")
    p.add_argument("--pair-stop", type=float, default=6.0,
                   help="s simulated per pair run (default 6: standstill and 1 s of acceleration; "
                        "short runs keep each pair inside one load pattern of a shared machine)")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 0.05 s, one round, candidates 1,2.5,5 ms")
    p.add_argument("--json", default=str(paths.runs_dir() / "bench.json"),
                   help="write the result here")
    p.add_argument("--keep", default=None, help="keep worker logs and result arrays in this folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=bench_main)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m newt_cosim.bench.master")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["bench", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
