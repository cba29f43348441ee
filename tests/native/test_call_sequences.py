"""Random FMI 2.0 call sequences against every FMU of a set.

Hypothesis draws sequences of CALLS calls (instantiate, setup, enter/exit initialisation,
doStep with odd steps, get/set of every type with valid and invalid value references,
get/set/free/serialize/deserialize FMU state, status queries, terminate, reset, free) and a
worker process executes each through ``fmpy.fmi2.FMU2Slave``'s low-level ``fmi2*`` calls, so
that an abort fails the test instead of the session. The worker mirrors the FMI 2.0
co-simulation state machine to tell an allowed call from a forbidden one, and checks:

* ``basic`` (what every set must do): no crash, every call returns within
  CALL_LIMIT s, no fmi2Fatal for a call the state table allows, no NaN or Inf with fmi2OK
  (fmi2GetRealStatus; fmi2GetReal, but for a variable the host itself set to NaN or Inf and
  that fmi2SetReal accepted: the FMU refuses such values at fmi2ExitInitializationMode or
  fmi2DoStep, and reading the host's own value back is no leak);
* ``strict`` (the native set's guarantee, docs/native_hosts.md): also no fmi2Fatal at all, a
  call the state table forbids is fmi2Error, invalid arguments (value references, step size,
  NULL FMU state, truncated or foreign serializations, a step past a defined stop time) are
  fmi2Error, valid getters and life-cycle calls are fmi2OK, and fmi2Instantiate returns NULL
  for a NULL or blank instance name, a wrong GUID or fmi2ModelExchange where the FMU has no
  such interface.

Only the native set runs now; the PythonFMU set joins by adding it to SETS. The default tier
runs a fixed set of QUICK_EXAMPLES sequences per FMU (derandomized: the same every run), the
long tier (``-m long``) EXAMPLES fresh ones. test_an_fmu_state_keeps_its_pending_inputs holds
one case the random sequences found now and then as a fixed sequence.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from call_oracle import (
    CALL_LIMIT,
    ERR,
    ERROR,
    INIT,
    INST,
    LOG_CATEGORIES,
    OK,
    REALS,
    STEP,
    STEPS,
    STRINGS,
    TERM,
    TYPES,
    Worker,
)
from fmpy import extract, read_model_description
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

CALLS = 200
EXAMPLES = int(os.environ.get("NEWT_CALL_SEQUENCES", "100"))  # sequences per FMU, long tier
QUICK_EXAMPLES = 10        # sequences per FMU, default tier

# set -> (session fixture with {name: .fmu}, oracle, NULL instance name / resource location
# drawn for fmi2Instantiate)
SETS = {"native": ("native_fmus", "strict", True)}
# the PythonFMU set: "python": ("python_fmus", "basic", False) (a NULL instance name or
# resource location aborts PythonFMU 0.7's C++ layer before our code runs, and
# std::logic_error "basic_string::_M_construct null not valid"). Not enabled yet: a NULL FMU
# state is fmi2Fatal in PythonFMU's C++ layer too (docs/fmus.md), which the basic oracle would
# have to exempt; tests/fmus/test_fmus_call_rules.py drives that set with its own sequences.

# --------------------------------------------------------------------------- strategies

def _weighted(pairs):
    """One of the strategies, with these weights (``st.one_of`` drops repeated strategies,
    so repeating one does not weight it)."""
    strategies = [s for _, s in pairs]
    return st.sampled_from([i for i, (w, _) in enumerate(pairs) for _ in range(w)]).flatmap(
        lambda i: strategies[i])


def _op_strategy(md):
    by_type = {t: [v.valueReference for v in md.modelVariables if v.type == t] for t in TYPES}
    n = len(md.modelVariables)
    all_refs = list(range(n))
    starts = {v.valueReference: v.start for v in md.modelVariables}

    def refs(vtype):
        good = st.sampled_from(by_type[vtype]) if by_type[vtype] else st.nothing()
        bad = st.sampled_from(all_refs + [n, n + 100, 2 ** 32 - 1])
        return st.lists(_weighted([(12, good), (1, bad)]), max_size=4)

    def number(text, kind, default):
        try:
            return kind(text)
        except (TypeError, ValueError):
            return default

    def value(vtype, vr):
        start = starts.get(vr)
        if vtype == "Real":
            base = number(start, float, 0.0)
            near = st.floats(base - 1, base + 1) if math.isfinite(base) else st.just(base)
            return _weighted([(6, st.just(base)), (6, near), (1, st.sampled_from(REALS))])
        if vtype == "Integer":
            return st.sampled_from([number(start, int, 0), 0, -1, 7, 2 ** 31 - 1, -2 ** 31])
        if vtype == "Boolean":
            return st.sampled_from([0, 1])
        return st.sampled_from(([start] if isinstance(start, str) else []) + STRINGS)

    @st.composite
    def set_op(draw):
        vtype = draw(st.sampled_from([t for t in TYPES if by_type[t]]))
        vrs = draw(refs(vtype))
        values = [draw(value(vtype, vr)) for vr in vrs]
        return ["set", vtype, vrs, values]

    get_op = st.sampled_from([t for t in TYPES if by_type[t]]).flatmap(
        lambda t: refs(t).map(lambda vrs: ["get", t, vrs]))
    idx = st.integers(-1, 5)
    weighted = [
        (25, st.tuples(st.just("step"), st.sampled_from(["now"] * 8 + ["later", "nan"]),
                       st.sampled_from(STEPS), st.booleans()).map(list)),
        (15, get_op), (15, set_op()),
        (6, st.just(["boot"])),
        (3, st.tuples(st.just("setup"), st.booleans(), st.sampled_from([0.0, 0.0, 1.5, -2.0]),
                      st.booleans(), st.sampled_from([1.0, 30.0, 0.01, -1.0])).map(list)),
        (3, st.just(["enter"])), (3, st.just(["exit"])),
        (5, st.just(["getstate"])), (5, idx.map(lambda i: ["setstate", i])),
        (3, idx.map(lambda i: ["freestate", i])), (4, idx.map(lambda i: ["serialize", i])),
        (4, st.tuples(st.just("deserialize"), idx,
                      st.sampled_from(["none", "none", "truncated", "empty", "garbage",
                                       "flipped"])).map(list)),
        (3, st.tuples(st.just("status"), st.sampled_from(["", "Real", "Integer", "Boolean",
                                                          "String"]),
                      st.sampled_from([0, 1, 2, 3, 4])).map(list)),
        (2, st.just(["terminate"])), (4, st.just(["reset"])), (1, st.just(["free"])),
        (1, st.tuples(st.just("debug"), st.booleans(),
                      st.lists(st.sampled_from(LOG_CATEGORIES), max_size=2)).map(list)),
    ]
    return _weighted(weighted)


def _instantiate_strategy(null_args: bool):
    names = ["ok"] * 6 + ["empty", "blank"] + (["null"] if null_args else [])
    return st.tuples(st.just("instantiate"), st.sampled_from(names),
                     st.sampled_from([True] * 5 + [False]), st.sampled_from([True] * 5 + [False]),
                     st.sampled_from([True] * 9 + [False] * null_args), st.booleans(),
                     st.booleans()).map(list)


def _sequence_strategy(md, null_args: bool):
    first = st.just(["instantiate", "ok", True, True, True, False, False])
    legal = st.integers(0, 2 ** 32).map(lambda seed: ["legal", seed])
    op = _weighted([(85, legal), (15, _op_strategy(md)), (1, _instantiate_strategy(null_args))])
    return st.tuples(first, st.lists(op, min_size=CALLS - 1, max_size=CALLS - 1)).map(
        lambda t: [t[0], *t[1]])


# --------------------------------------------------------------------------- the test

def _cases():
    import build_fmus
    import build_native

    names = {"native_fmus": build_native.models, "python_fmus": lambda: list(build_fmus.FMUS)}
    return [(s, name) for s, (fixture, _, _) in SETS.items() for name in names[fixture]()]


@pytest.fixture(scope="module")
def workers():
    pool = {}
    yield pool
    for w in pool.values():
        w.close()


@pytest.mark.parametrize("examples", [QUICK_EXAMPLES,
                                      pytest.param(EXAMPLES, marks=pytest.mark.long)])
@pytest.mark.parametrize("fmu_set,name", _cases())
def test_random_call_sequences(fmu_set, name, examples, request, workers, tmp_path_factory):
    fixture, oracle, null_args = SETS[fmu_set]
    fmus = request.getfixturevalue(fixture)
    if name not in fmus:
        pytest.skip(f"{name} is not in the {fmu_set} set")
    root = Path(extract(str(fmus[name]), str(tmp_path_factory.mktemp(f"seq_{name}"))))
    md = read_model_description(str(root))
    worker = workers.setdefault((fmu_set, name), Worker(root, oracle))
    seen, calls, tally, slowest = set(), [0], {}, [(0.0,)]

    # no shrinking unless asked (NEWT_SHRINK=1): a violation names its call already, and
    # shrinking a 200-call sequence takes minutes
    phases = [p for p in Phase if p != Phase.shrink or os.environ.get("NEWT_SHRINK")]
    @settings(max_examples=examples, deadline=None, database=None, phases=phases,
              derandomize=examples == QUICK_EXAMPLES,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(ops=_sequence_strategy(md, null_args))
    def check(ops):
        result = worker.run(ops)
        seen.update(result["states"])
        calls[0] = result["calls"]
        tally.update(result["tally"])
        slowest[0] = max(slowest[0], result["slowest"], key=lambda x: x[0])
        assert not result["violations"], "\n".join(result["violations"][:10])

    check()
    steps = {k.split()[-1]: n for k, n in tally.items() if k.startswith(f"step {STEP} ")}
    share = {st_: sum(n for k, n in tally.items() if k.split()[1] == st_) for st_ in sorted(seen)}
    print(f"{fmu_set} {name}: {examples} sequences, {calls[0]} FMI calls, states visited "
          f"{sorted(seen)}, calls per state {share}, doStep in stepComplete by status {steps}, "
          f"slowest call "
          f"{slowest[0]}")
    assert {INST, INIT, STEP, ERROR} <= seen, seen


def pending_input_sequences(md) -> dict:
    """FrontKinematics with wheel_travel set far outside the linkage's range (its outputs
    cannot be evaluated) and then terminated and read, directly and through an FMU state taken
    before the outputs were evaluated (restored as taken, and through its serialized form), and
    through one taken before the set: ``{case: (ops, status of the get in terminated)}``. The
    FMI standard allows the get in terminated; the outputs the FMU returns there are those of
    its inputs, which here fail: Error, whether or not an FMU state lies between set and get."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = ["instantiate", "ok", True, True, True, False, False]
    far = ["set", "Real", [vr["wheel_travel"]], [100.0]]
    end = [["terminate"], ["get", "Real", [vr["Ax"], vr["gamma"]]]]
    return {
        "direct": ([start, ["boot"], far, *end], ERR),
        "restored": ([start, ["boot"], far, ["getstate"], ["setstate", 0], *end], ERR),
        "deserialized": ([start, ["boot"], far, ["getstate"], ["serialize", 0],
                          ["deserialize", 0, "none"], ["setstate", 1], *end], ERR),
        "taken_before": ([start, ["boot"], ["getstate"], far, ["setstate", 0], *end], OK),
    }


