"""The native layer's argument checks, step semantics, NaN guard, reset, logging and several
instances, on the LayerProbe test model (calls that could crash run in a subprocess)."""

from __future__ import annotations

import ctypes as C
import math
import struct

import pytest
from layer_util import CS, DISCARD, ERROR, ME, OK, STATUS_KINDS, WARNING, Raw, run_isolated


@pytest.fixture()
def raw(probe_dir):
    return Raw(probe_dir)


@pytest.fixture()
def inst(raw):
    i = raw.instance("p1")
    assert i.c
    yield i
    i.free()


def bits(values):
    return struct.pack(f"<{len(values)}d", *values)


# ---------------------------------------------------------------------------------- instantiate
@pytest.mark.parametrize("name, guid, kind, why", [
    (None, None, CS, "instanceName must not be NULL or blank"),
    ("   ", None, CS, "instanceName must not be NULL or blank"),
    ("p", "{00000000-0000-0000-0000-000000000000}", CS, "does not match the FMU's"),
    ("p", None, ME, "co-simulation FMU only"),
])
def test_instantiate_refuses_with_a_message(raw, name, guid, kind, why):
    i = raw.instance(name, guid=guid, kind=kind)
    assert not i.c
    assert any(why in m for m in raw.texts())


def test_instantiate_without_callbacks_or_guid_returns_null(probe_dir):
    result = run_isolated(probe_dir, "instantiate_without_callbacks_or_guid")
    # no callbacks at all is allowed (no logger: silent); a NULL GUID is refused
    assert result == [True, False, True]


def test_null_pointers_and_instances_are_errors_not_crashes(probe_dir):
    result = run_isolated(probe_dir, "null_pointers_and_instances")
    assert result[:-1] == [ERROR] * 13 and result[-1] == OK


def test_percent_signs_in_names_and_messages_are_safe_with_fmpys_logger(probe_dir):
    # FMPy's logger proxy formats the message as printf does: '%' must arrive escaped
    result = run_isolated(probe_dir, "percent_signs_with_fmpys_logger")
    assert result == "FMICallException"


# ---------------------------------------------------------------------------------- values
def test_value_references_are_checked_by_type_and_causality(raw, inst):
    assert inst.set("Real", ["k"], [3.0]) == OK  # parameter before initialisation
    assert inst.set("Real", ["u"], [0.5]) == OK  # input any time after instantiation
    assert inst.init() == OK
    cases = [
        (lambda: inst.get("Real", [999]), "valueReference 999 does not exist"),
        (lambda: inst.get("Real", ["count"]),
         "valueReference 11 ('count', Integer output) is not a readable Real variable"),
        (lambda: inst.set("Real", ["x"], [1.0]),
         "valueReference 9 ('x', Real output) is not a settable now Real variable"),
        (lambda: inst.set("Real", ["k2"], [1.0]),
         "valueReference 4 ('k2', Real calculatedParameter) is not a settable now Real"),
        (lambda: inst.set("Real", ["k"], [1.0]),
         "valueReference 0 ('k', Real parameter) is not a settable now Real variable"),
        (lambda: inst.set("String", ["label"], ["x"]), "('label', String parameter)"),
        (lambda: inst.set("Integer", ["b"], [1]), "('b', Boolean input) is not a settable"),
    ]
    for call, message in cases:
        assert raw.fmi2Reset(inst.c) == OK and inst.init(k=3.0, u=0.5) == OK
        since = len(raw.messages)
        result = call()
        assert (result[0] if isinstance(result, tuple) else result) == ERROR, message
        assert any(message in m for m in raw.texts(since)), (message, raw.texts(since))


def test_a_refused_set_writes_nothing(raw, inst):
    assert inst.init() == OK
    assert inst.set("Real", ["u", "x"], [7.0, 1.0]) == ERROR
    assert inst.get("Real", ["u"]) == (OK, [0.0])  # error state: readable, u untouched


def test_parameters_and_inputs_of_every_type(raw, inst):
    assert inst.set("Integer", ["n"], [5]) == OK
    assert inst.set("Boolean", ["flag"], [1]) == OK
    assert inst.set("String", ["label"], ["xyz"]) == OK
    assert inst.init() == OK
    assert inst.get("Integer", ["n"]) == (OK, [5])
    assert inst.get("String", ["label", "tag"]) == (OK, ["xyz", "none"])
    assert inst.set("Boolean", ["b"], [7]) == OK  # any non-zero is true
    assert inst.get("Boolean", ["b", "on"]) == (OK, [1, 1])  # on = b and flag, feedthrough
    assert inst.set("String", ["tag"], ["t2"]) == OK and inst.get("String", ["tag"])[1] == ["t2"]
    assert inst.set("Integer", ["m"], [2]) == OK and inst.step(0.0, 0.1) == OK
    assert inst.get("Integer", ["count"]) == (OK, [3])


