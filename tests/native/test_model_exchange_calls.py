"""The FMI 2.0 Model Exchange calls of the native twins: the standard's state table enforced
(a call in a mode it does not allow is fmi2Error naming the call and the mode), the two
interfaces kept apart in one binary, the event update's results and FMU state bitwise.

Driven through FMPy's FMU2Model (the importer's view); the numbers come from the model's own
equations (the QuarterCar's static equilibrium: zero states and derivatives, the tyre's
static gap N_t0 / k_t; the torque table's breakpoints)."""

from __future__ import annotations

import csv
import ctypes
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave


def _open(fmu):
    md = read_model_description(str(fmu))
    inst = FMU2Model(guid=md.guid, unzipDirectory=extract(str(fmu)),
                     modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
    inst.instantiate(loggingOn=True)
    return md, inst


def _vec(getter, n):
    """FMPy's low-level vector getters fill a ctypes array"""
    out = (ctypes.c_double * n)()
    getter(out, n)
    return list(out)


def _set_x(inst, x):
    inst.setContinuousStates((ctypes.c_double * len(x))(*x), len(x))


def _vr(md, name):
    return next(v.valueReference for v in md.modelVariables if v.name == name)


def _initialised(fmu, params=()):
    md, inst = _open(fmu)
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    for name, value in params:
        inst.setBoolean([_vr(md, name)], [value])
    inst.exitInitializationMode()
    return md, inst


def test_quarter_car_equilibrium_and_its_gap(native_fmus):
    md, inst = _initialised(native_fmus["QuarterCar"], [("tyre_lift_off", True)])
    info = inst.newDiscreteStates()
    assert info[:4] == (False, False, False, False)  # no new iteration, no reset
    inst.enterContinuousTimeMode()
    assert _vec(inst.getContinuousStates, 4) == [0.0] * 4
    assert _vec(inst.getDerivatives, 4) == [0.0] * 4  # the static equilibrium
    k_t, n_t0 = inst.getReal([_vr(md, "k_t"), _vr(md, "N_t0")])
    gap = _vec(inst.getEventIndicators, 1)[0]
    assert gap == pytest.approx(-n_t0 / k_t, rel=1e-15)  # in contact: below the lift-off point
    # the wheel lifted by more than the static deflection: airborne, the gap positive
    _set_x(inst, [0.0, 2 * n_t0 / k_t, 0.0, 0.0])
    assert _vec(inst.getEventIndicators, 1)[0] == pytest.approx(n_t0 / k_t, rel=1e-12)
    assert inst.getReal([_vr(md, "N_t")])[0] == 0.0  # no tyre load in the air
    inst.terminate()
    inst.freeInstance()


def test_state_table_is_enforced(native_fmus):
    fmu = native_fmus["QuarterCar"]
    md, inst = _initialised(fmu)  # in eventMode
    with pytest.raises(FMICallException):
        _set_x(inst, [0.0] * 4)  # only in continuousTimeMode
    inst.freeInstance()

    md, inst = _initialised(fmu)
    inst.enterContinuousTimeMode()
    with pytest.raises(FMICallException):
        inst.newDiscreteStates()  # only in eventMode
    inst.freeInstance()

    md, inst = _initialised(fmu)
    inst.enterContinuousTimeMode()
    with pytest.raises(FMICallException):  # nx must be the FMU's number of states
        inst.fmi2GetDerivatives(inst.component, (ctypes.c_double * 3)(), 3)
    inst.freeInstance()


def test_interfaces_are_kept_apart(native_fmus):
    fmu = native_fmus["QuarterCar"]
    md, inst = _initialised(fmu)
    do_step = inst.dll.fmi2DoStep  # exported (the same binary), refused for this instance
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    assert do_step(inst.component, 0.0, 1e-3, 0) == 3  # fmi2Error
    inst.freeInstance()
    md = read_model_description(str(fmu))
    cs = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                   modelIdentifier=md.coSimulation.modelIdentifier, instanceName="cs")
    cs.instantiate()
    cs.setupExperiment(startTime=0.0)
    cs.enterInitializationMode()
    cs.exitInitializationMode()
    enter_event_mode = cs.dll.fmi2EnterEventMode  # a co-simulation instance has no event mode
    enter_event_mode.argtypes = [ctypes.c_void_p]
    assert enter_event_mode(cs.component) == 3  # fmi2Error
    cs.freeInstance()


