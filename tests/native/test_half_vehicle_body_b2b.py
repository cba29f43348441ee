"""HalfVehicleBody: the native twin against the PythonFMU twin, every output and calculated
parameter.

(a) the half-vehicle default scenario's HalfVehicleBody inputs (NewtHalfVehicle SSP over the
    PythonFMU set, 30 s at 1 ms: manoeuvre, pothole under both tyres), with the scenario's
    unilateral tyres and with linear ones;
(b) hypothesis: parameters around the half-vehicle set (invalid ones now and then: same
    message), random held inputs that lift either wheel off and land it inside steps, step
    sizes from 0.1 ms to 50 ms including ones the 1e-9 snapping maps onto the last step;
(c) the native FMU state round-trips bitwise (get/set and serialised) across lift-offs of
    both wheels, and fmi2Reset starts the run again from scratch;
(d) invalid parameters: the Python twin's message word for word.
Agreement: within 1e-10 of each signal's range (b2b.TOLERANCE); tables with -s or in
$NEWT_B2B_REPORT.

The linear ZOH step is the Python twin's float for float (numpy's 8-term dot products in
OpenBLAS's order); the 16 x 16 matrix exponential (newt_expm) and the eigenvalues (newt_eig,
not LAPACK's dgeev) agree to rounding, so the differences are ~1e-15 of range, not 0.
Damping is kept at zeta >= 0.1 in (b) for the reason given in test_quarter_car_b2b.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from b2b import TOLERANCE, Agreement, examples_settings, pythonfmu_run, tiers, unzipped
from b2b_run import FullTwin, compare, run_both, state_round_trip
from hypothesis import given
from hypothesis import strategies as st

from newt_physics.parameters import parameter_set

NAME = "HalfVehicleBody"
INPUTS = ("y_gf", "y_gr", "a", "F_D", "F_r", "F_link_f")
P = parameter_set("half-vehicle")


@pytest.fixture(scope="module")
def dirs(native_fmus, python_fmus, tmp_path_factory):
    return (unzipped(native_fmus[NAME], tmp_path_factory),
            unzipped(python_fmus[NAME], tmp_path_factory))


def scenario_params() -> dict:
    """HalfVehicleBody's parameter values in the NewtHalfVehicle SSP (its bound set)."""
    from newt_cosim.ssp import half

    return {k.split(".", 1)[1]: v[1] for k, v in half.component_parameters().items()
            if k.startswith(NAME + ".")}


def half_vehicle_inputs(python_fmus, tmp_path_factory) -> dict:
    """Every signal of the half-vehicle default scenario (:func:`b2b.pythonfmu_run`)."""
    return pythonfmu_run(python_fmus, tmp_path_factory, "NewtHalfVehicle")


def _switches(run, which: str) -> int:
    k = run["names"].index(f"contact_{which}")
    c = np.asarray(run["rows_py"])[:, k]
    return int(np.sum(c[1:] != c[:-1]))


@pytest.mark.parametrize("lift_off", [True, pytest.param(False, marks=pytest.mark.long)],
                         ids=["unilateral", "linear"])   # linear: also in the random cases
def test_default_scenario(dirs, python_fmus, tmp_path_factory, lift_off):
    sig = half_vehicle_inputs(python_fmus, tmp_path_factory)
    t = sig["time"]
    steps = [(float(t[k + 1] - t[k]), {n: float(sig[f"{NAME}.{n}"][k]) for n in INPUTS})
             for k in range(len(t) - 1)]
    base = scenario_params()
    assert base["tyre_lift_off"] is True  # the scenario's tyres
    run = run_both(dirs, dict(base, tyre_lift_off=lift_off), steps)
    assert run["error"] is None and len(run["rows_py"]) == len(t)
    if lift_off:
        assert _switches(run, "f") >= 2, "the pothole lifts the front wheel off and lands it"
    agree = Agreement(NAME)
    ratios = compare(agree, run)
    agree.report(f"half-vehicle default scenario, 30 s at 1 ms, tyre_lift_off = {lift_off}")
    assert max(ratios.values()) <= TOLERANCE, ratios