# ---------------------------------------------------------------------------------- stepping
@pytest.mark.parametrize("t, h", [(0.0, 0.0), (0.0, -0.1), (0.0, math.nan), (0.0, math.inf),
                                  (math.nan, 0.1), (math.inf, 0.1)])
def test_bad_step_arguments_are_errors(raw, inst, t, h):
    assert inst.init() == OK
    since = len(raw.messages)
    assert inst.step(t, h) == ERROR
    assert any("fmi2DoStep" in m and "is invalid" in m for m in raw.texts(since))


def test_a_step_past_the_stop_time_is_an_error(raw, inst):
    assert inst.init(stop=1.0) == OK
    assert inst.step(0.0, 0.9) == OK
    assert inst.step(0.9, 0.1 + 1e-12) == OK  # rounding of the master's time grid is fine
    assert inst.step(1.0, 1e-3) == ERROR
    assert any("ends after the stopTime = 1.0 s" in m for m in raw.texts())


def test_a_failing_step_is_discarded_and_changes_nothing(raw, inst):
    assert inst.init() == OK
    assert inst.set("Real", ["u"], [1.0]) == OK and inst.step(0.0, 0.1) == OK
    _, saved = inst.get_state()
    before = inst.real("x", "y")
    count = inst.get("Integer", ["count"])[1]
    assert inst.set("Real", ["u"], [-1.0]) == OK
    y_new = inst.real("y")  # feedthrough of the new input
    since = len(raw.messages)
    assert inst.step(0.1, 0.1) == DISCARD
    assert raw.texts(since) == [
        "p1 (LayerProbe): doStep(t = 0.1 s, h = 0.1 s) failed: u = -1.0 < 0: cannot step"]
    assert bits(inst.real("x", "y")) == bits([before[0], y_new[0]])
    assert inst.get("Integer", ["count"])[1] == count
    t = C.c_double()
    assert raw.fmi2GetRealStatus(inst.c, STATUS_KINDS["LastSuccessfulTime"], C.byref(t)) == OK
    assert t.value == 0.1
    done = C.c_int(1)
    assert raw.fmi2GetBooleanStatus(inst.c, STATUS_KINDS["Terminated"], C.byref(done)) == OK
    assert done.value == 0
    assert inst.step(0.1, 0.05) == ERROR  # stepFailed: restore a state first
    assert inst.set_state(saved) == OK and inst.set("Real", ["u"], [1.0]) == OK
    assert inst.step(0.1, 0.1) == OK
    inst.free_state(saved)


def test_no_nan_or_inf_leaves_the_fmu(raw, inst):
    assert inst.init() == OK
    assert inst.set("Real", ["u"], [1.0]) == OK and inst.step(0.0, 0.1) == OK
    good = inst.real("x", "y")
    assert inst.set("Real", ["u"], [1e308]) == OK
    since = len(raw.messages)
    st, vals = inst.get("Real", ["y"])  # y = k u + x overflows
    assert st == ERROR
    assert raw.texts(since)[0].startswith(
        "p1 (LayerProbe): fmi2GetReal: evaluating the outputs for the new inputs failed: "
        "output 'y' = inf is not finite (inputs: u = 1e+308, m = 0, b = False, tag = 'none')")
    assert bits(inst.get("Real", ["x", "y"])[1]) == bits(good)  # error state: last good values
    # in a step: discarded
    j = raw.instance("p2")
    assert j.init() == OK and j.set("Real", ["u"], [1e308]) == OK
    since = len(raw.messages)
    assert j.step(0.0, 0.1) == DISCARD
    assert "output 'x' = inf is not finite" in raw.texts(since)[0]
    # outputs for the held input cannot be computed either: refused, the last good ones stay
    assert j.get("Real", ["x", "y", "k2"])[0] == ERROR
    st, vals = j.get("Real", ["x", "y", "k2"])
    assert st == OK and vals == [0.0, 0.0, 4.0]
    j.free()


def test_invalid_parameters_fail_at_exit_initialization_mode(raw, inst):
    assert inst.setup() == OK and raw.fmi2EnterInitializationMode(inst.c) == OK
    assert inst.set("Real", ["k"], [-1.0]) == OK
    since = len(raw.messages)
    st, vals = inst.get("Real", ["k2"])  # initialisation mode: not computable yet
    assert st == WARNING and vals == [0.0]
    assert raw.texts(since) == ["p1: outputs not available yet: parameter 'k' = -1.0 is "
                                "invalid: must be > 0"]
    assert raw.fmi2ExitInitializationMode(inst.c) == ERROR
    assert raw.texts()[-1] == ("p1 (LayerProbe): initialisation failed: parameter 'k' = -1.0 "
                               "is invalid: must be > 0")
    assert inst.step(0.0, 0.1) == ERROR
    assert "(after: initialisation failed: parameter 'k'" in raw.texts()[-1]


