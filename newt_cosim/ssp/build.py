"""``newt-cosim build`` (= ``python build_fmus.py``): build everything - both FMU sets and the SSPs.

The FMUs are built, validated and documented by ``build_fmus.py`` (PythonFMU) and
``build_native.py`` (the C twins) at the root of the source checkout (the FMU sources are not
part of the installed package); the SSPs are packed by :mod:`newt_cosim.ssp.pack`. One import
direction: the application loads the two scripts (:func:`load_build_fmus`,
:func:`load_build_native`, one loader), ``build_native.py`` imports ``build_fmus.py`` and neither
imports the application; only ``build_fmus.py``'s ``__main__`` hands the command line over to
:func:`main` here, so that ``python build_fmus.py`` keeps building everything.

Registered by ``newt_cosim.cli`` (module name ``build`` in ``SUBCOMMAND_MODULES``).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys

from newt_cosim import paths

__all__ = ["load_build_fmus", "load_build_native", "add_arguments", "add_parser", "run", "main"]

_DESCRIPTION = ("Build the Newt FMUs into OUT/fmus and their native twins into OUT/fmus-native "
                "(FMI 2.0) and OUT/fmus-native-fmi3 (FMI 3.0), validate each with FMPy, and "
                "pack the SSPs into OUT/ssp (NewtFrontSuspension, its native twins "
                "NewtFrontSuspension-native and NewtFrontSuspension-fmi3, NewtWithGyro, "
                "NewtWithGyro-native, NewtHalfVehicle, NewtHalfVehicle-native and "
                "NewtHalfVehicle-fmi3).")

def _load_script(name: str):
    """The module ``name`` (``build_fmus`` or ``build_native``) of the source checkout."""
    if name in sys.modules:
        return sys.modules[name]
    script = paths.checkout("building the FMUs") / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def load_build_fmus():
    """The module ``build_fmus`` of the source checkout (:func:`newt_cosim.paths.checkout`).

    Raises :class:`newt_cosim.paths.SourceCheckoutError` outside a checkout.
    """
    return _load_script("build_fmus")


def load_build_native():
    """The module ``build_native`` of the source checkout (it imports ``build_fmus``, loaded
    first from the same checkout)."""
    load_build_fmus()
    return _load_script("build_native")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The FMU build's options (``build_fmus.add_arguments``, ``build_native.add_arguments``)
    and ``--no-ssp``."""
    load_build_fmus().add_arguments(parser)
    load_build_native().add_arguments(parser)
    parser.add_argument("--no-ssp", action="store_true", help="build the FMUs only, pack no SSP")


def run(args) -> int:
    """Build the FMU sets (PythonFMU, native FMI 2.0 and 3.0); unless ``--only``/``--no-ssp``,
    pack the SSPs into ``OUT/ssp``."""
    from newt_cosim.ssp import pack

    build_fmus = load_build_fmus()
    fmus = build_fmus.build_from_args(args)  # prints the table or the failure
    if fmus is None:
        return 1
    native = load_build_native().build_from_args(args)
    if native is None:
        return 1
    if args.only or args.no_ssp:
        return 0
    try:
        archives = pack.pack_all(fmus, args.out, native_paths=native.get(2),
                                 fmi3_paths=native.get(3))
    except Exception as exc:  # noqa: BLE001 - one clear line, not a trace
        print(f"build: SSP packing FAILED: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    for path in archives:
        print(f"SSP: {path}")
    return 0


def add_parser(subparsers):
    """Register ``build`` (the options of ``python build_fmus.py``)."""
    p = subparsers.add_parser("build", help="build and validate the FMUs (build/fmus) and the "
                                            "SSPs (build/ssp)", description=_DESCRIPTION)
    try:
        add_arguments(p)
    except paths.SourceCheckoutError as exc:  # e.g. an installed package: say so when asked
        p.set_defaults(func=lambda args, exc=exc: _missing(exc))
        return p
    p.set_defaults(func=run)
    return p


def _missing(exc) -> int:
    print(f"error[checkout]: newt-cosim build: {exc}", file=sys.stderr)
    return 2


def main(argv=None) -> int:
    """``python build_fmus.py [options]``: build everything (see :func:`run`)."""
    parser = argparse.ArgumentParser(prog="python build_fmus.py", description=_DESCRIPTION)
    try:
        add_arguments(parser)
    except paths.SourceCheckoutError as exc:
        return _missing(exc)
    return run(parser.parse_args(argv))