_H = [1e-3, 1e-3 * (1 + 1e-12), 2e-3, 1e-4, 3.7e-3, 0.02, 0.05]
PHYSICS = ("m", "g", "x_g", "h_g", "b", "h_p", "m_uf", "m_ur", "I_y", "k_wf", "c_wf", "k_tf",
           "k_wr", "c_wr", "k_tr", "yA", "z_wr", "x_Pr", "z_Pr")
_ROAD = st.one_of(st.sampled_from([0.0, -0.05, -0.1, 0.03]), st.floats(-0.1, 0.05))


@st.composite
def cases(draw):
    scale = {n: draw(st.floats(0.6, 1.6)) for n in ("m", "I_y", "m_uf", "m_ur", "k_wf", "k_wr",
                                                    "k_tf", "k_tr")}
    p = {n: P[n] * s for n, s in scale.items()}
    b = P["b"] * draw(st.floats(0.9, 1.1))
    p.update(b=b, x_g=b * draw(st.floats(0.4, 0.7)), h_g=P["h_g"] * draw(st.floats(0.7, 1.3)),
             h_p=draw(st.floats(0.0, 0.8)), x_Pr=b * draw(st.floats(0.5, 0.9)),
             z_Pr=P["z_Pr"] * draw(st.floats(0.5, 2.0)),
             tyre_lift_off=draw(st.booleans()))
    # zeta >= 0.1 of each corner on its share of the sprung mass
    m_s = p["m"] - p["m_uf"] - p["m_ur"]
    for c, k, share in (("c_wf", "k_wf", 1.0 - p["x_g"] / b), ("c_wr", "k_wr", p["x_g"] / b)):
        p[c] = draw(st.floats(0.1, 1.2)) * math.sqrt(4.0 * p[k] * m_s * share)
    if draw(st.integers(0, 11)) == 7:  # an invalid parameter now and then
        p[draw(st.sampled_from(PHYSICS))] = draw(st.sampled_from([-1.0, 0.0, math.nan, math.inf,
                                                                  1e4]))
    n = draw(st.integers(1, 40))
    steps = [(draw(st.sampled_from(_H)),
              {"y_gf": draw(_ROAD), "y_gr": draw(_ROAD), "a": draw(st.floats(-8.0, 5.0)),
               "F_D": draw(st.floats(0.0, 800.0)), "F_r": draw(st.floats(-3000.0, 3000.0)),
               "F_link_f": draw(st.one_of(st.floats(-3000.0, 3000.0),
                                          st.sampled_from([0.0, 5000.0, -8000.0])))})
             for _ in range(n)]
    return p, steps


AGREE_RANDOM = Agreement(NAME)
SEEN = {"examples": 0, "front": 0, "rear": 0, "switches": 0, "errors": 0}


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
            if params["tyre_lift_off"]:
                nf, nr = _switches(run, "f"), _switches(run, "r")
                SEEN["front"] += nf > 0
                SEEN["rear"] += nr > 0
                SEEN["switches"] += nf + nr
            ratios = compare(AGREE_RANDOM, run)
            assert max(ratios.values()) <= TOLERANCE, (ratios, params)

    check()


def test_random_agreement_table():
    """The worst case of the hypothesis run (after it, in file order), and what it covered."""
    if not AGREE_RANDOM.worst:
        pytest.skip("the hypothesis test did not run")
    AGREE_RANDOM.report("hypothesis: parameters, inputs, step sizes "
                        f"({SEEN['examples']} examples, {SEEN['front']} lifting the front and "
                        f"{SEEN['rear']} the rear wheel, {SEEN['switches']} contact switches, "
                        f"{SEEN['errors']} failing alike)")
    assert SEEN["front"] > 0 and SEEN["rear"] > 0, "no example lifted a wheel off"


