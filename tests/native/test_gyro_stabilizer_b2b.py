"""GyroStabilizer (the gyro slot's stand-in): the native twin against the PythonFMU twin, every
output (Real and the Integer mode) and calculated parameter.

(a) the NewtWithGyro system's gyro inputs (v, a from RigidLongitudinal, y_v, z_v from the quarter
    car; the default scenario's 30 s at 1 ms, the gyro being a pure sink) with the system's test
    gust (ssp/NewtWithGyro/gyro_gust.ssv): the gust tilts it, the controller catches it;
(b) hypothesis: vehicles and gyro units around the stand-in's values (no servo, no gimbal
    return, the controller off, invalid parameters now and then: same message), random held
    inputs, initial roll, gusts whose edges fall inside a step, step sizes from 0.1 ms to 0.5 s
    (capsizing and the gimbal leaving its range: the same refusal);
(c) each refusal of the model (capsize, gimbal range, the integrator's work bound, an
    overflowing trial step) word for word, and the invalid parameters with the Python twin's
    messages;
(d) the native FMU state round-trips bitwise (get/set and serialised), the first trial internal
    step included.
Agreement: within 1e-10 of each signal's range (b2b.TOLERANCE); tables with -s or in
$NEWT_B2B_REPORT. Both twins evaluate the same float expressions in the same order with the
same libm, so the differences found here are 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from b2b import TOLERANCE, Agreement, default_inputs, examples_settings, tiers, unzipped
from b2b_run import compare, run_both, state_round_trip
from hypothesis import given
from hypothesis import strategies as st

from newt_cosim.ssp import generate as ssp_gen

NAME = "GyroStabilizer"
GUST = {k: v for k, (v, _) in ssp_gen.GYRO_GUST.items()}
# slot input <- the system's source (ssp/slots/gyro.json)
SOURCES = {"v": "RigidLongitudinal.v", "a": "RigidLongitudinal.a", "y_v": "QuarterCar.y_v",
           "z_v": "QuarterCar.z_v"}


@pytest.fixture(scope="module")
def dirs(native_fmus, python_fmus, tmp_path_factory):
    return (unzipped(native_fmus[NAME], tmp_path_factory),
            unzipped(python_fmus[NAME], tmp_path_factory))


def test_newt_with_gyro_inputs(dirs, python_fmus, tmp_path_factory):
    sig = default_inputs(python_fmus, tmp_path_factory)
    t = sig["time"]
    steps = [(float(t[k + 1] - t[k]), {n: float(sig[src][k]) for n, src in SOURCES.items()})
             for k in range(len(t) - 1)]
    run = run_both(dirs, GUST, steps)
    assert run["error"] is None and len(run["rows_py"]) == len(t)
    rows = np.asarray(run["rows_py"])
    phi = rows[:, run["names"].index("phi")]
    assert math.radians(0.5) < np.abs(phi).max() < math.radians(5.0), "tilted and caught"
    assert np.ptp(rows[:, run["names"].index("M_pitch")]) > 0.0
    agree = Agreement(NAME)
    ratios = compare(agree, run)
    agree.report("NewtWithGyro inputs and gust, 30 s at 1 ms")
    assert max(ratios.values()) <= TOLERANCE, ratios


_H = [1e-4, 1e-3, 1e-3, 3.7e-3, 1e-2, 0.05, 0.5]


@st.composite
def cases(draw):
    b = draw(st.floats(1.8, 3.5))
    p = {"m": draw(st.floats(150.0, 500.0)), "g": draw(st.sampled_from([9.81, 3.71])),
         "h_g": draw(st.floats(0.3, 0.8)), "b": b, "x_g": b * draw(st.floats(0.3, 0.7)),
         "k_x": draw(st.one_of(st.just(0.0), st.floats(0.2, 0.6))),
         "m_s": draw(st.floats(5.0, 30.0)), "r_s": draw(st.floats(0.1, 0.3)),
         "Omega_s": draw(st.floats(200.0, 1000.0)), "I_g": draw(st.floats(0.1, 0.5)),
         "omega_srv": draw(st.one_of(st.just(0.0), st.floats(10.0, 100.0))),
         "omega_n": draw(st.floats(2.0, 8.0)), "zeta": draw(st.floats(0.3, 1.2)),
         "a_c": draw(st.one_of(st.just(0.0), st.floats(0.1, 1.0))),
         "phi_max": draw(st.floats(0.2, 1.0)), "delta_max": draw(st.floats(0.3, 1.5)),
         "phi0": draw(st.one_of(st.just(0.0), st.floats(-0.15, 0.15))),
         "M_pulse": draw(st.one_of(st.just(0.0), st.floats(-400.0, 400.0))),
         "t_pulse": draw(st.floats(0.0, 0.3)), "T_pulse": draw(st.floats(0.0, 0.2))}
    if draw(st.sampled_from([False] * 7 + [True])):  # an invalid parameter now and then
        name = draw(st.sampled_from(sorted(p)))
        p[name] = draw(st.sampled_from([-1.0, 0.0, math.nan, math.inf, 5.0]))
    n = draw(st.integers(1, 40))
    steps = [(draw(st.sampled_from(_H)),
              {"y_v": draw(st.floats(-0.05, 0.05)), "z_v": draw(st.floats(-0.5, 0.5)),
               "M_dist": draw(st.one_of(st.just(0.0), st.floats(-100.0, 100.0))),
               "F_lat": draw(st.one_of(st.just(0.0), st.floats(-150.0, 150.0))),
               "enable": draw(st.sampled_from([True] * 11 + [False])),
               "v": draw(st.floats(0.0, 30.0)), "a": draw(st.floats(-5.0, 5.0))})
             for _ in range(n)]
    return p, steps


AGREE_RANDOM = Agreement(NAME)
SEEN = {"examples": 0, "errors": 0, "refused steps": 0, "gust edges in a step": 0,
        "steps": 0}


def _edges_inside(params, steps) -> int:
    """How many gust edges fall strictly inside a step (the interval is split there)."""
    if not params.get("M_pulse") or not params.get("T_pulse", 0.0) > 0.0:
        return 0
    edges = (params["t_pulse"], params["t_pulse"] + params["T_pulse"])
    t, n = 0.0, 0
    for h, _ in steps:
        n += sum(t < e < t + h for e in edges)
        t += h
    return n


@pytest.mark.parametrize("tier", tiers(100))
def test_random_parameters_inputs_and_steps(dirs, tier):
    @examples_settings(tier)
    @given(case=cases())
    def check(case):
        params, steps = case
        run = run_both(dirs, params, steps)
        SEEN["examples"] += 1
        SEEN["errors"] += run["error"] is not None
        SEEN["refused steps"] += run["error"] is not None and bool(run["rows_py"])
        if run["rows_py"]:
            SEEN["gust edges in a step"] += _edges_inside(params, steps[:len(run["rows_py"]) - 1])
            SEEN["steps"] += len(run["rows_py"]) - 1
            ratios = compare(AGREE_RANDOM, run)
            assert max(ratios.values()) <= TOLERANCE, (ratios, params)

    check()   # the refusals of invalid parameters: test_invalid_parameters_same_message


def test_random_agreement_table():
    """The worst case of the hypothesis run (after it, in file order), and what it covered."""
    if not AGREE_RANDOM.worst:
        pytest.skip("the hypothesis test did not run")
    AGREE_RANDOM.report(f"hypothesis: parameters, inputs, step sizes ({SEEN['examples']} "
                        f"examples, {SEEN['steps']} steps compared, {SEEN['errors']} failing "
                        f"alike, of which {SEEN['refused steps']} in a step; "
                        f"{SEEN['gust edges in a step']} gust edges inside a step)")
    assert SEEN["refused steps"] > 0 and SEEN["gust edges in a step"] > 0


def _held(h, n, **inputs):
    return [(h, inputs)] * n


@pytest.mark.parametrize("params, steps, words", [
    # the controller off: the inverted pendulum falls over
    ({"phi0": 0.05}, _held(0.05, 60, enable=False), "vehicle capsized: roll angle phi = "),
    # a steady moment is carried by a lean and a gimbal offset: beyond a small delta_max
    ({"delta_max": 0.05}, _held(0.01, 300, M_dist=400.0), "gimbal out of range: delta = "),
    # a stiff servo for the explicit integrator: the work bound of one step
    ({"omega_srv": 1e6, "phi0": 0.01}, _held(1.0, 1),
     "gyro integrator needed more than 100000 internal steps for dt = 1.0 s (stiff or "
     "diverging state ("),
    # an absurd pitch rate: the precession moment overflows, a trial state goes infinite
    ({}, _held(1e-3, 1, z_v=1e308), "gyro integration overflowed in a step of 0.001 s from the "
     "state (0.0, 0.0, 0.0, 0.0) (an input or parameter is too large)"),
], ids=["capsize", "gimbal_range", "work_bound", "overflow"])
def test_refusals_same_message(dirs, params, steps, words):
    run = run_both(dirs, params, steps)  # asserts the two messages equal
    assert run["error"] is not None and run["error"].startswith(words), run["error"]
    assert run["rows_py"], "refused in a step, not at initialisation"


def _p(name):
    from newt_physics import gyro
    from newt_physics.parameters import VEHICLE

    return {**VEHICLE, **gyro.GYRO}[name].value


@pytest.mark.parametrize("params, message", [
    ({"m": -1.0}, "parameter 'm' = -1.0 kg is invalid: must be > 0"),
    ({"zeta": 0.0}, "parameter 'zeta' = 0.0 is invalid: must be > 0"),
    ({"Omega_s": math.nan}, "parameter 'Omega_s' = nan rad/s is invalid: must be finite"),
    ({"t_pulse": -1.0}, "parameter 't_pulse' = -1.0 s is invalid: must be >= 0"),
    ({"phi_max": 2.0}, "parameter 'phi_max' = 2.0 rad is invalid: must lie in "
                       f"[0.001, {0.5 * math.pi - 1e-3:g}]"),
    ({"x_g": 3.0}, "parameter 'x_g' = 3.0 m is invalid: must lie in [0, 2.5]"),
    ({"k_x": 1e200}, "parameter 'I_x' = inf kg.m2 is invalid: must be finite"),
    ({"Omega_s": -10.0}, f"parameter 'H' = {0.5 * _p('m_s') * _p('r_s') ** 2 * -10.0!r} N.m.s "
                         "is invalid: must be >= 0"),
    ({"Omega_s": 0.0}, "parameter 'H' = 0.0 N.m.s is invalid: must be > 0 when the roll gains "
                       "K_p, K_d are non-zero"),
    ({"g": 1e-300, "h_g": 1e-300}, "parameter 'g' = 1e-300 m/s2 is invalid: must be > 0 when "
                                   "the gains are designed (K_c = a_c omega_n^2 I_x / (m g h_g))"),
    ({"g": 1e-160, "h_g": 1e-160},
     f"parameter 'K_d' = inf N.m.s is invalid: must be finite; designed from m g h_g = "
     f"{_p('m') * 1e-160 * 1e-160:g} N.m and I_x = "
     f"{_p('m') * (1e-160 ** 2 + _p('k_x') ** 2):g} kg.m2 (a parameter is too small or too "
     "large)"),
    ({"phi0": 1.0}, "vehicle capsized: roll angle phi = 1 rad (57.3 deg) beyond phi_max = "
                    "45.0 deg"),
], ids=["m", "zeta", "Omega_s_nan", "t_pulse", "phi_max", "x_g_beyond_b", "I_x_overflow",
        "H_negative", "H_zero", "mgh_zero", "K_d_overflow", "phi0_capsized"])
def test_invalid_parameters_same_message(dirs, params, message):
    assert run_both(dirs, params, [])["error"] == message


def test_fmu_state_round_trip_bitwise(dirs):
    before = _held(1e-2, 50, M_dist=50.0, y_v=0.01, z_v=0.1)
    after = (_held(1e-2, 30, M_dist=0.0, F_lat=-100.0, z_v=-0.2)  # the gust starts inside
             + _held(0.05, 10, enable=False, M_dist=0.0, F_lat=0.0, z_v=0.0))
    state_round_trip(dirs[0], {"phi0": 0.02, "M_pulse": 200.0, "t_pulse": 0.655,
                               "T_pulse": 0.1}, before, after)