def check_pending_inputs(worker, md) -> dict:
    """Run pending_input_sequences on ``worker``: no violation of the oracle, and the get in
    terminated returned the status expected (the case really reaches it)."""
    got, before = {}, {}
    for case, (ops, want) in pending_input_sequences(md).items():
        result = worker.run(ops)
        assert not result["violations"], (case, result["violations"])
        tally = result["tally"]    # the worker's, over every sequence it ran
        got[case] = {k: n - before.get(k, 0) for k, n in tally.items()
                     if k.startswith(f"get {TERM} ") and n > before.get(k, 0)}
        before = tally
        assert got[case] == {f"get {TERM} {want}": 1}, (case, got[case])
    return got


def test_an_fmu_state_keeps_its_pending_inputs(native_fmus, tmp_path_factory):
    """The mirror restores with an FMU state whether inputs were set since the outputs were
    last evaluated (the random sequences had it forget that: a get in terminated after such a
    restore is fmi2Error, as without the FMU state, where the oracle wanted fmi2OK)."""
    root = Path(extract(str(native_fmus["FrontKinematics"]),
                        str(tmp_path_factory.mktemp("pending_FrontKinematics"))))
    worker = Worker(root, "strict")
    try:
        check_pending_inputs(worker, read_model_description(str(root)))
    finally:
        worker.close()


