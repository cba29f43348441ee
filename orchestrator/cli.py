"""Command line: ``python -m orchestrator run SSP [options]``.

Exit codes (one per error class, see :mod:`orchestrator.errors`):
0 ok, 1 unexpected internal error, 2 usage error (argparse), 10 other OrchestratorError,
11 SSPError, 12 UnsafeArchiveError, 13 ConnectionError_, 14 ParameterError, 15 FMUError,
16 SimulationError, 17 InitialisationError, 18 OutputError, 19 ComponentCrashError,
130 SimulationInterrupted.

Every failure ends with exactly one line on stderr, ``error[<Class>]: <message>``, never a
traceback; the FMUs' own log messages go to ``manifest.json`` (and to stderr with
``--verbose``).
"""

import argparse
import json
import logging
import sys

from .errors import OrchestratorError

EXIT_CODES = {"ok": 0, "internal": 1, "usage": 2, "OrchestratorError": 10, "SSPError": 11,
              "UnsafeArchiveError": 12, "ConnectionError_": 13, "ParameterError": 14,
              "FMUError": 15, "SimulationError": 16, "InitialisationError": 17,
              "OutputError": 18, "ComponentCrashError": 19, "SimulationInterrupted": 130}


class OneLineParser(argparse.ArgumentParser):
    """argparse parser whose usage errors are one line ``error[usage]: ...``, exit code 2."""

    def error(self, message):
        print(f"error[usage]: {self.prog}: {message} (see --help)", file=sys.stderr)
        sys.exit(EXIT_CODES["usage"])


def one_line_errors(parser):
    """Give an existing parser (e.g. an application's subparser) one-line usage errors."""
    parser.error = OneLineParser.error.__get__(parser)
    return parser


def report(exc):
    """Print the one-line report of an exception; return the exit code."""
    if isinstance(exc, OrchestratorError):
        print(f"error[{type(exc).__name__}]: {exc}", file=sys.stderr)
        return exc.exit_code
    if isinstance(exc, KeyboardInterrupt):
        print("error[SimulationInterrupted]: interrupted by SIGINT", file=sys.stderr)
        return EXIT_CODES["SimulationInterrupted"]
    print(f"error[internal]: {type(exc).__name__}: {exc}", file=sys.stderr)
    return EXIT_CODES["internal"]


def configure_logging(quiet=False, verbose=False):
    """Console logging of a CLI run: warnings of the master; FMU messages only if verbose
    (they are always kept in manifest.json)."""
    logging.basicConfig(level=logging.ERROR if quiet else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("orchestrator.fmu").setLevel(logging.INFO if verbose
                                                   else logging.CRITICAL + 1)


def add_run_arguments(parser, ssp_required=True):
    """Add the ``run`` options to an argparse parser (reused by applications' CLIs).

    With ``ssp_required=False`` the SSP positional becomes optional (a default SSP is then
    given to :func:`run_from_args`).
    """
    parser.add_argument("ssp", nargs=None if ssp_required else "?", default=None,
                        help=".ssp archive, SSP folder or .ssd file")
    parser.add_argument("--stop-time", type=float, default=None,
                        help="stop time in s (default: the SSD's DefaultExperiment)")
    parser.add_argument("--start-time", type=float, default=None, help="start time in s")
    parser.add_argument("--step", type=float, required=False, default=None,
                        help="fixed macro step in s")
    parser.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"), default="jacobi")
    parser.add_argument("--extrapolation", type=int, choices=(0, 1, 2), default=None,
                        help="input extrapolation order (default: 0 at a fixed step, 1 with "
                             "--tolerance)")
    parser.add_argument("--parameter-set", default=None, metavar="NAME_OR_FILE.ssv",
                        help="resources/NAME.ssv next to the SSD, or a path to an .ssv file")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="C.V=X", help="override a parameter (repeatable)")
    parser.add_argument("--input", dest="inputs", action="append", default=[],
                        metavar="C.V=FILE.csv[:column]",
                        help="drive an unconnected Real input from a CSV table (repeatable)")
    parser.add_argument("--record", action="append", default=None, metavar="PATTERN",
                        help="record only matching 'C.v' names (glob, repeatable; 'all' for "
                             "every variable)")
    parser.add_argument("--component-step", dest="component_steps", action="append",
                        default=[], metavar="C=SECONDS",
                        help="communication step of component C, a whole multiple of --step "
                             "(multi-rate; repeatable)")
    parser.add_argument("--isolate", action="append", default=[], metavar="COMPONENT",
                        help="run this FMU in a child process: a crash or hang of it ends the "
                             "run with a clear error, results kept (repeatable; 'all')")
    parser.add_argument("--call-timeout", type=float, default=None, metavar="S",
                        help="kill an isolated component whose FMI call takes over S seconds")
    parser.add_argument("--integrator-tolerance", dest="integrator_tolerance", action="append",
                        default=None, metavar="[C=]RTOL",
                        help="relative tolerance of the integrator of the Model Exchange "
                             "components (all, or component C; repeatable; default: the SSD's "
                             "annotation, the FMU's DefaultExperiment tolerance, else 1e-6)")
    add_adaptive_arguments(parser)
    parser.add_argument("--out", default=None, metavar="DIR", help="run folder to write")
    parser.add_argument("--breadcrumbs", default=None, metavar="FILE",
                        help="keep in FILE what the run is doing (phase, component, FMI call, "
                             "time), left behind if the process dies (orchestrator.breadcrumbs)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, errors only")
    parser.add_argument("--verbose", action="store_true",
                        help="also print the FMUs' log messages (always in manifest.json)")
    return parser


