"""The native twins' Model Exchange interface (FMI 2.0 and 3.0) against their co-simulation
interface.

The same FMU, driven by FMPy with the default scenario's inputs held over its 1 ms steps:
through ``ModelExchange`` (FMPy's CVode at a tight tolerance, the input changes as events,
the states' events located by CVode's root finding) and through ``CoSimulation`` (the exact
zero-order-hold step, exact for held inputs). Every Real output agrees within 1e-4 of its
range, the measured worst case is printed. The default tier runs windows of the scenario that
hold its events (the pothole's lift-off and touch-down, the start from and the stop to the
braking hold, the torque table's breakpoints); the long tier the whole 30 s. HalfVehicleBody and
GyroStabilizer, not in the default scenario, run with their own systems' inputs too (the
NewtHalfVehicle default scenario, NewtWithGyro with its test gust).

The ME calls themselves (state table, messages) are in test_model_exchange_calls.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from b2b import default_inputs
from fmpy import read_model_description
from me_run import held_signal, run_pair, worst

from newt_cosim import scenario
from newt_physics.parameters import parameter_set

TOLERANCE = 1e-4  # of each output's range
DT = 1e-3         # the scenario's step
P = parameter_set("baseline")
VALUES = scenario.DEFAULT.component_values(P)

# (component, window start, window end, what happens in it); None: the whole scenario
WINDOWS = [
    ("QuarterCar", 14.60, 14.95, "the pothole: lift-off at 14.72 s, touch-down at 14.74 s"),
    ("RigidLongitudinal", 4.90, 5.40, "the start from the braking hold at 5.0 s"),
    ("RigidLongitudinal", 22.60, 23.10, "the stop into the braking hold at 22.86 s"),
    ("TorqueProfile", None, None, "every breakpoint of the torque table a time event"),
    ("RoadProfile", 14.60, 14.95, "the pothole"),
    ("FrontKinematics", 14.60, 14.95, "the pothole"),
]
ME_FMUS = sorted({w[0] for w in WINDOWS})  # HalfVehicleBody: below


def _params(name: str, sig: dict, t0: float) -> dict:
    params = {k.split(".", 1)[1]: v for k, v in VALUES.items() if k.startswith(name + ".")}
    if name == "RigidLongitudinal":  # the window starts from the scenario's state there
        k = int(np.searchsorted(sig["time"], t0 - 1e-9))
        params.update(x0=float(sig[f"{name}.x"][k]), v0=float(sig[f"{name}.v"][k]))
    return params


def _compare(fmus, python_fmus, tmp_path_factory, name, t0, t1, what, fmi=2):
    sig = default_inputs(python_fmus, tmp_path_factory)
    return _compare_on(fmus[name], sig, name, lambda t0: _params(name, sig, t0), t0, t1, what,
                       fmi)


def _compare_on(fmu, sig, name, params_at, t0, t1, what, fmi=2):
    """ME against CS of ``fmu`` over ``sig`` (``time`` and ``name.input`` signals) from t0 to
    t1 (None: its ends), with the parameters ``params_at(t0)``; asserts and prints the worst."""
    t = sig["time"]
    t0 = float(t[0]) if t0 is None else t0
    t1 = float(t[-1]) if t1 is None else t1
    m = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    md = read_model_description(str(fmu))
    # the inputs the signals hold (the gyro's own disturbance inputs stay at their start)
    inputs = [v.name for v in md.modelVariables
              if v.causality == "input" and f"{name}.{v.name}" in sig]
    signal = held_signal(t[m], {n: sig[f"{name}.{n}"][m] for n in inputs}) if inputs else \
        np.array([(t[m][0],), (t[m][-1],)], dtype=[("time", float)])
    me, cs, outputs = run_pair(fmu, params_at(t0), signal, float(t[m][-1]), DT)
    assert len(cs) == int(m.sum()) and me["time"][-1] == pytest.approx(cs["time"][-1])
    ratios = worst(me, cs, outputs)
    k = max(ratios, key=ratios.get)
    print(f"\n{name} FMI {fmi}.0 ME vs CS, {t0:g}-{t1:g} s ({what}): worst {k} "
          f"{ratios[k]:.3g} of range")
    assert ratios[k] <= TOLERANCE, ratios
    return me, cs


@pytest.mark.parametrize("name,t0,t1,what", WINDOWS,
                         ids=[f"{w[0]}-{w[1]}" for w in WINDOWS])
def test_me_agrees_with_cs(native_fmus, python_fmus, tmp_path_factory, name, t0, t1, what):
    me, cs = _compare(native_fmus, python_fmus, tmp_path_factory, name, t0, t1, what)
    if name == "QuarterCar":  # the window holds a flight: both interfaces see it
        for r in (me, cs):
            assert r["N_t"].min() == pytest.approx(0.0, abs=1e-6) and r["N_t"][0] > 0.0
    if name == "RigidLongitudinal":  # a hold at v = 0 in the window, never a negative speed
        for r in (me, cs):
            assert r["v"].min() == 0.0 and r["v"].max() > 0.0


@pytest.mark.parametrize("name,t0,t1,what", [WINDOWS[0], WINDOWS[2]],
                         ids=["QuarterCar-pothole", "RigidLongitudinal-stop"])
def test_fmi3_me_agrees_with_cs_and_equals_fmi2_me(native_fmus, native_fmi3_fmus, python_fmus,
                                                    tmp_path_factory, name, t0, t1, what):
    """FMI 3.0's ME agrees with its CS, and equals FMI 2.0's ME bit for bit (one model, one
    layer): so the whole scenario below needs FMI 2.0 only."""
    me3, _ = _compare(native_fmi3_fmus, python_fmus, tmp_path_factory, name, t0, t1, what, fmi=3)
    me2, _ = _compare(native_fmus, python_fmus, tmp_path_factory, name, t0, t1, what, fmi=2)
    assert me3.dtype.names == me2.dtype.names
    for n in me2.dtype.names:
        assert np.array_equal(me3[n], me2[n]), n


@pytest.mark.long
@pytest.mark.parametrize("name", ME_FMUS)
def test_me_agrees_with_cs_whole_scenario(native_fmus, python_fmus, tmp_path_factory, name):
    _compare(native_fmus, python_fmus, tmp_path_factory, name, None, None,
             "the default scenario", 2)


def test_me_interface_is_declared(native_fmus, native_fmi3_fmus):
    """The states and derivatives of the declaration, in a validated modelDescription."""
    from fmpy.validation import validate_fmu

    from newt_fmu_quarter_car import QuarterCar

    md = read_model_description(str(native_fmus["QuarterCar"]))
    assert md.modelExchange is not None and md.coSimulation is not None
    assert [(d.variable.derivative.name, d.variable.name) for d in md.derivatives] == \
        [tuple(p) for p in QuarterCar.STATES]
    assert md.numberOfEventIndicators == len(QuarterCar.EVENT_INDICATORS) == 1
    md3 = read_model_description(str(native_fmi3_fmus["QuarterCar"]))
    assert md3.modelExchange is not None and md3.coSimulation is not None
    assert [(d.variable.derivative.name, d.variable.name) for d in md3.derivatives] == \
        [tuple(p) for p in QuarterCar.STATES]
    assert [e.variable.name for e in md3.eventIndicators] == ["tyre_gap"]
    for name in ME_FMUS + ["HalfVehicleBody", "GyroStabilizer"]:
        assert validate_fmu(str(native_fmus[name])) == [], name
        assert validate_fmu(str(native_fmi3_fmus[name])) == [], name


@pytest.mark.parametrize("fmi", [2, 3])
def test_half_vehicle_me_agrees_with_cs_through_both_flights(native_fmus, native_fmi3_fmus, fmi):
    """HalfVehicleBody (not in the default scenario): a 0.1 m step under each tyre throws it
    off the road in turn, braking at 1 s; both tyres' lift-off and touch-down are events."""
    t = np.round(np.arange(0.0, 1.5 + 1e-9, DT), 9)
    signal = held_signal(t, {"y_gf": np.where((t >= 0.1) & (t < 0.2), 0.1, 0.0),
                             "y_gr": np.where((t >= 0.5) & (t < 0.6), 0.1, 0.0),
                             "a": np.where(t > 1.0, -3.0, 0.0)})
    fmus = native_fmus if fmi == 2 else native_fmi3_fmus
    me, cs, outputs = run_pair(fmus["HalfVehicleBody"], {"tyre_lift_off": True}, signal, 1.5, DT)
    ratios = worst(me, cs, outputs)
    k = max(ratios, key=ratios.get)
    print(f"\nHalfVehicleBody FMI {fmi}.0 ME vs CS, two flights: worst {k} {ratios[k]:.3g} of "
          "range")
    assert ratios[k] <= TOLERANCE, ratios
    for r in (me, cs):  # each tyre leaves the road and lands again
        for n in ("N_f", "N_r"):
            assert r[n].min() == pytest.approx(0.0, abs=1e-6) and r[n][-1] > 0.0