@pytest.mark.parametrize("fmu_set,name", _cases())
def test_a_huge_step_returns_within_seconds(fmu_set, name, request, workers, tmp_path_factory):
    """fmi2DoStep(0, 1e9) right after initialisation (QuarterCar and HalfVehicleBody with
    tyre_lift_off and the (front) wheel on a 5 cm step, so the tyre leaves the road) returns,
    whatever its status, within CALL_LIMIT s: the work of one step is bounded."""

    fixture, oracle, _ = SETS[fmu_set]
    fmus = request.getfixturevalue(fixture)
    if name not in fmus:
        pytest.skip(f"{name} is not in the {fmu_set} set")
    root = Path(extract(str(fmus[name]), str(tmp_path_factory.mktemp(f"huge_{name}"))))
    vr = {v.name: v.valueReference for v in read_model_description(str(root)).modelVariables}
    ops = [["instantiate", "ok", True, True, True, False, False]]
    if "tyre_lift_off" in vr:  # the road input: QuarterCar's y_g, HalfVehicleBody's y_gf
        road = vr["y_g"] if "y_g" in vr else vr["y_gf"]
        ops += [["set", "Boolean", [vr["tyre_lift_off"]], [1]],
                ["set", "Real", [road], [0.05]]]
    ops += [["boot"], ["step", "now", 1e9, False]]
    worker = Worker(root, oracle)
    try:
        result = worker.run(ops, timeout=CALL_LIMIT * 4)
    finally:
        worker.close()
    assert not result["violations"], result["violations"]


