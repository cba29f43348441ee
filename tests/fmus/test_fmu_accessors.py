"""The PythonFMU models' fast Real get/set and their build-once initialisation, held to the plain
reference they replace: ``getattr``/``setattr`` per value reference, a build at every
initialisation.

Python-level (the FMU classes imported from fmus_src, driven as PythonFMU's C++ layer drives
them: lists of value references and of values); the FMI-level behaviour of the same calls is
covered by test_fmus_call_rules.py and test_fmus_runtime.py.
"""

from __future__ import annotations

import random
from types import SimpleNamespace

import numpy as np
import pytest

import newt_fmu_access
from newt_fmu_front_kinematics import FrontKinematics
from newt_fmu_gyro_stabilizer import GyroStabilizer
from newt_fmu_half_vehicle_body import HalfVehicleBody
from newt_fmu_quarter_car import QuarterCar
from newt_fmu_rigid_longitudinal import RigidLongitudinal
from newt_fmu_road_profile import RoadProfile

CLASSES = [QuarterCar, FrontKinematics, RigidLongitudinal]


def _stepping(cls, tmp_path):
    s = cls(instance_name="inst", resources=str(tmp_path), visible=False)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert s._error is None
    return s


def _refs(cls, ok):
    return [i for i, v in enumerate(cls.VARIABLES) if v.type == "Real" and ok(v)]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_real_get_set_equal_the_plain_attribute_path(cls, tmp_path):
    """Random lists of inputs set and of Real variables read (any order, repeats, single
    values, the same list again) give what setattr/getattr per reference give."""
    s = _stepping(cls, tmp_path)
    rng = random.Random(7)
    inputs = _refs(cls, lambda v: v.causality == "input")
    readable = _refs(cls, lambda v: True)
    names = [v.name for v in cls.VARIABLES]
    for _ in range(200):
        vrs = rng.sample(inputs, rng.randint(1, len(inputs)))
        values = [rng.uniform(-1e-3, 1e-3) for _ in vrs]
        s.set_real(vrs, values)
        for vr, value in zip(vrs, values, strict=True):
            assert getattr(s, names[vr]) is value
        assert s.do_step(s._t, 1e-3), s._error
        got = [rng.choice(readable) for _ in range(rng.randint(0, 12))]
        assert s.get_real(got) == [getattr(s, names[vr]) for vr in got]
        assert isinstance(s.get_real(got), list)
    assert s._error is None


@pytest.mark.parametrize("cls", [QuarterCar, RoadProfile, HalfVehicleBody, GyroStabilizer],
                         ids=lambda c: c.__name__)
def test_typed_gets_equal_the_plain_attribute_path(cls, tmp_path):
    """Integer, Boolean and String gets (compiled per list of references, the conversion in the
    compiled read) give ``[conv(getattr(...))]`` for random lists; a list with a reference of
    another type is refused as before: one fill value per reference, the error latched."""
    s = _stepping(cls, tmp_path)
    rng = random.Random(11)
    names = [v.name for v in cls.VARIABLES]
    kinds = {"Integer": (s.get_integer, int), "Boolean": (s.get_boolean, bool),
             "String": (s.get_string, str)}
    seen = 0
    for vtype, (get, conv) in kinds.items():
        refs = _typed_refs(cls, vtype)
        for _ in range(50 if refs else 0):
            vrs = [rng.choice(refs) for _ in range(rng.randint(1, 4))]
            got = get(vrs)
            assert got == [conv(getattr(s, names[vr])) for vr in vrs]
            assert all(type(g) is conv for g in got)
            seen += 1
    assert seen and s._error is None
    # a model may hold numpy scalars: the FMI value is still the plain type
    foreign = {"Integer": np.int64(3), "Boolean": np.bool_(True), "String": np.str_("x")}
    for vtype, (get, conv) in kinds.items():
        for vr in _typed_refs(cls, vtype):
            setattr(s, names[vr], foreign[vtype])
            (got,) = get([vr])
            assert type(got) is conv and got == conv(foreign[vtype])
    real = _refs(cls, lambda v: True)[0]
    assert s.get_boolean([real]) == [False] and s._error is not None


def _typed_refs(cls, vtype):
    return [i for i, v in enumerate(cls.VARIABLES) if v.type == vtype]


def test_set_real_other_sequences_and_length_mismatch_as_zip(tmp_path):
    """A tuple of values sets as a list does; a list of the wrong length sets the values up to
    the shorter one and raises ValueError, as the reference ``zip(strict=True)`` loop does."""
    s = _stepping(QuarterCar, tmp_path)
    vr = {v.name: i for i, v in enumerate(QuarterCar.VARIABLES)}
    key = [vr["y_g"], vr["F_v"], vr["F_u"]]
    s.set_real(key, [0.0, 0.0, 0.0])          # the compiled setter of this list exists now
    s.set_real(key, (1e-3, 2.0, 3.0))
    assert (s.y_g, s.F_v, s.F_u) == (1e-3, 2.0, 3.0)
    s.set_real(key, iter([4e-3, 5.0, 6.0]))
    assert (s.y_g, s.F_v, s.F_u) == (4e-3, 5.0, 6.0)
    ref = SimpleNamespace(y_g=s.y_g, F_v=s.F_v, F_u=s.F_u)
    for values in ([7e-3], [8e-3, 9.0, 10.0, 11.0]):
        with pytest.raises(ValueError) as want:
            for name, value in zip(("y_g", "F_v", "F_u"), values, strict=True):
                setattr(ref, name, value)
        with pytest.raises(ValueError) as got:
            s.set_real(key, values)
        assert str(got.value) == str(want.value)
        assert (s.y_g, s.F_v, s.F_u) == (ref.y_g, ref.F_v, ref.F_u)


