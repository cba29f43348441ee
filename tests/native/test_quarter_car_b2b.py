"""QuarterCar: the native twin against the PythonFMU twin, every output and calculated parameter.

(a) the default scenario's QuarterCar inputs (y_g, F_v, F_u; 30 s at 1 ms, step sizes as the
    master forms them), with the scenario's unilateral tyre and with the linear thesis tyre;
(b) hypothesis: parameters around the baseline (invalid ones now and then: same message),
    random held inputs that make the unilateral tyre lift off and land inside steps, step
    sizes from 0.1 ms to 50 ms including ones the 1e-9 snapping maps onto the last step;
(c) the native FMU state round-trips bitwise (get/set and serialised), across a lift-off.
Agreement: within 1e-10 of each signal's range (b2b.TOLERANCE); tables with -s or in
$NEWT_B2B_REPORT.

Damping is kept at zeta >= 0.1 in (b): an undamped wheel bouncing on the unilateral tyre
amplifies any rounding difference exponentially (the Python twin against itself with y_u(0)
moved by 1e-18 m drifts to 2e-11 of range within 1.5 s), so no two implementations that are
not bit-identical agree there to 1e-10 over long runs.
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

NAME = "QuarterCar"
INPUTS = ("y_g", "F_v", "F_u")
PHYSICS = ("m_v", "m_u", "k_w", "c_w", "k_t", "N_t0")
P = parameter_set("baseline")
SCENARIO = {k.split(".", 1)[1]: v for k, v in scenario.DEFAULT.component_values(P).items()
            if k.startswith(NAME + ".")}


@pytest.fixture(scope="module")
def dirs(native_fmus, python_fmus, tmp_path_factory):
    return (unzipped(native_fmus[NAME], tmp_path_factory),
            unzipped(python_fmus[NAME], tmp_path_factory))


def _switches(run) -> int:
    k = run["names"].index("contact")
    c = np.asarray(run["rows_py"])[:, k]
    return int(np.sum(c[1:] != c[:-1]))


@pytest.mark.parametrize("lift_off", [True, False], ids=["unilateral", "linear"])
def test_default_scenario(dirs, python_fmus, tmp_path_factory, lift_off):
    sig = default_inputs(python_fmus, tmp_path_factory)
    t = sig["time"]
    steps = [(float(t[k + 1] - t[k]), {n: float(sig[f"{NAME}.{n}"][k]) for n in INPUTS})
             for k in range(len(t) - 1)]
    params = dict(SCENARIO, tyre_lift_off=lift_off)
    assert SCENARIO["tyre_lift_off"] is True  # the scenario's tyre (its pothole lifts it)
    run = run_both(dirs, params, steps)
    assert run["error"] is None and len(run["rows_py"]) == len(t)
    if lift_off:
        assert _switches(run) >= 2, "the pothole lifts the wheel off and lands it"
    agree = Agreement(NAME)
    ratios = compare(agree, run)
    agree.report(f"default scenario, 30 s at 1 ms, tyre_lift_off = {lift_off}")
    assert max(ratios.values()) <= TOLERANCE, ratios


_H = [1e-3, 1e-3 * (1 + 1e-12), 2e-3, 1e-4, 3.7e-3, 0.02, 0.05]


@st.composite
def cases(draw):
    m_v, k_w = draw(st.floats(60.0, 400.0)), draw(st.floats(8e3, 8e4))
    zeta = draw(st.floats(0.1, 1.2))
    p = {"m_v": m_v, "m_u": draw(st.floats(8.0, 60.0)), "k_w": k_w,
         "c_w": zeta * math.sqrt(4.0 * k_w * m_v), "k_t": draw(st.floats(1e5, 1e6)),
         "N_t0": draw(st.floats(300.0, 3000.0)), "tyre_lift_off": draw(st.booleans())}
    if draw(st.integers(0, 11)) == 7:  # an invalid parameter now and then
        p[draw(st.sampled_from(PHYSICS))] = draw(st.sampled_from([-1.0, 0.0, math.nan, math.inf]))
    n = draw(st.integers(1, 40))
    steps = [(draw(st.sampled_from(_H)),
              {"y_g": draw(st.one_of(st.sampled_from([0.0, -0.05, -0.1, 0.03]),
                                     st.floats(-0.1, 0.05))),
               "F_v": draw(st.floats(-3000.0, 3000.0)),
               "F_u": draw(st.one_of(st.floats(-3000.0, 3000.0),
                                     st.sampled_from([0.0, 5000.0, -8000.0])))})
             for _ in range(n)]
    return p, steps


AGREE_RANDOM = Agreement(NAME)
SEEN = {"examples": 0, "switching": 0, "switches": 0, "errors": 0}


@pytest.mark.parametrize("tier", tiers(80))
def test_random_parameters_inputs_and_steps(dirs, tier):
    @examples_settings(tier)
    @given(case=cases())
    def check(case):
        params, steps = case
        run = run_both(dirs, params, steps)
        SEEN["examples"] += 1
        SEEN["errors"] += run["error"] is not None
        if run["rows_py"]:
            n = _switches(run) if params["tyre_lift_off"] else 0
            SEEN["switching"] += n > 0
            SEEN["switches"] += n
            ratios = compare(AGREE_RANDOM, run)
            assert max(ratios.values()) <= TOLERANCE, (ratios, params)

    check()


def test_random_agreement_table():
    """The worst case of the hypothesis run (after it, in file order), and what it covered."""
    if not AGREE_RANDOM.worst:
        pytest.skip("the hypothesis test did not run")
    AGREE_RANDOM.report("hypothesis: parameters, inputs, step sizes "
                        f"({SEEN['examples']} examples, {SEEN['switching']} with "
                        f"{SEEN['switches']} contact switches, {SEEN['errors']} failing alike)")
    assert SEEN["switching"] > 0, "no example lifted the tyre off"


@pytest.mark.parametrize("params, message", [
    ({"m_v": -1.0}, "parameter 'm_v' = -1.0 kg is invalid: must be > 0"),
    ({"m_u": 0.0}, "parameter 'm_u' = 0.0 kg is invalid: must be > 0"),
    ({"k_w": math.nan}, "parameter 'k_w' = nan N/m is invalid: must be finite"),
    ({"k_t": -math.inf}, "parameter 'k_t' = -inf N/m is invalid: must be finite"),
    ({"c_w": -1e-05}, "parameter 'c_w' = -1e-05 N.s/m is invalid: must be >= 0"),
    ({"N_t0": math.inf}, "parameter 'N_t0' = inf N is invalid: must be finite"),
    ({"N_t0": 0.0, "tyre_lift_off": True},
     "parameter 'N_t0' = 0.0 N is invalid: must be > 0 with tyre_lift_off (static tyre load)"),
])
def test_invalid_parameters_same_message(dirs, params, message):
    assert run_both(dirs, params, [])["error"] == message


def test_valid_edge_parameters(dirs):
    """c_w = 0 (zeta 0), overdamped (zeta >= 1: omega_d = 0), N_t0 <= 0 with the linear tyre."""
    for params in ({"c_w": 0.0}, {"c_w": 1e5}, {"N_t0": -50.0, "tyre_lift_off": False}):
        run = run_both(dirs, params, [(1e-3, {"y_g": 0.01, "F_v": 0.0, "F_u": 0.0})] * 50)
        assert run["error"] is None
        ratios = compare(Agreement(NAME), run)
        assert max(ratios.values()) <= TOLERANCE, (params, ratios)


def test_chattering_contact_same_message(dirs):
    """More than 16 contact switches inside one 1 ms sub-step: the same refusal."""
    params = {"m_v": 100.0, "m_u": 0.001, "k_w": 1e4, "c_w": 0.0, "k_t": 1e10, "N_t0": 1000.0,
              "tyre_lift_off": True}
    steps = [(1e-3, {"y_g": 0.01 if k > 5 else 0.0, "F_v": 0.0, "F_u": 0.0}) for k in range(50)]
    run = run_both(dirs, params, steps)
    assert run["error"] == ("parameter 'tyre_lift_off' = True is invalid: more than 16 contact "
                            "switches within 0.001 s: chattering contact (reduce detect_dt)")


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning")  # numpy, in the Python twin
@pytest.mark.parametrize("lift_off", [False, True])
def test_non_finite_output_same_refusal(dirs, lift_off):
    run = run_both(dirs, {"tyre_lift_off": lift_off},
                   [(1e-3, {"y_g": 0.0, "F_v": 0.0, "F_u": 0.0}),
                    (2e-3, {"y_g": 1e308, "F_v": 0.0, "F_u": 0.0})])
    assert run["error"] is not None and "is not finite" in run["error"], run["error"]


def _brief_excursion(p, N_t0):
    """Steps with a 2 ms road bump, sized (the contact mode's flow, the linear model, scales
    with it) so that the wheel's rebound on that flow peaks 2 um above the lift-off point in
    the middle of a 1 ms step: ``(steps, index of that step, bump height)``."""
    from newt_physics import quarter_car as qc

    lin = qc.Discretisation(p, 1e-3)
    y = lin.step((0.0,) * 4, 1.0, 0.0, 0.0, 2e-3)  # a unit bump
    y_u = []
    for _ in range(3000):  # 30 ms after it, road level again
        y = lin.step(y, 0.0, 0.0, 0.0, 1e-5)
        y_u.append(y[1])
    k = int(np.argmax(y_u))
    d = (N_t0 / p.k_t + 2e-6) / y_u[k]
    still = {"y_g": 0.0, "F_v": 0.0, "F_u": 0.0}
    steps = ([(1e-3, still)] * 3 + [(2e-3, dict(still, y_g=d))]
             + [(round((k + 1) * 1e-5 - 0.5e-3, 9), still)] + [(1e-3, still)] * 30)
    return steps, 5, d


def _fine_reference(p, N_t0, steps, h_fine: float = 1e-5):
    """Rows (the FMU's outputs) after each step of ``steps`` by lift-off Discretisation steps
    of at most ``h_fine`` (a flight of 0.5 ms spans ~50 of them: seen at their ends), and the
    number of contact changes at those fine steps."""
    from newt_physics import quarter_car as qc

    d = qc.Discretisation(p, h_fine, tyre_lift_off=True, N_t0=N_t0)
    x = (0.0,) * 4

    def row(x, u):
        return dict(zip(qc.STATE_NAMES, x, strict=True)) | d.derived_outputs(x, u)._asdict()

    u = tuple(steps[0][1][n] for n in INPUTS)
    rows, switches, contact = [row(x, u)], 0, True
    for h, inputs in steps:
        u = tuple(inputs[n] for n in INPUTS)
        n = math.ceil(h / h_fine - 1e-9)
        for _ in range(n):
            x = d.step(x, *u, h / n)
            c = d.contact(x, u[0])
            switches += c != contact
            contact = c
        rows.append(row(x, u))
    return rows, switches


def test_brief_lift_off_inside_one_sub_step_is_caught(dirs):
    """A flight of ~0.5 ms that starts and ends inside one 1 ms sub-step (a short sharp bump
    throws the wheel just over the lift-off point). Before, only the sub-step's end was
    tested, both ends are in contact, and the step was the contact mode's (linear tyre) flow:
    the tyre pulled the wheel down. Now the 7 interior gap samples see it: both twins agree
    with a reference of 10 us steps and differ from the linear flow."""
    from newt_physics import quarter_car as qc

    p, N_t0 = qc.QuarterCarParams.from_mapping(P), SCENARIO["N_t0"]
    steps, k, d = _brief_excursion(p, N_t0)
    # the premise: on the contact mode's flow the step starts and ends in contact, the gap
    # peaks above the lift-off point inside it
    lin = qc.Discretisation(p, 1e-3)
    x = (0.0,) * 4
    for h, inputs in steps[:k]:
        x = lin.step(x, *(inputs[n] for n in INPUTS), h)
    g0 = N_t0 / p.k_t
    gap = [lin.step(x, 0.0, 0.0, 0.0, tau)[1] - g0 for tau in np.linspace(0.0, 1e-3, 101)[1:]]
    assert x[1] - g0 < 0.0 and gap[-1] < 0.0 and 1e-6 < max(gap) < 3e-6, (x[1] - g0, gap)
    # ... so the sub-step's end alone (the interior samples switched off) misses it: the
    # unilateral tyre's step is the linear one
    old = qc.Discretisation(p, 1e-3, tyre_lift_off=True, N_t0=N_t0)
    old._sampled = lambda *_: False
    x_old = x_lin = (0.0,) * 4
    for h, inputs in steps[:k + 1]:
        u = tuple(inputs[n] for n in INPUTS)
        x_old, x_lin = old.step(x_old, *u, h), lin.step(x_lin, *u, h)
    assert np.max(np.abs(np.subtract(x_old, x_lin))) <= 1e-15, (x_old, x_lin)
    ref, switches = _fine_reference(p, N_t0, steps)
    assert switches == 2, "the reference: one flight"
    run = run_both(dirs, SCENARIO, steps)
    assert run["error"] is None
    names = run["names"]
    ref_rows = [[float(r[n]) for n in names] for r in ref]
    worst = {}
    for key in ("rows_py", "rows_nat"):
        worst[key] = max(Agreement(NAME).compare(names, ref_rows, run[key]).values())
    linear = run_both(dirs, dict(SCENARIO, tyre_lift_off=False), steps)  # what was stepped
    worst["linear"] = max(Agreement(NAME).compare(names, ref_rows, linear["rows_py"]).values())
    print(f"\nbrief lift-off ({d * 1e3:.2f} mm bump, 2 ms): max |twin - reference| / range",
          worst)
    assert worst["rows_py"] <= 1e-9 and worst["rows_nat"] <= 1e-9, worst
    assert worst["linear"] > 1e-6, worst
    agree = Agreement(NAME)
    ratios = compare(agree, run)
    agree.report("brief lift-off inside one sub-step")
    assert max(ratios.values()) <= TOLERANCE, ratios


@pytest.fixture(scope="module")
def newt_expm(tmp_path_factory):
    """fmus_native/lib/newt_expm.c alone as a shared library (the FMUs' compiler flags)."""
    import ctypes
    import subprocess

    import build_native

    so = tmp_path_factory.mktemp("expm") / "newt_expm.so"
    subprocess.run(["cc", *build_native.CFLAGS, "-shared", "-fPIC", "-o", str(so),
                    str(build_native.LIB_DIR / "newt_expm.c"), "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.newt_expm.argtypes = [ctypes.c_int, dp, dp]

    def expm(a):
        a = np.ascontiguousarray(a, dtype=float)
        e = np.empty_like(a)
        assert lib.newt_expm(a.shape[0], a.ctypes.data_as(dp), e.ctypes.data_as(dp)) == 0
        return e
    return expm


def test_expm_matches_scipy(newt_expm):
    """newt_expm against scipy.linalg.expm: the quarter-car ZOH matrices (both tyre modes,
    0.1 us .. 10 s) and random general, triangular and diagonal matrices up to 12 x 12."""
    from scipy.linalg import expm

    from newt_physics import quarter_car as qc

    def rel(a):
        ref = expm(a)
        return float(np.max(np.abs(newt_expm(a) - ref)) / np.max(np.abs(ref)))

    d = qc.Discretisation(qc.QuarterCarParams.from_mapping(P), 1e-3)
    worst = {}
    for A, B in ((d.A, d.B), (d.A_air, d.B_air)):
        M = np.zeros((7, 7))
        M[:4, :4], M[:4, 4:] = A, B
        for dt in np.geomspace(1e-7, 10.0, 57):
            key = "qc dt <= 0.1 s" if dt <= 0.1 else "qc dt <= 10 s"
            worst[key] = max(worst.get(key, 0.0), rel(M * dt))
    assert np.array_equal(newt_expm(np.zeros((7, 7))), np.eye(7))
    rng = np.random.default_rng(13)
    for n in (2, 3, 5, 7, 12):
        for scale in np.geomspace(1e-4, 1.0, 9):
            a = rng.standard_normal((n, n)) * scale
            for kind, m in (("general", a), ("upper", np.triu(a)), ("lower", np.tril(a)),
                            ("diagonal", np.diag(np.diag(a)))):
                worst[kind] = max(worst.get(kind, 0.0), rel(m))
    print("\nnewt_expm vs scipy.linalg.expm, max |diff| / max |expm|:", worst)
    assert worst["qc dt <= 0.1 s"] <= 1e-14 and worst["qc dt <= 10 s"] <= 1e-12, worst
    assert max(worst[k] for k in ("general", "upper", "lower", "diagonal")) <= 1e-14, worst


def test_fmu_state_round_trip_bitwise(dirs):
    params = dict(SCENARIO, tyre_lift_off=True)
    before = [(1e-3, {"y_g": 0.0, "F_v": 100.0, "F_u": -50.0})] * 20
    after = ([(2e-3, {"y_g": -0.08, "F_v": 0.0, "F_u": 0.0})] * 40  # drops, lifts off, lands
             + [(1e-3 * (1 + 1e-12), {"y_g": 0.0, "F_v": 0.0, "F_u": 4000.0})] * 20)
    state_round_trip(dirs[0], params, before, after)
