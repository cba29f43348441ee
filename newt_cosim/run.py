"""``newt-cosim run`` and ``newt-cosim reference``: the Newt system's main job.

``run [SSP] [orchestrator run options]`` co-simulates the Newt SSP (default
``build/ssp/NewtFrontSuspension.ssp`` of the source checkout, built first if missing; see
:mod:`newt_cosim.paths`) with the default scenario's step
and stop time unless given, writes the run folder (``results.csv``, ``results.mat``,
``manifest.json`` from the orchestrator, plus the thesis-like PNGs and ``summary.txt/json``) and
prints the Tables 7.1/7.2-like summary. On a system that is not the Newt one it runs and writes
the results all the same and says which Newt figures and summary it left out for lack of their
columns (``python -m orchestrator run`` is the generic runner).

``reference`` prints the co-simulation error table against the monolithic reference (Jacobi /
Gauss-Seidel x extrapolation 0/1/2 at 10, 5, 2, 1 ms) and writes it as JSON.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from newt_cosim import paths
from newt_cosim import scenario as _scenario
from newt_cosim.results import read_results

__all__ = ["add_parser", "ensure_ssp", "read_results", "run_main", "reference_main"]


def ensure_ssp(path: str | Path | None = None, native: bool = False) -> Path:
    """The SSP at ``path`` (default ``build/ssp/NewtFrontSuspension.ssp`` of the source
    checkout, or its native twin ``NewtFrontSuspension-native.ssp``), building the FMUs into the
    checkout's ``build/`` and packing it if it is missing."""
    from newt_cosim.ssp import build, pack

    default = pack.native_ssp if native else pack.default_ssp
    path = Path(path) if path is not None else default()
    if path.is_file():
        return path
    builder = build.load_build_native() if native else build.load_build_fmus()
    print(f"building {path} (FMUs + SSP) ...", file=sys.stderr)
    return pack.pack_ssp(builder.build_all(paths.build_dir()), path)


def _physics_params(args):
    """Physics parameter set of a run: the named set (or an .ssv file, e.g. from
    optimize-geometry, read back onto it) with the ``--set`` overrides of the Newt component
    parameters named like a physics symbol (``QuarterCar.k_w=30000``).

    Raises
    ------
    newt_physics.errors.ParameterError
        naming an override whose value is not a number.
    """
    from newt_cosim.ssp.physics_params import (
        apply_assignments,
        base_physics,
        component_units,
        parse_assignment,
    )

    ps = base_physics(args.parameter_set)
    component_parameters = component_units()  # "Component.variable" of every Newt parameter
    physical = []
    for item in args.overrides:
        name, value = parse_assignment(item)
        if name in component_parameters and name.partition(".")[2] in ps:
            physical.append((name, value))
    return apply_assignments(ps, physical)[0]


def _half_physics(args):
    """Physics set of a NewtHalfVehicle run (its SSP set's, e.g. ``half-vehicle`` for the sine
    sweep set) with the ``--set`` overrides of parameters named like a physics symbol."""
    from newt_cosim.ssp import half
    from newt_cosim.ssp.physics_params import apply_assignments, parse_assignment

    try:
        ps = half.physics_set(args.parameter_set or half.BOUND_SET)
    except KeyError:  # an .ssv file or another set: as every other run
        return _physics_params(args)
    items = [parse_assignment(i) for i in args.overrides]
    # Component.symbol of the variant's components, as the symbol (its value is the physics')
    return apply_assignments(ps, [(n.partition(".")[2], v) for n, v in items
                                  if n.partition(".")[0] in half.COMPONENTS
                                  and n.partition(".")[2] in ps])[0]


