"""Study throughput: runs per second of a seeded LHS study on the native and the PythonFMU SSP,
with the stepping floor beside it, and the whole ``newt-cosim sweep`` command.

Study: vehicle mass ``vehicle.m`` in [300, 340] kg x wheel damping ``QuarterCar.c_w`` in
[1000, 2000] N s/m, a seeded Latin hypercube, braking scenario (18.5 s to brake release +
0.5 s, ~5.5 s simulated) at 2 ms, KPIs dive_braking, spring_share_braking, stopping_distance.

Table 1, steady state (one LocalCluster of ``--workers`` processes kept for the whole
benchmark, so cluster start-up is not in it): per round and SSP one study of ``--runs`` (native)
or ``--python-runs`` (PythonFMU) runs; runs/s = runs / dispatch wall time (first batch
submitted -> last row in). Beside it the *stepping floor*: the stepping alone of one run
(the macro-step loop, timed between the first and the last progress tick of a run on kept
instances, scaled to all steps), measured right after the study in every worker at once (the
same processes and the same contention as the study's runs), as runs/s = workers / stepping
time; the share is runs/s over floor runs/s (1.0 would be a study that costs nothing but
stepping).

Table 2, whole command: ``python -m newt_cosim sweep SPEC --out DIR --quiet --no-plots
--max-workers W`` timed as a process (start-up, cluster, sampling, runs, table), ``--whole``
(native) and ``--whole-python`` runs. With ``--baseline DIR`` (a checkout of other code, put
first on ``PYTHONPATH``) each round times both, alternating which goes first, and reports
the ratio per pair (of wall and of CPU time: the CPU time of the whole process tree, which
a busy shared machine moves far less than the wall time). Table 3 is the CPU time per run in
the workers (stepping thread, whole run), measured with the stepping floor.
``--python-baseline SSP`` is a PythonFMU SSP of other FMUs (built by
the baseline's ``build_fmus.py``): it adds a steady-state row ``pythonfmu-base`` (this
checkout's master on those FMUs, alternating with the other rows, so the two PythonFMU rows
compare the FMUs alone) and is the SSP of the baseline's whole PythonFMU command.

SSPs and rounds alternate, so a host whose load moves (a shared 2-core VM) moves both sides of
every comparison; the spread (min-max over rounds) is printed next to the median. Run
``uptime`` before and after. Figures: docs/benchmarks.md.

    python -m newt_cosim.bench.study [--rounds 3] [--workers 2] [--runs 400]
        [--python-runs 60] [--whole 1000] [--whole-python 100] [--baseline DIR]
        [--native SSP] [--python SSP] [--python-baseline SSP] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from newt_cosim.paths import build_dir
from newt_cosim.study import dispatch, load_study, run_study

KPIS = ["dive_braking", "spring_share_braking", "stopping_distance"]


def spec_text(system, runs: int, seed: int = 1) -> str:
    """The benchmark's study spec (TOML) on ``system`` with ``runs`` LHS samples."""
    kpis = ", ".join(f'"{k}"' for k in KPIS)
    return f'''[study]
name = "bench-study {runs} runs"
application = "newt"
system = "{Path(system).resolve()}"
scenario = "braking"
kpis = [{kpis}]

[simulation]
step = 0.002

[parameters]
"vehicle.m" = {{ low = 300, high = 340 }}
"QuarterCar.c_w" = {{ low = 1000, high = 2000 }}

[sampling]
method = "lhs"
samples = {runs}
seed = {seed}
'''


def _spec(folder, system, runs, name):
    path = Path(folder) / f"{name}-{runs}.toml"
    path.write_text(spec_text(system, runs))
    return path


def run_costs(spec_path, n: int = 10) -> dict:
    """Medians over ``n`` runs on kept instances (the first, which loads the FMUs, not
    counted): wall and CPU time of the stepping alone of one run, CPU time of the whole run
    (``app.expand`` and ``simulate``), s. CPU times: of the stepping thread
    (``time.thread_time`` at the first and the last progress tick, which the run thread
    calls), of the process for the whole run; on a machine shared with other jobs they move
    far less than wall times."""
    from newt_cosim.study import plan_runs
    from newt_cosim.study_newt.application import APPLICATION as app
    from orchestrator import simulate
    from orchestrator.reuse import RunCache

    tasks = plan_runs(load_study(spec_path, "newt"))[:n + 1]
    wall, cpu, run_cpu = [], [], []
    with RunCache() as cache:
        for i, task in enumerate(tasks):
            c0 = time.process_time()
            plan = app.expand(task["run"])
            ticks = []
            simulate(task["system"], cache=cache, raise_on_failure=True,
                     progress=lambda f, ticks=ticks: ticks.append(
                         (time.perf_counter(), time.thread_time(), f)),
                     **plan.simulate)
            c1 = time.process_time()
            (t1, u1, f1), (t2, u2, f2) = ticks[0], ticks[-1]
            if i:       # the first run loads the FMUs
                wall.append((t2 - t1) / (f2 - f1))
                cpu.append((u2 - u1) / (f2 - f1))
                run_cpu.append(c1 - c0)
    return {"stepping_s": statistics.median(wall), "stepping_cpu_s": statistics.median(cpu),
            "run_cpu_s": statistics.median(run_cpu)}


