"""Road profiles: geometry, slopes, ISO 8608 spectrum and reproducibility, tables, rigid-wheel
envelope."""

import math

import numpy as np
import pytest

from newt_physics.errors import ParameterError
from newt_physics.road import (
    ISO8608,
    ISO8608_GD_N0,
    PROFILE_PARAMETERS,
    Bump,
    Flat,
    Pothole,
    RigidWheelEnvelope,
    SineSweep,
    Table,
    Washboard,
    make_profile,
    profile_parameters,
    read_table_csv,
)

R_T = 0.3157  # rolling radius, Table 5.1

PROFILES = [
    Flat(),
    Bump(2.0, 0.6, 0.04),
    Pothole(1.0, 0.5, 0.05),
    Washboard(0.5, 3.0, 0.01, 0.4),
    SineSweep(0.0, 20.0, 0.01, 5.0, 0.5),
    ISO8608("C", 30.0, seed=3),
    Table([0.0, 1.0, 2.0, 4.0], [0.0, 0.02, -0.01, 0.0]),
]


@pytest.mark.parametrize("prof", PROFILES, ids=repr)
def test_scalar_and_vector_paths_agree(prof):
    x = np.linspace(-1.0, 35.0, 3001)
    np.testing.assert_allclose(prof(x), [prof(float(v)) for v in x], atol=1e-15)
    np.testing.assert_allclose(prof.slope(x), [prof.slope(float(v)) for v in x], atol=1e-12)
    assert isinstance(prof(1.3), float) and isinstance(prof.slope(1.3), float)


@pytest.mark.parametrize("prof", [p for p in PROFILES if not isinstance(p, Pothole)], ids=repr)
def test_slope_is_derivative(prof):
    x = np.linspace(-1.0, 35.0, 2001) + 1e-4  # off the table knots
    h = 1e-7
    fd = (prof(x + h) - prof(x - h)) / (2 * h)
    ok = np.abs(prof.slope(x) - fd) < 1e-5 * (1 + np.abs(fd))
    assert ok.mean() > 0.995  # all but points straddling a kink


def test_pothole_geometry():
    p = Pothole(x_start=10.0, length=0.5, depth=0.05)  # thesis sec. 6.2
    assert p(9.999) == 0.0 and p(10.0) == -0.05 and p(10.499) == -0.05 and p(10.5) == 0.0
    x = np.linspace(9, 12, 30001)
    inside = (x >= 10.0) & (x < 10.5)
    np.testing.assert_array_equal(p(x), np.where(inside, -0.05, 0.0))
    assert inside.sum() * (x[1] - x[0]) == pytest.approx(0.5, abs=2e-4)
    assert np.all(p.slope(x) == 0.0)


def test_bump_geometry():
    b = Bump(1.0, 0.4, 0.03)
    assert b(1.2) == pytest.approx(0.03) and b(1.0) == 0.0
    assert b(1.4) == pytest.approx(0.0, abs=1e-15)
    x = np.linspace(0.0, 2.0, 4001)
    assert b(x).max() == pytest.approx(0.03) and b(x).min() == 0.0
    assert np.trapezoid(b(x), x) == pytest.approx(0.5 * 0.03 * 0.4, rel=1e-6)  # mean height h/2


def test_washboard_is_continuous_whole_waves():
    w = Washboard(0.0, 2.1, 0.01, 0.5)
    assert w.n_waves == 4 and w.x_end == pytest.approx(2.0)
    x = np.linspace(-0.5, 2.5, 30001)
    assert np.abs(np.diff(w(x))).max() < 2 * math.pi * 0.01 / 0.5 * (x[1] - x[0]) * 1.01