def test_each_wheel_lifts_off_and_lands(dirs):
    """A dip under the front tyre only, then under the rear tyre only: each wheel leaves the
    road and lands again (switch instants inside steps; the pitch the drop excites lifts
    the other wheel briefly too)."""
    still = {"y_gf": 0.0, "y_gr": 0.0, "a": 0.0, "F_D": 0.0, "F_r": 0.0, "F_link_f": 0.0}
    steps = ([(1e-3, still)] * 20 + [(1e-3, dict(still, y_gf=-0.08))] * 150
             + [(2e-3, still)] * 100 + [(1e-3, dict(still, y_gr=-0.08))] * 150
             + [(3.7e-3, still)] * 60)
    agree = Agreement(NAME)
    run = run_both(dirs, {"tyre_lift_off": True}, steps)
    assert run["error"] is None
    c = np.asarray(run["rows_py"])
    cf, cr = (c[:, run["names"].index(f"contact_{w}")] for w in "fr")
    assert cf[:21].min() == 1.0 and cf[21:170].min() == 0.0, "the front wheel lifts off first"
    assert cr[270:420].min() == 0.0, "the rear wheel lifts off over its own dip"
    assert cf[-1] == 1.0 and cr[-1] == 1.0, "both have landed"
    ratios = compare(agree, run)
    agree.report("front then rear wheel lift-off")
    assert max(ratios.values()) <= TOLERANCE, ratios


@pytest.mark.parametrize("params, message", [
    ({"m": 0.0}, "parameter 'm' = 0.0 kg is invalid: must be > 0"),
    ({"I_y": 0.0}, "parameter 'I_y' = 0.0 kg.m2 is invalid: must be > 0"),
    ({"k_tr": math.nan}, "parameter 'k_tr' = nan N/m is invalid: must be finite"),
    ({"c_wr": math.inf}, "parameter 'c_wr' = inf N.s/m is invalid: must be finite"),
    ({"h_p": -math.inf}, "parameter 'h_p' = -inf m is invalid: must be finite"),
    ({"x_g": 3.0}, "parameter 'x_g' = 3.0 m is invalid: must lie strictly between 0 and "
                   "b = 2.5 m"),
    ({"x_Pr": 2.5}, "parameter 'x_Pr' = 2.5 m is invalid: must lie between the axles "
                    "(0 < x_Pr < b = 2.5 m): the IC of the rear swing arm"),
    ({"m_uf": 200.0, "m_ur": 150.0}, "parameter 'm_uf' = 200.0 kg is invalid: m_uf + m_ur = "
                                     "350 kg must be < m = 316.5 kg (a sprung mass must "
                                     "remain)"),
    ({"x_g": 0.05}, "parameter 'x_g' = 0.05 m is invalid: puts the sprung CoG at "
                    "l_f = -0.123599 m, outside the wheelbase b = 2.5 m"),
])
def test_invalid_parameters_same_message(dirs, params, message):
    """fmi2Error at exitInitializationMode with the Python twin's message, word for word."""
    assert run_both(dirs, params, [])["error"] == message


def test_valid_edge_parameters(dirs):
    """Undamped corners (c = 0: the damping ratios are rounding noise about 0 in both twins,
    compared absolutely), overdamped body modes (real eigenvalues: zeta = 1), the drag below
    ground (h_p < 0)."""
    steps = [(1e-3, {"y_gf": 0.01, "y_gr": -0.01, "a": 1.0, "F_D": 50.0, "F_r": 100.0,
                     "F_link_f": 10.0})] * 50
    for params in ({"c_wf": 0.0, "c_wr": 0.0}, {"c_wf": 2e4, "c_wr": 3e4}, {"h_p": -0.2}):
        run = run_both(dirs, params, steps)
        assert run["error"] is None
        ratios = compare(Agreement(NAME), run)
        if params.get("c_wf") == 0.0:
            for name in ("zeta_heave", "zeta_pitch"):
                k = run["cp_names"].index(name)
                assert abs(run["cp_nat"][k]) <= 1e-12 and abs(run["cp_py"][k]) <= 1e-12
                del ratios[name]
        assert max(ratios.values()) <= TOLERANCE, (params, ratios)


