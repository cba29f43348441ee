"""Whole-process wall time of one run: ``python -m orchestrator run`` against libcosim.

Each runner is a fresh Python process doing all a user's single run does: start the
interpreter, import, read the SSP, run the default experiment at step ``h`` recording the two
signals of :data:`newt_cosim.bench.runners.SIGNALS`, write a CSV, exit. The processes run in
alternating pairs (the order flips every pair, so a drift of the machine's load hits both
alike) and the figure is the median of the per-pair ratios, with their spread.

The libcosim process is kept as lean as Python allows: ``libcosimpy``, the standard library
and nothing else (the SSP unpacked with zipfile, the baseline ``.ssv`` read with ElementTree
and applied through the initial-value API, since libcosim ignores system-level parameter
bindings; the CSV written by hand).

``python -m newt_cosim.bench.whole [--ssp SSP] [--step H] [--pairs N] [--before DIR]``;
``--before DIR`` adds a third process, ``python -m orchestrator run`` from another checkout
(e.g. the previous commit, ``git archive``-d into DIR), paired with the same alternation.
Before measuring, the bytecode of each orchestrator package measured is compiled
(:func:`compile_bytecode`), as an installed package's is.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from newt_cosim.bench.runners import SIGNALS
from newt_cosim.paths import build_dir

LIBCOSIM_PROCESS = r"""
import sys, tempfile, zipfile
from pathlib import Path
from xml.etree import ElementTree as ET
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

ssp, h, out, signals = sys.argv[1], float(sys.argv[2]), Path(sys.argv[3]), sys.argv[4:]
log_output_level(CosimLogLevel.ERROR)
with tempfile.TemporaryDirectory() as d:
    with zipfile.ZipFile(ssp) as z:
        z.extractall(d)
    ssd = ET.parse(Path(d) / "SystemStructure.ssd").getroot()
    stop = float(next(e for e in ssd.iter() if e.tag.endswith("DefaultExperiment"))
                 .get("stopTime"))
    n = int(round(stop / h))
    h_ns = int(round(h * 1e9))
    ex = CosimExecution.from_ssp_file(d, step_size=h_ns)
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    refs = {c: {v.name.decode(): v.reference for v in ex.slave_variables(i)}
            for c, i in idx.items()}
    setters = {"Real": (ex.real_initial_value, float), "Integer": (ex.integer_initial_value, int),
               "Boolean": (ex.boolean_initial_value, lambda v: v.lower() in ("true", "1")),
               "String": (ex.string_initial_value, str)}
    ssv = ET.parse(Path(d) / "resources" / "baseline.ssv").getroot()
    for p in (e for e in ssv.iter() if e.tag.endswith("}Parameter")):
        comp, var = p.get("name").split(".", 1)
        value = p[0]
        fn, conv = setters[value.tag.rsplit("}", 1)[1]]
        fn(idx[comp], refs[comp][var], conv(value.get("value")))
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    keys = [tuple(s.split(".", 1)) for s in signals]
    for c, v in keys:
        obs.start_time_series(idx[c], refs[c][v], CosimVariableType.REAL)
    if not ex.simulate_until(n * h_ns):
        sys.exit("libcosim simulate_until failed")
    cols, times = [], None
    for c, v in keys:
        times, _, vals = obs.time_series_real_samples(idx[c], refs[c][v], from_step=0,
                                                      sample_count=n + 1)
        cols.append(vals)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.csv", "w") as f:
        f.write(",".join(["time", *signals]) + "\n")
        for k, t in enumerate(times):
            f.write(",".join([repr(t * 1e-9), *(repr(col[k]) for col in cols)]) + "\n")
    del obs, ex
"""


def commands(ssp, h, out_dir, before=None):
    """name -> (argv, cwd, env) of each whole-process runner."""
    ours = [sys.executable, "-m", "orchestrator", "run", str(ssp), "--step", repr(h)]
    for s in SIGNALS:
        ours += ["--record", s]
    run = {"ours": ([*ours, "--out", str(out_dir / "ours")], None, None),
           "libcosim": ([sys.executable, "-c", LIBCOSIM_PROCESS, str(ssp), repr(h),
                         str(out_dir / "libcosim"), *SIGNALS], None, None)}
    if before is not None:
        env = dict(os.environ, PYTHONPATH=str(before))
        run["before"] = ([*ours, "--out", str(out_dir / "before")], str(before), env)
    return run


def wall(argv, cwd, env):
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def compile_bytecode(*packages):
    """Compile the packages' bytecode, as ``pip install`` does for an installed package (and
    as libcosimpy's is): an editable checkout under ``PYTHONDONTWRITEBYTECODE=1`` would
    otherwise compile every module from source in every process."""
    import compileall
    for p in packages:
        compileall.compile_dir(str(p), quiet=1)


def measure(ssp, h, pairs, before=None):
    """name -> list of walls (s), the runners alternating in order, reversed every round."""
    import orchestrator
    compile_bytecode(Path(orchestrator.__file__).parent,
                     *([Path(before) / "orchestrator"] if before is not None else []))
    with tempfile.TemporaryDirectory(prefix="newt_whole_") as d:
        cmds = commands(ssp, h, Path(d), before)
        for argv, cwd, env in cmds.values():      # warm-up: page cache, compiled kernels
            wall(argv, cwd, env)
        walls = {name: [] for name in cmds}
        names = list(cmds)
        for k in range(pairs):
            for name in (names if k % 2 == 0 else names[::-1]):
                walls[name].append(wall(*cmds[name]))
    return walls


def report(walls):
    lines = [f"{'process':10s} {'median s':>9s} {'min s':>7s} {'max s':>7s}"]
    for name, w in walls.items():
        lines.append(f"{name:10s} {statistics.median(w):9.3f} {min(w):7.3f} {max(w):7.3f}")
    base = walls["libcosim"]
    for name in (n for n in walls if n != "libcosim"):
        r = [a / b for a, b in zip(walls[name], base, strict=True)]
        lines.append(f"{name} / libcosim: median {statistics.median(r):.2f}x "
                     f"(pairs {min(r):.2f}-{max(r):.2f}x, n={len(r)})")
    if "before" in walls:
        r = [a / b for a, b in zip(walls["ours"], walls["before"], strict=True)]
        lines.append(f"ours / before: median {statistics.median(r):.2f}x "
                     f"(pairs {min(r):.2f}-{max(r):.2f}x)")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m newt_cosim.bench.whole", description=__doc__)
    ap.add_argument("--ssp", type=Path, default=None,
                    help="default: the build's NewtFrontSuspension-native.ssp")
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--pairs", type=int, default=7)
    ap.add_argument("--before", type=Path, default=None)
    args = ap.parse_args(argv)
    ssp = args.ssp or build_dir() / "ssp" / "NewtFrontSuspension-native.ssp"
    print(report(measure(ssp.resolve(), args.step, args.pairs, args.before)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
