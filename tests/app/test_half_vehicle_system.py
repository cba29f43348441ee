"""The NewtHalfVehicle SSP: run by our master and by libcosim with the same results;
static, acceleration, cruise and braking tyre loads equal the rigid model's; the rear wheel meets
the pothole a wheelbase later; the ADAMS-mass parameter set gives Table 7.1's standstill loads.

Tolerances: phase means within 0.5 % of the rigid model (the acceptance figure; the physics is
exact in steady state, the margin covers the transients left in the windows); libcosim within
1e-8 of each signal's range (both are Jacobi with inputs held, as test_ssp_portability).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from newt_cosim import scenario
from newt_cosim.ssp import half as ssp_half
from newt_physics.parameters import parameter_set
from orchestrator import simulate

H, T_END = 1e-3, 24.0  # standstill, acceleration, cruise with the pothole (14.7 s), braking
SIGNALS = ["HalfVehicleBody.N_f", "HalfVehicleBody.N_r", "HalfVehicleBody.theta",
           "HalfVehicleBody.wheel_travel_f", "HalfVehicleBody.y_s", "FrontKinematics.F_u",
           "RoadProfileRear.y_g", "RigidLongitudinal.x"]


@pytest.fixture(scope="module")
def archive(built_fmus, tmp_path_factory):
    return ssp_half.pack(built_fmus, tmp_path_factory.mktemp("half") / "NewtHalfVehicle.ssp")


@pytest.fixture(scope="module")
def ours(archive):
    return simulate(archive, stop_time=T_END, step=H, algorithm="jacobi", extrapolation=0,
                    progress=False)


def _window(res, a, b):
    t = res.time
    return (t > a) & (t < b)


def test_static_loads_are_the_rigid_models(ours):
    m = _window(ours, 1.0, 4.9)
    assert np.all(np.abs(ours["HalfVehicleBody.N_f"][m] - 1355.0) < 0.05)
    assert np.all(np.abs(ours["HalfVehicleBody.N_r"][m] - 1749.9) < 0.05)


@pytest.mark.parametrize("phase", ["acceleration", "constant speed", "deceleration"])
def test_phase_loads_match_the_rigid_model(ours, phase):
    a, b = scenario.DEFAULT.phases[phase]
    m = _window(ours, a + 1.0, b - 0.3)
    if phase == "constant speed":  # leave the pothole out
        t_hole = scenario.DEFAULT.pothole_time
        m &= np.abs(ours.time - t_hole) > 1.0
    for axle in ("f", "r"):
        co = ours[f"HalfVehicleBody.N_{axle}"][m].mean()
        rigid = ours[f"RigidLongitudinal.N_{axle}"][m].mean()
        assert co == pytest.approx(rigid, rel=5e-3), (phase, axle)


def test_pitch_sign_and_rear_road_delay(ours):
    acc = scenario.DEFAULT.phases["acceleration"]
    brk = scenario.DEFAULT.phases["deceleration"]
    th = ours["HalfVehicleBody.theta"]
    assert th[_window(ours, acc[0] + 1, acc[1] - 0.3)].mean() > 0.0  # nose up
    assert th[_window(ours, brk[0] + 1, brk[1] - 0.3)].mean() < 0.0  # nose down
    t = ours.time
    t_f = t[ours["RoadProfile.y_g"] < 0.0][0]
    t_r = t[ours["RoadProfileRear.y_g"] < 0.0][0]
    v = 100 / 3.6
    assert t_r - t_f == pytest.approx(parameter_set("half-vehicle")["b"] / v, abs=2e-3)
    # unilateral tyres: the loads never pull, both wheels leave the ground in the hole
    assert ours["HalfVehicleBody.N_f"].min() == 0.0
    assert ours["HalfVehicleBody.N_r"].min() == 0.0


def _libcosim_run(ssp, stop, step, signals):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.FATAL)
    ex = CosimExecution.from_ssp_file(str(ssp), step_size=int(round(step * 1e9)))
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    refs = {c: {v.name.decode(): v.reference for v in ex.slave_variables(i)}
            for c, i in idx.items()}
    n = int(round(stop / step))
    series = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(series)
    for s in signals:
        c, v = s.split(".")
        series.start_time_series(idx[c], refs[c][v], CosimVariableType.REAL)
    assert ex.simulate_until(int(round(stop * 1e9)))
    out, times = {}, None
    for s in signals:
        c, v = s.split(".")
        t, _, values = series.time_series_real_samples(idx[c], refs[c][v], from_step=0,
                                                      sample_count=n + 1)
        out[s], times = np.asarray(values), np.asarray(t) * 1e-9
    return times, out


@pytest.mark.long  # the native half-vehicle SSP under libcosim, every output over the whole
# scenario, is the default tier's (tests/native/test_hosts_masters.py)
def test_libcosim_runs_it_as_ours(archive, ours):
    pytest.importorskip("libcosimpy")
    times, lib = _libcosim_run(archive, T_END, H, SIGNALS)
    n = len(times)
    assert n >= int(T_END / H)
    np.testing.assert_allclose(times, ours.time[:n], rtol=0, atol=1e-12)
    for s in SIGNALS:
        mine = ours[s][:n]
        assert np.max(np.abs(lib[s] - mine)) <= 1e-8 * max(np.ptp(mine), 1e-9), s
    # the rear road's x offset (ssc:LinearTransformation) is applied by libcosim too
    assert lib["RoadProfileRear.y_g"].min() == pytest.approx(-0.05, abs=1e-12)


def test_adams_parameter_set(archive):
    res = simulate(archive, stop_time=2.0, step=H, parameter_set="half-vehicle-adams",
                   progress=False)
    assert res["HalfVehicleBody.N_f"][-1] == pytest.approx(1389.0, abs=0.05)  # Table 7.1
    assert res["HalfVehicleBody.N_r"][-1] == pytest.approx(1770.0, abs=0.05)
    assert res["RigidLongitudinal.N_f"][-1] == pytest.approx(1389.0, abs=0.05)


def test_summary_beside_the_thesis(ours, tmp_path):
    """The run summary (newt-cosim run on this SSP): loads equal the rigid model's per phase,
    the front spring's steady share equals the kinematics' statics (quarter car: 41.8 % /
    18.4 %), the pitch stays inside Fig. 7.5's range in the flat phases."""
    from newt_cosim import summary_half

    assert summary_half.is_half_vehicle(ours)
    S = summary_half.summarise(ours, scenario.DEFAULT.phases)
    for row in S["phases"].values():
        assert row["N_f"] == pytest.approx(row["N_f_rigid"], rel=5e-3)
        assert row["N_r"] == pytest.approx(row["N_r_rigid"], rel=5e-3)
    assert S["spring_share"]["acceleration"]["share"] == pytest.approx(0.418, abs=2e-3)
    assert S["spring_share"]["deceleration"]["share"] == pytest.approx(0.184, abs=2e-3)
    lo, hi = summary_half.THESIS_PITCH_RANGE_DEG
    for name in ("acceleration", "deceleration"):
        assert lo < math.degrees(S["phases"][name]["theta"]) < hi
    text = summary_half.write(ours, tmp_path, scenario.DEFAULT.phases)
    assert "Pitch over the manoeuvre" in text
    assert (tmp_path / "half_pitch.png").is_file() and (tmp_path / "summary.json").is_file()