def _params(overrides: dict):
    """HalfVehicleParams of the FMUs' defaults (the half-vehicle set) with ``overrides``."""
    from newt_physics import half_vehicle as hv

    return hv.HalfVehicleParams.from_mapping({n: overrides.get(n, P[n]) for n in PHYSICS})


def _states(run, key: str) -> np.ndarray:
    rows = np.asarray(run[key])
    return rows[:, [run["names"].index(n) for n in STATES]]


STATES = ("y_s", "theta", "y_uf", "y_ur", "z_s", "omega", "z_uf", "z_ur")
BOUNCE = {"m_uf": 0.001, "k_tf": 1e8, "c_wf": 0.0, "tyre_lift_off": True}


def test_bouncing_wheel_steps_through(dirs):
    """A 1 g wheel on a 1e8 N/m tyre, kicked by a 1 cm road step, bounces: it lands and leaves
    again within one sub-step. Before, the landing located by brentq could lie a rounding
    error on the old side, so the bracket of the next switch had no sign change and both
    twins failed the step ("f(a) and f(b) must have different signs"). Now each switch is
    located GAP_TOL past the boundary: both twins step through alike, the front wheel leaves
    and lands again and again, and the unilateral model's energy (an airborne tyre's
    potential continued linearly) is the road step's 0.5 k_tf (1 cm)^2 and then only
    decreases (the rear damper; the front has none)."""
    from newt_physics import half_vehicle as hv

    steps = [(1e-3, {"y_gf": 0.01 if k > 5 else 0.0, "y_gr": 0.0, "a": 0.0, "F_D": 0.0,
                     "F_r": 0.0, "F_link_f": 0.0}) for k in range(50)]
    run = run_both(dirs, BOUNCE, steps)
    assert run["error"] is None and len(run["rows_py"]) == 51
    assert _switches(run, "f") >= 4, "the wheel leaves and lands more than once"
    assert np.asarray(run["rows_py"])[:, run["names"].index("contact_r")].min() == 1.0
    agree = Agreement(NAME)
    ratios = compare(agree, run)
    agree.report("bouncing 1 g wheel on a 1e8 N/m tyre")
    assert max(ratios.values()) <= TOLERANCE, ratios
    p = _params(BOUNCE)
    for key in ("rows_py", "rows_nat"):
        E = np.array([hv.energy(p, x, 0.01, 0.0, tyre_lift_off=True)
                      for x in _states(run, key)[7:]])  # after the road step (step 6)
        assert E[0] <= 0.5 * 1e8 * 0.01 ** 2 * (1 + 1e-9), (key, E[0])
        assert np.all(np.diff(E) <= 1e-9 * E[0]), (key, np.max(np.diff(E)))
        assert E[-1] > 0.9 * E[0], "the undamped front keeps bouncing"


def test_too_many_switches_in_a_step_same_refusal(dirs):
    """The bouncing wheel in one 0.2 s step: more than MAX_SWITCHES = 64 contact switches in
    it, refused alike (QuarterCar's bound and message)."""
    steps = [(1e-3, {"y_gf": 0.0, "y_gr": 0.0, "a": 0.0, "F_D": 0.0, "F_r": 0.0,
                     "F_link_f": 0.0}),
             (0.2, {"y_gf": 0.01, "y_gr": 0.0, "a": 0.0, "F_D": 0.0, "F_r": 0.0,
                    "F_link_f": 0.0})]
    assert run_both(dirs, BOUNCE, steps)["error"] == (
        "more than 64 contact switches in a step of 0.2 s with tyre_lift_off: use shorter steps")


