"""Session fixtures: the C test-double FMUs, the pythonfmu GyroStabilizer and its native twin,
built once.

The fixtures live beside the doubles they build; test modules do
``from c_fmus.conftest_helpers import c_fmus  # noqa: F401`` (pytest then finds the fixture).
"""

from __future__ import annotations

import pytest

from shared_build import shared_build

from .build import C_FMU_DIR, build_c_fmu

# folder name -> what it is
DOUBLES = {
    "gyro_double": "good GyroStabilizer double (fixed 5 ms step, no state get/set, "
                   "Integer/Boolean ports)",
    "me_only": "model-exchange-only FMU (run as a Model Exchange component)",
    "gyro_wrong_names": "Simulink-style names (passes with its mapping.json)",
    "gyro_wrong_units": "deg / km/h / N instead of rad / m/s / N.m, and an unknown unit",
    "gyro_wrong_causality": "inputs as parameters, outputs as locals, Real enable, 2.5 ms step",
}


@pytest.fixture(scope="session")
def c_fmus(tmp_path_factory) -> dict:
    """Build every double into a session temp folder; return {folder name: .fmu path}."""
    return shared_build(tmp_path_factory, "c_fmus", lambda out: {
        name: build_c_fmu(C_FMU_DIR / name, out) for name in DOUBLES})


@pytest.fixture(scope="session")
def gyro_stand_in(built_fmus):
    """The pythonfmu GyroStabilizer FMU of the session's PythonFMU set (``built_fmus``: built
    once, not again for the slot tests)."""
    return built_fmus["GyroStabilizer"]


@pytest.fixture(scope="session")
def gyro_native(native_fmus):
    """The native (C) GyroStabilizer twin of the session's native set (``native_fmus``)."""
    return native_fmus["GyroStabilizer"]


# FMI 3.0 co-simulation doubles (one FMI 3.0 layer, fmi3_cs.inc) and the FMI 2.0 one that ends
# the simulation; built by their own fixture (the FMI 2.0 set above is checked as such)
CS_DOUBLES = {
    "fmi3_gain": "FMI 3.0 CS gain y = k u (feedthrough) and integral x of u, rollback",
    "fmi3_stair": "FMI 3.0 CS time-event stair y = height * floor(t / period)",
    "fmi3_types": "FMI 3.0 CS with every scalar type (Float32 .. UInt64, Boolean, String, Binary)",
    "fmi3_terminate": "FMI 3.0 CS ramp that sets terminateSimulation at t_end",
    "fmi3_early": "FMI 3.0 CS sawtooth that returns early from doStep at its events",
    "fmi2_terminate": "FMI 2.0 CS ramp whose doStep is discarded with fmi2Terminated at t_end",
    "gyro_double3": "the GyroStabilizer double's model as an FMI 3.0 CS FMU (fixed 5 ms step)",
}


@pytest.fixture(scope="session")
def cs_fmus(tmp_path_factory) -> dict:
    """Build the FMI 3.0 CS doubles and fmi2_terminate; return {folder name: .fmu path}."""
    return shared_build(tmp_path_factory, "cs_fmus", lambda out: {
        name: build_c_fmu(C_FMU_DIR / name, out) for name in CS_DOUBLES})


@pytest.fixture(scope="session")
def me_gyro(tmp_path_factory) -> dict:
    """The GyroStabilizer double's model as Model Exchange FMUs (me/gyro.c, the equations of
    gyro_double/gyro_model.inc): ``{"2.0": .fmu path, "3.0": .fmu path}``."""
    from .me.build import FMIS, build_me_fmu
    return shared_build(tmp_path_factory, "me_gyro", lambda out: {
        fmi: build_me_fmu("MEGyroStabilizer", fmi, out) for fmi in FMIS})
