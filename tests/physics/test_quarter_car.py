"""Quarter car (thesis sec. 5.6): Table 5.10, eigenvalues vs eq. 5.68-5.70 (with the 2-DOF
caveat), energy dissipation, exact ZOH vs solve_ivp, step-size (in)dependence, tyre lift-off."""

import math

import numpy as np
import pytest

from newt_physics.errors import ParameterError
from newt_physics.parameters import parameter_set
from newt_physics.quarter_car import (
    OUTPUT_NAMES,
    Discretisation,
    QuarterCarParams,
    damped_frequency,
    damping_ratio,
    derived_outputs,
    energy,
    frequency_response,
    natural_angular_frequency,
    natural_frequency,
    ride_rate,
    simulate,
    state_space,
    stiffness_ratio,
)

P = QuarterCarParams.from_mapping(parameter_set("baseline"))


def printed(value, printed_value, decimals):
    return abs(value - printed_value) <= 0.5 * 10.0 ** -decimals + 1e-9


def test_table_5_10():
    assert printed(natural_frequency(P), 2.043, 3)
    assert printed(damping_ratio(P), 0.401, 3)
    assert printed(stiffness_ratio(P), 12.0, 1)
    assert ride_rate(P) == pytest.approx(1.0 / (1.0 / P.k_w + 1.0 / P.k_t))  # springs in series
    assert damped_frequency(P) == pytest.approx(
        natural_angular_frequency(P) * math.sqrt(1 - damping_ratio(P) ** 2))


def test_state_space_is_eq_5_64_with_external_forces():
    A, B, C, D = state_space(P)
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.normal(size=4) * [0.01, 0.01, 0.1, 0.1]
        u = rng.normal(size=3) * [0.01, 100.0, 100.0]
        y_v, y_u, z_v, z_u = x
        y_g, F_v, F_u = u
        F_w, F_c, F_t = P.k_w * (y_v - y_u), P.c_w * (z_v - z_u), P.k_t * (y_u - y_g)
        expected = [z_v, z_u, (-F_w - F_c + F_v) / P.m_v, (F_w + F_c - F_t + F_u) / P.m_u]
        np.testing.assert_allclose(A @ x + B @ u, expected, rtol=1e-12, atol=1e-12)
        y = dict(zip(OUTPUT_NAMES, C @ x + D @ u, strict=True))
        d = derived_outputs(P, x, u)
        for name in ("a_v", "a_u", "wheel_travel", "F_t", "F_w", "F_c"):
            assert y[name] == pytest.approx(getattr(d, name), rel=1e-12, abs=1e-12), name


def _undamped_body_mode(p):
    A, _, _, _ = state_space(QuarterCarParams(p.m_v, p.m_u, p.k_w, 0.0, p.k_t))
    w = np.sort(np.abs(np.linalg.eigvals(A).imag))
    return w[0], w[-1]  # body and wheel-hop angular frequencies


def test_undamped_eigenfrequencies_vs_eq_5_68():
    w_body, w_hop = _undamped_body_mode(P)
    # exact 2-DOF invariants: trace and determinant of M^-1 K
    assert w_body ** 2 + w_hop ** 2 == pytest.approx(P.k_w / P.m_v + (P.k_w + P.k_t) / P.m_u,
                                                     rel=1e-10)
    assert (w_body * w_hop) ** 2 == pytest.approx(P.k_w * P.k_t / (P.m_v * P.m_u), rel=1e-10)
    # eq. 5.68 neglects the unsprung mass: Rayleigh's quotient with the massless-wheel mode shape
    # bounds the body mode from above, w_body^2 <= RR / (m_v + m_u (k_w/(k_w+k_t))^2) < RR / m_v
    bound = ride_rate(P) / (P.m_v + P.m_u * (P.k_w / (P.k_w + P.k_t)) ** 2)
    assert w_body ** 2 <= bound * (1 + 1e-12) and bound < natural_angular_frequency(P) ** 2
    # ... and is reached as m_u -> 0
    small = QuarterCarParams(P.m_v, 1e-6 * P.m_v, P.k_w, P.c_w, P.k_t)
    assert (_undamped_body_mode(small)[0]
            == pytest.approx(natural_angular_frequency(small), rel=1e-6))


