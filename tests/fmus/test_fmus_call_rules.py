"""The PythonFMU set under the FMI 2.0 co-simulation call rules: FMU state saved and
restored exactly in every state, parameters checked against their physics and declared bounds,
no NaN/Inf with fmi2OK, the work of one doStep bounded, bad step arguments and forbidden calls
refused, random call sequences; and what only PythonFMU's C++ layer decides.

Everything that may abort the process (random sequences, PythonFMU's own failure paths) runs
in a subprocess, so that an abort fails a test rather than the session.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import pytest

from child_process import run_script
from fmu_helpers import FMICallException, Slave

HERE = Path(__file__).resolve().parent
SEQUENCES = 40             # random call sequences per FMU (long tier)
SEQUENCES_QUICK = 10       # the same in the default tier
NAMES = ["QuarterCar", "RigidLongitudinal", "FrontKinematics", "RoadProfile", "TorqueProfile",
         "GyroStabilizer"]
DBL_MIN = sys.float_info.min

# per FMU: parameters (valid, not the defaults), input schedule i -> {input: value}
SCENARIOS = {
    "QuarterCar": (dict(c_w=1200.0, tyre_lift_off=True),
                   lambda i: dict(y_g=-0.03 if i > 2 else 0.0, F_v=-200.0, F_u=30.0 * i)),
    "RigidLongitudinal": (dict(v0=5.0), lambda i: dict(T_f=100.0 + i, T_r=150.0, psi=0.01)),
    "FrontKinematics": ({}, lambda i: dict(wheel_travel=0.04 * math.sin(0.2 * i), F_f=-900.0,
                                           dN_f=400.0)),
    "RoadProfile": (dict(kind="washboard", length=5.0), lambda i: dict(x=0.05 * i)),
    "TorqueProfile": (dict(torque_scale=0.5), lambda i: {}),
    "GyroStabilizer": (dict(phi0=0.05, M_pulse=50.0, t_pulse=0.07),
                       lambda i: dict(M_dist=10.0 * math.sin(i), z_v=0.01)),
}
OTHER = {  # a different valid parameter set, to mutate an instance before a restore
    "QuarterCar": dict(m_v=120.0), "RigidLongitudinal": dict(m=300.0),
    "FrontKinematics": dict(BR_front=0.5), "RoadProfile": dict(kind="bump"),
    "TorqueProfile": dict(time_scale=2.0), "GyroStabilizer": dict(zeta=0.9),
}
H = 0.02


def _start(name):
    return 5.0 if name == "TorqueProfile" else 0.0


def _errors(s: Slave, since: int = 0):
    return [m for st, _, m in s.messages[since:] if st in ("ERROR", "FATAL")]


def _values(s: Slave) -> dict:
    """Every variable, read through the FMI getters."""
    return s.get_dict([v.name for v in s.md.modelVariables])


def _step(s: Slave, h: float = H) -> str:
    """One doStep from the slave's time: 'OK' or the status of the refusal."""
    try:
        s.fmu.doStep(currentCommunicationPoint=s.t, communicationStepSize=h)
    except FMICallException as exc:
        return "DISCARD" if "discard" in str(exc) else str(exc)
    s.t += h
    return "OK"


# ------------------------------------------------------------------ driving to a state
def _to_state(s: Slave, name: str, state: str):
    """Drive a fresh instance into ``state``."""
    params, inputs = SCENARIOS[name]
    if state == "instantiated":
        s.set(**params)
        return
    s.fmu.setupExperiment(startTime=_start(name))
    s.t = _start(name)
    s.set(**params)
    s.fmu.enterInitializationMode()
    s.set(**inputs(0))
    if state == "init":
        return
    s.fmu.exitInitializationMode()
    for i in range(4):
        s.set(**inputs(i))
        assert _step(s) == "OK", s.log_text()
    if state == "stepComplete":
        return
    if state == "error":  # a refused doStep latches its error, like an fmi2Error
        assert _step(s, 0.0) == "DISCARD"
    elif state == "stepFailed":  # a discarded step (not latched): QuarterCar's work bound
        assert _step(s, 1e9) == "DISCARD"
    elif state == "terminated":
        s.fmu.terminate()