def test_reset_returns_to_instantiated_with_start_values(raw, inst):
    assert inst.set("Real", ["k"], [5.0]) == OK and inst.set("String", ["tag"], ["t"]) == OK
    assert inst.init(u=1.0) == OK and inst.step(0.0, 0.5) == OK
    first = inst.real("x", "y", "k2")
    assert raw.fmi2Reset(inst.c) == OK
    assert inst.get("Real", ["x"])[0] == ERROR  # instantiated: no values yet
    assert raw.fmi2Reset(inst.c) == OK
    assert inst.init(u=1.0) == OK
    assert inst.get("String", ["tag"])[1] == ["none"] and inst.real("k", "k2") == [2.0, 4.0]
    assert raw.fmi2Reset(inst.c) == OK
    assert inst.init(k=5.0, u=1.0) == OK and inst.step(0.0, 0.5) == OK
    assert bits(inst.real("x", "y", "k2")) == bits(first)


# ---------------------------------------------------------------------------------- logging
def test_debug_logging_is_honoured(raw):
    quiet = raw.instance("quiet")
    quiet.init()
    loud = raw.instance("loud", logging=True)
    loud.init()
    # loggingOn alone reports what a status needs, no per-call trace (hosts turn it on to see
    # errors)
    assert not [m for m in raw.messages if m[0] in ("quiet", "loud")]
    cats = (C.c_char_p * 1)(b"logCalls")
    assert raw.fmi2SetDebugLogging(loud.c, 1, 1, cats) == OK
    n = len(raw.messages)
    loud.step(0.0, 0.1)
    assert raw.messages[n:] == [("loud", OK, "logCalls", "fmi2DoStep (state stepComplete)")]
    assert raw.fmi2SetDebugLogging(loud.c, 1, 0, None) == OK  # all categories: trace stays
    n = len(raw.messages)
    loud.step(0.1, 0.1)
    assert raw.texts(n) == ["fmi2DoStep (state stepComplete)"]
    assert raw.fmi2SetDebugLogging(loud.c, 0, 0, None) == OK  # all off
    n = len(raw.messages)
    loud.step(0.2, 0.1)
    assert len(raw.messages) == n
    every = (C.c_char_p * 1)(b"logAll")
    assert raw.fmi2SetDebugLogging(quiet.c, 1, 1, every) == OK
    n = len(raw.messages)
    quiet.step(0.0, 0.1)
    assert raw.texts(n) == ["fmi2DoStep (state stepComplete)"]
    # errors are reported whatever the debug logging
    assert raw.fmi2SetDebugLogging(quiet.c, 0, 0, None) == OK
    assert quiet.step(0.1, -1.0) == ERROR and raw.messages[-1][1:3] == (ERROR, "logStatusError")
    bad = (C.c_char_p * 1)(b"logNoSuchThing")
    assert raw.fmi2SetDebugLogging(loud.c, 1, 1, bad) == ERROR
    assert "unknown log category 'logNoSuchThing'" in raw.texts()[-1]
    quiet.free()
    loud.free()


# ---------------------------------------------------------------------------------- instances
def test_several_instances_are_independent(raw):
    def run(k, inputs):
        i = raw.instance(f"solo{k}")
        i.init(k=k)
        out = []
        for n, u in enumerate(inputs):
            i.set("Real", ["u"], [u])
            assert i.step(n * 0.1, 0.1) == OK
            out += i.real("x", "y", "k2")
        i.free()
        return out

    inputs = [0.5, 1.5, 0.0, 2.0, 0.25]
    solo = {k: run(k, inputs) for k in (1.0, 2.5, 4.0)}
    many = {k: raw.instance(f"many{k}") for k in solo}
    for k, i in many.items():
        assert i.init(k=k) == OK
    got = {k: [] for k in solo}
    for n, u in enumerate(inputs):
        for k, i in many.items():
            i.set("Real", ["u"], [u])
            assert i.step(n * 0.1, 0.1) == OK
            got[k] += i.real("x", "y", "k2")
    for k, i in many.items():
        assert bits(got[k]) == bits(solo[k])
        i.free()


def test_types_platform_and_version(raw):
    assert raw.fmi2GetTypesPlatform() == b"default" and raw.fmi2GetVersion() == b"2.0"