def _brief_excursion():
    """Steps with a 2 ms road bump under the front tyre, sized (the linear flow scales with
    it) so that the wheel's rebound on the contact mode's flow peaks 2 um above the lift-off
    point in the middle of a 1 ms step: ``(steps, index of that step, bump height)``."""
    from newt_physics import half_vehicle as hv

    p = _params({})
    lin = hv.Discretisation(p, 1e-3)  # the contact mode's flow: the linear model
    g0 = hv.geometry(p).N_f0 / p.k_tf
    y = lin.step(np.zeros(8), (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), 2e-3)  # a unit bump
    Ad, _ = lin.matrices(1e-5)
    y_uf = []
    for _ in range(2000):  # 20 ms after it, road level again
        y = Ad @ y
        y_uf.append(y[2])
    k = int(np.argmax(y_uf))
    d = (g0 + 2e-6) / y_uf[k]
    still = {"y_gf": 0.0, "y_gr": 0.0, "a": 0.0, "F_D": 0.0, "F_r": 0.0, "F_link_f": 0.0}
    steps = ([(1e-3, still)] * 3 + [(2e-3, dict(still, y_gf=d))]
             + [(round((k + 1) * 1e-5 - 0.5e-3, 9), still)] + [(1e-3, still)] * 30)
    return steps, 5, d


def _fine_reference(p, steps, h_fine: float = 1e-5):
    """Rows (the FMU's outputs) after each step of ``steps`` by Discretisation steps of at
    most ``h_fine`` (a flight of 0.5 ms spans ~50 of them: trivially detected), and the number
    of front contact changes at those fine steps."""
    import math

    from newt_physics import half_vehicle as hv

    d = hv.Discretisation(p, h_fine, tyre_lift_off=True)
    x = np.zeros(8)
    u = tuple(steps[0][1][n] for n in INPUTS)

    def row(x, u):
        o = d.outputs(x, u)
        accelerations = dict(zip(("a_s", "alpha", "a_uf", "a_ur"), d.derivatives(x, u)[4:],
                                 strict=True))
        return dict(zip(STATES, x, strict=True)) | o._asdict() | accelerations

    rows, switches, contact = [row(x, u)], 0, True
    for h, inputs in steps:
        u = tuple(inputs[n] for n in INPUTS)
        n = math.ceil(h / h_fine - 1e-9)
        for _ in range(n):
            x = d.step(x, u, h / n)
            c = d.outputs(x, u).contact_f
            switches += c != contact
            contact = c
        rows.append(row(x, u))
    return rows, switches


def test_brief_lift_off_inside_one_sub_step_is_caught(dirs):
    """A flight of ~0.5 ms that starts and ends inside one 1 ms sub-step (a short sharp bump
    throws the wheel just over the lift-off point). Before, only the sub-step's end was
    tested, both ends are in contact, and the step was the contact mode's (linear tyre)
    flow: the tyre pulled the wheel down. Now the 8 gap samples see it: both twins agree with
    a reference of 10 us steps and differ from the linear flow."""
    from newt_physics import half_vehicle as hv

    steps, k, d = _brief_excursion()
    p = _params({})
    # the premise: on the contact mode's flow the step starts and ends in contact, the gap
    # peaks above the lift-off point inside it
    lin = hv.Discretisation(p, 1e-3)
    x = np.zeros(8)
    for h, inputs in steps[:k]:
        x = lin.step(x, tuple(inputs[n] for n in INPUTS), h)
    still = tuple(steps[k][1][n] for n in INPUTS)
    g0 = hv.geometry(p).N_f0 / p.k_tf
    gap = [lin.step(x, still, tau)[2] - g0 for tau in np.linspace(0.0, 1e-3, 101)[1:]]
    assert x[2] - g0 < 0.0 and gap[-1] < 0.0 and 1e-6 < max(gap) < 3e-6, (x[2] - g0, gap)
    ref, switches = _fine_reference(p, steps)
    assert switches == 2, "the reference: one flight"
    run = run_both(dirs, {"tyre_lift_off": True}, steps)
    assert run["error"] is None
    names = run["names"]
    ref_rows = [[float(r[n]) for n in names] for r in ref]
    worst = {}
    for key in ("rows_py", "rows_nat"):
        ratios = Agreement(NAME).compare(names, ref_rows, run[key])
        worst[key] = max(ratios.values())
    linear = run_both(dirs, {"tyre_lift_off": False}, steps)  # what the old code stepped
    worst["linear"] = max(Agreement(NAME).compare(names, ref_rows, linear["rows_py"]).values())
    print(f"\nbrief lift-off ({d * 1e3:.2f} mm bump, 2 ms): max |twin - reference| / range",
          worst)
    assert worst["rows_py"] <= 1e-9 and worst["rows_nat"] <= 1e-9, worst
    assert worst["linear"] > 1e-6, worst
    agree = Agreement(NAME)
    ratios = compare(agree, run)
    agree.report("brief lift-off inside one sub-step")
    assert max(ratios.values()) <= TOLERANCE, ratios