def _continue(s: Slave, name: str, state: str):
    """The same continuation from ``state`` for both instances: outcomes and final values."""
    params, inputs = SCENARIOS[name]
    outcomes = []
    if state == "instantiated":
        s.fmu.setupExperiment(startTime=_start(name))
        s.t = _start(name)
        s.fmu.enterInitializationMode()
    if state in ("instantiated", "init"):
        s.fmu.exitInitializationMode()
    if state != "terminated":
        for i in range(4, 8):
            s.set(**inputs(i))
            outcomes.append(_step(s))
    return outcomes, _values(s)


def _mutate(s: Slave, name: str, state: str):
    """Change everything a later restore must bring back (the state machine state too)."""
    _, inputs = SCENARIOS[name]
    if state == "instantiated":
        s.set(**OTHER[name])
        s.fmu.setupExperiment(startTime=_start(name) + 1.0, stopTime=100.0)
        s.t = _start(name) + 1.0
        s.fmu.enterInitializationMode()
    if state in ("instantiated", "init"):
        s.set(**OTHER[name])
        s.fmu.exitInitializationMode()
    if state != "terminated":
        for i in range(3):
            s.set(**inputs(10 + i))
            _step(s, 0.5 * H)
        s.fmu.terminate()
    s.fmu.reset()  # and a reset: a fresh Python instance in PythonFMU


STATES = ["instantiated", "init", "stepComplete", "error", "terminated"]
CASES = [(n, st) for n in NAMES for st in STATES] + [("QuarterCar", "stepFailed")]


@pytest.mark.parametrize("name,state", CASES, ids=[f"{n}-{st}" for n, st in CASES])
def test_fmu_state_restores_exactly_in_every_state(extracted_fmus, name, state):
    """Save in a state, change everything (values, state machine, reset), restore: the FMU
    state is the same bytes, and it continues exactly like an instance never disturbed."""
    ref = Slave(extracted_fmus[name], "ref")
    _to_state(ref, name, state)
    t = ref.t
    expected = _continue(ref, name, state)
    ref.close()

    s = Slave(extracted_fmus[name], "restored")
    _to_state(s, name, state)
    saved = s.fmu.getFMUstate()
    data = bytes(s.fmu.serializeFMUstate(saved))
    _mutate(s, name, state)
    s.fmu.setFMUstate(saved)
    s.t = t
    again = s.fmu.getFMUstate()
    assert bytes(s.fmu.serializeFMUstate(again)) == data
    s.fmu.freeFMUstate(again)
    # a deserialized copy restores the same
    copy = s.fmu.deSerializeFMUstate(data)
    s.fmu.setFMUstate(copy)
    s.fmu.freeFMUstate(copy)
    assert _continue(s, name, state) == expected
    # restoring logs no error (the mutation may have: a terminate in Instantiated, ...)
    n_msg = len(s.messages)
    s.fmu.setFMUstate(saved)
    assert _errors(s, n_msg) == []
    s.fmu.freeFMUstate(saved)
    s.close()


def test_state_right_after_instantiation_resets_by_restoring(extracted_fmus):
    """QuarterCar's fmi2GetFMUstate right after fmi2Instantiate, before any physics object
    exists, is a valid state (not fmi2Fatal); restoring it after a run starts over."""
    s = Slave(extracted_fmus["QuarterCar"], "snap")
    st = s.fmu.getFMUstate()
    s.init(c_w=900.0)
    first = [(_step(s, 0.01), s.get("y_u")[0]) for _ in range(3)]
    s.fmu.setFMUstate(st)
    s.init(c_w=900.0)
    assert [(_step(s, 0.01), s.get("y_u")[0]) for _ in range(3)] == first
    assert _errors(s) == []
    s.fmu.freeFMUstate(st)
    s.close()