def test_sine_sweep_wavelengths():
    s = SineSweep(x_start=5.0, length=50.0, amplitude=0.02, wavelength=10.0, wavelength_end=1.0)
    assert s.frequency(5.0) == pytest.approx(0.1) and s.frequency(55.0) == pytest.approx(1.0)
    x = np.linspace(5.0, 55.0, 500001)
    y = s(x)
    assert np.abs(y).max() == pytest.approx(0.02, rel=1e-4)
    # zero crossings: local half-wavelength 1/(2 n(x)) with n linear in x (linear sweep)
    zc = x[1:][np.sign(y[1:]) != np.sign(y[:-1])]
    zc = zc[(zc > 5.01) & (zc < 54.9)]
    mid = 0.5 * (zc[1:] + zc[:-1])
    np.testing.assert_allclose(np.diff(zc), 0.5 / s.frequency(mid), rtol=2e-3)
    assert s(4.9) == 0.0 and s(55.1) == 0.0
    with pytest.raises(ParameterError, match="'wavelength_end'"):
        SineSweep(0.0, 10.0, 0.01, 1.0, 2.0)


def test_iso8608_reproducible_by_seed():
    a, b, c = ISO8608("B", 50.0, seed=7), ISO8608("B", 50.0, seed=7), ISO8608("B", 50.0, seed=8)
    x = np.linspace(0, 50, 5001)
    np.testing.assert_array_equal(a(x), b(x))
    assert np.abs(a(x) - c(x)).max() > 1e-3


@pytest.mark.parametrize("iso_class", ["A", "C", "E"])
def test_iso8608_spectrum_level_and_slope(iso_class):
    L = 1000.0
    road = ISO8608(iso_class, L, seed=11, dx=0.05)
    raw = road.raw[:-1]
    N = len(raw)
    # one-sided displacement PSD from the periodogram, G(n_k) = 2 |Y_k|^2 dx / N
    Y = np.fft.rfft(raw)
    n = np.fft.rfftfreq(N, road.dx)
    G = 2.0 * np.abs(Y) ** 2 * road.dx / N
    band = (n > 0.02) & (n < 2.0)
    slope, intercept = np.polyfit(np.log10(n[band] / 0.1), np.log10(G[band]), 1)
    assert slope == pytest.approx(-2.0, abs=0.05)  # w = 2
    # Gd(n0) of the class
    assert 10 ** intercept == pytest.approx(ISO8608_GD_N0[iso_class], rel=0.1)
    # variance = integral of the PSD over the generated band
    var = ISO8608_GD_N0[iso_class] * 0.1 ** 2 * (1 / road.n_min - 1 / road.n_max)
    assert raw.var() == pytest.approx(var, rel=0.05)
    # the taper brings both ends to zero
    assert road(road.extent[0]) == 0.0 and abs(road(road.extent[1])) < 1e-12


def test_iso8608_class_ratio():
    assert ISO8608_GD_N0["A"] == 16e-6 and ISO8608_GD_N0["H"] == pytest.approx(16e-6 * 4 ** 7)
    a, d = ISO8608("A", 200.0, seed=1), ISO8608("D", 200.0, seed=1)
    assert d.raw.std() / a.raw.std() == pytest.approx(8.0, rel=1e-9)  # 4^3 in PSD -> 8 in amplitude
    with pytest.raises(ParameterError, match="'iso_class'"):
        ISO8608("Z", 10.0)


# --- tables -----------------------------------------------------------------------------------

def test_table_interpolation_and_extrapolation():
    t = Table([0.0, 1.0, 3.0], [0.0, 0.01, -0.01])
    assert t(0.5) == pytest.approx(0.005) and t(2.0) == pytest.approx(0.0)
    assert t(-5.0) == 0.0 and t(10.0) == -0.01
    assert t.slope(0.5) == pytest.approx(0.01) and t.slope(2.0) == pytest.approx(-0.01)
    assert t.slope(5.0) == 0.0