def _body_eigenvalue(p):
    A, _, _, _ = state_space(p)
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag > 0]
    return ev[np.argmin(np.abs(ev))]


def test_damped_eigenvalues_vs_eq_5_69_5_70():
    # eq. 5.69/5.70 are the 1-DOF sprung mass on k_w: exact for the body mode as k_t -> inf
    # (then RR -> k_w and the wheel is fixed). Check that limit tightly ...
    rigid = QuarterCarParams(P.m_v, P.m_u, P.k_w, P.c_w, 1e12)
    lam = _body_eigenvalue(rigid)
    assert -lam.real / abs(lam) == pytest.approx(damping_ratio(rigid), rel=1e-5)
    assert lam.imag == pytest.approx(damped_frequency(rigid), rel=1e-5)
    # ... and with the Table 5.10 tyre the 2-DOF body mode is only approximately described: the
    # tyre in series lowers the mode's damping (0.36 vs 0.401) and its frequency sits between
    # omega_d and omega_n of the formulas.
    lam = _body_eigenvalue(P)
    zeta_2dof = -lam.real / abs(lam)
    assert zeta_2dof < damping_ratio(P)
    assert damped_frequency(P) < lam.imag < natural_angular_frequency(P)
    assert abs(zeta_2dof - damping_ratio(P)) / damping_ratio(P) < 0.15


def test_energy_rate_is_damper_dissipation():
    A, _, _, _ = state_space(P)
    rng = np.random.default_rng(2)
    for _ in range(20):
        x = rng.normal(size=4) * [0.01, 0.01, 0.1, 0.1]
        # grad E . (A x) with E = 1/2 (m_v z_v^2 + m_u z_u^2 + k_w (y_v-y_u)^2 + k_t y_u^2)
        y_v, y_u, z_v, z_u = x
        grad = np.array([P.k_w * (y_v - y_u), -P.k_w * (y_v - y_u) + P.k_t * y_u,
                         P.m_v * z_v, P.m_u * z_u])
        assert grad @ (A @ x) == pytest.approx(-P.c_w * (z_v - z_u) ** 2, rel=1e-10, abs=1e-12)


def test_free_response_decays_and_energy_decreases():
    d = Discretisation(P, 1e-3)
    s = (0.02, 0.0, 0.0, 0.0)
    E = [energy(P, s, 0.0)]
    for _ in range(5000):
        s = d.step(s, 0.0, 0.0, 0.0)
        E.append(d.energy(s, 0.0))
    E = np.array(E)
    assert np.all(np.diff(E) <= 1e-15 * E[0])  # dE/dt = -c_w (z_v - z_u)^2 <= 0
    assert E[-1] < 1e-6 * E[0]
    assert max(abs(v) for v in s) < 1e-5


def test_zoh_matches_solve_ivp_for_held_inputs():
    dt = 1e-3
    d = Discretisation(P, dt)
    u = (0.02, 150.0, -300.0)  # step road input and constant external forces
    t = np.arange(0, 1001) * dt
    ref = simulate(P, t, lambda _t: u[0], lambda _t: u[1], lambda _t: u[2],
                   x0=[0.0, 0.005, 0.1, -0.2])
    s = (0.0, 0.005, 0.1, -0.2)
    out = [s]
    for _ in range(1000):
        s = d.step(s, *u)
        out.append(s)
    np.testing.assert_allclose(np.array(out), ref, atol=1e-10)
    # static limit: y_v - y_u = F_v / k_w etc.
    y_v, y_u, _, _ = d.step(s, *u, dt=100.0)
    assert y_u - u[0] == pytest.approx((u[1] + u[2]) / P.k_t, rel=1e-9)
    assert y_v - y_u == pytest.approx(u[1] / P.k_w, rel=1e-9)