def test_example_study_loads():
    from newt_cosim.study.spec import load_study

    spec = Path(__file__).resolve().parents[2] / "examples" / "half_vehicle_pitch.toml"
    study = load_study(spec)
    assert {a.name for a in study.axes} == {"HalfVehicleBody.I_y", "HalfVehicleBody.k_wr"}


def test_fmu_outputs_are_the_physics(built_fmus):
    """The wrapper maps every output of newt_physics.half_vehicle (held inputs from rest)."""
    from fmpy import simulate_fmu

    from newt_physics import half_vehicle as hv

    u = {"y_gf": 0.01, "y_gr": -0.005, "a": 3.0, "F_D": 100.0, "F_r": 250.0, "F_link_f": 60.0}
    sig = np.array([(0.0, *u.values()), (1.0, *u.values())],
                   dtype=[("time", float)] + [(k, float) for k in u])
    names = list(hv.STATE_NAMES) + list(hv.Outputs._fields)
    res = simulate_fmu(str(built_fmus["HalfVehicleBody"]), stop_time=0.5, step_size=1e-3,
                       output_interval=1e-3, input=sig, output=names)
    p = hv.HalfVehicleParams.from_mapping(parameter_set("half-vehicle"))
    d = hv.Discretisation(p, 1e-3)
    x = np.zeros(8)
    inputs = tuple(u.values())
    for k in range(1, len(res)):
        x = d.step(x, inputs)
        if k % 100:
            continue
        o = d.outputs(x, inputs)
        for name, value in zip(hv.STATE_NAMES, x, strict=True):
            assert res[name][k] == pytest.approx(value, rel=1e-12, abs=1e-15), name
        for name, value in zip(hv.Outputs._fields, o, strict=True):
            assert res[name][k] == pytest.approx(float(value), rel=1e-12, abs=1e-12), name
