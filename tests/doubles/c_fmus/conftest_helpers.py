"""Session fixtures: the C test-double FMUs, the pythonfmu GyroStabilizer and its native twin,
built once.

The fixtures live beside the doubles they build; test modules do
``from c_fmus.conftest_helpers import c_fmus  # noqa: F401`` (pytest then finds the fixture).
"""

from __future__ import annotations

import pytest

from .build import C_FMU_DIR, build_c_fmu

# folder name -> what it is
DOUBLES = {
    "gyro_double": "good GyroStabilizer double (fixed 5 ms step, no state get/set, "
                   "Integer/Boolean ports)",
    "me_only": "model-exchange-only FMU (must be refused)",
    "gyro_wrong_names": "Simulink-style names (passes with its mapping.json)",
    "gyro_wrong_units": "deg / km/h / N instead of rad / m/s / N.m, and an unknown unit",
    "gyro_wrong_causality": "inputs as parameters, outputs as locals, Real enable, 2.5 ms step",
}


@pytest.fixture(scope="session")
def c_fmus(tmp_path_factory) -> dict:
    """Build every double into a session temp folder; return {folder name: .fmu path}."""
    out = tmp_path_factory.mktemp("c_fmus")
    return {name: build_c_fmu(C_FMU_DIR / name, out) for name in DOUBLES}


@pytest.fixture(scope="session")
def gyro_stand_in(built_fmus):
    """The pythonfmu GyroStabilizer FMU of the session's PythonFMU set (``built_fmus``: built
    once, not again for the slot tests)."""
    return built_fmus["GyroStabilizer"]


@pytest.fixture(scope="session")
def gyro_native(tmp_path_factory):
    """The native (C) GyroStabilizer twin built by build_native, linux64 only (what this
    process loads; the win64 DLL has its own tests in tests/native)."""
    import build_native

    out = tmp_path_factory.mktemp("gyro_native")
    return build_native.build_all(out, only=["GyroStabilizer"], skip_win64=True)["GyroStabilizer"]