def _postprocess(args, out: Path, sc) -> tuple[str | None, dict[str, str]]:
    """Newt figures and summary of the run folder ``out``.

    Returns the summary text (None if left out) and ``{left-out output: first missing column}``
    for the parts whose columns the results lack (a system that is not the Newt one).
    """
    from newt_cosim import plots, summary
    from newt_cosim.results import MissingColumn, column

    res = read_results(out / "results.csv")
    from newt_cosim import summary_half

    if summary_half.is_half_vehicle(res):  # the half-vehicle variant: its own summary and plots
        return summary_half.write(res, out, sc.phases, _half_physics(args)), {}
    skipped: dict[str, str] = {}
    try:
        N_t = column(res, "QuarterCar.N_t")
    except MissingColumn as exc:  # no Newt quarter car: no Newt physics to evaluate either
        ps, S0, no_summary = None, None, exc.name
    else:
        ps = _physics_params(args)
        S0 = float(N_t[0]) - ps["m_u"] * ps["g"]  # static spring share of N_t0
    plots.plot_all(res, out, static_spring_force=S0, skipped=skipped)
    if ps is not None:
        try:
            S = summary.summarise(res, ps, sc.phases)
        except MissingColumn as exc:
            no_summary = exc.name
        else:
            text = summary.format_summary(S)
            (out / "summary.txt").write_text(text + "\n")
            (out / "summary.json").write_text(S.to_json())
            return text, skipped
    skipped["summary.txt/json"] = no_summary
    return None, skipped


def _skipped_note(skipped: dict[str, str]) -> str:
    parts = ", ".join(f"{name} (no column '{col}')" for name, col in skipped.items())
    return (f"note: skipped the Newt outputs this system lacks the columns for: {parts}; the "
            "results are complete (python -m orchestrator run is the generic runner)")


def run_main(args) -> int:
    """``newt-cosim run``: co-simulate, then plots and summary in the run folder.

    Every failure ends with one line ``error[<kind>]: message`` on stderr and a non-zero exit
    code (the orchestrator's codes, see ``docs/orchestrator.md``), never a traceback.
    """
    from orchestrator.cli import report

    try:
        return _run_main(args)
    except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - one line, not a trace
        return report(exc)