def _run(d, dt, T, y_g, dy_g=None):
    s = (0.0, 0.0, 0.0, 0.0)
    out = [s]
    for i in range(int(round(T / dt))):
        t0 = i * dt
        if dy_g is None:
            s = d.step(s, y_g(t0), 0.0, 0.0, dt)
        else:
            s = d.step_ramp(s, y_g(t0), 0.0, 0.0, (y_g(t0 + dt) - y_g(t0)) / dt, dt=dt)
        out.append(s)
    return np.array(out)


def test_held_input_1ms_vs_10ms_exact():
    d = Discretisation(P, 1e-3)
    y_g = lambda t: 0.03  # noqa: E731  (held: step at t = 0)
    a, b = _run(d, 1e-3, 2.0, y_g), _run(d, 1e-2, 2.0, y_g)
    assert np.abs(a[::10] - b).max() < 1e-12


def test_smooth_input_1ms_vs_10ms_zero_order_hold_lag():
    # ZOH samples the input at the step start: a lag of dt/2, so for a sine y_g = A sin(w t) the
    # error is ~ Y w dt/2 (first order in dt). Figures: 2 Hz, 10 mm, 3 s:
    # |y_v(1 ms) - y_v(10 ms)| = 1.02 mm of a 18.1 mm response.
    A_g, w = 0.01, 2 * math.pi * 2.0
    y_g = lambda t: A_g * math.sin(w * t)  # noqa: E731
    d = Discretisation(P, 1e-3)
    a, b = _run(d, 1e-3, 3.0, y_g), _run(d, 1e-2, 3.0, y_g)
    t = np.arange(len(b)) * 1e-2
    ref = simulate(P, t, y_g, max_step=1e-3)
    Y = np.abs(ref[:, 0]).max()
    e1, e10 = np.abs(a[::10, 0] - ref[:, 0]).max(), np.abs(b[:, 0] - ref[:, 0]).max()
    assert e10 <= 1.1 * Y * w * 1e-2 / 2 and e1 <= 1.1 * Y * w * 1e-3 / 2
    assert 8.0 < e10 / e1 < 12.0  # first order
    # the ramp (first-order-hold) step removes the lag: second order, 10 ms within 0.2 % of Y
    a, b = _run(d, 1e-3, 3.0, y_g, dy_g=True), _run(d, 1e-2, 3.0, y_g, dy_g=True)
    e1, e10 = np.abs(a[::10, 0] - ref[:, 0]).max(), np.abs(b[:, 0] - ref[:, 0]).max()
    assert e10 < 2e-3 * Y and 50.0 < e10 / e1 < 150.0


def test_step_ramp_exact_for_ramp_input():
    d = Discretisation(P, 5e-3)
    rate = 0.1  # m/s ground rise
    t = np.arange(0, 201) * 5e-3
    ref = simulate(P, t, lambda tt: rate * tt)
    s, out = (0.0, 0.0, 0.0, 0.0), [(0.0, 0.0, 0.0, 0.0)]
    for i in range(200):
        s = d.step_ramp(s, rate * t[i], 0.0, 0.0, rate)
        out.append(s)
    np.testing.assert_allclose(np.array(out), ref, atol=1e-11)


def test_frequency_response_vs_two_dof_impedance():
    f = np.array([0.0, 0.5, 1.0, 2.0, 2.04, 3.0, 10.0, 20.0, 50.0])
    w = 2 * np.pi * f
    kc = P.k_w + 1j * w * P.c_w
    H = kc * P.k_t / ((-P.m_v * w ** 2 + kc) * (-P.m_u * w ** 2 + kc + P.k_t) - kc ** 2)
    np.testing.assert_allclose(frequency_response(P, f), np.abs(H), rtol=1e-10)
    fine = np.linspace(0.2, 6.0, 2000)
    peak = fine[np.argmax(frequency_response(P, fine))]
    assert 1.5 < peak < natural_frequency(P)  # Fig. 5.13: amplification around 2 Hz


# --- unilateral tyre --------------------------------------------------------------------------

N_T0 = 1355.0


def test_lift_off_never_triggered_equals_linear():
    lin = Discretisation(P, 1e-3)
    uni = Discretisation(P, 1e-3, tyre_lift_off=True, N_t0=1e6)
    s1 = s2 = (0.01, 0.0, 0.0, 0.0)
    for _ in range(500):
        s1, s2 = lin.step(s1, 0.0, 0.0, 0.0), uni.step(s2, 0.0, 0.0, 0.0)
    assert np.abs(np.array(s1) - np.array(s2)).max() < 1e-15


