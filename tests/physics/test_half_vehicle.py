"""Pitch-plane half vehicle physics (newt_physics.half_vehicle): loads against the
rigid model, quasi-static pitch against a hand formula, eigenfrequencies, energy, the rigid-rear
limit against today's quarter car, ZOH exactness, the rear anti-lift of Table 6.1 / eq. 6.1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import eigh

from newt_physics import antidive, kinematics
from newt_physics import half_vehicle as hv
from newt_physics import longitudinal as lo
from newt_physics import quarter_car as qc
from newt_physics.parameters import parameter_set

PS = parameter_set("half-vehicle")
P = hv.HalfVehicleParams.from_mapping(PS)
G = hv.geometry(P)
VEH = lo.VehicleParams.from_mapping(PS)
TAN_XI_F = antidive.tan_xi_F(kinematics.ride_height_pose(kinematics.Geometry.from_mapping(PS)),
                             PS["yA"])


def _case(v, T_f, T_r):
    """Rigid-model outputs and the half vehicle's inputs for a held state (v, torques)."""
    o = lo.outputs(0.0, v, T_f, T_r, 0.0, VEH)
    return o, dict(a=o.a, F_D=o.F_D, F_r=o.F_r, F_link_f=o.F_f * TAN_XI_F)


# the thesis manoeuvre's phases (Table 5.3 torques, 40 % front): acceleration from rest,
# cruise at 100 kph, braking at the Table 5.6 torques
CASES = {
    "acceleration": (5.0, 248.8, 373.2),
    "cruise": (27.78, 26.7, 40.1),
    "braking": (27.78, -508.9, -307.9),
}


def test_static_loads_and_sprung_cog():
    assert G.N_f0 == pytest.approx(1355.0, abs=0.05)
    assert G.N_r0 == pytest.approx(1749.9, abs=0.05)
    assert (G.N_f0, G.N_r0) == pytest.approx(lo.static_loads(VEH), rel=1e-12)
    # Table 4.2: CoG without wheels at 1432 mm behind the front wheel, 595 mm high
    assert G.l_f == pytest.approx(1.432, abs=5e-4)
    assert G.h_s == pytest.approx(0.595, abs=5e-4)
    assert G.m_s == pytest.approx(276.5)  # Table 4.1 aggregated mass without wheels


@pytest.mark.parametrize("case", list(CASES))
def test_steady_loads_match_rigid_model(case):
    o, u = _case(*CASES[case])
    x = hv.steady_state(P, **u)
    out = hv.outputs(P, x, (0.0, 0.0, u["a"], u["F_D"], u["F_r"], u["F_link_f"]))
    assert out.N_f == pytest.approx(o.N_f, rel=5e-3)
    assert out.N_r == pytest.approx(o.N_r, rel=5e-3)
    # it is in fact exact: the pitch moment is eq. 5.6/5.8's
    assert out.N_f == pytest.approx(o.N_f, rel=1e-10)
    assert out.N_r == pytest.approx(o.N_r, rel=1e-10)


@pytest.mark.parametrize("case", list(CASES))
def test_steady_loads_emerge_from_the_dynamics(case):
    """Held inputs from rest: after the transients the ZOH run settles on the rigid loads."""
    o, u = _case(*CASES[case])
    d = hv.Discretisation(P, 1e-2)
    x = np.zeros(8)
    inputs = (0.0, 0.0, u["a"], u["F_D"], u["F_r"], u["F_link_f"])
    for _ in range(500):
        x = d.step(x, inputs)
    out = d.outputs(x, inputs)
    assert out.N_f == pytest.approx(o.N_f, rel=5e-3)
    assert out.N_r == pytest.approx(o.N_r, rel=5e-3)