@pytest.mark.parametrize("fmi", [2, 3])
def test_gyro_me_agrees_with_cs_through_the_gust(native_fmus, native_fmi3_fmus, fmi):
    """GyroStabilizer (not in the default scenario): its test gust's edges are time events, a
    lateral force step at 2 s an input event; the CS step is its own Dormand-Prince."""
    t = np.round(np.arange(0.0, 3.0 + 1e-9, DT), 9)
    signal = held_signal(t, {"F_lat": np.where(t > 2.0, 20.0, 0.0)})
    fmus = native_fmus if fmi == 2 else native_fmi3_fmus
    gust = {"M_pulse": 30.0, "t_pulse": 0.5, "T_pulse": 0.25}
    me, cs, outputs = run_pair(fmus["GyroStabilizer"], gust, signal, 3.0, DT)
    ratios = worst(me, cs, outputs)
    k = max(ratios, key=ratios.get)
    print(f"\nGyroStabilizer FMI {fmi}.0 ME vs CS, gust and side force: worst {k} "
          f"{ratios[k]:.3g} of range")
    assert ratios[k] <= TOLERANCE, ratios
    assert np.ptp(cs["phi"]) > 1e-3  # the gust rolls it


# the half vehicle's and the gyro's own scenarios: (window start, end, what); None: all 30 s.
# The half vehicle's both in the long tier (its scenario is a run of the PythonFMU system of its
# own; the default tier has its two flights above)
HALF_WINDOWS = [
    pytest.param(14.60, 14.95, "the pothole: the front tyre's flight at 14.723 s, the rear's at "
                 "14.813 s", id="pothole", marks=pytest.mark.long),
    pytest.param(None, None, "the half-vehicle default scenario", id="whole",
                 marks=pytest.mark.long)]
