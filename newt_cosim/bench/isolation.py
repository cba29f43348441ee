"""The cost of an isolated component: in-process against isolated, paired and alternating.

Each run is ``simulate(SSP, step=1e-3, record=[...])`` of the default scenario (30 s) in a fresh
Python process, timed inside it from just before ``simulate`` to just after (imports excluded,
setup and close included: what the benchmark runners time). Per round one in-process and one
isolated run (``isolate=[COMPONENT]``), the side that goes first alternating between rounds, so
a host whose load moves moves both sides of a pair. Printed: per side the median wall time with
its spread (min-max over rounds) and the real-time factor (simulated / wall, median and best);
the isolation cost per macro step (isolated minus in-process wall over the number of steps,
median and spread over the pairs), in wall time and in CPU time of both processes (the
master and its isolation host; on a loaded machine the CPU time is the steadier figure); the
round trips to the child per macro step; the load average before and after.

``--baseline DIR`` (a checkout of other code, put first on ``PYTHONPATH``) times the same two
sides with that code as well, in the same rounds, so the change of the isolated cost is paired
too. Figures: docs/benchmarks.md.

    python -m newt_cosim.bench.isolation [--rounds 7] [--ssp build/ssp/NewtWithGyro-native.ssp]
        [--component GyroStabilizer] [--stop-time 30] [--baseline DIR] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

from newt_cosim.paths import build_dir

# one run in a fresh process: prints {"wall": s, "cpu": s of this process and its reaped
# children (the isolation host), "steps": n, "requests": n or null}
_CHILD = r"""
import json, sys, time
from orchestrator import simulate
ssp, comp, stop = sys.argv[1], sys.argv[2], float(sys.argv[3])
iso = [comp] if sys.argv[4] == "1" else None
counted = {}
if iso:
    from orchestrator import isolation
    close = isolation.IsolatedInstance.close
    def counting_close(self, *a, **k):
        counted[self.name] = self.requests()
        return close(self, *a, **k)
    isolation.IsolatedInstance.close = counting_close
import resource
def cpu():
    return sum(getattr(resource.getrusage(who), f) for who in
               (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN) for f in ("ru_utime", "ru_stime"))
c0, t = cpu(), time.perf_counter()
r = simulate(ssp, stop_time=stop, step=1e-3, progress=False,
             record=["QuarterCar.y_v", "QuarterCar.wheel_travel"], isolate=iso)
wall, c1 = time.perf_counter() - t, cpu()
assert r.status == "ok", r.status
print(json.dumps({"wall": wall, "cpu": c1 - c0, "steps": len(r.time) - 1,
                  "requests": counted.get(comp)}))
"""


def one_run(ssp, component, stop, isolated, pythonpath=None) -> dict:
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), env.get("PYTHONPATH", "")])
    with tempfile.TemporaryDirectory() as d:
        # run from an empty folder: ``-c`` puts the working directory first on the module
        # path, and a checkout there would shadow the baseline
        p = subprocess.run([sys.executable, "-c", _CHILD, str(ssp), component, str(stop),
                            "1" if isolated else "0"], env=env, cwd=d, capture_output=True,
                           text=True, timeout=600)
    if p.returncode:
        raise RuntimeError(f"run ({'isolated' if isolated else 'in-process'}, "
                           f"{pythonpath or 'this checkout'}) exited {p.returncode}: "
                           f"{p.stderr.strip()[-500:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _spread(xs, fmt="{:.0f}"):
    return f"{fmt.format(statistics.median(xs))} ({fmt.format(min(xs))}-{fmt.format(max(xs))})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m newt_cosim.bench.isolation",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--ssp", default=str(build_dir() / "ssp" / "NewtWithGyro-native.ssp"))
    ap.add_argument("--component", default="GyroStabilizer", help="the component isolated")
    ap.add_argument("--stop-time", type=float, default=30.0)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--baseline", default=None, metavar="DIR",
                    help="also time this checkout (first on PYTHONPATH), in the same rounds")
    ap.add_argument("--json", default=None, metavar="FILE", help="write every run here")
    args = ap.parse_args(argv)
    codes = [("current", None)] + ([("baseline", args.baseline)] if args.baseline else [])
    sides = [(who, path, iso) for who, path in codes for iso in (False, True)]
    load0 = os.getloadavg()
    print(f"{args.ssp}, {args.component} isolated or not, {args.stop_time:g} s at 1 ms, "
          f"{args.rounds} rounds; load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}",
          flush=True)
    runs = {(who, iso): [] for who, _, iso in sides}
    for r in range(args.rounds):
        order = sides if r % 2 == 0 else sides[::-1]
        for who, path, iso in order:
            runs[who, iso].append(one_run(args.ssp, args.component, args.stop_time, iso, path))
        print(f"round {r + 1}: " + ", ".join(
            f"{who} {'isolated' if iso else 'in-process'} {1e3 * runs[who, iso][-1]['wall']:.0f}"
            " ms" for who, _, iso in sides), flush=True)
    load1 = os.getloadavg()
    print()
    print("| code | run | wall ms, median (min-max) | real-time factor, median / best |"
          " CPU ms (both processes) | round trips per step |")
    print("| --- | --- | --- | --- | --- | --- |")
    for who, _, iso in sides:
        rs = runs[who, iso]
        walls = [1e3 * x["wall"] for x in rs]
        rtf = [args.stop_time / x["wall"] for x in rs]
        req = rs[0]["requests"]
        trips = f"{req / rs[0]['steps']:.2f}" if req else "-"
        print(f"| {who} | {'isolated' if iso else 'in-process'} | {_spread(walls)} | "
              f"{statistics.median(rtf):.0f}x / {max(rtf):.0f}x | "
              f"{_spread([1e3 * x['cpu'] for x in rs])} | {trips} |")
    print()
    for who, _, _ in sides[::2]:
        steps = runs[who, False][0]["steps"]
        for what in ("wall", "cpu"):
            cost = [1e6 * (b[what] - a[what]) / steps
                    for a, b in zip(runs[who, False], runs[who, True], strict=True)]
            print(f"{who}: isolation cost per macro step, {what} (isolated - in-process, per "
                  f"pair) {_spread(cost, '{:.1f}')} us")
    print(f"load average before {load0[0]:.2f}, after {load1[0]:.2f} "
          f"(5 min {load1[1]:.2f}, 15 min {load1[2]:.2f}); {os.cpu_count()} CPUs")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({f"{who}-{'isolated' if iso else 'in-process'}": runs[who, iso]
                       for who, _, iso in sides} | {"load": [load0, load1]}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
