"""RigidLongitudinal: the native twin against the PythonFMU twin, every output and calculated
parameter.

(a) the default scenario's RigidLongitudinal inputs (T_f, T_r, psi; 30 s at 1 ms): standstill,
    0-100 kph, cruise, verge-of-skidding braking to standstill, standstill;
(b) hypothesis: vehicles around the baseline (no drag, no rolling resistance, lift, invalid
    parameters now and then: same message), random held torques and incline (driving,
    coasting, braking to standstill inside a step, holding on a slope), step sizes from 1 ms
    to 2 s;
(c) the native FMU state round-trips bitwise (get/set and serialised).
Agreement: within 1e-10 of each signal's range (b2b.TOLERANCE); tables with -s or in
$NEWT_B2B_REPORT. Both twins evaluate the same float expressions with the same libm, so
the differences found here are 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from b2b import TOLERANCE, Agreement, default_inputs, examples_settings, tiers, unzipped
from b2b_run import compare, run_both, state_round_trip
from hypothesis import given
from hypothesis import strategies as st

from newt_cosim import scenario
from newt_physics.parameters import parameter_set

NAME = "RigidLongitudinal"
INPUTS = ("T_f", "T_r", "psi")
P = parameter_set("baseline")
SCENARIO = {k.split(".", 1)[1]: v for k, v in scenario.DEFAULT.component_values(P).items()
            if k.startswith(NAME + ".")}


@pytest.fixture(scope="module")
def dirs(native_fmus, python_fmus, tmp_path_factory):
    return (unzipped(native_fmus[NAME], tmp_path_factory),
            unzipped(python_fmus[NAME], tmp_path_factory))


def test_default_scenario(dirs, python_fmus, tmp_path_factory):
    sig = default_inputs(python_fmus, tmp_path_factory)
    t = sig["time"]
    zero = np.zeros(len(t))
    steps = [(float(t[k + 1] - t[k]),
              {n: float(sig.get(f"{NAME}.{n}", zero)[k]) for n in INPUTS})
             for k in range(len(t) - 1)]
    run = run_both(dirs, SCENARIO, steps)
    assert run["error"] is None and len(run["rows_py"]) == len(t)
    v = np.asarray(run["rows_py"])[:, run["names"].index("v")]
    assert v.max() > 27.0 and v[-1] == 0.0, "0-100 kph and braking to standstill"
    agree = Agreement(NAME)
    ratios = compare(agree, run)
    agree.report("default scenario, 30 s at 1 ms")
    assert max(ratios.values()) <= TOLERANCE, ratios


_H = [1e-3, 1e-2, 3.7e-3, 0.1, 0.5, 2.0]
_T = [0.0, 300.0, -300.0, 800.0, -1000.0]


@st.composite
def cases(draw):
    b = draw(st.floats(1.8, 3.5))
    p = {"m": draw(st.floats(200.0, 600.0)), "g": draw(st.sampled_from([9.81, 3.71])),
         "A": draw(st.sampled_from([0.0, 1.169, 2.0])),
         "C_D": draw(st.one_of(st.floats(0.0, 0.6), st.just(0.26))),
         "C_L": draw(st.one_of(st.floats(-0.3, 0.3), st.just(0.0))),
         "C_R": draw(st.one_of(st.floats(0.0, 0.05), st.just(0.0))),
         "rho": draw(st.sampled_from([0.0, 1.275])), "r_t": draw(st.floats(0.2, 0.4)),
         "b": b, "x_g": b * draw(st.floats(0.35, 0.65)), "h_g": draw(st.floats(0.25, 0.7)),
         "x_p": b * draw(st.floats(0.0, 1.0)), "h_p": draw(st.floats(0.0, 1.2)),
         "x0": draw(st.floats(-100.0, 100.0)),
         "v0": draw(st.one_of(st.just(0.0), st.floats(0.0, 40.0)))}
    if draw(st.integers(0, 11)) == 7:  # an invalid parameter now and then
        name = draw(st.sampled_from(sorted(p)))
        p[name] = draw(st.sampled_from([-1.0, 0.0, math.nan, math.inf, 5.0]))
    n = draw(st.integers(1, 40))
    steps = [(draw(st.sampled_from(_H)),
              {"T_f": draw(st.one_of(st.sampled_from(_T), st.floats(-1200.0, 1200.0))),
               "T_r": draw(st.one_of(st.sampled_from(_T), st.floats(-1200.0, 1200.0))),
               "psi": draw(st.one_of(st.just(0.0), st.floats(-0.2, 0.2)))})
             for _ in range(n)]
    return p, steps


AGREE_RANDOM = Agreement(NAME)
SEEN = {"examples": 0, "stops": 0, "held": 0, "errors": 0}


@pytest.mark.parametrize("tier", tiers(100))
def test_random_vehicles_inputs_and_steps(dirs, tier):
    @examples_settings(tier)
    @given(case=cases())
    def check(case):
        params, steps = case
        run = run_both(dirs, params, steps)
        SEEN["examples"] += 1
        SEEN["errors"] += run["error"] is not None
        if run["rows_py"]:
            v = np.asarray(run["rows_py"])[:, run["names"].index("v")]
            SEEN["stops"] += int(np.sum((v[1:] == 0.0) & (v[:-1] > 0.0)))
            SEEN["held"] += int(np.sum((v[1:] == 0.0) & (v[:-1] == 0.0)))
            ratios = compare(AGREE_RANDOM, run)
            assert max(ratios.values()) <= TOLERANCE, (ratios, params)

    check()


def test_random_agreement_table():
    """The worst case of the hypothesis run (after it, in file order), and what it covered."""
    if not AGREE_RANDOM.worst:
        pytest.skip("the hypothesis test did not run")
    AGREE_RANDOM.report(f"hypothesis: vehicles, inputs, step sizes ({SEEN['examples']} "
                        f"examples, {SEEN['stops']} stops inside a step, {SEEN['held']} held "
                        f"steps, {SEEN['errors']} failing alike)")
    assert SEEN["stops"] > 0 and SEEN["held"] > 0


def _held(T_f, T_r, psi, h, n):
    return [(h, {"T_f": T_f, "T_r": T_r, "psi": psi})] * n


@pytest.mark.parametrize("params, steps", [
    ({"v0": 1.0}, _held(800.0, 800.0, 0.0, 600.0, 2)),  # tanh u >= 20: the overflow-free form
    ({"C_R": 0.0, "v0": 20.0}, _held(0.0, 0.0, 0.0, 5.0, 6)),  # a0 = 0: 1/(1 + k v t)
    ({"rho": 0.0, "v0": 12.0}, _held(-400.0, -300.0, 0.0, 0.7, 8)),  # k = 0: stop at v/-a0
    ({"A": 0.0}, _held(300.0, 200.0, 0.05, 0.5, 8)),  # k = 0 driving
    ({"v0": 30.0}, _held(-900.0, -600.0, 0.0, 0.25, 20)),  # tan branch, stop inside a step
    ({}, _held(-200.0, -100.0, 0.1, 0.1, 10)),  # held uphill by brakes and rolling resistance
    ({"C_R": 0.001}, _held(0.0, 0.0, 0.3, 0.1, 10)),  # would roll back: hold saturates
    ({}, _held(0.0, 900.0, 0.0, 0.01, 30)),  # drives off from standstill (a0 > 0 at v = 0)
    ({"C_L": 0.4, "v0": 25.0}, _held(100.0, 100.0, -0.1, 0.2, 10)),  # lift, downhill
], ids=["u_large", "a0_zero", "k0_stop", "k0_drive", "tan_stop", "held_uphill", "held_saturated",
        "drive_off", "lift_downhill"])
def test_every_branch(dirs, params, steps):
    run = run_both(dirs, params, steps)
    assert run["error"] is None, run["error"]
    ratios = compare(Agreement(NAME), run)
    assert max(ratios.values()) <= TOLERANCE, ratios


@pytest.mark.parametrize("params, message", [
    ({"m": -1.0}, "parameter 'm' = -1.0 kg is invalid: must be > 0"),
    ({"g": 0.0}, "parameter 'g' = 0.0 m/s2 is invalid: must be > 0"),
    ({"A": -2.0}, "parameter 'A' = -2.0 m2 is invalid: must be >= 0"),
    ({"C_D": math.nan}, "parameter 'C_D' = nan is invalid: must be finite"),
    ({"rho": math.inf}, "parameter 'rho' = inf kg/m3 is invalid: must be finite"),
    ({"h_p": -math.inf}, "parameter 'h_p' = -inf m is invalid: must be finite"),
    ({"x_g": 2.5}, "parameter 'x_g' = 2.5 m is invalid: must lie strictly between 0 and the "
                   "wheelbase b = 2.5 m"),
    ({"C_L": 20.0}, "parameter 'C_L' = 20.0 is invalid: must satisfy C_R*C_L <= C_D = 0.26 "
                    "(net aerodynamic force must oppose motion)"),
    ({"x0": math.nan}, "parameter 'x0' = nan m is invalid: must be finite"),
    ({"v0": -0.001}, "parameter 'v0' = -0.001 m/s is invalid: must be >= 0"),
])
def test_invalid_parameters_same_message(dirs, params, message):
    assert run_both(dirs, params, [])["error"] == message


def test_wheel_lifted_same_refusal(dirs):
    """A wheelie (N_f < 0 while F_f != 0): mu_f = inf is refused alike by both twins."""
    run = run_both(dirs, {"v0": 10.0, "h_g": 1.0, "b": 1.5, "x_g": 1.2},
                   [(1e-3, {"T_f": 50.0, "T_r": 5000.0, "psi": 0.0})])
    assert run["error"] is not None and "'mu_f' = inf" in run["error"], run["error"]


def test_fmu_state_round_trip_bitwise(dirs):
    before = [(1e-2, {"T_f": 300.0, "T_r": 400.0, "psi": 0.0})] * 50
    after = ([(1e-2, {"T_f": 200.0, "T_r": 200.0, "psi": 0.05})] * 30
             + [(0.1, {"T_f": -900.0, "T_r": -600.0, "psi": 0.0})] * 20)  # brakes to standstill
    state_round_trip(dirs[0], {"v0": 5.0}, before, after)