@pytest.mark.parametrize("case", list(CASES))
def test_quasi_static_pitch_hand_formula(case):
    """theta = (y_vf - y_vr) / b with each corner's tyre and spring deflection:
    front spring carries dN_f + F_f tan(xi_F) (sec. 5.3), rear spring dN_r - F_r tan(xi_R)."""
    o, u = _case(*CASES[case])
    dN_f, dN_r = o.dN_f, -o.dN_f
    y_vf = -dN_f / P.k_tf - (dN_f + u["F_link_f"]) / P.k_wf
    y_vr = -dN_r / P.k_tr - (dN_r - G.tan_xi_R * u["F_r"]) / P.k_wr
    theta_hand = (y_vf - y_vr) / P.b
    x = hv.steady_state(P, **u)
    assert x[1] == pytest.approx(theta_hand, rel=1e-9)
    if case == "braking":
        assert theta_hand < 0.0  # nose down
    if case == "acceleration":
        assert theta_hand > 0.0  # nose up


def test_eigenfrequencies_match_the_linearised_model():
    """Undamped: a free run started in each eigenvector of (K, M) oscillates at its frequency;
    the body modes are near the classical two-DOF bounce/pitch of the ride rates."""
    Pu = hv.HalfVehicleParams.from_mapping({**PS, "c_wf": 0.0, "c_wr": 0.0})
    M, _, K, _ = hv.matrices(Pu)
    w2, V = eigh(K, M)
    f = np.sqrt(w2) / (2 * math.pi)
    d = hv.Discretisation(Pu, 1e-4)
    for k in range(4):
        x = np.concatenate([V[:, k] * 1e-3 / np.max(np.abs(V[:, k])), np.zeros(4)])
        n = int(round(3.0 / f[k] / 1e-4))
        ys = []
        for _ in range(n):
            x = d.step(x, (0.0,) * 6)
            ys.append(x[int(np.argmax(np.abs(V[:, k])))])
        ys = np.asarray(ys)
        crossings = np.nonzero(np.diff(np.sign(ys)) != 0)[0]
        period = 2 * np.mean(np.diff(crossings)) * 1e-4
        assert 1.0 / period == pytest.approx(f[k], rel=2e-3)
    # damped modes (eigenvalues of A) carry the same undamped frequencies when c -> 0
    modes = hv.eigenmodes(Pu)
    assert sorted(m[0] for m in modes.values()) == pytest.approx(sorted(f), rel=1e-9)
    # classical bounce/pitch with ride rates RR (unsprung masses neglected): within 3 %
    RRf, RRr = hv.ride_rates(P)
    Kb = np.array([[RRf + RRr, RRf * G.l_f - RRr * G.l_r],
                   [RRf * G.l_f - RRr * G.l_r, RRf * G.l_f ** 2 + RRr * G.l_r ** 2]])
    fb = np.sqrt(eigh(Kb, np.diag([G.m_s, P.I_y]))[0]) / (2 * math.pi)
    assert sorted([modes["heave"][0], modes["pitch"][0]]) == pytest.approx(fb, rel=0.03)


def test_energy_decays_through_the_dampers_only():
    x0 = np.array([0.01, 0.004, -0.003, 0.002, 0.1, -0.2, 0.3, 0.0])
    h = 2e-5
    d = hv.Discretisation(P, h)
    x, E0 = x0, hv.energy(P, x0)
    dissipated, E_prev = 0.0, E0

    def power(s):
        o = hv.outputs(P, s, (0.0,) * 6)
        wtf = s[4] + G.l_f * s[5] - s[6]
        wtr = s[4] - G.l_r * s[5] - s[7]
        return o.F_cf * wtf + o.F_cr * wtr

    for _ in range(int(1.0 / h)):
        new = d.step(x, (0.0,) * 6)
        dissipated += 0.5 * h * (power(x) + power(new))
        E = hv.energy(P, new)
        assert E <= E_prev + 1e-12 * E0
        x, E_prev = new, E
    assert E0 - E_prev == pytest.approx(dissipated, rel=1e-5)
    assert E_prev < 0.05 * E0
    # without dampers it is conserved
    Pu = hv.HalfVehicleParams.from_mapping({**PS, "c_wf": 0.0, "c_wr": 0.0})
    du = hv.Discretisation(Pu, 1e-3)
    x = x0
    for _ in range(2000):
        x = du.step(x, (0.0,) * 6)
    assert hv.energy(Pu, x) == pytest.approx(hv.energy(Pu, x0), rel=1e-9)