def add_adaptive_arguments(parser):
    """Variable-step and iterative-coupling options (:mod:`orchestrator.adaptive`)."""
    g = parser.add_argument_group("error control and strong coupling")
    g.add_argument("--tolerance", type=float, default=None, metavar="RTOL",
                   help="variable macro step: relative tolerance of the estimated coupling "
                        "error of every connected input (--step is then the first step)")
    g.add_argument("--min-step", type=float, default=None, metavar="S",
                   help="smallest macro step, a hard floor (default: max step / 1e4, a soft "
                        "one: steps over the tolerance there are taken and marked)")
    g.add_argument("--max-step", type=float, default=None, metavar="S",
                   help="largest macro step (default: the SSD's errorControl annotation, "
                        "else run length / 100)")
    g.add_argument("--coupling", choices=("explicit", "iterative"), default="explicit",
                   help="iterative: repeat each macro step until the inputs converge")
    g.add_argument("--coupling-tolerance", type=float, default=1e-6, metavar="TOL",
                   help="iterative: relative convergence tolerance of the inputs")
    g.add_argument("--max-iterations", type=int, default=50, metavar="N",
                   help="iterative: iterations per macro step before giving up")
    g.add_argument("--acceleration", choices=("anderson", "none"), default="anderson",
                   help="iterative: IQN-ILS (Anderson) or plain fixed point")
    g.add_argument("--power-bond", dest="power_bonds", action="append", default=[],
                   metavar="A.F:B.v", help="force output A.F and velocity output B.v joined "
                   "by connections: energy residual in the manifest (repeatable)")
    return parser


def adaptive_kwargs(args):
    """The :func:`~orchestrator.simulation.simulate` keywords of those options."""
    return {name: getattr(args, name, default) for name, default in (
        ("tolerance", None), ("min_step", None), ("max_step", None), ("coupling", "explicit"),
        ("coupling_tolerance", 1e-6), ("max_iterations", 50), ("acceleration", "anderson"),
        ("power_bonds", None))}


