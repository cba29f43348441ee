"""``newt-cosim`` command line: one subcommand per module.

Each subcommand module provides ``add_parser(subparsers)`` (registers itself and sets
``func``) so this file stays a thin dispatcher.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# module (inside newt_cosim) per subcommand group, in help order, with the subcommands it adds
SUBCOMMAND_MODULES = {
    "run": ("run", "reference"),
    "ssp.build": ("build",),
    "thesis.check": ("thesis-check",),
    "slots.check": ("check-slot",),
    "study_newt.application": ("sweep",),  # the study engine with the Newt application
    "thesis.optimize_geometry": ("optimize-geometry",),
    "bench.master": ("bench",),
}


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; given the command line, only the module of the subcommand it names is
    imported (a run does not pay for the imports of the sweep, the bench or the optimiser),
    else (help, a typo) every module, so that help and errors list every subcommand."""
    from orchestrator.cli import OneLineParser

    parser = OneLineParser(
        prog="newt-cosim",
        description="Newt front-suspension co-simulation (FMI 2.0 CS / SSP)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    first = next((a for a in argv if not a.startswith("-")), None) if argv else None
    if first is not None and any(a in ("-h", "--help") for a in argv[:argv.index(first)]):
        first = None
    chosen = [m for m, names in SUBCOMMAND_MODULES.items() if first in names]
    for name in chosen or SUBCOMMAND_MODULES:
        importlib.import_module(f"newt_cosim.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


def console_main() -> None:
    """Entry point of the ``newt-cosim`` script: run, then end the process without the
    exit-time destructors of loaded FMU libraries (see ``orchestrator.cli.exit_process``)."""
    from orchestrator.cli import exit_process

    exit_process(main())


if __name__ == "__main__":
    console_main()