def _thesis_like_inputs(t):
    """Acceleration 0-2 s, cruise, braking 3-4 s, a 50 mm pothole at the front at 2.5 s."""
    if t < 2.0:
        o, u = _case(5.0 + 2.0 * t, 248.8, 373.2)
    elif t < 3.0:
        o, u = _case(27.78, 26.7, 40.1)
    else:
        o, u = _case(20.0, -508.9, -307.9)
    y_gf = -0.05 if 2.5 <= t < 2.52 else 0.0
    return o, u, y_gf


def test_rigid_rear_and_large_pitch_inertia_give_todays_quarter_car():
    """Rear spring and tyre rigid: the body pivots about the rear axle; with
    (I_y + m_s l_r^2) / b^2 = m_v the front corner is the quarter car with today's imposed
    F_v = -dN_spring, F_u = -dN_link (FrontKinematics)."""
    m_v = PS["m_v"]
    I_y = m_v * P.b ** 2 - G.m_s * G.l_r ** 2  # 560 kg.m2: large
    Pr = hv.HalfVehicleParams.from_mapping({**PS, "k_wr": 1e11, "k_tr": 1e11, "c_wr": 0.0,
                                            "I_y": I_y})
    qp = qc.QuarterCarParams(m_v=m_v, m_u=P.m_uf, k_w=P.k_wf, c_w=P.c_wf, k_t=P.k_tf)
    h = 1e-3
    dh, dq = hv.Discretisation(Pr, h), qc.Discretisation(qp, h)
    x, s = np.zeros(8), (0.0,) * 4
    err_v = err_u = peak_v = peak_u = 0.0
    for i in range(4000):
        o, u, y_gf = _thesis_like_inputs(i * h)
        dN_link, dN_spring, F_v, F_u = antidive.load_split(TAN_XI_F, o.F_f, o.dN_f)
        x = dh.step(x, (y_gf, 0.0, u["a"], u["F_D"], u["F_r"], u["F_link_f"]))
        s = dq.step(s, y_gf, F_v, F_u)
        yvf = x[0] + hv.geometry(Pr).l_f * x[1]
        err_v = max(err_v, abs(yvf - s[0]))
        err_u = max(err_u, abs(x[2] - s[1]))
        peak_v, peak_u = max(peak_v, abs(s[0])), max(peak_u, abs(s[1]))
    # 4.6e-9 m of a 13 mm peak: the rest is the 1e11 N/m 'rigid' rear's compliance
    assert err_v < 1e-5 * peak_v
    assert err_u < 1e-5 * peak_u


def test_zoh_independent_of_the_step_and_matches_reference():
    d1, d10 = hv.Discretisation(P, 1e-3), hv.Discretisation(P, 1e-2)
    x1 = x10 = np.zeros(8)
    samples = []
    for k in range(300):  # inputs held on a 10 ms grid
        _, u, y_gf = _thesis_like_inputs(k * 1e-2 + 2.0)
        inp = (y_gf, 0.0, u["a"], u["F_D"], u["F_r"], u["F_link_f"])
        for _ in range(10):
            x1 = d1.step(x1, inp)
        x10 = d10.step(x10, inp)
        samples.append(inp)
    assert np.max(np.abs(x1 - x10)) < 1e-12 * max(1.0, np.max(np.abs(x10)))

    def held(t):
        return samples[min(int(t / 1e-2 + 1e-9), len(samples) - 1)]

    t = np.arange(0.0, 1.0 + 1e-9, 1e-2)
    ref = hv.simulate(P, t, held, max_step=1e-3)
    x = np.zeros(8)
    for k in range(1, len(t)):
        x = d10.step(x, samples[k - 1])
        assert np.allclose(x, ref[k], rtol=1e-5, atol=1e-8)


