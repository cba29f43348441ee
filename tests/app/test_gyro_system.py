"""The NewtWithGyro variant (ssp/gyro_slot.md): it runs and balances, a foreign FMU with the
slot's connectors replaces the stand-in with only its SSD component changed, the native (C)
stand-in in the slot gives the PythonFMU run's results, and multi-rate runs match single-rate
runs where the slow FMU is smooth.

Tolerances (stated, with their reason):

* stand-in co-simulated vs the stand-alone ``newt_physics.gyro`` integration during standstill
  (all slot inputs 0): 1e-7 rad (both integrate with rtol 1e-9; only the step splitting differs);
* native stand-in vs the PythonFMU stand-in, every recorded signal: 1e-9 of its range (the
  twins' back-to-back tolerance; tests/native/test_gyro_stabilizer_b2b.py finds them equal);
* C double (ode4 at its fixed 5 ms) vs the stand-in (adaptive), at the 5 ms points:
  1e-3 of the peak roll (ode4's local error at 5 ms over a 2 s roll period is far smaller);
* gyro at 5 ms vs 1 ms, at its 5 ms points: 1e-3 of the peak roll with held inputs (k = 0),
  1e-5 with k = 1; between its points the 5 ms run holds its output, so the difference is bounded
  by max|phi_dot| * 4 ms (hold) plus that point tolerance;
* the gyro as a Model Exchange FMU (the double's equations, integrated by the master's CVode at
  rtol 1e-8) stepped at the double's 5 ms vs the FMI 2.0 CS double: the same inputs held over the
  same steps, so only the integration inside a step differs: RK4 at 5 ms against CVode. RK4's
  local error is ~(h lam)^5 / 120 of the fastest mode (the 50 /s gimbal servo: h lam = 0.25,
  8e-6 a step), a mode that decays by exp(-h lam) = 0.78 a step, so its error stays below
  8e-6 / 0.22 < 4e-5 of that mode's amplitude: 1e-4 of each signal's range;
* the ME gyro at the system's step h = 1 ms vs the CS double at its 5 ms: the co-simulation error
  of the gyro's held inputs, first order in its step H. Estimated from the runs at h/2: the
  gyro's part of the change (ME: (h - h/2), the Newt outputs' own change being that of the CS
  runs, which hold 5 ms in both) times (5 ms - 1 ms) / (h - h/2) = 8 predicts the difference;
  bound: twice that (the O(H^2) rest: H * 50 /s = 0.25 < 1) plus the 1e-4 of the scheme above;
  compared at the double's 5 ms points (it holds its outputs between them);
* ME gyro FMI 3.0 vs FMI 2.0: the same model code on both layers, the same master calls: equal;
* RoadProfile and TorqueProfile at 10 ms on the flat road before the pothole (0-14 s): the held
  torque lags by less than 10 ms, so |dv| <= 10 ms * (range of a); suspension outputs within 5 %
  of their range (the torque table has steps, i.e. the torque FMU is not smooth at its knots).
"""
import math
import zipfile

import numpy as np
import pytest

from c_fmus.conftest_helpers import (
    c_fmus,  # noqa: F401 (fixture)
    cs_fmus,  # noqa: F401 (fixture)
    gyro_native,  # noqa: F401 (fixture)
    me_gyro,  # noqa: F401 (fixture)
)
from newt_cosim.ssp import generate as ssp_gen
from newt_cosim.ssp import pack as ssp_pack
from newt_physics import gyro
from orchestrator import simulate
from orchestrator.cli import main as orchestrator_main

GUST = ssp_gen.GYRO_GUST
T_ON, T_OFF = GUST["t_pulse"][0], GUST["t_pulse"][0] + GUST["T_pulse"][0]
M_PULSE = GUST["M_pulse"][0]


