"""Session fixtures shared by the test suite.

``build_root``: the session's build folder (``OUT`` of ``python build_fmus.py --out OUT``).
``built_fmus``: all Newt FMUs built once per session into ``build_root/fmus`` by
``build_fmus.build_all(out_dir)``; returns ``{name: Path of the .fmu}``.
``native_fmus``: every native twin built once per session into ``build_root/fmus-native`` by
``build_native.build_sets`` (with their FMI 3.0 twins, ``native_fmi3_fmus``, into
``build_root/fmus-native-fmi3``), ``{name: Path}``: linux64 and win64; win64 is skipped only
when the mingw-w64 cross-compiler is missing, with a warning saying so. ``NEWT_NATIVE_ONLY=A,B``
restricts the set (while developing one model; the default is all).
``extracted_fmus``: the PythonFMU FMUs unzipped once (FMPy and the test driver accept the folder).

Both sets share one build folder, so the build script run on it finds everything up to date.

Under pytest-xdist (``-n``, as the README's test command runs) each worker is its own session:
``shared_build`` (tests/doubles/shared_build.py) lets the first worker that needs a build make
it, in one folder the workers of the run share, while the others wait on a file lock and reuse
it, so every set is built once per run, not once per worker.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from shared_build import shared_build

ROOT = Path(__file__).resolve().parent.parent
# the application's source checkout (newt_cosim.paths) is this one, whatever the working directory
os.environ.setdefault("NEWT_ROOT", str(ROOT))


@pytest.fixture(scope="session")
def build_root(tmp_path_factory) -> Path:
    return shared_build(tmp_path_factory, "newt_build", lambda folder: folder)


@pytest.fixture(scope="session")
def built_fmus(build_root, tmp_path_factory) -> dict[str, Path]:
    """Build every FMU once into the run's build folder: ``{name: Path}``."""
    import build_fmus

    return shared_build(tmp_path_factory, "newt_build_python",
                        lambda _folder: build_fmus.build_all(build_root))


@pytest.fixture(scope="session")
def native_sets(build_root, tmp_path_factory) -> dict[int, dict[str, Path]]:
    """Both FMI versions of the native twins, ``{2: {name: Path}, 3: {name: Path}}``."""
    import shutil
    import warnings

    import build_native

    skip_win64 = shutil.which(build_native.MINGW) is None
    if skip_win64:
        warnings.warn(f"native_fmus: {build_native.MINGW} not found, building linux64 only "
                      "(install gcc-mingw-w64-x86-64 for the win64 DLLs)", stacklevel=2)
    only = [n for n in os.environ.get("NEWT_NATIVE_ONLY", "").split(",") if n] or None
    return shared_build(tmp_path_factory, "newt_build_native",
                        lambda _folder: build_native.build_sets(build_root, only=only,
                                                                skip_win64=skip_win64))


@pytest.fixture(scope="session")
def native_fmus(native_sets) -> dict[str, Path]:
    return native_sets[2]


@pytest.fixture(scope="session")
def native_fmi3_fmus(native_sets) -> dict[str, Path]:
    return native_sets[3]


@pytest.fixture(scope="session")
def extracted_fmus(built_fmus, tmp_path_factory) -> dict[str, Path]:
    """The built FMUs unzipped once each: ``{name: folder}``."""
    from fmu_helpers import extract_fmu

    return shared_build(tmp_path_factory, "newt_fmus_unzipped", lambda root: {
        name: extract_fmu(path, root / name) for name, path in built_fmus.items()})


# PythonFMU 0.7's shared libraries stay loaded in the test process; their static destructors
# run after the interpreter is finalised and intermittently corrupt the heap at exit
# ("corrupted double-linked list", SIGABRT; see orchestrator.cli.exit_process). After pytest has
# printed its summary and every plugin has unconfigured, end the process with pytest's own exit
# status instead of running that teardown.
_EXIT_STATUS = {"code": None}


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS["code"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    import os

    if _EXIT_STATUS["code"] is None or os.environ.get("NEWT_PYTEST_NORMAL_EXIT"):
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    os._exit(_EXIT_STATUS["code"])