def steady(client, spec_path, workers) -> dict:
    """One study on the warm cluster: runs/s of its dispatch, in-worker time per run."""
    study = load_study(spec_path, "newt")
    with tempfile.TemporaryDirectory() as d:
        res = run_study(study, d, client=client, progress=False, plots=False)
    bad = [r for r in res.rows if r["status"] != "ok"]
    if bad:
        raise RuntimeError(f"{len(bad)} runs not ok: {bad[0]['error']}")
    n = len(res.rows)
    return {"runs": n, "run_s": res.timing["run_s"], "runs_per_s": n / res.timing["run_s"],
            "in_worker_ms": 1e3 * statistics.median(r["wall_time_s"] for r in res.rows),
            "batch_size": res.timing.get("batch_size", 1), "workers": workers}


def whole(spec_path, workers, pythonpath=None) -> tuple[float, float]:
    """Wall time and CPU time (the process and every process it waited for: its cluster's
    workers) of the whole ``python -m newt_cosim sweep`` process, s."""
    import resource

    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), env.get("PYTHONPATH", "")])
    def children_cpu():
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)
        return ru.ru_utime + ru.ru_stime

    with tempfile.TemporaryDirectory() as d:
        c = children_cpu()
        t = time.perf_counter()
        # run from the empty folder: ``python -m`` puts the working directory first on the
        # module path, before PYTHONPATH, and a checkout there would shadow the baseline
        proc = subprocess.run([sys.executable, "-m", "newt_cosim", "sweep", str(spec_path),
                               "--out", "out", "--quiet", "--no-plots", "--max-workers",
                               str(workers)], env=env, cwd=d, capture_output=True, text=True)
        wall = time.perf_counter() - t
        cpu = children_cpu() - c
    if proc.returncode != 0:
        raise RuntimeError(f"sweep {spec_path} ({pythonpath or 'this checkout'}) exited "
                           f"{proc.returncode}: {proc.stderr.strip()[-500:]}")
    return wall, cpu