def test_lift_off_matches_reference_and_keeps_loads_non_negative():
    """A 50 mm pothole under the rear wheel at speed with unilateral tyres."""
    pot = lambda t: -0.05 if 0.1 <= t < 0.118 else 0.0  # noqa: E731 (0.5 m at 28 m/s)

    def inputs(t):
        return (0.0, pot(t), 0.0, 0.0, 0.0, 0.0)

    d = hv.Discretisation(P, 1e-3, tyre_lift_off=True, detect_dt=1e-4)
    t = np.arange(0.0, 0.5 + 1e-9, 1e-3)
    ref = hv.simulate(P, t, inputs, tyre_lift_off=True, max_step=1e-4)
    x = np.zeros(8)
    lifted = False
    for k in range(1, len(t)):
        x = d.step(x, inputs(t[k - 1]))
        o = d.outputs(x, inputs(t[k]))
        assert o.N_r >= -1e-9 and o.N_f >= -1e-9
        lifted |= not o.contact_r
        assert np.allclose(x[:4], ref[k, :4], atol=2e-6)
    assert lifted


def test_unilateral_energy_is_the_linear_one_in_contact_and_continues_linearly():
    """energy(tyre_lift_off=True): the linear model's in contact; beyond the lift-off point the
    tyre's potential grows by N_t0 per metre (its force stays N_t0), continuous there."""
    x = np.array([0.01, 0.004, -0.003, 0.002, 0.1, -0.2, 0.3, 0.0])
    assert hv.energy(P, x, 0.001, -0.002, tyre_lift_off=True) == pytest.approx(
        hv.energy(P, x, 0.001, -0.002), rel=1e-14)
    d0 = G.N_f0 / P.k_tf
    at, above = x.copy(), x.copy()
    at[2], above[2] = d0, d0 + 0.01
    E_at = hv.energy(P, at, tyre_lift_off=True)
    assert E_at == pytest.approx(hv.energy(P, at), rel=1e-14)
    suspension = hv.energy(P, above) - hv.energy(P, at) - 0.5 * P.k_tf * (0.01 ** 2
                                                                         + 2 * 0.01 * d0)
    assert hv.energy(P, above, tyre_lift_off=True) - E_at == pytest.approx(
        suspension + G.N_f0 * 0.01, rel=1e-9)


def test_lift_off_work_limits():
    """The bounds of one lift-off step's work (as quarter_car's): MAX_SWITCHES contact switches
    and MAX_RESOLVES sub-steps re-done on the exact flow, each refused by name."""
    from newt_physics.errors import WorkLimitError

    dip = (-0.08, 0.0, 0.0, 0.0, 0.0, 0.0)  # the front wheel drops (airborne), lands
    d = hv.Discretisation(P, tyre_lift_off=True)
    assert d.outputs(d.step(np.zeros(8), dip, 0.1), dip).contact_f  # landed inside the step
    d.MAX_SWITCHES = 0
    with pytest.raises(WorkLimitError, match="more than 0 contact switches in a step of 0.1 s"):
        d.step(np.zeros(8), dip, 0.1)
    d = hv.Discretisation(P, tyre_lift_off=True)
    d.MAX_RESOLVES = 0
    with pytest.raises(WorkLimitError, match="more than 0 sub-steps with a contact change"):
        d.step(np.zeros(8), dip, 0.1)


def test_rear_anti_lift_of_table_6_1():
    """eq. 6.1 from the Table 6.1 geometry: tan(xi_R) = 200 / (2500 - 1834) = 0.3003.

    The thesis prints ALR = 0.87; with its rear brake ratio eps_id = 0.377 (eq. 5.49; 0.375 in
    eq. 5.52) eq. 6.1 gives 0.505. 0.87 needs BR_rear = 0.649, which is no ratio of the thesis;
    the nearest, 1 - eps_id = 0.625 (the *front* ratio), gives 0.838. The model uses the
    geometry (tan xi_R), not the printed ALR.
    """
    assert G.tan_xi_R == pytest.approx(0.2 / 0.666, rel=1e-12)
    assert hv.anti_lift_ratio(P, PS["BR_rear"]) == pytest.approx(0.5054, abs=5e-4)
    assert hv.anti_lift_ratio(P, 0.375) == pytest.approx(0.5027, abs=5e-4)
    assert hv.anti_lift_ratio(P, 0.625) == pytest.approx(0.838, abs=5e-4)
    assert 0.87 / hv.anti_lift_ratio(P, 1.0) == pytest.approx(0.649, abs=5e-4)
    # the swing arm carries ALR of the rear load change in steady braking
    o, u = _case(*CASES["braking"])
    out = hv.outputs(P, hv.steady_state(P, **u), (0.0, 0.0, u["a"], u["F_D"], u["F_r"],
                                                  u["F_link_f"]))
    assert out.dN_link_r / out.dN_r == pytest.approx(
        G.tan_xi_R * u["F_r"] / (-o.dN_f), rel=1e-9)


