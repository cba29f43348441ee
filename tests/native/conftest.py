"""Session fixtures of the native-twin tests (``native_fmus`` itself is in tests/conftest.py,
beside the PythonFMU set it shares a build folder with).

``native_fmi3_fmus``: their FMI 3.0 twins (``native_sets[3]``, built with them from the same
objects by ``build_native.build_sets``, in tests/conftest.py).
``python_fmus``: the PythonFMU set (the root conftest's ``built_fmus``: ``build_fmus.build_all``
into a temp dir, built once per session).
``probe_dir``: the LayerProbe test FMU, built and extracted once.
"""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def python_fmus(built_fmus) -> dict[str, Path]:
    return built_fmus


@pytest.fixture(scope="session")
def probe_dir(tmp_path_factory) -> Path:
    """The LayerProbe test FMU (tests/native/probe), built and extracted once."""
    from layer_util import build_probe, extract

    out = tmp_path_factory.mktemp("newt_probe")
    return extract(build_probe(out / "fmu"), out / "LayerProbe")