def _spread(xs, fmt="{:.1f}"):
    return f"{fmt.format(statistics.median(xs))} ({fmt.format(min(xs))}-{fmt.format(max(xs))})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--native", default=str(build_dir() / "ssp/NewtFrontSuspension-native.ssp"))
    ap.add_argument("--python", default=str(build_dir() / "ssp/NewtFrontSuspension.ssp"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--runs", type=int, default=400, help="native runs per steady-state study")
    ap.add_argument("--python-runs", type=int, default=60)
    ap.add_argument("--whole", type=int, default=1000,
                    help="native runs of the whole-command study (0: none)")
    ap.add_argument("--whole-python", type=int, default=0)
    ap.add_argument("--baseline", default=None, metavar="DIR",
                    help="also time the whole command with this checkout first on PYTHONPATH")
    ap.add_argument("--python-baseline", default=None, metavar="SSP",
                    help="PythonFMU SSP of the baseline's FMUs: a steady-state row of its own "
                         "and the baseline's whole PythonFMU command")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    for p in (args.native, args.python, args.python_baseline):
        if p is not None and not Path(p).is_file():
            print(f"error: SSP {p} not found (python build_fmus.py builds build/ssp)",
                  file=sys.stderr)
            return 2
    ssps = {"native": (args.native, args.runs, args.whole),
            "pythonfmu": (args.python, args.python_runs, args.whole_python)}
    if args.python_baseline:
        ssps["pythonfmu-base"] = (args.python_baseline, args.python_runs, 0)
    tmp = tempfile.mkdtemp(prefix="bench_study_")
    specs = {k: _spec(tmp, p, n, k) for k, (p, n, _) in ssps.items() if n}
    wspecs = {k: _spec(tmp, p, w, k + "-whole") for k, (p, _, w) in ssps.items() if w}
    # the baseline's whole command runs on its own PythonFMU SSP when one is given
    bspecs = dict(wspecs)
    if args.python_baseline and "pythonfmu" in wspecs:
        bspecs["pythonfmu"] = _spec(tmp, args.python_baseline, args.whole_python,
                                    "pythonfmu-base-whole")
    from dask.distributed import Client

    load0 = os.getloadavg()
    cluster = dispatch.local_cluster(args.workers)
    client = Client(cluster)
    client.wait_for_workers(args.workers)
    client.run(dispatch.warm_up, "newt")
    rows = {k: [] for k in specs}
    wrows = {(k, who): [] for k in wspecs for who in (["current"] + (["baseline"] if
                                                                         args.baseline else []))}
    wcpu = {key: [] for key in wrows}
    try:
        for i in range(max(1, args.rounds)):
            order = list(specs) if i % 2 == 0 else list(specs)[::-1]
            for k in order:
                r = steady(client, specs[k], args.workers)
                per_worker = list(client.run(run_costs, str(specs[k])).values())
                for key, name in (("stepping_ms", "stepping_s"),
                                  ("stepping_cpu_ms", "stepping_cpu_s"),
                                  ("run_cpu_ms", "run_cpu_s")):
                    r[key] = 1e3 * statistics.median(c[name] for c in per_worker)
                r["floor_runs_per_s"] = args.workers / (r["stepping_ms"] / 1e3)
                rows[k].append(r)
            for k in wspecs:
                sides = [("current", None)] + ([("baseline", args.baseline)]
                                               if args.baseline else [])
                for who, path in (sides if i % 2 == 0 else sides[::-1]):
                    spec = bspecs[k] if who == "baseline" else wspecs[k]
                    wall, cpu = whole(spec, args.workers, path)
                    wrows[k, who].append(wall)
                    wcpu[k, who].append(cpu)
    finally:
        client.close()
        cluster.close()
    load1 = os.getloadavg()
    print(f"Study throughput, {args.workers} workers, {args.rounds} rounds, median (min-max); "
          f"load average {load0[0]:.1f} before, {load1[0]:.1f} after")
    print(f"{'SSP':14} {'runs':>5} {'batch':>5} {'runs/s':>18} {'in-worker ms':>18} "
          f"{'stepping ms':>16} {'floor runs/s':>19} {'share':>6}")
    for k, rs in rows.items():
        share = statistics.median(r["runs_per_s"] / r["floor_runs_per_s"] for r in rs)
        print(f"{k:14} {rs[0]['runs']:5d} {rs[0]['batch_size']:5d} "
              f"{_spread([r['runs_per_s'] for r in rs]):>18} "
              f"{_spread([r['in_worker_ms'] for r in rs]):>18} "
              f"{_spread([r['stepping_ms'] for r in rs], '{:.2f}'):>16} "
              f"{_spread([r['floor_runs_per_s'] for r in rs], '{:.0f}'):>19} {share:6.2f}")
    print(f"\nCPU per run in the workers, ms (kept instances, serial), median (min-max)\n"
          f"{'SSP':14} {'stepping CPU':>22} {'whole run CPU':>22}")
    for k, rs in rows.items():
        print(f"{k:14} {_spread([r['stepping_cpu_ms'] for r in rs], '{:.2f}'):>22} "
              f"{_spread([r['run_cpu_ms'] for r in rs], '{:.2f}'):>22}")
    if wrows:
        print("\nWhole `python -m newt_cosim sweep` command (s, median (min-max))")
        for (k, who), ws in wrows.items():
            n = ssps[k][2]
            print(f"  {k:10} {who:9} {n:6d} runs  {_spread(ws, '{:.2f}')} s  "
                  f"{_spread([n / w for w in ws])} runs/s; CPU {_spread(wcpu[k, who])} s")
        if args.baseline:
            for k in wspecs:
                for what, table in (("wall", wrows), ("CPU", wcpu)):
                    ratios = [b / c for b, c in zip(table[k, "baseline"], table[k, "current"],
                                                    strict=True)]
                    print(f"  {k:10} baseline / current per pair, {what}: "
                          f"{', '.join(f'{x:.2f}x' for x in ratios)}; median "
                          f"{statistics.median(ratios):.2f}x")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(
            {"steady": rows, "whole": {f"{k}/{w}": v for (k, w), v in wrows.items()},
             "whole_cpu": {f"{k}/{w}": v for (k, w), v in wcpu.items()},
             "load": [load0, load1], "args": vars(args)}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