def test_derived_parameters():
    ps = PS
    m_vf, m_vr = G.m_s * G.l_r / P.b, G.m_s * G.l_f / P.b
    RRf, RRr = hv.ride_rates(P)
    assert math.sqrt(RRf / m_vf) == pytest.approx(math.sqrt(RRr / m_vr), rel=1e-12)
    assert P.c_wf / math.sqrt(4 * P.k_wf * m_vf) == pytest.approx(
        P.c_wr / math.sqrt(4 * P.k_wr * m_vr), rel=1e-12)
    adams = parameter_set("half-vehicle-adams")
    Pa = hv.HalfVehicleParams.from_mapping(adams)
    Ga = hv.geometry(Pa)
    assert (Ga.N_f0, Ga.N_r0) == pytest.approx((1389.0, 1770.0), abs=1e-6)  # Table 7.1
    assert adams["m"] == pytest.approx(322.0, abs=0.05)
    for name in ("I_y", "k_wr", "c_wr"):
        assert "derived" in ps.meta(name).source


def test_bad_parameters_name_the_culprit():
    with pytest.raises(ValueError, match="x_Pr"):
        hv.HalfVehicleParams.from_mapping({**PS, "x_Pr": 3.0})
    with pytest.raises(ValueError, match="I_y"):
        hv.HalfVehicleParams.from_mapping({**PS, "I_y": -1.0})
    with pytest.raises(ValueError, match="m_uf"):
        hv.HalfVehicleParams.from_mapping({**PS, "m_uf": 300.0})


@pytest.mark.parametrize("f, delay", [(0.8, 0.09), (2.3, 0.0), (7.0, 0.09), (18.0, 0.09)])
def test_frequency_response_is_the_stationary_sine_response(f, delay):
    """frequency_response against the ZOH-stepped model driven by y_gf = sin(w t),
    y_gr = sin(w (t - delay)) until stationary: amplitude and phase of every response."""
    H = hv.frequency_response(P, f, delay)
    dt = 1e-4
    d = hv.Discretisation(P, dt)
    w = 2 * math.pi * f
    n_settle = int(round(3.0 / dt))  # slowest decay 1/(zeta w) ~ 0.2 s: e^-15 left
    n_meas = int(round(np.ceil(2 * f) / f / dt))  # whole periods, >= 2
    x = np.zeros(8)
    rows = []
    for k in range(n_settle + n_meas):
        t = k * dt
        # ZOH of the inputs: hold their value at the step's middle (second-order accurate)
        u = (math.sin(w * (t + dt / 2)), math.sin(w * (t + dt / 2 - delay)), 0.0, 0.0, 0.0, 0.0)
        if k >= n_settle:
            o = d.outputs(x, u)
            rows.append((t, x[0], x[1], x[2], x[3], o.y_vf, o.y_vr))
        x = d.step(x, u)
    a = np.array(rows)
    basis = np.exp(1j * w * a[:, 0])
    for col, name in enumerate(("y_s", "theta", "y_uf", "y_ur", "y_vf", "y_vr"), start=1):
        # complex amplitude by projection on e^{i w t} over whole periods (y = Im(H e^{iwt}))
        c = 2 * np.mean(a[:, col] * np.conj(basis))  # = -i H  for y = Im(H e^{iwt})
        assert 1j * c == pytest.approx(H[name][0], abs=2e-3 * max(1.0, abs(H[name][0]))), name
    # the static limit: the road lifts everything, no pitch without delay
    H0 = hv.frequency_response(P, 1e-4, 0.0)
    assert abs(H0["y_s"][0]) == pytest.approx(1.0, abs=1e-6) and abs(H0["theta"][0]) < 1e-6