def test_many_reference_lists_stay_right_and_bounded(tmp_path):
    """A host that passes ever new lists (here every ordered pair of readable references) gets
    the right values, and the per-instance tables stay bounded."""
    s = _stepping(FrontKinematics, tmp_path)
    names = [v.name for v in FrontKinematics.VARIABLES]
    readable = _refs(FrontKinematics, lambda v: True)
    pairs = [(a, b) for a in readable for b in readable]
    assert len(pairs) > newt_fmu_access.CACHE_MAX
    for a, b in pairs:
        assert s.get_real([a, b]) == [getattr(s, names[a]), getattr(s, names[b])]
    assert len(s._real_getters) <= newt_fmu_access.CACHE_MAX


def test_accessor_of_names_that_are_not_identifiers():
    """Names Python cannot write as attributes in code go through getattr/setattr."""
    obj = SimpleNamespace()
    names = ["a.b", "der(x)", "class", "plain"]
    put = newt_fmu_access.accessor("set", names)
    put(obj, [1.0, 2.0, 3.0, 4.0])
    assert [getattr(obj, n) for n in names] == [1.0, 2.0, 3.0, 4.0]
    assert newt_fmu_access.accessor("get", names)(obj) == [1.0, 2.0, 3.0, 4.0]
    assert newt_fmu_access.accessor("get", [])(obj) == []
    assert newt_fmu_access.getter(names)(obj) == (1.0, 2.0, 3.0, 4.0)


@pytest.mark.parametrize("names", [["y_v"], ["y_v", "a_v", "contact"], [], ["plain", "a.b"]],
                         ids=["one", "several", "none", "mixed"])
def test_getter_is_the_tuple_of_getattr(names):
    """The compiled snapshot reader (outputs before a step, every variable of an FMU state) is
    ``tuple(getattr(obj, n) for n in names)``: the same objects, in order, a tuple even of
    one or no name; a missing attribute raises AttributeError as getattr does."""
    obj = SimpleNamespace(**{n: object() for n in names})
    got = newt_fmu_access.getter(names)(obj)
    assert type(got) is tuple
    assert len(got) == len(names)
    assert all(g is getattr(obj, n) for g, n in zip(got, names, strict=True))
    if names:
        with pytest.raises(AttributeError):
            newt_fmu_access.getter(names)(SimpleNamespace())


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_a_failed_step_restores_every_output(cls, tmp_path):
    """Outputs written by a step that fails half-way are restored from the snapshot taken
    before it (and the state is the one before): the next good step from there equals a step
    on an instance that never failed."""
    s, ref = _stepping(cls, tmp_path), _stepping(cls, tmp_path)
    outs = s._out_all
    assert s.do_step(s._t, 1e-3) and ref.do_step(ref._t, 1e-3)
    before = [getattr(s, n) for n in outs]
    evaluate = s._evaluate

    def half_then_fail():
        for n in outs:
            setattr(s, n, float("nan"))
        raise ArithmeticError("injected")
    s._evaluate = half_then_fail
    assert not s.do_step(s._t, 1e-3)
    assert [getattr(s, n) for n in outs] == before
    s._evaluate = evaluate
    assert s.do_step(s._t, 1e-3) and ref.do_step(ref._t, 1e-3)
    assert [getattr(s, n) for n in outs] == [getattr(ref, n) for n in outs]


def _build_counter(s, monkeypatch):
    calls = []
    build = s._build

    def counted():
        calls.append(1)
        build()
    monkeypatch.setattr(s, "_build", counted)
    return calls


def test_initialisation_builds_again_only_for_changed_parameters(tmp_path, monkeypatch):
    """Reads in initialisation mode after sets build the physics once per parameter set (not
    once per read); a changed parameter, -0.0 for 0.0 included, builds again; the calculated
    parameters then equal those of a fresh instance initialised with the final values."""
    vr = {v.name: i for i, v in enumerate(QuarterCar.VARIABLES)}
    s = QuarterCar(instance_name="inst", resources=str(tmp_path), visible=False)
    calls = _build_counter(s, monkeypatch)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    out = [vr[n] for n in ("RR", "zeta", "F_t", "a_v")]
    first = s.get_real(out)
    s.set_real([vr["y_g"]], [1e-3])        # an input: outputs again, no new build
    s.get_real(out)
    assert len(calls) == 1
    s.set_real([vr["c_w"]], [1700.0])
    changed = s.get_real(out)
    assert len(calls) == 2 and changed[1] != first[1]
    s.set_real([vr["c_w"]], [1700.0])      # the same value again
    s.get_real(out)
    assert len(calls) == 2
    s.set_real([vr["c_w"]], [0.0])
    s.get_real(out)
    s.set_real([vr["c_w"]], [-0.0])
    s.get_real(out)
    assert len(calls) == 4
    s.set_real([vr["c_w"]], [1700.0])
    s.exit_initialization_mode()
    assert len(calls) == 5 and s._error is None
    fresh = QuarterCar(instance_name="fresh", resources=str(tmp_path), visible=False)
    fresh.set_real([vr["c_w"], vr["y_g"]], [1700.0, 1e-3])
    fresh.setup_experiment(0.0)
    fresh.enter_initialization_mode()
    fresh.exit_initialization_mode()
    every = _refs(QuarterCar, lambda v: True)
    assert s.get_real(every) == fresh.get_real(every)