def _write(tmp_path, text, name="road.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_read_table_csv_ok(tmp_path):
    p = _write(tmp_path, "x, y_g, note\n0,0,a\n1,0.01,b\n2,0,c\n")
    t = read_table_csv(p)
    assert t(1.0) == pytest.approx(0.01) and t(0.5) == pytest.approx(0.005)


@pytest.mark.parametrize("text,match", [
    ("x,z\n0,0\n", "no column 'y_g'"),
    ("x,y_g\n0,0\n1,nan\n", "row 3, column 'y_g'"),
    ("x,y_g\n0,0\n1,abc\n", "row 3, column 'y_g'"),
    ("x,y_g\n0,0\n2,0\n1,0\n", "row 4"),
    ("x,y_g\n0,0\n0,0.01\n", "row 3"),
    ("x,y_g\n", "no data rows"),
])
def test_read_table_csv_errors_name_file_and_row(tmp_path, text, match):
    p = _write(tmp_path, text)
    with pytest.raises(ParameterError, match=match) as e:
        read_table_csv(p)
    assert str(p) in str(e.value)


def test_table_validation():
    with pytest.raises(ParameterError, match="'x'"):
        Table([0.0, 0.0], [0.0, 1.0])
    with pytest.raises(ParameterError, match="'y_g'"):
        Table([0.0, 1.0], [0.0, float("nan")])


# --- rigid wheel envelope ---------------------------------------------------------------------

def test_envelope_never_below_profile():
    for prof in (Pothole(1.0, 0.5, 0.05), Bump(1.0, 0.6, 0.04), Washboard(0.5, 2.0, 0.01, 0.3),
                 ISO8608("D", 20.0, seed=2)):
        env = RigidWheelEnvelope(prof, R_T)
        assert np.all(env.ys >= prof(env.xs) - 1e-15)


def test_envelope_pothole_circle_geometry():
    x0, L, d = 1.0, 0.5, 0.05  # thesis pothole
    env = RigidWheelEnvelope(Pothole(x0, L, d), R_T)
    # horizontal travel until the wheel touches the bottom
    s_star = math.sqrt(R_T ** 2 - (R_T - d) ** 2)
    assert 2 * s_star < L  # so the wheel reaches the bottom
    tol = 1e-12  # the corners are exact; between grid points the table interpolates linearly
    # entering: the wheel pivots on the leading edge x0: y = sqrt(r^2 - (x - x0)^2) - r
    x = np.linspace(x0 + 0.01, x0 + s_star - 0.01, 50)
    xs = env.xs[(env.xs > x0) & (env.xs < x0 + s_star)]
    np.testing.assert_allclose(env(xs), np.sqrt(R_T ** 2 - (xs - x0) ** 2) - R_T, atol=tol)
    np.testing.assert_allclose(env(x), np.sqrt(R_T ** 2 - (x - x0) ** 2) - R_T, atol=2e-6)
    # leaving: the wheel climbs on the trailing edge x0 + L
    x = np.linspace(x0 + L - s_star + 0.01, x0 + L - 0.01, 50)
    np.testing.assert_allclose(env(x), np.sqrt(R_T ** 2 - (x0 + L - x) ** 2) - R_T, atol=2e-6)
    assert env(x0 + L / 2) == pytest.approx(-d)
    assert env(x0 - 0.01) == 0.0 and env(x0 + L + 0.01) == 0.0
    # a short hole the wheel bridges: lowest point sqrt(r^2 - (L/2)^2) - r, shallower than the hole
    short = RigidWheelEnvelope(Pothole(x0, 0.2, d), R_T)
    xg = short.xs[(short.xs > x0) & (short.xs < x0 + 0.2)]
    exact = np.maximum(np.sqrt(R_T ** 2 - (xg - x0) ** 2),
                       np.sqrt(R_T ** 2 - (xg - x0 - 0.2) ** 2)) - R_T
    np.testing.assert_allclose(short(xg), exact, atol=1e-12)  # resting on both corners
    lowest = math.sqrt(R_T ** 2 - 0.1 ** 2) - R_T
    # V-shaped minimum between grid points
    assert lowest - 1e-12 <= short.ys.min() <= lowest + short.dx
    assert short.ys.min() > -d


def test_envelope_bump_top_and_flat():
    # curvature radius at the top of the cosine bump L^2/(2 pi^2 h) > r: the wheel touches the top
    b = Bump(1.0, 1.0, 0.02)
    assert 1.0 / (2 * math.pi ** 2 * 0.02) > R_T
    env = RigidWheelEnvelope(b, R_T)
    assert env.ys.max() == pytest.approx(0.02, abs=1e-6)  # crest sampled on the dx grid
    assert env(1.5) == pytest.approx(0.02, abs=1e-6)
    flat = RigidWheelEnvelope(Flat(), R_T)
    assert flat(3.0) == 0.0 and flat.slope(3.0) == 0.0


# --- factory ----------------------------------------------------------------------------------

def test_make_profile_kinds(tmp_path):
    p = _write(tmp_path, "x,y_g\n0,0\n1,0.01\n")
    built = {
        "flat": make_profile("flat"),
        "bump": make_profile("bump", x_start=1.0, length=0.5, height=0.02),
        "pothole": make_profile("Pothole", x_start=1.0, length=0.5, depth=0.05),
        "washboard": make_profile("washboard", x_start=0.0, length=2.0, amplitude=0.01,
                                  wavelength=0.5),
        "sine_sweep": make_profile("sine_sweep", x_start=0.0, length=10.0, amplitude=0.01,
                                   wavelength=2.0, wavelength_end=0.5),
        "iso8608": make_profile("iso8608", x_start=0.0, length=20.0, iso_class="b", seed=1),
        "table": make_profile("table", table_file=str(p)),
    }
    assert set(built) == set(PROFILE_PARAMETERS)
    assert built["pothole"](1.2) == -0.05 and built["table"](0.5) == pytest.approx(0.005)
    env = make_profile("pothole", x_start=1.0, length=0.5, depth=0.05, envelope_radius=R_T)
    assert isinstance(env, RigidWheelEnvelope) and env(1.25) == pytest.approx(-0.05)
    assert "envelope_radius" in profile_parameters("bump")


def test_make_profile_errors():
    with pytest.raises(ParameterError, match="'kind'"):
        make_profile("speed_bump")
    with pytest.raises(ParameterError, match="'depth'"):
        make_profile("bump", depth=0.05)
    with pytest.raises(ParameterError, match="'table_file'"):
        make_profile("table")
    with pytest.raises(ParameterError, match="'length'"):
        make_profile("pothole", length=-0.5)
    with pytest.raises(ParameterError, match="'envelope_radius'"):
        make_profile("flat", envelope_radius=-1.0)
    with pytest.raises(ParameterError, match="'table_file'"):
        make_profile("table", table_file="/nonexistent/road.csv")


# --- ADAMS/COSIN sine_sweep: both sweep types, amplitude from start to end --------------------

def _sweeps():
    kw = dict(x_start=2.0, length=40.0, amplitude=0.01, wavelength=8.0, wavelength_end=0.8)
    return {(t, r): SineSweep(**kw, amplitude_ratio=r, sweep_type=t)
            for t in (0, 1) for r in (1.0, 0.3)}


@pytest.mark.parametrize("key", list(_sweeps()))
def test_sine_sweep_wavelength_and_amplitude_at_start_and_end(key):
    s = _sweeps()[key]
    for x, wl, amp in ((2.0, 8.0, 0.01), (42.0, 0.8, 0.01 * key[1])):
        assert 1.0 / s.frequency(x) == pytest.approx(wl, rel=1e-12)
        assert s.amplitude_at(x) == pytest.approx(amp, rel=1e-12)
    # the local frequency is the phase's derivative / 2 pi (central differences)
    x = np.linspace(2.5, 41.5, 40)
    h = 1e-5
    dphase = (s._phase(x + h - 2.0) - s._phase(x - h - 2.0)) / (2 * h)
    np.testing.assert_allclose(dphase / (2 * math.pi), s.frequency(x), rtol=1e-7)


def test_log_sweep_constant_wavelength_ratio_per_cycle():
    """ADAMS sweep_type 1: each cycle's length (between upward zero crossings) is the last's
    times one constant factor, exp(-d) with d = (wavelength - wavelength_end) / length."""
    s = _sweeps()[1, 1.0]
    # upward crossings where the phase is 2 pi k: invert the phase exactly
    k = np.arange(1, int(s._phase(40.0) / (2 * math.pi)))
    xk = 2.0 + s.wavelength / s.d * (1.0 - np.exp(-k * s.d))
    np.testing.assert_allclose(s._phase(xk - 2.0), 2 * math.pi * k, rtol=1e-12)
    cycles = np.diff(xk)
    np.testing.assert_allclose(cycles[1:] / cycles[:-1], s.ratio_per_cycle, rtol=1e-12)
    # and from the road itself: its upward zero crossings found by bisection of y
    from scipy.optimize import brentq

    up = np.array([brentq(s, a - 0.3 * c, a + 0.3 * c, xtol=1e-13)
                   for a, c in zip(xk[1:9], cycles[:8], strict=True)])
    np.testing.assert_allclose(np.diff(up)[1:] / np.diff(up)[:-1], s.ratio_per_cycle, rtol=1e-9)
    assert s.ratio_per_cycle == pytest.approx(math.exp(-(8.0 - 0.8) / 40.0), rel=1e-15)


@pytest.mark.parametrize("key", list(_sweeps()))
def test_sine_sweep_continuous_and_slope_is_the_derivative(key):
    s = _sweeps()[key]
    x = np.linspace(2.0 + 1e-6, 42.0 - 1e-6, 200001)
    y = s(x)
    dx = x[1] - x[0]
    # continuity: no jump larger than the steepest slope allows
    slope_max = 2 * math.pi * 0.01 / 0.8 * 1.01 + 0.01 / 40.0
    assert np.abs(np.diff(y)).max() <= slope_max * dx
    # slope = dy/dx by central differences (array and scalar paths)
    h = 1e-6
    xs = np.linspace(2.1, 41.9, 397)
    fd = (s(xs + h) - s(xs - h)) / (2 * h)
    np.testing.assert_allclose(s.slope(xs), fd, rtol=1e-5, atol=1e-9)
    assert [s.slope(float(v)) for v in xs[:5]] == pytest.approx(list(s.slope(xs[:5])), rel=1e-12)
    assert [s(float(v)) for v in xs[:5]] == pytest.approx(list(s(xs[:5])), rel=1e-12, abs=1e-18)
    # starts at 0 (phase 0), and is 0 outside
    assert s(2.0) == 0.0 and s(1.9) == 0.0 and s(42.1) == 0.0 and s.slope(1.0) == 0.0


def test_sine_sweep_defaults_are_the_linear_constant_amplitude_road():
    """amplitude_ratio = 1, sweep_type = 0 give exactly the road of before (the formula of the
    linear sweep written out here)."""
    s = SineSweep(0.0, 30.0, 0.02, 6.0, 0.5)
    x = np.linspace(0.01, 29.99, 1001)
    n0, n1 = 1 / 6.0, 1 / 0.5
    ph = 2 * math.pi * (n0 * x + (n1 - n0) * x * x / (2 * 30.0))
    assert np.array_equal(s(x), 0.02 * np.sin(ph))
    assert np.array_equal(s.slope(x), 0.02 * 2 * math.pi * (n0 + (n1 - n0) * x / 30.0)
                          * np.cos(ph))
    equal = SineSweep(0.0, 30.0, 0.02, 2.0, 2.0, sweep_type="log")  # d = 0: a plain sine
    np.testing.assert_allclose(equal(x), 0.02 * np.sin(2 * math.pi * x / 2.0), atol=1e-15)


@pytest.mark.parametrize("kw, match", [
    (dict(sweep_type=2), "'sweep_type' = 2 is invalid: must be 0 \\(linear\\) or 1"),
    (dict(sweep_type="cubic"), "'sweep_type' = 'cubic'"),
    (dict(sweep_type=True), "'sweep_type' = True"),
    (dict(amplitude_ratio=-0.1), "'amplitude_ratio' = -0.1 is invalid: must be >= 0"),
    (dict(amplitude_ratio=math.nan), "'amplitude_ratio' = nan is invalid: must be finite"),
])
def test_sine_sweep_bad_parameters(kw, match):
    with pytest.raises(ParameterError, match=match):
        make_profile("sine_sweep", **kw)