def test_torque_table_breakpoints_are_time_events(native_fmus):
    fmu = native_fmus["TorqueProfile"]
    md, inst = _initialised(fmu)
    times = []
    info = inst.newDiscreteStates()
    while info[4] and len(times) < 1000:  # nextEventTimeDefined
        times.append(info[5])
        inst.enterContinuousTimeMode()
        inst.setTime(info[5])
        inst.enterEventMode()
        info = inst.newDiscreteStates()
    inst.freeInstance()
    with open(Path(extract(str(fmu))) / "resources" / "thesis_manoeuvre.csv") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    table = sorted(float(r[0]) for r in rows[1:])
    assert times == [t for t in table if t > 0.0]


def test_fmu_state_restores_me_bitwise(native_fmus):
    md, inst = _initialised(native_fmus["RigidLongitudinal"])
    inst.newDiscreteStates()
    inst.enterContinuousTimeMode()
    inst.setTime(0.5)
    _set_x(inst, [12.0, 3.0])
    saved = inst.getFMUstate()
    before = (_vec(inst.getContinuousStates, 2), _vec(inst.getDerivatives, 2))
    _set_x(inst, [1.0, 0.25])
    inst.setFMUstate(saved)
    assert (_vec(inst.getContinuousStates, 2), _vec(inst.getDerivatives, 2)) == before
    inst.freeFMUstate(saved)
    # the stop: a speed the integrator located just below 0 is set to 0, the hold
    _set_x(inst, [12.0, -1e-12])
    inst.enterEventMode()
    info = inst.newDiscreteStates()
    assert info[3]  # valuesOfContinuousStatesChanged
    assert _vec(inst.getContinuousStates, 2) == [12.0, 0.0]
    inst.freeInstance()


def test_fmi3_me_indicator_variables_and_state_table(native_fmi3_fmus):
    """FMI 3.0: the same calls; each event indicator is also the local variable that names it
    (ModelStructure/EventIndicator), readable with fmi3GetFloat64."""
    from fmpy.fmi3 import FMU3Model

    fmu = native_fmi3_fmus["QuarterCar"]
    md = read_model_description(str(fmu))
    (indicator,) = md.eventIndicators
    inst = FMU3Model(guid=md.guid, unzipDirectory=extract(str(fmu)),
                     modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me3")
    inst.instantiate(loggingOn=True)
    inst.setBoolean([_vr(md, "tyre_lift_off")], [True])
    inst.enterInitializationMode(startTime=0.0)
    inst.exitInitializationMode()  # -> EventMode
    with pytest.raises(FMICallException):
        inst.fmi3SetContinuousStates(inst.component, (ctypes.c_double * 4)(), 4)  # CT mode only
    inst.freeInstance()

    inst = FMU3Model(guid=md.guid, unzipDirectory=extract(str(fmu)),
                     modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me3")
    inst.instantiate(loggingOn=True)
    inst.setBoolean([_vr(md, "tyre_lift_off")], [True])
    inst.enterInitializationMode(startTime=0.0)
    inst.exitInitializationMode()
    assert inst.updateDiscreteStates()[:4] == (False, False, False, False)
    inst.enterContinuousTimeMode()
    k_t, n_t0 = inst.getFloat64([_vr(md, "k_t"), _vr(md, "N_t0")])
    x = (ctypes.c_double * 4)(0.0, 0.5 * n_t0 / k_t, 0.0, 0.0)
    inst.fmi3SetContinuousStates(inst.component, x, 4)
    z = (ctypes.c_double * 1)()
    inst.fmi3GetEventIndicators(inst.component, z, 1)
    assert z[0] == pytest.approx(-0.5 * n_t0 / k_t, rel=1e-12)
    assert inst.getFloat64([indicator.variable.valueReference]) == [z[0]]
    dx = (ctypes.c_double * 4)()
    inst.fmi3GetContinuousStateDerivatives(inst.component, dx, 4)
    assert list(dx)[:2] == [0.0, 0.0] and dx[3] < 0.0  # the wheel pressed up falls back
    inst.terminate()
    inst.freeInstance()