def _pothole_drop(dt, depth=0.05, T=0.6, detect_dt=1e-3):
    d = Discretisation(P, dt, tyre_lift_off=True, N_t0=N_T0, detect_dt=detect_dt)
    s, out, N_t = (0.0, 0.0, 0.0, 0.0), [(0.0, 0.0, 0.0, 0.0)], []
    for _ in range(int(round(T / dt))):
        s = d.step(s, -depth, 0.0, 0.0, dt)
        out.append(s)
        N_t.append(d.derived_outputs(s, (-depth, 0.0, 0.0)).N_t)
    return np.array(out), np.array(N_t)


def test_lift_off_drop_matches_reference_and_is_step_independent():
    # ground drops 50 mm (held): the tyre would have to pull with k_t * 0.05 = 15 kN > N_t0,
    # so the wheel flies, lands, and may bounce
    a, N_a = _pothole_drop(1e-3)
    b, _ = _pothole_drop(1e-2, detect_dt=1e-2)  # one sub-step per step: touchdown found inside it
    assert np.abs(a[::10] - b).max() < 1e-10  # switch instants located exactly inside the steps
    assert np.all(N_a >= -1e-6) and np.any(N_a == 0.0)  # unilateral: never pulls, does lift off
    t = np.arange(len(b)) * 1e-2
    ref = simulate(P, t, lambda _t: -0.05, tyre_lift_off=True, N_t0=N_T0, max_step=2e-4)
    np.testing.assert_allclose(b, ref, atol=1e-8)
    # linear tyre: much faster wheel response (pulled down), so the models clearly differ
    lin = Discretisation(P, 1e-2)
    s = (0.0, 0.0, 0.0, 0.0)
    for _ in range(5):
        s = lin.step(s, -0.05, 0.0, 0.0)
    assert abs(s[1] - b[5, 1]) > 1e-3


def test_lift_off_interior_gap_samples_are_the_exact_flow():
    """Discretisation._stack's rows (sample k of SAMPLES - 1 interior ones, either mode) give
    the mode's violation ``sign (y_u - y_g)`` of the exact flow over ``k h / SAMPLES`` and
    their limit ``sign N_t0 / k_t + GAP_TOL``."""
    d = Discretisation(P, 1e-3, tyre_lift_off=True, N_t0=N_T0)
    s, u = (0.004, 0.003, 0.2, -0.7), (0.001, 300.0, -200.0)
    for airborne in (False, True):
        h = 0.9e-3
        _, G = d._stack(h, airborne)
        assert len(G) == d.SAMPLES - 1
        sign = -1.0 if airborne else 1.0
        for k, (*g, lim) in enumerate(G, start=1):
            y = d._flow(s, k * h / d.SAMPLES, airborne, *u)
            value = float(np.dot(g, list(s) + [u[0], u[1], u[2] - N_T0 * airborne]))
            assert value == pytest.approx(sign * (y[1] - u[0]), rel=1e-13, abs=1e-17)
            assert lim == sign * N_T0 / P.k_t + d.GAP_TOL


def test_discretisation_validation():
    with pytest.raises(ParameterError, match="'N_t0'"):
        Discretisation(P, 1e-3, tyre_lift_off=True)
    with pytest.raises(ParameterError, match="'dt'"):
        Discretisation(P, 0.0)


@pytest.mark.parametrize("name,value", [("m_v", -140.0), ("m_u", 0.0), ("k_w", -1.0), ("k_t", 0.0),
                                        ("c_w", -1.0), ("m_v", float("nan"))])
def test_invalid_parameters_name_the_parameter(name, value):
    kw = dict(m_v=P.m_v, m_u=P.m_u, k_w=P.k_w, c_w=P.c_w, k_t=P.k_t)
    kw[name] = value
    with pytest.raises(ParameterError, match=f"parameter '{name}'"):
        QuarterCarParams(**kw)
