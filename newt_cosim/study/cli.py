"""``sweep`` subcommand: run or resume a study (``newt-cosim sweep SPEC --out DIR``).

The engine is generic (any SSP): it reads a TOML or YAML study spec, samples the varied
parameters (list, range, full grid, zipped lists or a seeded Latin hypercube), keys every run by
a hash of its inputs, runs the co-simulations on Dask worker processes (a ``LocalCluster``
with one thread per worker by default: pythonfmu FMUs share their process's interpreter; or an
existing cluster, ``--scheduler tcp://host:port``), computes the KPIs in the worker and
collects one table row per run. Everything application-specific (derived parameters, named
scenarios, pre-steps, named KPIs) comes from the *application* the spec names
(``[study] application``). Spec format, KPIs and examples: ``docs/studies.md``.
"""

from __future__ import annotations

import argparse
import sys
import time

from .application import APPLICATIONS
from .engine import run_study
from .errors import ClusterError, StudyError
from .select import format_selection
from .spec import load_study


def sweep_main(args) -> int:
    """``newt-cosim sweep SPEC --out DIR``: exit 0 all runs ok, 1 some failed, 2 bad spec,
    3 the Dask cluster cannot be reached or started."""
    try:
        study = load_study(args.spec, args.default_application)
        if args.application:
            study.application = args.application
        t = time.perf_counter()
        res = run_study(study, args.out, scheduler=args.scheduler, max_workers=args.max_workers,
                        keep_runs=args.keep_runs, serial=args.serial,
                        retry_failed=args.retry_failed, progress=not args.quiet,
                        plots=not args.no_plots, connect_timeout=args.connect_timeout,
                        batch_size=args.batch_size)
    except (StudyError, ValueError) as exc:
        print(f"error[{type(exc).__name__}]: {exc}", file=sys.stderr)
        return 2
    except ClusterError as exc:
        print(f"error[ClusterError]: {exc} (finished runs are kept in {args.out}/runs.jsonl)",
              file=sys.stderr)
        return 3
    wall = time.perf_counter() - t
    if not args.quiet:
        print(f"{study.name}: {len(res.rows)} runs ({res.executed} run, {res.skipped} already "
              f"done), {len(res.failed)} not ok, {wall:.1f} s")
        for r in res.failed:
            print(f"  run {r['run']} {r['key']} {r['status']}: {r['error']}")
        if res.selection is not None:
            print(format_selection(res.selection))
        print(f"table: {res.csv} , {res.parquet}")
        for p in res.plots:
            print(f"plot: {p}")
    return 1 if res.failed else 0


def add_parser(subparsers, default_application: str = "generic") -> None:
    """Register ``sweep``; ``default_application``: for specs without
    ``[study] application``."""
    p = subparsers.add_parser(
        "sweep", help="run a design study (parameter sweep) on Dask",
        description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", help="study spec (TOML, or YAML for .yaml/.yml), see docs/studies.md")
    p.add_argument("--out", required=True, metavar="DIR", help="study folder (resumable)")
    p.add_argument("--scheduler", default=None, metavar="tcp://host:port",
                   help="use an existing Dask cluster instead of a LocalCluster")
    p.add_argument("--connect-timeout", type=float, default=30.0, metavar="S",
                   help="with --scheduler: seconds to wait for the scheduler and its first "
                        "worker (default 30)")
    p.add_argument("--max-workers", type=int, default=None, metavar="N",
                   help="LocalCluster worker processes (default: CPU count); with --scheduler: "
                        "at most N runs in flight")
    p.add_argument("--batch-size", type=int, default=None, metavar="N",
                   help="runs per Dask task (default: about 8 tasks per worker, at most 16)")
    p.add_argument("--serial", action="store_true", help="no Dask: run in this process")
    p.add_argument("--keep-runs", action="store_true", help="keep every run folder in DIR/runs/")
    p.add_argument("--retry-failed", action="store_true", help="rerun failed runs on resume")
    p.add_argument("--application", default=None,
                   help=f"override [study] application ({', '.join(APPLICATIONS)}, or a "
                        f"module)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=sweep_main, default_application=default_application)


def main(argv=None) -> int:
    """``python -m newt_cosim.study sweep SPEC --out DIR`` (the generic application by
    default)."""
    parser = argparse.ArgumentParser(prog="python -m newt_cosim.study")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)
