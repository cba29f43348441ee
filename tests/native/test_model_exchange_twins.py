"""The native twins' Model Exchange interface (FMI 2.0 and 3.0) against their co-simulation
interface.

The same FMU, driven by FMPy with the default scenario's inputs held over its 1 ms steps:
through ``ModelExchange`` (FMPy's CVode at a tight tolerance, the input changes as events,
the states' events located by CVode's root finding) and through ``CoSimulation`` (the exact
zero-order-hold step, exact for held inputs). Every Real output agrees within 1e-4 of its
range, the measured worst case is printed. The default tier runs windows of the scenario that
hold its events (the pothole's lift-off and touch-down, the start from and the stop to the
braking hold, the torque table's breakpoints); the long tier the whole 30 s.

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
    t = sig["time"]
    t0 = float(t[0]) if t0 is None else t0
    t1 = float(t[-1]) if t1 is None else t1
    m = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    fmu = fmus[name]
    md = read_model_description(str(fmu))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    signal = held_signal(t[m], {n: sig[f"{name}.{n}"][m] for n in inputs}) if inputs else \
        np.array([(t[m][0],), (t[m][-1],)], dtype=[("time", float)])
    me, cs, outputs = run_pair(fmu, _params(name, sig, t0), signal, float(t[m][-1]), DT)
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
