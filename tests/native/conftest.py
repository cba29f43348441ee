"""Session fixtures of the native-twin tests.

``native_fmus``: every native FMU (``build_native.build_all``) built once into a session temp
dir, ``{name: Path}``; ``native_fmi3_fmus``: their FMI 3.0 twins (built with them, from the same
objects: ``build_native.build_sets``). linux64 and win64; win64 is skipped only when the mingw-w64
cross-compiler is missing, with a warning saying so. ``NEWT_NATIVE_ONLY=A,B`` restricts the set
(while developing one model; the default is all).
``python_fmus``: the PythonFMU set (the root conftest's ``built_fmus``: ``build_fmus.build_all``
into a temp dir, built once per session).
"""

from __future__ import annotations

import os
import shutil
import warnings
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def native_sets(tmp_path_factory) -> dict[int, dict[str, Path]]:
    import build_native

    skip_win64 = shutil.which(build_native.MINGW) is None
    if skip_win64:
        warnings.warn(f"native_fmus: {build_native.MINGW} not found, building linux64 only "
                      "(install gcc-mingw-w64-x86-64 for the win64 DLLs)", stacklevel=2)
    only = [n for n in os.environ.get("NEWT_NATIVE_ONLY", "").split(",") if n] or None
    out = tmp_path_factory.mktemp("newt_native")
    return build_native.build_sets(out, only=only, skip_win64=skip_win64)


@pytest.fixture(scope="session")
def native_fmus(native_sets) -> dict[str, Path]:
    return native_sets[2]


@pytest.fixture(scope="session")
def native_fmi3_fmus(native_sets) -> dict[str, Path]:
    return native_sets[3]


@pytest.fixture(scope="session")
def python_fmus(built_fmus) -> dict[str, Path]:
    return built_fmus


@pytest.fixture(scope="session")
def probe_dir(tmp_path_factory) -> Path:
    """The LayerProbe test FMU (tests/native/probe), built and extracted once."""
    from layer_util import build_probe, extract

    out = tmp_path_factory.mktemp("newt_probe")
    return extract(build_probe(out / "fmu"), out / "LayerProbe")