def run_from_args(args, default_ssp=None):
    """Run a simulation from parsed arguments; returns the process exit code.

    Prints one clear line on failure (``error[<Class>]: message``) to stderr.
    """
    ssp = args.ssp or default_ssp
    configure_logging(args.quiet, getattr(args, "verbose", False))
    if ssp is None:
        print("error[usage]: no SSP given", file=sys.stderr)
        return EXIT_CODES["usage"]
    if args.step is None and getattr(args, "tolerance", None) is None:
        print("error[usage]: --step is required (or --tolerance)", file=sys.stderr)
        return EXIT_CODES["usage"]
    inputs = {}
    for item in args.inputs:
        name, eq, spec = item.partition("=")
        if not eq or not name.strip() or not spec.strip():
            print(f"error[usage]: --input {item!r} is not C.V=FILE.csv[:column]",
                  file=sys.stderr)
            return EXIT_CODES["usage"]
        inputs[name.strip()] = spec.strip()
    record = args.record
    if record == ["all"]:
        record = "all"
    try:
        from .simulation import simulate
        res = simulate(ssp, stop_time=args.stop_time, step=args.step, algorithm=args.algorithm,
                       extrapolation=args.extrapolation, parameter_set=args.parameter_set,
                       overrides=args.overrides, start_time=args.start_time, record=record,
                       out_dir=args.out, progress=False if args.quiet else None,
                       inputs=inputs or None,
                       component_steps=getattr(args, "component_steps", None) or None,
                       isolate=getattr(args, "isolate", None) or None,
                       call_timeout=getattr(args, "call_timeout", None),
                       integrator_tolerance=getattr(args, "integrator_tolerance", None),
                       breadcrumbs=getattr(args, "breadcrumbs", None),
                       **adaptive_kwargs(args))
    except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - one line, not a trace
        return report(exc)
    if not args.quiet:
        m = res.manifest
        where = f" -> {args.out}" if args.out else ""
        a = m.get("adaptive") or {}
        extra = (f" ({a['steps_rejected']} rejected, steps {a['smallest_step']:.3g}.."
                 f"{a['largest_step']:.3g} s)" if a.get("steps_accepted") else "")
        end = m.get("ended_by")
        if end:
            extra += (f", ended at t={end['end_time']:.6g} s by component "
                      f"'{end['component']}' (it asked to end at t={end['time']:.6g} s)")
        print(f"ok: {m['steps_completed']} steps{extra}, {len(res.names)} variables, "
              f"{m['wall_time_s']:.3g} s{where}")
    return 0


def _check(args):
    from .simulation import check_system
    configure_logging(quiet=True)
    try:
        rep = check_system(args.ssp, parameter_set=args.parameter_set,
                           overrides=args.overrides)
    except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - one line, not a trace
        return report(exc)
    print(json.dumps(rep, indent=2, sort_keys=True))
    return 0


def build_parser():
    parser = OneLineParser(prog="python -m orchestrator",
                           description="Generic FMI 2.0 co-simulation master for SSP")
    sub = parser.add_subparsers(dest="command", required=True)
    add_run_arguments(sub.add_parser("run", help="run a co-simulation"))
    chk = sub.add_parser("check", help="load and check a system, print a JSON report")
    chk.add_argument("ssp")
    chk.add_argument("--parameter-set", default=None)
    chk.add_argument("--set", dest="overrides", action="append", default=[])
    val = sub.add_parser("validate", help="validate an SSD against the SSP 1.0 schema")
    val.add_argument("ssd")
    return parser


def exit_process(code):
    """End a CLI process with ``code`` without running exit-time library destructors.

    All results are written and closed when this is called. FMU shared libraries stay loaded
    in the process (FMI masters load them with dlopen; PythonFMU libraries may not unload), and
    their static destructors run after the interpreter is finalised at a normal exit, where
    they intermittently corrupted the heap ("corrupted double-linked list", SIGABRT: 1 of 80
    runs with the libraries unloaded, about 1 in 7 with them kept loaded). ``os._exit`` after
    flushing stdout/stderr skips that phase, so the exit code is the run's.
    """
    import os
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:   # pragma: no cover - closed stream
            pass
    os._exit(int(code))


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.command == "run":
        return run_from_args(args)
    if args.command == "check":
        return _check(args)
    from .schema import validate_ssd
    problems = validate_ssd(args.ssd)
    for p in problems:
        print(p)
    return EXIT_CODES["SSPError"] if problems else 0