def test_a_long_lift_off_step_is_refused_not_looped(dirs):
    """Both twins bound one step's work (10^5 sub-steps of 1 ms) with the same message; the
    Python twin's bound is checked on its physics (before it, such a step took hours)."""
    from newt_physics import half_vehicle as hv
    from newt_physics.errors import WorkLimitError

    want = ("a step of 1e+06 s needs 1000000000 contact-detection sub-steps of "
            "detect_dt = 0.001 s; at most 100000 per step with tyre_lift_off "
            "(steps <= 100 s)")
    tw = FullTwin(dirs[0])
    try:
        assert tw.init(tyre_lift_off=True) is None
        r = tw.step(1e6, y_gf=0.05)
        assert r == want, r
    finally:
        tw.close()
    d = hv.Discretisation(hv.HalfVehicleParams.from_mapping(parameter_set("half-vehicle")),
                          tyre_lift_off=True)
    with pytest.raises(WorkLimitError) as ei:
        d.step(np.zeros(len(hv.STATE_NAMES)), (0.05, 0.0, 0.0, 0.0, 0.0, 0.0), 1e6)
    assert str(ei.value) == want


def test_fmu_state_round_trip_bitwise(dirs):
    params = dict(scenario_params(), tyre_lift_off=True)
    still = {"y_gf": 0.0, "y_gr": 0.0, "a": 2.0, "F_D": 100.0, "F_r": 600.0, "F_link_f": -50.0}
    before = [(1e-3, still)] * 20
    after = ([(2e-3, dict(still, y_gf=-0.08))] * 40   # the front drops, lifts off, lands
             + [(2e-3, dict(still, y_gr=-0.08))] * 40  # then the rear
             + [(1e-3 * (1 + 1e-12), dict(still, F_link_f=4000.0))] * 20)
    state_round_trip(dirs[0], params, before, after)


def test_reset_starts_again_from_scratch(dirs):
    """Run, fmi2Reset, other parameters, run again: the outputs equal a fresh Python twin's."""
    steps = [(1e-3, {"y_gf": -0.08 if k < 60 else 0.0, "y_gr": 0.0, "a": 3.0, "F_D": 0.0,
                     "F_r": 800.0, "F_link_f": 0.0}) for k in range(120)]
    nat, py = FullTwin(dirs[0]), FullTwin(dirs[1])
    try:
        assert nat.init(tyre_lift_off=True) is None
        for h, inputs in steps:
            assert not isinstance(nat.step(h, **inputs), str)
        nat.slave.fmu.reset()
        params = {"tyre_lift_off": False, "I_y": 900.0}
        assert nat.init(**params) is None and py.init(**params) is None
        assert nat.calculated() == pytest.approx(py.calculated(), rel=1e-12)
        rows_nat, rows_py = [nat.values()], [py.values()]
        for h, inputs in steps:
            rows_nat.append(nat.step(h, **inputs))
            rows_py.append(py.step(h, **inputs))
        assert rows_nat[0] == rows_py[0]  # the static equilibrium again, exactly
        agree = Agreement(NAME)
        ratios = agree.compare(py.names, rows_py, rows_nat)
        assert max(ratios.values()) <= TOLERANCE, ratios
    finally:
        nat.close()
        py.close()