# ------------------------------------------------------------------ parameters, NaN and Inf
def test_subnormal_gravity_and_mass_fail_initialisation_without_leaking(extracted_fmus):
    """g, h_g, m_v = 5e-324 (subnormal: their reciprocals overflow) lie outside the declared
    min (DBL_MIN, not 0.0): initialisation fails naming them, and nothing non-finite leaves
    the FMU."""
    for name, param in [("GyroStabilizer", "g"), ("GyroStabilizer", "h_g"),
                        ("QuarterCar", "m_v")]:
        s = Slave(extracted_fmus[name], "tiny").init(**{param: 5e-324})
        errors = _errors(s)
        assert errors and "initialisation failed" in errors[0], s.log_text()
        assert f"parameter '{param}' = 5e-324" in errors[0] and "subnormal" in errors[0]
        values = s.get(*[v.name for v in s.md.modelVariables if v.type == "Real"])
        assert all(math.isfinite(v) for v in values)
        assert _step(s) == "DISCARD" and param in s.messages[-1][2]
        s.close()


def test_physics_refuses_overflowing_combinations_by_name(extracted_fmus):
    """Within the declared bounds but overflowing the model: the physics names the cause."""
    cases = [("QuarterCar", dict(m_v=1e-305), "'m_v' = 1e-305 kg is invalid: makes k_w / m_v"),
             ("QuarterCar", dict(m_v=1e-300), "zero-order-hold matrices of a 0.001 s step are "
                                              "not finite"),
             ("QuarterCar", dict(k_w=1e308, k_t=1e308), "'k_w' = 1e+308 N/m is invalid: makes "
                                                       "(k_w + k_t) / m_u"),
             ("GyroStabilizer", dict(g=1e-300, h_g=1e-20), "'K_")]
    for name, params, text in cases:
        s = Slave(extracted_fmus[name], "combo").init(**params)
        errors = _errors(s)
        assert errors and text in errors[0], s.log_text()
        assert all(math.isfinite(v) for v in
                   s.get(*[v.name for v in s.md.modelVariables if v.type == "Real"]))
        s.close()


def _computed_reals(md_vars):
    """The Real variables the FMU computes (parameters and inputs read back as set)."""
    return [v.name for v in md_vars if v.type == "Real"
            and v.causality in ("output", "calculatedParameter")]


def _declared_ok(var, value) -> bool:
    lo = -math.inf if var.min is None else float(var.min)
    hi = math.inf if var.max is None else float(var.max)
    return math.isfinite(value) and lo <= value <= hi


EXTREMES = [0.0, -1.0, 5e-324, 1e-300, 1e300, -1e300, math.nan, math.inf]


@pytest.mark.parametrize("name", NAMES)
def test_no_parameter_value_gives_nan_or_inf_with_ok(extracted_fmus, name):
    """Every Real parameter at extreme values: outside its declared bounds (or non-finite)
    the initialisation fails naming it; inside, it works or fails, and in every case each
    value read with fmi2OK is finite and each doStep either succeeds or is discarded."""
    md_vars = Slave(extracted_fmus[name], "md").md.modelVariables
    params = [v for v in md_vars if v.causality == "parameter" and v.type == "Real"]
    reals = _computed_reals(md_vars)
    for p in params:
        for value in EXTREMES:
            s = Slave(extracted_fmus[name], "x").init(start_time=_start(name), **{p.name: value})
            errors = _errors(s)
            where = f"{name}.{p.name} = {value!r}: {s.log_text()}"
            if not _declared_ok(p, value):
                assert errors and f"parameter '{p.name}' = " in errors[0], where
            assert all(math.isfinite(v) for v in s.get(*reals)), where
            for _ in range(2):
                assert _step(s, 0.05) in ("OK", "DISCARD"), where
                assert all(math.isfinite(v) for v in s.get(*reals)), where
            s.close()


def test_outputs_read_in_initialisation_mode_stay_finite(extracted_fmus):
    """In Initialization Mode the outputs follow the parameters; an invalid set keeps the last
    finite values (a warning), never half-computed NaN/Inf."""
    s = Slave(extracted_fmus["GyroStabilizer"], "initmode")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    good = s.get("K_p", "K_c", "I_x")
    s.set(g=1e-300, h_g=1e-20)
    assert s.get("K_p", "K_c", "I_x") == good
    assert any(st == "WARNING" and "not available yet" in m for st, _, m in s.messages)
    s.set(g=9.81, h_g=0.56)
    assert s.get("K_p", "K_c", "I_x") == good
    s.fmu.exitInitializationMode()
    assert _errors(s) == []
    s.close()