GYRO_WINDOWS = [
    pytest.param(0.0, 2.0, "standstill and the test gust at 1.0-1.2 s", id="gust"),
    pytest.param(None, None, "NewtWithGyro: the default scenario and the gust", id="whole",
                 marks=pytest.mark.long)]


@pytest.mark.parametrize("t0,t1,what", HALF_WINDOWS)
def test_half_vehicle_me_agrees_with_cs_over_its_default_scenario(native_fmus, python_fmus,
                                                                  tmp_path_factory, t0, t1,
                                                                  what):
    """HalfVehicleBody with the NewtHalfVehicle default scenario's inputs and parameters (the
    PythonFMU system's run, as test_half_vehicle_body_b2b): each tyre leaves the road at the
    pothole and lands again in both interfaces."""
    from test_half_vehicle_body_b2b import half_vehicle_inputs, scenario_params

    sig = half_vehicle_inputs(python_fmus, tmp_path_factory)
    params = scenario_params()
    me, cs = _compare_on(native_fmus["HalfVehicleBody"], sig, "HalfVehicleBody",
                         lambda _t0: params, t0, t1, what)
    for r in (me, cs):
        for n in ("N_f", "N_r"):
            assert r[n].min() == pytest.approx(0.0, abs=1e-6) and r[n][-1] > 0.0, n


@pytest.mark.parametrize("t0,t1,what", GYRO_WINDOWS)
def test_gyro_me_agrees_with_cs_over_newt_with_gyro(native_fmus, python_fmus, tmp_path_factory,
                                                    t0, t1, what):
    """GyroStabilizer with its inputs in NewtWithGyro (the default scenario's speed,
    acceleration and body motion) and the system's test gust (as test_gyro_stabilizer_b2b): the
    gust's edges are time events, the roll it causes is caught."""
    from test_gyro_stabilizer_b2b import GUST, SOURCES

    sig = default_inputs(python_fmus, tmp_path_factory)
    gyro = {"time": sig["time"], **{f"GyroStabilizer.{n}": sig[src] for n, src in SOURCES.items()}}
    me, cs = _compare_on(native_fmus["GyroStabilizer"], gyro, "GyroStabilizer",
                         lambda _t0: dict(GUST), t0, t1, what)
    assert np.ptp(cs["phi"]) > 1e-3  # the gust rolls it