def _run_main(args) -> int:
    from orchestrator.cli import run_from_args

    sc = _scenario.DEFAULT
    if args.ssp is None:
        try:
            args.ssp = str(ensure_ssp(native=args.native))
        except Exception as exc:  # noqa: BLE001 - one clear line, not a trace
            print(f"error[build]: no SSP given and the default one is missing; cannot build it: "
                  f"{exc}", file=sys.stderr)
            return 1
    if args.step is None:
        args.step = sc.step
    if args.stop_time is None and args.parameter_set == "half-vehicle-sine-sweep":
        from newt_cosim import sine_sweep

        args.stop_time = sine_sweep.STOP_TIME  # the sweep run's own duration
    if args.out is None:
        args.out = str(paths.runs_dir() / time.strftime("newt-%Y%m%d-%H%M%S"))
    code = run_from_args(args)
    if code != 0:
        return code
    out = Path(args.out)
    try:
        text, skipped = _postprocess(args, out, sc)
        text = _append_coupling_report(out, text)
        text = _append_ended_by(out, text)
    except Exception as exc:  # noqa: BLE001 - the results are written; say what failed after
        print(f"error[postprocess]: the run succeeded ({out / 'results.csv'}) but the plots/"
              f"summary failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        if skipped:
            print(_skipped_note(skipped), file=sys.stderr)
        if text is not None:
            print(text)
        _print_adaptive(out)
        print(f"run folder: {out}")
    return 0


def _append_ended_by(out: Path, text: str | None) -> str | None:
    """A run an FMU ended (the manifest's ``ended_by``): who and when, in summary.txt (and
    summary.json as ``ended_by``), since the summary then covers a shorter run."""
    import json

    end = json.loads((out / "manifest.json").read_text()).get("ended_by")
    if not end:
        return text
    line = (f"The run ended at t={end['end_time']:.6g} s: component '{end['component']}' asked "
            f"to end the simulation at t={end['time']:.6g} s.")
    path = out / "summary.txt"
    body = path.read_text() if path.exists() else ""
    path.write_text(body + ("\n" if body else "") + line + "\n")
    sj = out / "summary.json"
    if sj.exists():
        data = json.loads(sj.read_text())
        data["ended_by"] = end
        sj.write_text(json.dumps(data, indent=2))
    return line if text is None else text + "\n\n" + line


def _append_coupling_report(out: Path, text: str | None) -> str | None:
    """Variable-step / iterative runs: the per-connection coupling error (and power bonds)
    of the manifest, appended to summary.txt (and summary.json as ``coupling``)."""
    import json

    from orchestrator.adaptive import format_report

    a = json.loads((out / "manifest.json").read_text()).get("adaptive") or {}
    if not a.get("connections"):
        return text
    section = format_report(a)
    path = out / "summary.txt"
    body = path.read_text() if path.exists() else ""
    path.write_text(body + ("\n" if body else "") + section + "\n")
    sj = out / "summary.json"
    if sj.exists():
        data = json.loads(sj.read_text())
        data["coupling"] = {k: a[k] for k in ("connections", "power_bonds") if k in a}
        sj.write_text(json.dumps(data, indent=2))
    return section if text is None else text + "\n\n" + section


def _print_adaptive(out: Path) -> None:
    """--tolerance / --coupling iterative: steps and the connections that limited them."""
    import json

    a = json.loads((out / "manifest.json").read_text()).get("adaptive") or {}
    if not a.get("steps_accepted"):
        return
    conns = sorted(a["connections"].items(), key=lambda kv: -kv[1]["limiting_steps"])[:3]
    lim = ", ".join(f"{name} ({c['limiting_steps']} steps, {c['rejections']} rejections)"
                    for name, c in conns if c["limiting_steps"])
    print(f"macro steps: {a['steps_accepted']} accepted, {a['steps_rejected']} rejected, "
          f"{a['smallest_step']:.3g}..{a['largest_step']:.3g} s; limited by: {lim}")


def reference_main(args) -> int:
    """``newt-cosim reference``: error table co-simulation vs monolithic reference."""
    from orchestrator.cli import report

    try:
        return _reference_main(args)
    except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - one line, not a trace
        return report(exc)


def _reference_main(args) -> int:
    from newt_cosim import reference

    ssp = args.ssp or str(ensure_ssp())
    steps = [float(s) * 1e-3 for s in args.steps.split(",")]

    def progress(row):
        if not args.quiet:
            print(f"  {row['algorithm']:<12} ex {row['extrapolation']} h {1e3 * row['step']:g} ms: "
                  f"{row['wall_s']:.1f} s", file=sys.stderr, flush=True)

    table = reference.error_table(ssp, steps=steps, algorithms=args.algorithms.split(","),
                                  extrapolations=[int(e) for e in args.extrapolations.split(",")],
                                  stop_time=args.stop_time, parameter_set_name=args.parameter_set,
                                  progress=progress)
    print(reference.format_error_table(table))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        reference.write_json(table, args.json)
        print(f"written: {args.json}")
    return 0


def add_parser(subparsers) -> None:
    """Register ``run`` and ``reference`` (``newt_cosim.cli`` SUBCOMMAND_MODULES entry ``run``)."""
    from orchestrator.cli import add_run_arguments, one_line_errors

    p = subparsers.add_parser(
        "run", help="co-simulate the Newt SSP (default scenario), write plots and summary",
        description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(p, ssp_required=False)
    p.add_argument("--native", action="store_true",
                   help="without an SSP argument: the native twins' SSP "
                        "(build/ssp/NewtFrontSuspension-native.ssp) instead of the PythonFMU one")
    one_line_errors(p)
    p.set_defaults(func=run_main)
    r = subparsers.add_parser("reference", help="co-simulation error vs the monolithic reference")
    r.add_argument("ssp", nargs="?", default=None, help="Newt SSP (default: the built one)")
    r.add_argument("--steps", default="10,5,2,1", help="macro steps in ms (default 10,5,2,1)")
    r.add_argument("--algorithms", default="jacobi,gauss-seidel")
    r.add_argument("--extrapolations", default="0,1,2")
    r.add_argument("--stop-time", type=float, default=None, help="s (default 30)")
    r.add_argument("--parameter-set", default="baseline")
    r.add_argument("--json", default=str(paths.runs_dir() / "reference_error_table.json"),
                   help="write the table as JSON here (default: runs/ of the current directory "
                        "or $NEWT_ROOT)")
    r.add_argument("--quiet", action="store_true")
    one_line_errors(r)
    r.set_defaults(func=reference_main)


def main(argv=None) -> int:
    from orchestrator.cli import OneLineParser

    parser = OneLineParser(prog="python -m newt_cosim.run")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    from orchestrator.cli import exit_process

    exit_process(main())