@pytest.fixture(scope="module")
def variant(built_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("gyro") / "NewtWithGyro.ssp"
    return ssp_pack.pack_variant_ssp(built_fmus, out)


def _with_gyro(variant, fmu, out):
    """The variant SSP with ``fmu`` as GyroStabilizer: only the component's source differs
    (and the stand-in-only gust binding is dropped; the disturbance comes through M_dist)."""
    with zipfile.ZipFile(variant) as zi, zipfile.ZipFile(out, "w") as zo:
        for item in zi.infolist():
            if item.filename == "SystemStructure.ssd":
                zo.writestr(item.filename, ssp_gen.variant_ssd_text(
                    f"resources/{fmu.name}", stand_in_gust=False))
            elif item.filename not in ("resources/GyroStabilizer.fmu", "resources/gyro_gust.ssv"):
                zo.writestr(item, zi.read(item.filename))
        zo.write(fmu, f"resources/{fmu.name}")
    return out


@pytest.fixture(scope="module")
def native_variant(built_fmus, gyro_native, tmp_path_factory):
    """The same SSP with the native GyroStabilizer twin in the slot (same file name, same SSD
    and gust binding): only the FMU's binary differs."""
    out = tmp_path_factory.mktemp("gyro_native_ssp") / "NewtWithGyroNativeGyro.ssp"
    return ssp_pack.pack_variant_ssp({**built_fmus, ssp_gen.GYRO: gyro_native}, out)


@pytest.fixture(scope="module")
def double_variant(variant, c_fmus, tmp_path_factory):
    """The same SSP with the C double (FMI 2.0 CS) as GyroStabilizer."""
    return _with_gyro(variant, c_fmus["gyro_double"],
                      tmp_path_factory.mktemp("gyro_double") / "NewtWithGyroDouble.ssp")


@pytest.fixture(scope="module")
def double3_variant(variant, cs_fmus, tmp_path_factory):
    """... with the FMI 3.0 CS build of the same double's model."""
    return _with_gyro(variant, cs_fmus["gyro_double3"],
                      tmp_path_factory.mktemp("gyro_double3") / "NewtWithGyroDouble3.ssp")


@pytest.fixture(scope="module")
def me_variants(variant, me_gyro, tmp_path_factory):
    """... with the same model as a Model Exchange FMU: ``{"2.0": ssp, "3.0": ssp}``."""
    return {fmi: _with_gyro(variant, fmu, tmp_path_factory.mktemp(f"gyro_me{fmi[0]}")
                            / f"NewtWithGyroME{fmi[0]}.ssp") for fmi, fmu in me_gyro.items()}


_RUNS = {}


def run(ssp, stop, step=1e-3, **kw):
    key = (str(ssp), stop, step, tuple(sorted((k, str(v)) for k, v in kw.items())))
    if key not in _RUNS:
        _RUNS[key] = simulate(ssp, stop_time=stop, step=step, progress=False, **kw)
    return _RUNS[key]


def pulse(t):
    return M_PULSE if T_ON <= t < T_OFF - 1e-12 else 0.0


def test_variant_runs_and_balances(variant):
    r = run(variant, 10.0)
    assert r.status == "ok"
    phi, t = r["GyroStabilizer.phi"], r.time
    # slot connections: Jacobi sets each input at t_n from the source's output at t_n
    for src, dst in (("RigidLongitudinal.v", "v"), ("RigidLongitudinal.a", "a"),
                     ("QuarterCar.y_v", "y_v"), ("QuarterCar.z_v", "z_v")):
        np.testing.assert_array_equal(r[f"GyroStabilizer.{dst}"][1:], r[src][:-1])
    assert r.manifest["parameters"]["GyroStabilizer.M_pulse"]["value"] == M_PULSE
    peak = np.abs(phi).max()
    t_peak = t[np.argmax(np.abs(phi))]
    assert T_ON < t_peak < T_OFF + 1.0 and peak > math.radians(0.5)   # the gust tilts it
    assert peak < math.radians(5.0)                                    # ... and it is caught
    calm = (t > 4.5) & (t <= 5.0)                                      # end of standstill
    assert np.abs(phi[calm]).max() < 0.2 * peak
    # by then the fast modes have died out: the roll decays with the slowest closed-loop
    # eigenvalue of the linearised stand-in (gimbal return)
    slowest = max(gyro.closed_loop_eigenvalues(gyro.gyro_parameters()).real)
    i0, i1 = int(round(4.5 / 1e-3)), int(round(5.0 / 1e-3))
    rate = math.log(abs(phi[i1] / phi[i0])) / 0.5
    assert rate == pytest.approx(slowest, rel=0.05)
    assert np.abs(phi[t > 5.0]).max() < 0.5 * peak     # driving away does not tip it either
    assert np.all(r["GyroStabilizer.mode"] == 1)


def test_stand_in_in_the_system_matches_the_stand_alone_model(variant):
    """During standstill the slot inputs are 0: the co-simulated roll must be the physics
    package's own integration of the gust (parameters, binding and plumbing all right)."""
    r = run(variant, 10.0)
    still = r.time <= 5.0
    for name in ("y_v", "z_v", "a", "v"):
        assert np.abs(r[f"GyroStabilizer.{name}"][still]).max() < 1e-12
    p = gyro.gyro_parameters()
    u = gyro.GyroInputs(0.0, 0.0, 0.0, 0.0, True)
    x, h, t = gyro.GyroState(0.0), None, 0.0
    for t_check in (1.1, 1.33, 2.0, 3.0, 5.0):
        pulse = gyro.Pulse(M_PULSE, T_ON, T_OFF - T_ON)
        x, h = gyro.advance_interval(x, u, t, t_check - t, p, pulse, h)
        t = t_check
        i = int(round(t_check / 1e-3))
        assert r["GyroStabilizer.phi"][i] == pytest.approx(x.phi, abs=1e-7)
        assert r["GyroStabilizer.delta"][i] == pytest.approx(x.delta, abs=1e-7)


def test_gyro_is_a_pure_sink_the_default_system_is_unchanged(variant, built_fmus, tmp_path):
    """One-way coupling: the Newt outputs with the gyro equal those of the default SSP."""
    default = ssp_pack.pack_ssp(built_fmus, tmp_path / "Newt.ssp")
    a = run(default, 10.0)
    b = run(variant, 10.0)
    for name in ("RigidLongitudinal.v", "RigidLongitudinal.x", "QuarterCar.y_v",
                 "FrontKinematics.F_v", "QuarterCar.N_t"):
        np.testing.assert_array_equal(a[name], b[name])


def test_native_stand_in_gives_the_pythonfmu_run(variant, native_variant, gyro_native):
    """The native twin in the gyro slot under our master: every recorded signal (the gyro's
    outputs and inputs, the Newt components') as with the PythonFMU stand-in."""
    from fmpy import read_model_description

    a, b = run(variant, 10.0), run(native_variant, 10.0)
    assert b.status == "ok"
    native_guid = read_model_description(str(gyro_native)).guid
    assert b.manifest["fmus"]["GyroStabilizer"]["guid"] == native_guid   # the C twin ran
    assert a.manifest["fmus"]["GyroStabilizer"]["guid"] != native_guid
    assert list(a.names) == list(b.names)
    gyro_names = [n for n in a.names if n.startswith("GyroStabilizer.")]
    assert {"GyroStabilizer.phi", "GyroStabilizer.M_pitch", "GyroStabilizer.mode"} <= \
        set(gyro_names)
    np.testing.assert_array_equal(np.asarray(a.time), np.asarray(b.time))
    worst = (0.0, "")
    for name in a.names:
        x, y = np.asarray(a[name], dtype=float), np.asarray(b[name], dtype=float)
        span = float(np.ptp(x)) or max(1.0, float(np.max(np.abs(x))))
        rel = float(np.max(np.abs(x - y))) / span
        worst = max(worst, (rel, name))
        assert rel <= 1e-9, f"{name}: native gyro run differs by {rel:.3g} of its range"
    print(f"\nNewtWithGyro, native vs PythonFMU stand-in: worst {worst[0]:.2e} of range "
          f"({worst[1]}) over {len(a.names)} signals")


def test_foreign_double_replaces_the_stand_in(variant, double_variant):
    d = run(double_variant, 6.0, inputs={"GyroStabilizer.M_dist": pulse})
    s = run(variant, 6.0)
    cs = d.manifest["settings"]["communication_steps"]["GyroStabilizer"]
    assert cs == {"step": 0.005, "multiple": 5, "source": "fmu-fixed-step"}
    assert d.manifest["fmus"]["GyroStabilizer"]["file"] == "gyro_double.fmu"
    phi_d, phi_s = d["GyroStabilizer.phi"], s["GyroStabilizer.phi"]
    assert set((np.flatnonzero(np.diff(phi_d)) + 1) % 5) == {0}     # stepped at 5 ms only
    peak = np.abs(phi_s).max()
    assert np.abs(phi_d[::5] - phi_s[::5]).max() < 1e-3 * peak
    assert np.all(d["GyroStabilizer.mode"] == 1) and np.all(d["GyroStabilizer.enable"] == 1)


def test_fmi3_cs_gyro_runs_in_the_slot_as_its_fmi2_twin(double_variant, double3_variant):
    """The FMI 3.0 CS gyro (same model code on the FMI 3.0 layer) in NewtWithGyro: multi-rate
    at its fixed 5 ms, stepped by the Python loop (no FMI 2.0 C entry points), gives the FMI
    2.0 double's run (C kernel) exactly: the two master paths are the same operations."""
    kw = dict(inputs={"GyroStabilizer.M_dist": pulse})
    d2, d3 = run(double_variant, 6.0, **kw), run(double3_variant, 6.0, **kw)
    assert d3.manifest["fmus"]["GyroStabilizer"]["kind"] == "fmi3-cs"
    assert d3.manifest["settings"]["communication_steps"]["GyroStabilizer"]["multiple"] == 5
    assert d3.manifest["settings"]["step_kernel"].startswith("python")
    assert d2.names == d3.names
    np.testing.assert_array_equal(d3.data, d2.data)
    assert np.abs(d3["GyroStabilizer.phi"]).max() > math.radians(0.5)   # the pulse tilts it


def test_fmi3_cs_gyro_isolated_as_the_slot_recommends_gives_the_same_bits(double3_variant):
    """The gyro slot recommends isolating a foreign gyro: the FMI 3.0 CS gyro in a child
    process (orchestrator.isolation) gives the in-process run bit for bit, multi-rate and with
    its input function."""
    kw = dict(inputs={"GyroStabilizer.M_dist": pulse})
    a = run(double3_variant, 6.0, **kw)
    b = run(double3_variant, 6.0, isolate=["GyroStabilizer"], **kw)
    assert b.manifest["settings"]["isolated"] == {"GyroStabilizer": None}
    assert b.manifest["fmus"]["GyroStabilizer"]["kind"] == "fmi3-cs"
    assert a.names == b.names and len(a.time) == 6001
    assert a.time.tobytes() == b.time.tobytes() and a.data.tobytes() == b.data.tobytes()


GYRO_OUTPUTS = ("phi", "phi_dot", "delta", "delta_dot", "M_roll", "T_gimbal", "M_pitch", "M_yaw",
                "dN_f_gyro")
ME_KW = dict(inputs={"GyroStabilizer.M_dist": pulse}, integrator_tolerance=1e-8)


def _at_5ms(r, name, step):
    """``name`` at the double's 5 ms communication points of a run at ``step``."""
    return np.asarray(r[f"GyroStabilizer.{name}"], dtype=float)[::int(round(0.005 / step))]


@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
def test_me_gyro_on_the_double_s_grid_gives_the_cs_double(double_variant, me_variants, fmi):
    """Stepped at 5 ms like the CS double, the ME gyro sees the same held inputs: only RK4 at
    5 ms against CVode inside the steps differs."""
    d = run(double_variant, 6.0, inputs=ME_KW["inputs"])
    m = run(me_variants[fmi], 6.0, component_steps={"GyroStabilizer": 0.005}, **ME_KW)
    assert m.status == "ok"
    assert m.manifest["model_exchange"]["GyroStabilizer"]["kind"] == f"fmi{fmi[0]}-me"
    assert m.manifest["settings"]["communication_steps"]["GyroStabilizer"]["multiple"] == 5
    np.testing.assert_array_equal(np.asarray(m.time), np.asarray(d.time))
    worst = (0.0, "")
    for name in GYRO_OUTPUTS:
        x, y = np.asarray(d[f"GyroStabilizer.{name}"]), np.asarray(m[f"GyroStabilizer.{name}"])
        rel = float(np.abs(x - y).max() / np.ptp(x))
        worst = max(worst, (rel, name))
        assert rel < 1e-4, f"{name}: ME (FMI {fmi}) at 5 ms differs by {rel:.3g} of its range"
    np.testing.assert_array_equal(m["GyroStabilizer.mode"], d["GyroStabilizer.mode"])
    assert np.abs(d["GyroStabilizer.phi"]).max() > math.radians(0.5)   # the pulse tilts it
    print(f"\nME gyro (FMI {fmi}) at 5 ms vs FMI 2.0 CS double: worst {worst[0]:.2e} of range "
          f"({worst[1]})")


@pytest.mark.long  # the default tier: every shape in the slot (test_check_slot.py), the FMI 3.0
# CS and the ME gyros against the CS double (above)
def test_gyro_in_each_shape_agrees_within_the_cosimulation_error(double_variant,
                                                                  double3_variant, me_variants):
    """NewtWithGyro with the gyro as FMI 2.0 CS, FMI 3.0 CS, FMI 2.0 ME, FMI 3.0 ME at the
    system's 1 ms: each agrees with the FMI 2.0 CS run within the co-simulation error estimated
    from the runs at half the step (module docstring)."""
    h = 1e-3
    shapes = {"fmi2-cs": double_variant, "fmi3-cs": double3_variant,
              "fmi2-me": me_variants["2.0"], "fmi3-me": me_variants["3.0"]}
    runs = {s: run(ssp, 6.0, **ME_KW) for s, ssp in shapes.items()}
    half = {s: run(shapes[s], 6.0, step=h / 2, **ME_KW) for s in ("fmi2-cs", "fmi2-me")}
    ref = runs["fmi2-cs"]
    for s, r in runs.items():
        assert r.status == "ok", s
        np.testing.assert_array_equal(np.asarray(r.time), np.asarray(ref.time))
        np.testing.assert_array_equal(r["GyroStabilizer.mode"], ref["GyroStabilizer.mode"])
    np.testing.assert_array_equal(runs["fmi3-me"].data, runs["fmi2-me"].data)
    report = []
    for name in GYRO_OUTPUTS:
        cs, me = _at_5ms(ref, name, h), _at_5ms(runs["fmi2-me"], name, h)
        cs_h, me_h = _at_5ms(half["fmi2-cs"], name, h / 2), _at_5ms(half["fmi2-me"], name, h / 2)
        span = float(np.ptp(cs))
        gyro_part = (me - me_h) - (cs - cs_h)         # the ME gyro's hold, h -> h/2
        estimate = float(np.abs(gyro_part).max()) * (0.005 - h) / (h - h / 2)
        bound = 2.0 * estimate + 1e-4 * span
        for s in shapes:
            diff = float(np.abs(_at_5ms(runs[s], name, h) - cs).max())
            assert diff <= bound, (f"{name}: gyro as {s} differs from the FMI 2.0 CS run by "
                                   f"{diff / span:.3g} of its range, bound {bound / span:.3g}")
            report.append(f"{name:10s} {s}: {diff / span:.2e} of range (bound "
                          f"{bound / span:.2e}, estimate {estimate / span:.2e})")
        # the estimate is of the size of the difference it explains (not vacuous)
        assert float(np.abs(me - cs).max()) > 0.25 * estimate, name
    print("\nNewtWithGyro, gyro shapes vs FMI 2.0 CS at the 5 ms points:\n" + "\n".join(report))


def test_cli_runs_the_foreign_double_variant(double_variant, tmp_path):
    code = orchestrator_main(["run", str(double_variant), "--step", "0.001", "--stop-time", "0.5",
                              "--out", str(tmp_path / "run"), "--quiet"])
    assert code == 0 and (tmp_path / "run" / "results.csv").is_file()


@pytest.mark.parametrize("algorithm,k,tol", [("jacobi", 0, 1e-3), ("gauss-seidel", 1, 1e-5)])
def test_multirate_gyro_matches_single_rate(variant, algorithm, k, tol):
    a = run(variant, 6.0, algorithm=algorithm, extrapolation=k)
    b = run(variant, 6.0, algorithm=algorithm, extrapolation=k,
            component_steps={"GyroStabilizer": 0.005})
    assert b.manifest["settings"]["step_multiples"]["GyroStabilizer"] == 5
    pa, pb = a["GyroStabilizer.phi"], b["GyroStabilizer.phi"]
    peak = np.abs(pa).max()
    point = np.abs(pa[::5] - pb[::5]).max()
    assert point < tol * peak
    hold = 0.004 * np.abs(a["GyroStabilizer.phi_dot"]).max()
    assert np.abs(pa - pb).max() <= hold + tol * peak


def test_multirate_road_and_torque_match_single_rate_on_the_flat_part(variant):
    steps = {"RoadProfile": 0.01, "TorqueProfile": 0.01}
    a = run(variant, 14.0)               # the pothole starts at 14.7 s
    b = run(variant, 14.0, component_steps=steps)
    assert b.manifest["settings"]["step_multiples"]["TorqueProfile"] == 10
    np.testing.assert_array_equal(a["RoadProfile.y_g"], b["RoadProfile.y_g"])   # flat: 0
    dv = np.abs(a["RigidLongitudinal.v"] - b["RigidLongitudinal.v"]).max()
    assert dv <= 0.01 * np.ptp(a["RigidLongitudinal.a"])
    for name in ("QuarterCar.y_v", "QuarterCar.N_t", "FrontKinematics.F_v"):
        assert np.abs(a[name] - b[name]).max() < 0.05 * np.ptp(a[name]), name
