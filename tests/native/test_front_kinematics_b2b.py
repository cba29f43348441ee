"""FrontKinematics: the native twin against the PythonFMU twin, output for output.

(a) the default scenario's FrontKinematics inputs (wheel_travel, F_f, dN_f, 30 s at 1 ms);
(b) hypothesis: geometries around the baseline and temporary ones (feasible or not: an
    infeasible one must fail with the same message), random inputs and step sizes;
(c) the FMU state of the native twin round-trips bitwise (get/set and serialised).
Agreement: every output within 1e-10 of its signal's range (b2b.TOLERANCE).
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from b2b import (
    TOLERANCE,
    Agreement,
    Twin,
    default_inputs,
    examples_settings,
    run_pair,
    tiers,
    unzipped,
)
from hypothesis import given
from hypothesis import strategies as st

from newt_physics.parameters import parameter_set

NAME = "FrontKinematics"
INPUTS = ("wheel_travel", "F_f", "dN_f")
GEOMETRY = ("L1", "L2", "L3", "L4", "phi", "y0s", "yA")
BASES = [parameter_set("baseline"), parameter_set("temporary-geometry")]


@pytest.fixture(scope="module")
def dirs(native_fmus, python_fmus, tmp_path_factory):
    return (unzipped(native_fmus[NAME], tmp_path_factory),
            unzipped(python_fmus[NAME], tmp_path_factory))


def test_default_scenario(dirs, python_fmus, tmp_path_factory):
    run = default_inputs(python_fmus, tmp_path_factory)
    t = run["time"]
    steps = [(float(t[k + 1] - t[k]), {n: float(run[f"{NAME}.{n}"][k]) for n in INPUTS})
             for k in range(len(t) - 1)]
    names, rows_py, rows_nat, err = run_pair(dirs, {}, steps)
    assert err is None and len(rows_py) == len(t)
    agree = Agreement(NAME)
    ratios = agree.compare(names, rows_py, rows_nat)
    agree.report("default scenario, 30 s at 1 ms")
    assert max(ratios.values()) <= TOLERANCE, ratios


def _scaled(base, draw):
    """Around a thesis geometry; the wide spread makes many linkages that cannot close."""
    spread = draw(st.sampled_from([0.1, 0.1, 0.5]))
    p = {n: base[n] * draw(st.floats(1.0 - spread, 1.0 + spread)) for n in GEOMETRY
         if n != "phi"}
    p["phi"] = base["phi"] + draw(st.floats(-2.5 * spread, 2.5 * spread))
    return p


@st.composite
def scenarios(draw):
    base = draw(st.sampled_from(BASES))
    p = _scaled(base, draw)
    p["b"] = draw(st.floats(1.5, 3.5))
    p["h_g"] = draw(st.floats(0.2, 1.0))
    p["BR_front"] = draw(st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0, -0.1, 1.5])))
    p["travel"] = draw(st.one_of(st.floats(0.0, 0.12), st.just(0.0)))
    # beyond +-travel too: closure errors while stepping
    reach = draw(st.sampled_from([1.3, 1.3, 6.0])) * max(p["travel"], 0.02)
    if draw(st.integers(0, 9)) == 0:  # an invalid parameter now and then
        name = draw(st.sampled_from(GEOMETRY + ("b", "h_g", "travel")))
        p[name] = draw(st.sampled_from([-1.0, 0.0, math.nan, math.inf, 2.0]))
    n = draw(st.integers(1, 25))
    steps = [(draw(st.sampled_from([1e-3, 2e-3, 1e-4, 0.05, 0.37])),
              {"wheel_travel": draw(st.floats(-reach, reach)),
               "F_f": draw(st.floats(-8000.0, 8000.0)),
               "dN_f": draw(st.floats(-5000.0, 5000.0))}) for _ in range(n)]
    return p, steps


AGREE_RANDOM = Agreement(NAME)
OUTCOMES: Counter = Counter()  # "ok" / the first words of the common error


@pytest.mark.parametrize("tier", tiers(80))
def test_random_geometries_inputs_and_steps(dirs, tier):
    @examples_settings(tier)
    @given(case=scenarios())
    def check(case):
        params, steps = case
        names, rows_py, rows_nat, err = run_pair(dirs, params, steps)
        OUTCOMES["ok" if err is None else " ".join(err.split(":")[0].split()[:4])] += 1
        if rows_py:
            ratios = AGREE_RANDOM.compare(names, rows_py, rows_nat)
            assert max(ratios.values()) <= TOLERANCE, (ratios, params)

    check()


def test_random_agreement_table():
    """The worst case of the hypothesis run (after it, in file order)."""
    if AGREE_RANDOM.worst:
        AGREE_RANDOM.report("hypothesis: geometries, inputs, step sizes")
        print("\n".join(f"{n:4d} {k}" for k, n in sorted(OUTCOMES.items())))


@pytest.mark.parametrize("params, message", [
    ({"L1": -1.0}, "parameter 'L1' = -1.0 m is invalid: must be > 0"),
    ({"phi": math.inf}, "parameter 'phi' = inf rad is invalid: must be finite"),
    ({"BR_front": 1.5}, "parameter 'BR_front' = 1.5 is invalid: must lie in [0, 1]"),
    ({"travel": 0.6}, "travel = 0.6 m reaches the CoG height h_g = 0.56 m"),
    ({"L3": 0.7}, "linkage cannot close at wheel_travel = -0.0500 m: |AC| = 0.41463 m < "
                  "|L2 - L3| = 0.50778 m (triangle A-B-C)"),
    ({"L2": 0.05}, "linkage cannot close at wheel_travel = -0.0500 m: |AC| = 0.41463 m > "
                   "L2 + L3 = 0.41120 m (triangle A-B-C)"),
    ({"y0s": 0.9}, "linkage cannot close at wheel_travel = -0.0500 m: swing arm cannot reach "
                   "the wheel centre, |y0 - yA| = 0.53430 m > L1 = 0.46768 m"),
])
def test_invalid_parameters_same_message(dirs, params, message):
    *_, err = run_pair(dirs, params, [])
    assert err == message


@pytest.mark.parametrize("params, inputs, message", [
    ({}, {"wheel_travel": math.nan},
     "parameter 'wheel_travel' = nan m is invalid: must be a finite number"),
    ({}, {"wheel_travel": -0.6}, "linkage cannot close at wheel_travel = -0.6000 m: swing arm "
                                 "cannot reach the wheel centre, |y0 - yA| = 0.54524 m > "
                                 "L1 = 0.46768 m"),
    ({"h_g": 0.1, "travel": 0.05}, {"wheel_travel": -0.12},
     "CoG height h_g + wheel_travel = -0.0200 m <= 0 at wheel_travel = -0.1200 m"),
    ({}, {"F_f": math.inf}, "output 'dN_link' = -inf is not finite "
                            "(inputs: wheel_travel = 0.01, F_f = inf, dN_f = 0.0)"),
])
def test_step_errors_same_message(dirs, params, inputs, message):
    *_, err = run_pair(dirs, params, [(1e-3, {"wheel_travel": 0.01}), (1e-3, inputs)])
    assert err == message


def test_fmu_state_round_trip_bitwise(dirs):
    nat = Twin(dirs[0])
    try:
        assert nat.init() is None
        fmu = nat.slave.fmu
        nat.step(1e-3, wheel_travel=0.01, F_f=-900.0, dN_f=700.0)
        state = fmu.getFMUstate()
        before = nat.values()
        blob = fmu.serializeFMUstate(state)
        after = nat.step(1e-3, wheel_travel=-0.03, F_f=500.0, dN_f=-200.0)
        assert after != before
        fmu.setFMUstate(state)
        assert np.array_equal(np.array(nat.values()).view(np.uint64),
                              np.array(before).view(np.uint64))
        nat.step(1e-3, wheel_travel=-0.03, F_f=500.0, dN_f=-200.0)
        restored = fmu.deSerializeFMUstate(blob)
        fmu.setFMUstate(restored)
        assert np.array(nat.values()).tobytes() == np.array(before).tobytes()
        fmu.freeFMUstate(restored)
        fmu.freeFMUstate(state)
    finally:
        nat.close()