def test_finite_outputs_whose_sum_overflows_are_not_refused(extracted_fmus):
    """Each output is checked, not their sum (m_v = m_u = 1, F_v = F_u = 1e308)."""
    s = Slave(extracted_fmus["QuarterCar"], "sum").init(m_v=1.0, m_u=1.0)
    s.set(F_v=1e308, F_u=1e308)
    assert _step(s, 1e-3) == "OK", s.log_text()
    a_v, a_u = s.get("a_v", "a_u")
    assert math.isfinite(a_v) and math.isfinite(a_u) and a_v + a_u == math.inf
    assert _errors(s) == []
    s.close()


def test_discarded_step_keeps_the_step_size_of_the_state(extracted_fmus):
    """doStep(1 ms), then a discarded doStep(2 ms): the FMU state still holds
    1 ms, so a next step of 1 ms (within 1e-9) reuses its matrices, bit for bit."""
    h_odd = 1e-3 * (1.0 + 1e-12)
    ref = Slave(extracted_fmus["QuarterCar"], "ref").init()
    assert _step(ref, 1e-3) == "OK" and _step(ref, h_odd) == "OK"
    expected = ref.get("y_v", "y_u", "z_v", "z_u")
    ref.close()
    s = Slave(extracted_fmus["QuarterCar"], "h").init()
    assert _step(s, 1e-3) == "OK"
    s.set(y_g=1e308)
    assert _step(s, 2e-3) == "DISCARD"
    st = s.fmu.getFMUstate()
    state = json.loads(bytes(s.fmu.serializeFMUstate(st)))
    s.fmu.freeFMUstate(st)
    assert state["internal"][-1] == 1e-3
    s.set(y_g=0.0)
    assert _step(s, h_odd) == "OK"
    assert s.get("y_v", "y_u", "z_v", "z_u") == expected
    s.close()


# ------------------------------------------------------------------ bounded steps
def test_lift_off_step_beyond_the_work_bound_is_discarded_at_once(extracted_fmus):
    """doStep(0, 1e9) with tyre_lift_off would need days of sub-steps: it is discarded before
    any work, naming the step and the limit; the FMU state is unchanged."""
    ref = Slave(extracted_fmus["QuarterCar"], "ref").init(tyre_lift_off=True)
    ref.set(y_g=-0.05)
    _step(ref, 0.01)
    expected = ref.get("y_v", "y_u", "z_u")
    ref.close()
    s = Slave(extracted_fmus["QuarterCar"], "long").init(tyre_lift_off=True)
    s.set(y_g=-0.05)
    t0 = time.perf_counter()
    assert _step(s, 1e9) == "DISCARD"
    assert time.perf_counter() - t0 < 1.0
    msg = s.messages[-1][2]
    assert "h = 1e+09 s" in msg and "at most 100000 per step" in msg and "<= 100 s" in msg, msg
    assert _step(s, 0.01) == "OK"  # not latched: a shorter step works, from the same state
    assert s.get("y_v", "y_u", "z_u") == expected
    s.close()


def test_lift_off_step_at_the_boundary_is_bounded(extracted_fmus):
    """A long lift-off step with the total load at exactly zero (F_u = N_t0): the contact
    changes in (almost) every sub-step; the step is refused within the resolve or switch
    budget instead of taking minutes."""
    s = Slave(extracted_fmus["QuarterCar"], "hover").init(tyre_lift_off=True)
    s.set(F_u=s.get("N_t0")[0])
    t0 = time.perf_counter()
    outcome = _step(s, 50.0)
    took = time.perf_counter() - t0
    assert took < 10.0, took
    if outcome == "DISCARD":
        assert "with tyre_lift_off" in s.messages[-1][2], s.log_text()
    s.close()


