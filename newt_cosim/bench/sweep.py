"""Throughput of a 40-run Newt sweep on a LocalCluster of 1 and 2 worker processes.

Study: quarter car k_w (8 values) x c_w (5 values), braking scenario (18.5 s to brake release
+ 0.5 s, ~5.4 s simulated at 1 ms), KPIs dive_braking, spring_share_braking, stopping_distance.
Measured per configuration: cluster start-up (workers started and warmed up: imports done, as
``sweep.run_tasks`` does), sweep wall time (tasks submitted -> last row),
the runs' own wall time inside the workers, and the per-run Dask overhead

    overhead = (sweep wall time * workers - sum of in-worker run times) / runs

(scheduling, (de)serialisation, result transfer and the client's journal/progress work; on a
2-core machine the client and scheduler share the cores with the workers). A separate no-op
measurement (200 trivial tasks on one worker) gives Dask's bare per-task round trip.

On a shared 2-core machine one sweep per configuration scatters widely, so the benchmark runs
``--rounds`` rounds (default 3), each a 1-worker and a 2-worker sweep in alternating order, and
reports the per-round speed-ups and their median; the machine ceiling (2 vs 1 plain CPU-bound
processes) is measured before and after, and just before each round (host load on a shared VM
moves it within minutes). Figures: docs/benchmarks.md.

    python -m newt_cosim.bench.sweep [--kw 8 --cw 5] [--rounds 3] [--json runs/bench_sweep.json]
                                     [--system SSP]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from newt_cosim.run import ensure_ssp
from newt_cosim.study import dispatch, run_study, study_from_dict


def study(n_kw: int = 8, n_cw: int = 5, system=None):
    return study_from_dict({
        "study": {"name": "bench", "application": "newt",
                  "system": str(system or ensure_ssp()),
                  "scenario": "braking",
                  "kpis": ["dive_braking", "spring_share_braking", "stopping_distance"]},
        "simulation": {"step": 0.001},
        "parameters": {"QuarterCar.k_w": {"start": 20000.0, "stop": 34000.0, "num": n_kw},
                       "QuarterCar.c_w": {"start": 1000.0, "stop": 2000.0, "num": n_cw}}})


def _noop(x):
    return x


def _spin(_=None):
    t = time.perf_counter()
    s = 0
    for i in range(3_000_000):
        s += i * i
    return time.perf_counter() - t


def cpu_ceiling(reps: int = 5) -> float:
    """Throughput ratio of 2 vs 1 CPU-bound Python processes right now (2.0 = two free cores;
    other processes on the machine lower it). Best of ``reps``."""
    import multiprocessing as mp

    one, two = [], []
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [0, 1], chunksize=1)
        for _ in range(reps):
            one.append(_spin())
            t = time.perf_counter()
            pool.map(_spin, [0, 1], chunksize=1)
            two.append(time.perf_counter() - t)
    return 2.0 * min(one) / min(two)


def dask_noop_overhead(n: int = 200) -> float:
    """Mean wall time per trivial task on a 1-worker LocalCluster, s."""
    from dask.distributed import Client, wait

    cl = dispatch.local_cluster(1)
    c = Client(cl)
    try:
        wait(c.map(_noop, range(10), pure=False))      # warm up
        t = time.perf_counter()
        futs = [c.submit(_noop, i, pure=False) for i in range(n)]
        for f in futs:
            f.result()
        return (time.perf_counter() - t) / n
    finally:
        c.close()
        cl.close()


def measure(workers: int, st) -> dict:
    from dask.distributed import Client

    t = time.perf_counter()
    cl = dispatch.local_cluster(workers)
    c = Client(cl)
    c.wait_for_workers(workers)
    c.run(dispatch.warm_up, st.application)   # as run_tasks does for its own clusters
    start = time.perf_counter() - t
    try:
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            res = run_study(st, d, client=c, progress=False, plots=False)
            wall = time.perf_counter() - t
    finally:
        c.close()
        cl.close()
    bad = [r for r in res.rows if r["status"] != "ok"]
    if bad:
        raise RuntimeError(f"{len(bad)} runs failed: {bad[0]['error']}")
    inside = sum(r["wall_time_s"] for r in res.rows)
    n = len(res.rows)
    return {"workers": workers, "runs": n, "cluster_start_s": start, "sweep_wall_s": wall,
            "runs_per_s": n / wall, "mean_run_s": inside / n,
            "overhead_per_run_s": (wall * workers - inside) / n}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kw", type=int, default=8)
    ap.add_argument("--cw", type=int, default=5)
    ap.add_argument("--json", default=None)
    ap.add_argument("--system", default=None, help="SSP (default: build/ssp, built if missing)")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median reported)")
    args = ap.parse_args(argv)
    st = study(args.kw, args.cw, args.system)
    noop = dask_noop_overhead()
    ceiling0 = cpu_ceiling()
    rounds = []
    for i in range(max(1, args.rounds)):
        order = (1, 2) if i % 2 == 0 else (2, 1)
        ceiling = cpu_ceiling(3)      # what the (shared) machine gives two processes right now
        got = {w: measure(w, st) for w in order}
        rounds.append((got[1], got[2], got[1]["sweep_wall_s"] / got[2]["sweep_wall_s"],
                       ceiling))
    ceiling1 = cpu_ceiling()
    speedups = [r[2] for r in rounds]
    speedup = statistics.median(speedups)
    print(f"{'round':>5} {'workers':>7} {'runs':>5} {'start s':>8} {'sweep s':>8} {'runs/s':>7} "
          f"{'run s':>7} {'overhead/run ms':>16}")
    for i, (one, two, _, _) in enumerate(rounds, 1):
        for r in (one, two):
            print(f"{i:5d} {r['workers']:7d} {r['runs']:5d} {r['cluster_start_s']:8.2f} "
                  f"{r['sweep_wall_s']:8.2f} {r['runs_per_s']:7.2f} {r['mean_run_s']:7.3f} "
                  f"{1e3 * r['overhead_per_run_s']:16.1f}")
    print(f"speed-up 2 vs 1 worker per round: {', '.join(f'{x:.2f}x' for x in speedups)}; "
          f"median {speedup:.2f}x (target >= 1.8x)")
    print("machine ceiling just before each round: "
          + ", ".join(f"{r[3]:.2f}x" for r in rounds))
    print(f"bare Dask task round trip {1e3 * noop:.2f} ms")
    print(f"machine ceiling (2 vs 1 CPU-bound processes, before/after): {ceiling0:.2f}x / "
          f"{ceiling1:.2f}x")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"rounds": [{"one": a, "two": b, "speedup": x}
                                                          for a, b, x, _ in rounds],
                                               "ceiling_per_round": [r[3] for r in rounds],
                                               "speedup_median": speedup, "noop_task_s": noop,
                                               "cpu_ceiling": [ceiling0, ceiling1]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
