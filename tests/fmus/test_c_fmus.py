"""C test-double FMUs (tests/doubles/c_fmus): they build, run under FMPy and behave like a
Simulink export.

The GyroStabilizer double is an independent C implementation (fixed-step RK4 at 5 ms) of the
equations in newt_physics.gyro; agreeing with the adaptive Python model is a cross-check of both.
"""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from c_fmus.conftest_helpers import (
    DOUBLES,
    c_fmus,  # noqa: F401 (fixture)
)
from fmu_helpers import Slave, extract_fmu
from newt_physics import gyro

STEP = 0.005  # the double's fixed step (its DefaultExperiment stepSize)
PARAMS = ("m", "g", "h_g", "b", "x_g", "I_x", "H", "I_g", "omega_srv", "K_p", "K_d", "K_c")


def _start_values(p, **extra):
    return {**{k: getattr(p, k) for k in PARAMS}, **extra}


def test_every_double_builds_into_a_zip_with_its_binary(c_fmus):
    assert set(c_fmus) == set(DOUBLES)
    for name, path in c_fmus.items():
        md = read_model_description(str(path), validate=False)
        iface = md.coSimulation or md.modelExchange
        with zipfile.ZipFile(path) as zf:
            members = set(zf.namelist())
        assert "modelDescription.xml" in members
        assert f"binaries/linux64/{iface.modelIdentifier}.so" in members, name


@pytest.mark.parametrize("name", ["gyro_double", "me_only", "gyro_wrong_names",
                                  "gyro_wrong_causality"])
def test_doubles_are_valid_fmi2(c_fmus, name):
    assert validate_fmu(str(c_fmus[name])) == []


def test_wrong_units_double_is_flagged_by_fmpy_too(c_fmus):
    problems = validate_fmu(str(c_fmus["gyro_wrong_units"]))
    assert any('"furlong"' in p for p in problems) and any('"rpm"' in p for p in problems)


def test_gyro_double_declares_a_simulink_like_interface(c_fmus):
    md = read_model_description(str(c_fmus["gyro_double"]))
    cs = md.coSimulation
    assert cs is not None and md.modelExchange is None
    assert cs.canHandleVariableCommunicationStepSize is False
    assert cs.canGetAndSetFMUstate is False
    step = md.defaultExperiment.stepSize
    assert step == str(STEP) or float(step) == STEP
    types = {v.name: v.type for v in md.modelVariables}
    assert types["mode"] == "Integer" and types["enable"] == "Boolean"


def test_gyro_double_matches_the_python_model_at_its_step(c_fmus):
    p = gyro.gyro_parameters()
    phi0 = 0.02
    r = simulate_fmu(str(c_fmus["gyro_double"]), stop_time=5.0, step_size=STEP,
                     output_interval=STEP, start_values=_start_values(p, phi0=phi0))
    ref = gyro.simulate(p, 5.0, STEP, x0=gyro.GyroState(phi=phi0))
    assert len(r) == len(ref["t"])
    # RK4 (the double) vs adaptive DP45 (rtol 1e-9): bounded by RK4's local error on the fastest
    # closed-loop mode, (h |lambda|)^5 / 5!, with a factor 10 for its accumulation over a few steps
    lam = np.max(np.abs(gyro.closed_loop_eigenvalues(p)))
    tol = 10.0 * (STEP * lam) ** 5 / 120.0
    for k in ("phi", "phi_dot", "delta", "delta_dot", "M_roll", "T_gimbal"):
        scale = np.max(np.abs(ref[k]))
        assert np.max(np.abs(r[k] - ref[k])) < tol * scale, k
    # and it balances: released from 1.15 deg, back below 10 % of it within 5 s
    assert abs(r["phi"][-1]) < 0.1 * phi0
    assert np.all(r["mode"] == 1)


def test_gyro_double_refuses_another_step_size_visibly(c_fmus, tmp_path):
    # own callbacks (fmu_helpers.Slave): simulate_fmu(logger=...) installs a process-global FMPy
    # logger proxy that dangles after the call and crashes later default-logger FMUs
    s = Slave(extract_fmu(c_fmus["gyro_double"], tmp_path))
    try:
        s.init()
        with pytest.raises(FMICallException, match="fmi2DoStep"):
            s.step(0.001)
        assert "differs from the fixed step 0.005 s" in s.log_text()
        s.step(STEP)                           # the required step is accepted
    finally:
        s.close()


def test_gyro_double_boolean_and_integer_ports(c_fmus):
    # enable = false: gimbal held, mode output 0, the vehicle starts to fall (inverted pendulum)
    p = gyro.gyro_parameters()
    r = simulate_fmu(str(c_fmus["gyro_double"]), stop_time=0.5, step_size=STEP,
                     output_interval=STEP, start_values=_start_values(p, phi0=0.01, enable=False))
    assert np.all(r["mode"] == 0)
    rate = math.sqrt(p.mgh / p.I_x)           # capsize rate of the locked-gimbal pendulum
    assert r["phi"][-1] == pytest.approx(0.01 * math.cosh(rate * 0.5), rel=1e-3)


def test_gyro_double_has_no_state_get_set(c_fmus, tmp_path):
    s = Slave(extract_fmu(c_fmus["gyro_double"], tmp_path))
    try:
        s.init()
        with pytest.raises(FMICallException):
            s.fmu.getFMUstate()
        assert "not supported" in s.log_text()
        s.step(STEP)                           # still usable after the refused call
    finally:
        s.close()


def test_me_only_fmu_is_recognised_as_not_cosimulation(c_fmus):
    path = str(c_fmus["me_only"])
    md = read_model_description(path)
    assert md.coSimulation is None and md.modelExchange is not None
    with pytest.raises(Exception, match="(?i)co-?simulation"):
        simulate_fmu(path, fmi_type="CoSimulation", stop_time=1.0)
    # it is a working ME FMU: FMPy's own solver integrates x' = (u - x)/tau, u = 1, tau = 0.5
    r = simulate_fmu(path, stop_time=2.0, output_interval=0.1)
    assert r["y"][-1] == pytest.approx(1.0 - math.exp(-2.0 / 0.5), abs=1e-3)


def test_master_reads_the_me_only_fmu_as_model_exchange(c_fmus):
    from orchestrator.system import read_fmu

    md = read_fmu(c_fmus["me_only"], "Gyro")
    assert md.coSimulation is None and md.modelExchange.modelIdentifier == "MEOnly"
    assert read_fmu(c_fmus["gyro_double"], "Gyro").coSimulation is not None