@pytest.mark.parametrize("params,text", [
    (dict(kind="iso8608", length=1e6), "'length' = 1000000.0 m is invalid: needs more than "
                                       "1000000 grid points of dx = 0.02 m (length <= 20000 m)"),
    (dict(kind="bump", length=0.5, envelope_radius=1e-5),
     "'envelope_radius' = 1e-05 m is invalid: is too small for the profile's 0.5 m"),
    (dict(kind="bump", length=0.5, envelope_radius=5e-324), "'envelope_radius' = 5e-324 m"),
])
def test_road_tables_are_bounded_at_initialisation(extracted_fmus, params, text):
    """The profile tables built at initialisation (ISO 8608 grid, rigid-wheel envelope) have at
    most newt_physics.road.MAX_GRID_POINTS points: a 1000 km random road or a 10 um wheel over
    a bump is refused at once, by name, instead of allocating gigabytes for minutes."""
    t0 = time.perf_counter()
    s = Slave(extracted_fmus["RoadProfile"], "road").init(**params)
    assert time.perf_counter() - t0 < 2.0
    errors = _errors(s)
    assert errors and text in errors[0], s.log_text()
    s.close()


def test_discretisation_work_limits():
    """The physics limits themselves (newt_physics.quarter_car.Discretisation)."""
    from newt_physics.errors import WorkLimitError
    from newt_physics.parameters import parameter_set
    from newt_physics.quarter_car import Discretisation, QuarterCarParams

    p = QuarterCarParams.from_mapping(parameter_set("baseline"))
    d = Discretisation(p, 1e-3, tyre_lift_off=True, N_t0=1355.0)
    limit = d.MAX_SUBSTEPS * d.detect_dt
    d.step((0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, limit)  # at the limit: computed
    for dt in (limit * 1.001, 1e9, math.inf, math.nan):
        with pytest.raises(WorkLimitError, match="contact-detection sub-steps"):
            d.step((0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, dt)
    small = Discretisation(p, 1e-3, tyre_lift_off=True, N_t0=1355.0)
    small.MAX_SWITCHES = 0
    with pytest.raises(WorkLimitError, match="more than 0 contact switches"):
        small.step((0.0, 0.0, 0.0, 0.0), -0.05, 0.0, 0.0, 0.6)  # airborne, lands
    small = Discretisation(p, 1e-3, tyre_lift_off=True, N_t0=1355.0)
    small.MAX_RESOLVES = 0
    with pytest.raises(WorkLimitError, match="more than 0 sub-steps with a contact change"):
        small.step((0.0, 0.0, 0.0, 0.0), -0.05, 0.0, 0.0, 0.6)


BAD_STEPS = [(0.0, 0.0, "finite and > 0"), (0.0, -0.01, "finite and > 0"),
             (0.0, math.nan, "finite and > 0"), (0.0, math.inf, "finite and > 0"),
             (math.nan, 0.01, "communication point must be finite"),
             (1e308, 1.7e308, "t + h overflows")]


@pytest.mark.parametrize("name", NAMES)
def test_bad_step_arguments_are_refused_and_latched(extracted_fmus, name):
    """h = 0, negative, NaN or Inf, a NaN time or an overflowing end: discarded with a
    message (PythonFMU cannot return fmi2Error from Python), latched like an fmi2Error until
    a state from before is restored."""
    for t, h, text in BAD_STEPS:
        s = Slave(extracted_fmus[name], "bad").init(start_time=_start(name))
        before = s.fmu.getFMUstate()
        with pytest.raises(FMICallException, match="discard"):
            s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        assert text in s.messages[-1][2], (t, h, s.log_text())
        assert _step(s) == "DISCARD" and text in s.messages[-1][2]  # latched
        s.fmu.setFMUstate(before)
        assert _step(s) == "OK"
        s.fmu.freeFMUstate(before)
        s.close()


@pytest.mark.parametrize("name", NAMES)
def test_step_past_the_stop_time_is_refused(extracted_fmus, name):
    t0 = _start(name)
    s = Slave(extracted_fmus[name], "stop")
    s.fmu.setupExperiment(startTime=t0, stopTime=t0 + 0.3)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    t = t0
    for _ in range(3):  # ends at t0 + 0.30000000000000004: rounding, accepted
        s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
        t += 0.1
    with pytest.raises(FMICallException, match="discard"):
        s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
    assert f"past the stopTime {t0 + 0.3:.9g} s" in s.messages[-1][2], s.log_text()
    s.close()


def test_setup_experiment_arguments_are_checked(extracted_fmus):
    for kw, text in [(dict(startTime=math.nan), "startTime must be finite"),
                     (dict(startTime=1.0, stopTime=0.5), "stopTime must be finite and >= "),
                     (dict(startTime=0.0, stopTime=math.inf), "stopTime must be finite")]:
        s = Slave(extracted_fmus["RoadProfile"], "setup")
        s.fmu.setupExperiment(**kw)
        assert text in s.log_text()
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        assert _step(s) == "DISCARD"  # latched
        s.close()


# ------------------------------------------------------------------ the state table
def _raw_step(s):
    try:
        s.fmu.fmi2DoStep(s.fmu.component, s.t, 0.01, 1)
    except FMICallException:
        pass


def _init_terminate(s):
    s.init()
    s.fmu.terminate()


def _enter(s):
    s.fmu.enterInitializationMode()


# name: (setup before the call, the call, text of the logged error); QuarterCar
FORBIDDEN = {
    "getReal-instantiated": (None, lambda s: s.fmu.getReal([0]),
                             "fmi2GetReal is not allowed in the Instantiated state"),
    "getInteger-instantiated": (None, lambda s: s.fmu.getInteger([0]),
                                "fmi2GetInteger is not allowed in the Instantiated state"),
    "getBoolean-instantiated": (None, lambda s: s.fmu.getBoolean([0]),
                                "fmi2GetBoolean is not allowed in the Instantiated state"),
    "getString-instantiated": (None, lambda s: s.fmu.getString([0]),
                               "fmi2GetString is not allowed in the Instantiated state"),
    "exit-without-enter": (None, lambda s: s.fmu.exitInitializationMode(),
                           "fmi2ExitInitializationMode is not allowed in the Instantiated"),
    "enter-twice": (_enter, lambda s: s.fmu.enterInitializationMode(),
                    "fmi2EnterInitializationMode is not allowed in the InitializationMode"),
    "terminate-instantiated": (None, lambda s: s.fmu.terminate(),
                               "fmi2Terminate is not allowed in the Instantiated state"),
    "terminate-init": (_enter, lambda s: s.fmu.terminate(),
                       "fmi2Terminate is not allowed in the InitializationMode state"),
    "setup-in-init": (_enter, lambda s: s.fmu.setupExperiment(startTime=0.0),
                      "fmi2SetupExperiment is not allowed in the InitializationMode state"),
    "setup-stepping": (Slave.init, lambda s: s.fmu.setupExperiment(startTime=0.0),
                       "fmi2SetupExperiment is not allowed in the StepComplete state"),
    "doStep-instantiated": (None, _raw_step, "fmi2DoStep is not allowed in the Instantiated"),
    "doStep-init": (_enter, _raw_step, "fmi2DoStep is not allowed in the InitializationMode"),
    "doStep-terminated": (_init_terminate, _raw_step,
                          "fmi2DoStep is not allowed in the Terminated state"),
    "terminate-twice": (_init_terminate, lambda s: s.fmu.terminate(),
                        "fmi2Terminate is not allowed in the Terminated state"),
    "setReal-terminated": (_init_terminate, lambda s: s.set(y_g=0.1),
                           "('y_g', Real input) is not a settable Real variable in the "
                           "Terminated state"),
    "setReal-parameter-stepping": (Slave.init, lambda s: s.set(m_v=100.0),
                                   "('m_v', Real parameter) is not a settable Real variable "
                                   "in the StepComplete state"),
    "setReal-output": (Slave.init, lambda s: s.fmu.setReal([10], [1.0]),
                       "('y_v', Real output) is not a settable Real variable"),
    "setReal-calculatedParameter": (Slave.init, lambda s: s.fmu.setReal([22], [1.0]),
                                    "('RR', Real calculatedParameter) is not a settable"),
    "getReal-of-a-Boolean": (Slave.init, lambda s: s.fmu.getReal([6]),
                             "valueReference 6 ('tyre_lift_off', Boolean parameter) is not a "
                             "readable Real variable"),
    "getInteger-of-a-Real": (Slave.init, lambda s: s.fmu.getInteger([0]),
                             "valueReference 0 ('m_v', Real parameter) is not a readable "
                             "Integer variable"),
    "setBoolean-of-a-Real": (Slave.init, lambda s: s.fmu.setBoolean([7], [True]),
                             "valueReference 7 ('y_g', Real input) is not a settable Boolean"),
    "setString-of-a-Real": (Slave.init, lambda s: s.fmu.setString([7], ["x"]),
                            "valueReference 7 ('y_g', Real input) is not a settable String"),
    "getReal-2**32-1": (Slave.init, lambda s: s.fmu.getReal([2 ** 32 - 1]),
                        "valueReference 4294967295 does not exist"),
    "setReal-2**32-20": (Slave.init, lambda s: s.fmu.setReal([2 ** 32 - 20], [1.0]),
                         "valueReference 4294967276 does not exist"),
}


@pytest.mark.parametrize("case", list(FORBIDDEN))
def test_forbidden_call_is_refused_like_an_error(extracted_fmus, case):
    """A call the FMI 2.0 CS state table (or the variable's causality/type) forbids: PythonFMU
    makes it return fmi2OK, so it is logged with status Error, naming the call and the state,
    and latched: the next doStep is discarded; restoring a state from before clears it."""
    setup, call, text = FORBIDDEN[case]
    s = Slave(extracted_fmus["QuarterCar"], "forbidden")
    if setup is not None:
        setup(s)
    before = s.fmu.getFMUstate()
    n = len(s.messages)
    result = call(s)
    errors = _errors(s, n)
    assert any(text in e for e in errors), s.log_text()
    if isinstance(result, list):  # a refused get still returns one value per reference
        assert all(not isinstance(v, float) or math.isfinite(v) for v in result)
    if case == "getReal-2**32-1":
        assert result == [0.0]  # not r_k, the last variable (a negative index in Python)
    if case == "setReal-2**32-20":
        assert s.get("y_g") == [0.0]  # not y_g, the 20th variable from the end
    if setup is Slave.init:  # stepping: latched, the next step is refused ...
        assert _step(s) == "DISCARD" and text in s.messages[-1][2]
        s.fmu.setFMUstate(before)  # ... until a state from before is restored
        assert _step(s) == "OK"
    s.fmu.freeFMUstate(before)
    s.close()


def test_forbidden_call_latches_until_restore_or_reset(extracted_fmus):
    s = Slave(extracted_fmus["QuarterCar"], "latch")
    s.fmu.getReal([0])  # in Instantiated: refused
    st_bad = s.fmu.getFMUstate()
    s.init()
    assert _step(s) == "DISCARD"
    assert "fmi2GetReal is not allowed in the Instantiated state" in s.messages[-1][2]
    s.fmu.reset()  # a fresh instance
    s.init()
    assert _step(s) == "OK"
    s.fmu.setFMUstate(st_bad)  # the latched error is part of the state
    s.fmu.freeFMUstate(st_bad)
    s.init()
    assert _step(s) == "DISCARD"
    s.close()


@pytest.mark.parametrize("name", NAMES)
def test_allowed_calls_in_every_state_log_no_error(extracted_fmus, name):
    """A full life cycle with every call the table allows, FMU state in each state, reads in
    Terminated: no error logged, nothing refused."""
    params, inputs = SCENARIOS[name]
    s = Slave(extracted_fmus[name], "allowed")
    states = [s.fmu.getFMUstate()]
    s.set(**params)
    s.fmu.setupExperiment(startTime=_start(name), stopTime=_start(name) + 1.0)
    s.t = _start(name)
    s.fmu.enterInitializationMode()
    states.append(s.fmu.getFMUstate())
    s.set(**inputs(0))
    _values(s)
    s.fmu.exitInitializationMode()
    for i in range(3):
        s.set(**inputs(i))
        _values(s)
        assert _step(s) == "OK"
        states.append(s.fmu.getFMUstate())
    s.fmu.terminate()
    _values(s)
    states.append(s.fmu.getFMUstate())
    for st in states:
        bytes(s.fmu.serializeFMUstate(st))
        s.fmu.freeFMUstate(st)
    assert _errors(s) == [], s.log_text()
    s.fmu.fmi2FreeInstance(s.fmu.component)


# ------------------------------------------------------------------ subprocess runs
def _result(p) -> tuple:
    """(returncode, the last JSON line printed or None, stderr) of a finished child."""
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    return p.returncode, (json.loads(lines[-1]) if lines else None), p.stderr


def _run_probe(probe: str, extracted: dict, timeout: float = 300.0):
    """``pythonfmu_probes.PROBE`` in a fresh interpreter on the extracted FMUs."""
    fmus = json.dumps({k: str(v) for k, v in extracted.items()})
    return _result(run_script(HERE / "pythonfmu_probes.py", probe, fmus, timeout=timeout,
                              cwd=HERE))


def test_blank_instance_name_is_refused_at_instantiation(extracted_fmus):
    """fmi2Instantiate with a blank instanceName returns NULL (FMI 2.0: non-empty): our
    constructor raises, which PythonFMU turns into a logged fmi2Fatal and a NULL component,
    before any instance exists. The next instantiation works."""
    rc, out, err = _run_probe("blank_instance_name", extracted_fmus)
    assert rc == 0, err
    assert out["''"] != "instantiated" and out["'   '"] != "instantiated", out
    assert out["after"] == 0.0


def test_null_instance_name_is_refused(extracted_fmus):
    """fmi2Instantiate with a NULL instanceName returns NULL with a message (PythonFMU 0.7's own
    layer built a std::string from NULL and aborted the host process)."""
    rc, out, err = _run_probe("null_instance_name", extracted_fmus, timeout=120)
    assert rc == 0, (rc, out, err[-500:])
    assert out["returned"] is False
    assert any("instanceName is NULL" in m for m in out["messages"]), out


def test_layer_statuses(extracted_fmus):
    """The FMI layer's own answers: a ModelExchange instantiation of this co-simulation-only
    FMU is refused with a message (Python never sees fmuType),
    fmi2GetRealStatus(fmi2LastSuccessfulTime) before any step is NaN with fmi2OK,
    fmi2ExitInitializationMode answers fmi2OK after a failed initialisation (the latched error
    is logged, the next doStep refused), and a NULL FMU state is an fmi2Error."""
    rc, out, err = _run_probe("layer_statuses", extracted_fmus, timeout=120)
    assert rc == 0, err[-2000:]
    assert "me is a co-simulation FMU (fmuType 0 requested)" in out.pop("model_exchange_message")
    assert out == {"model_exchange_component": False, "exit_status_after_failed_init": 0,
                   "last_time_status": 0, "last_time_is_nan": True, "null_state_status": 3}, out




@pytest.mark.parametrize("n_seq", [SEQUENCES_QUICK,
                                   pytest.param(SEQUENCES, marks=pytest.mark.long)])
@pytest.mark.parametrize("name", NAMES)
def test_random_call_sequences(extracted_fmus, name, n_seq):
    """Random call sequences as a loose host would make them (odd steps, values, references,
    states, garbage serializations, resets), in a subprocess (``call_rules_driver.py``): no
    crash, no call longer than a few seconds, no fmi2Fatal, no NaN/Inf read with fmi2OK, and
    every call the state table or the variable declarations forbid logged as an error.
    SEQUENCES_QUICK sequences in the default tier, SEQUENCES in the long tier."""
    n_calls = 100
    rc, out, err = _result(run_script(HERE / "call_rules_driver.py", extracted_fmus[name], name,
                                      16, n_seq, n_calls, timeout=600, cwd=HERE))
    assert rc == 0 and out is not None, err[-3000:]
    assert out["sequences"] == n_seq and out["calls"] == n_seq * n_calls
    # both paths exercised (per SEQUENCES sequences: more than 50 good steps, 100 refusals)
    assert out["ok_steps"] > 50 * n_seq / SEQUENCES and out["refused"] > 100 * n_seq / SEQUENCES, \
        out
    assert out["fatal"] == [], out["fatal"][:5]
    assert out["nan_ok"] == [], out["nan_ok"][:5]
    assert out["unrefused"] == [], out["unrefused"][:5]
    assert out["max_call_s"] < 15.0, (out["max_call_s"], out["slowest"])