@pytest.fixture(scope="module")
def newt_eig(tmp_path_factory):
    """fmus_native/lib/newt_eig.c alone as a shared library (the FMUs' compiler flags)."""
    import ctypes
    import subprocess

    import build_native

    so = tmp_path_factory.mktemp("eig") / "newt_eig.so"
    subprocess.run(["cc", *build_native.CFLAGS, "-shared", "-fPIC", "-o", str(so),
                    str(build_native.LIB_DIR / "newt_eig.c"), "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.newt_eigvals.argtypes = [ctypes.c_int, dp, dp, dp]
    lib.newt_null_vector.argtypes = [ctypes.c_int, dp, dp, dp, dp]

    def eigvals(a):
        a = np.ascontiguousarray(a, dtype=float)
        wr, wi = np.empty(a.shape[0]), np.empty(a.shape[0])
        status = lib.newt_eigvals(a.shape[0], a.ctypes.data_as(dp), wr.ctypes.data_as(dp),
                                  wi.ctypes.data_as(dp))
        return status, wr + 1j * wi

    def null_vector(a):
        ar, ai = np.ascontiguousarray(a.real), np.ascontiguousarray(a.imag)
        vr, vi = np.empty(a.shape[0]), np.empty(a.shape[0])
        lib.newt_null_vector(a.shape[0], ar.ctypes.data_as(dp), ai.ctypes.data_as(dp),
                             vr.ctypes.data_as(dp), vi.ctypes.data_as(dp))
        return vr + 1j * vi

    eigvals.null_vector = null_vector
    return eigvals


def test_eigvals_match_numpy(newt_eig):
    """newt_eigvals against numpy.linalg.eigvals: the half vehicle's A (both parameter sets)
    and random matrices up to 16 x 16; non-finite input is refused."""
    from newt_physics import half_vehicle as hv

    def rel(a):
        status, got = newt_eig(a)
        assert status == 0
        ref = np.linalg.eigvals(a)
        # pair each reference eigenvalue with the nearest computed one
        return max(float(np.min(np.abs(got - r)) / abs(r)) for r in ref)

    worst = {"half vehicle": 0.0, "random": 0.0}
    for name in ("half-vehicle", "half-vehicle-adams"):
        A, _ = hv.state_space(hv.HalfVehicleParams.from_mapping(parameter_set(name)))
        worst["half vehicle"] = max(worst["half vehicle"], rel(A))
    rng = np.random.default_rng(15)
    for n in (1, 2, 3, 5, 8, 16):
        for _ in range(20):
            worst["random"] = max(worst["random"], rel(rng.standard_normal((n, n))))
    print("\nnewt_eigvals vs numpy.linalg.eigvals, max |diff| / |lambda|:", worst)
    assert worst["half vehicle"] <= 1e-13 and worst["random"] <= 1e-10, worst
    assert newt_eig(np.array([[1.0, math.nan], [0.0, 1.0]]))[0] == -1


def test_null_vector_of_singular_complex_matrices(newt_eig):
    """newt_null_vector (the mode shapes behind the heave/pitch classification): B - lambda I
    for an eigenvalue lambda of a random complex B, |S v| <= 1e-12 |S| |v|."""
    rng = np.random.default_rng(16)
    worst = 0.0
    for n in (2, 3, 4, 8):
        for _ in range(20):
            b = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
            s = b - np.linalg.eigvals(b)[rng.integers(n)] * np.eye(n)
            v = newt_eig.null_vector(s.copy())
            worst = max(worst, float(np.linalg.norm(s @ v) / np.linalg.norm(s)
                                     / np.linalg.norm(v)))
    assert worst <= 1e-12, worst
