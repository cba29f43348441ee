"""Model Exchange components (FMI 2.0 and 3.0) integrated by the master.

References: FMPy's own CVode simulation of the same FMU at a tight tolerance (within 1e-3 of
each signal's range, the issue's criterion), closed-form solutions (the stiff linear system,
the stair's event times, the ball's first impact, the feedthrough's held inputs), and a
monolithic solution of the mixed system (a co-simulation mass and an ME lag) against which the
co-simulation error falls with the step and with the error-controlled master's tolerance.
"""
import json
import math
import subprocess
import sys
import zipfile
from ctypes import byref

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi2 import fmi2FMUstate
from scipy.linalg import expm

from c_fmus.me.build import FMIS, build_all
from c_fmus.me.models import MODELS
from mass_lib import build_mass_fmus
from orch_testlib import connector, write_ssp
from orchestrator import simulate
from orchestrator.errors import FMUError, ParameterError, SSPError
from orchestrator.model_exchange import ModelExchangeInstance
from orchestrator.system import read_fmu
from shared_build import shared_build


@pytest.fixture(scope="session")
def me_fmus(tmp_path_factory):
    return shared_build(tmp_path_factory, "me_fmus", build_all)


def one(tmp_path, fmu, name="M", bind=""):
    return write_ssp(tmp_path / "s", [(name, "m", [], bind)], [], fmus={"m": fmu})


def params(values):
    """Inline SSD parameter bindings {name: value} of one component."""
    typ = {bool: "Boolean", int: "Integer", float: "Real"}
    body = "".join(f'<ssv:Parameter name="{k}"><ssv:{typ[type(v)]} value="{str(v).lower()}"/>'
                   f"</ssv:Parameter>" for k, v in values.items())
    return ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{body}</ssv:Parameters>'
            '</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
            '</ssd:ParameterBindings>')


# ------------------------------------------------------------------ against FMPy's CVode

@pytest.mark.parametrize("fmi", FMIS)
@pytest.mark.parametrize("model", list(MODELS))
def test_each_double_agrees_with_fmpy_cvode(tmp_path, me_fmus, model, fmi):
    fmu = me_fmus[(model, fmi)]
    start = {"MEFeedthrough": {"u": 1.5, "n_in": 3, "b_in": True},
             "MEGyroStabilizer": {"phi0": 0.02}}.get(model, {})      # the gyro: let it roll
    stop = MODELS[model].stop_time
    ref = simulate_fmu(str(fmu), stop_time=stop, relative_tolerance=1e-10, output_interval=0.01,
                       record_events=False, start_values=start)
    res = simulate(one(tmp_path, fmu), stop_time=stop, step=0.01, progress=False, record="all",
                   overrides={f"M.{k}": v for k, v in start.items()}, integrator_tolerance=1e-9)
    assert len(res.time) == len(ref)
    np.testing.assert_allclose(res.time, ref["time"], rtol=0, atol=1e-12)
    outputs = [n for n in ref.dtype.names if n != "time"]
    assert outputs
    for name in outputs:
        want, got = ref[name].astype(float), res[f"M.{name}"]
        scale = max(np.ptp(want), abs(want).max(), 1e-12)
        assert np.max(np.abs(got - want)) <= 1e-3 * scale, name
    me = res.manifest["model_exchange"]["M"]
    assert me["kind"] == ("fmi3-me" if fmi == "3.0" else "fmi2-me")
    assert me["relative_tolerance"] == 1e-9
    kernel = res.manifest["settings"]["step_kernel"]
    assert kernel.startswith("python (") and "no C entry points" in kernel and "M" in kernel


# ------------------------------------------------------------------ closed forms

@pytest.mark.parametrize("fmi", FMIS)
def test_stiff_linear_system_against_its_exact_solution(tmp_path, me_fmus, fmi):
    """Eigenvalues -1000 and -1 at a 0.1 s step (100 times the fast time constant): the
    integrator is stiff-capable, its error falls with its tolerance."""
    ssp = one(tmp_path, me_fmus[("MEStiffLinear", fmi)])
    k, T, u = 1000.0, 1.0, 1.0
    A = np.array([[-k, k, 0.0], [0.0, -1 / T, u / T], [0.0, 0.0, 0.0]])
    errors = []
    for rtol in (1e-4, 1e-7, 1e-10):
        res = simulate(ssp, stop_time=3.0, step=0.1, progress=False, integrator_tolerance=rtol)
        exact = np.array([expm(A * t) @ [1.0, 0.0, 1.0] for t in res.time])
        err = max(np.max(np.abs(res["M.x1"] - exact[:, 0])),
                  np.max(np.abs(res["M.x2"] - exact[:, 1])))
        errors.append(err)
        assert res.manifest["model_exchange"]["M"]["integrator_steps"] < 20000
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-7


@pytest.mark.parametrize("fmi", FMIS)
def test_stair_time_events_land_on_their_times_inside_steps(tmp_path, me_fmus, fmi):
    """Period 0.7 s with a 0.25 s step: every event falls inside a step; the counter at each
    communication point is the number of multiples of 0.7 passed."""
    ssp = one(tmp_path, me_fmus[("MEStair", fmi)], bind=params({"period": 0.7}))
    res = simulate(ssp, stop_time=5.0, step=0.25, progress=False)
    want = np.floor(res.time / 0.7 + 1e-9)
    np.testing.assert_array_equal(res["M.counter"], want)
    np.testing.assert_allclose(res["M.y"], 0.5 * want, rtol=0, atol=1e-15)
    assert res.manifest["model_exchange"]["M"]["events"] == 7


@pytest.mark.parametrize("fmi", FMIS)
def test_stair_asking_to_end_the_simulation_stops_at_its_event(tmp_path, me_fmus, fmi):
    ssp = one(tmp_path, me_fmus[("MEStair", fmi)], bind=params({"n_stop": 3}))
    res = simulate(ssp, stop_time=5.0, step=0.5, progress=False)
    # a clean end (FMI 3.0 terminateSimulation / FMI 2.0 terminateSimulation in event update):
    # status ok, ended at the last communication point before the FMU's request
    end = res.manifest["ended_by"]
    assert res.status == "ok" and end["component"] == "M" and end["time"] == pytest.approx(3.0)
    assert res.time[-1] == pytest.approx(2.5) and res["M.counter"][-1] == 2
    assert res.manifest["model_exchange"]["M"]["terminate_requested"]
    assert res.manifest["model_exchange"]["M"]["last_successful_time"] == pytest.approx(3.0)


@pytest.mark.parametrize("fmi", FMIS)
def test_bouncing_ball_state_events_are_located_by_root_finding(tmp_path, me_fmus, fmi):
    """A 0.1 s step, far coarser than the bounces near rest: the first impact lies at
    sqrt(2 h0 / g) = 0.4515 s; the ball never sinks below the ground; it comes to rest after
    the number of bounces the restitution gives (rebound 0.7^n v1 < v_min)."""
    ssp = one(tmp_path, me_fmus[("MEBouncingBall", fmi)])
    res = simulate(ssp, stop_time=3.0, step=0.1, progress=False, integrator_tolerance=1e-10)
    g, e, v_min = 9.81, 0.7, 0.1
    t1, v1 = math.sqrt(2 / g), math.sqrt(2 * g)
    n_bounces = 1 + math.floor(math.log(v_min / (e * v1)) / math.log(e)) + 1
    assert res["M.bounces"][-1] == n_bounces
    assert res["M.resting"][-1] and res["M.h"][-1] == 0.0
    assert res["M.h"].min() >= -1e-9
    # before the first impact the fall is exact; just after it the ball rises with e v1
    i = int(np.searchsorted(res.time, t1))
    t = res.time[i]
    assert res["M.h"][i - 1] == pytest.approx(1 - g * res.time[i - 1] ** 2 / 2, abs=1e-8)
    assert res["M.v"][i] == pytest.approx(e * v1 - g * (t - t1), abs=1e-6)
    assert res["M.bounces"][i] == 1 and res["M.bounces"][i - 1] == 0


@pytest.mark.parametrize("fmi", FMIS)
def test_feedthrough_holds_its_inputs_and_handles_input_events(tmp_path, me_fmus, fmi):
    """Inputs set at a communication point hold over the step: y = gain u(t_n) at t_n+1
    (Jacobi). positive changes only in an event update: that it follows the sign of u shows
    that a sign change of an event indicator caused by new inputs starts an event."""
    ssp = one(tmp_path, me_fmus[("MEFeedthrough", fmi)])
    res = simulate(ssp, stop_time=1.0, step=0.05, progress=False,
                   inputs={"M.u": lambda t: math.sin(2 * math.pi * t)})
    u = np.sin(2 * np.pi * res.time)
    assert np.array_equal(res["M.y"][1:], 2.0 * u[:-1])
    assert np.array_equal(res["M.positive"][1:], u[:-1] > 0)
    assert res["M.positive"][1:].any() and not res["M.positive"][1:].all()
    assert res.manifest["model_exchange"]["M"]["events"] >= 2


# ------------------------------------------------------------------ rollback

@pytest.mark.parametrize("fmi", FMIS)
def test_state_restored_redoes_a_step_bit_for_bit(me_fmus, fmi):
    """Save, step over the first bounce (t = 0.4515 s), restore, step again: same outputs,
    same event count; the state saved before the bounce is the state after restoring."""
    fmu = me_fmus[("MEBouncingBall", fmi)]
    md = read_fmu(fmu, "B")
    inst = ModelExchangeInstance("B", fmu, md, tolerance=1e-8)
    vrs = [md.modelVariables[i].valueReference for i in (1, 3)]     # h, v
    try:
        inst.instantiate()
        inst.setup_experiment(0.0, 3.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        inst.do_step(0.0, 0.4)
        before = inst.get_real(vrs)
        saved = inst.get_state(0.4)
        inst.do_step(0.4, 0.2)
        first, events = inst.get_real(vrs), inst.n_events
        assert events == 1
        inst.set_state(saved, 0.4)
        assert inst.get_real(vrs) == before and inst.n_events == 0
        inst.do_step(0.4, 0.2)
        assert inst.get_real(vrs) == first and inst.n_events == events
        inst.free_state(saved)
        # the same through the raw-entry-point form of the protocol
        handle = fmi2FMUstate()
        assert inst.c_get_state(inst.component, byref(handle)) == 0 and handle.value
        inst.do_step(0.6, 0.3)
        assert inst.c_set_state(inst.component, handle) == 0
        inst.do_step(0.6, 0.3)
        again = inst.get_real(vrs)
        assert inst.c_set_state(inst.component, handle) == 0
        inst.do_step(0.6, 0.3)
        assert inst.get_real(vrs) == again
        assert inst.c_free_state(inst.component, byref(handle)) == 0 and not handle.value
    finally:
        inst.close()


@pytest.fixture(scope="session")
def mass_fmu(tmp_path_factory):
    return shared_build(tmp_path_factory, "mass_fmus", build_mass_fmus)["orchtest_mass"]


def mixed_ssp(folder, mass_fmu, me_fmu):
    """A co-simulation mass (FMI 2.0 CS, PythonFMU) pushed by F = F0 x1 of an ME lag that
    follows the mass's position: m x'' = -k x - c v + F0 x1, x1' = K (x2 - x1),
    x2' = (x - x2) / T; x(0) = 1, the rest 0."""
    mass = [connector("F_ext", "input", unit="N"), connector("x", "output", unit="m")]
    return write_ssp(folder, [("A", "mass", mass, params({"m": 1.0, "k": 4.0, "c": 0.1,
                                                          "x0": 1.0})),
                              ("M", "me", [], params({"k": 1000.0, "T": 0.5, "x1": 0.0}))],
                     [("A", "x", "M", "u"),
                      ("M", "x1", "A", "F_ext", '<ssc:LinearTransformation factor="2.0"/>')],
                     fmus={"mass": mass_fmu, "me": me_fmu})


def monolithic(t):
    m, k, c, F0, K, T = 1.0, 4.0, 0.1, 2.0, 1000.0, 0.5
    A = np.array([[0, 1, 0, 0], [-k / m, -c / m, F0 / m, 0], [0, 0, -K, K],
                  [1 / T, 0, 0, -1 / T]])
    return np.array([expm(A * ti) @ [1.0, 0.0, 0.0, 0.0] for ti in t])


@pytest.mark.parametrize("fmi", FMIS)
def test_mixed_system_converges_to_the_monolithic_solution(tmp_path, me_fmus, mass_fmu, fmi):
    ssp = mixed_ssp(tmp_path / "s", mass_fmu, me_fmus[("MEStiffLinear", fmi)])
    errors = {}
    for alg in ("jacobi", "gauss-seidel"):
        for h in (0.01, 0.005):
            res = simulate(ssp, stop_time=2.0, step=h, algorithm=alg, progress=False,
                           integrator_tolerance=1e-9)
            exact = monolithic(res.time)
            errors[alg, h] = max(np.max(np.abs(res["A.x"] - exact[:, 0])),
                                 np.max(np.abs(res["M.x2"] - exact[:, 3])))
        # explicit coupling with held inputs: first order in the step
        assert 1.7 < errors[alg, 0.01] / errors[alg, 0.005] < 2.6, errors
        assert errors[alg, 0.005] < 0.01
    assert errors["gauss-seidel", 0.01] < errors["jacobi", 0.01]


@pytest.mark.parametrize("fmi", FMIS)
def test_error_controlled_master_rolls_back_the_me_component(tmp_path, me_fmus, mass_fmu, fmi):
    """Rejected steps are redone from the saved FMU and integrator states; the error falls with
    the tolerance and iterative coupling converges with the ME component too."""
    ssp = mixed_ssp(tmp_path / "s", mass_fmu, me_fmus[("MEStiffLinear", fmi)])
    errors = []
    for tol in (1e-2, 1e-3):
        res = simulate(ssp, stop_time=2.0, step=0.2, tolerance=tol, max_step=0.2,
                       progress=False, integrator_tolerance=1e-9)
        a = res.manifest["adaptive"]
        assert a["rollback"] and a["steps_rejected"] > 0
        assert a["kernel"].startswith("python (") and "no C entry points" in a["kernel"]
        exact = monolithic(res.time)
        errors.append(np.max(np.abs(res["A.x"] - exact[:, 0])))
        assert errors[-1] < 2 * tol      # the tolerance is relative to |x| <= 1 m
    assert errors[1] < errors[0] / 5
    res = simulate(ssp, stop_time=2.0, step=0.01, coupling="iterative", progress=False,
                   integrator_tolerance=1e-9)
    exact = monolithic(res.time)
    assert res.manifest["adaptive"]["iterations_max"] > 1
    assert np.max(np.abs(res["A.x"] - exact[:, 0])) < 2e-3


# ------------------------------------------------------------------ settings and errors

def test_integrator_tolerance_names_an_me_component(tmp_path, me_fmus, mass_fmu):
    ssp = mixed_ssp(tmp_path / "s", mass_fmu, me_fmus[("MEStiffLinear", "2.0")])
    with pytest.raises(ParameterError, match=r"'A' is not a Model Exchange component "
                                             r"\(Model Exchange components: M\)"):
        simulate(ssp, stop_time=0.1, step=0.01, progress=False, integrator_tolerance=["A=1e-6"])
    with pytest.raises(ParameterError, match=r"integrator tolerance for 'M': 2 must be in"):
        simulate(ssp, stop_time=0.1, step=0.01, progress=False, integrator_tolerance={"M": 2})
    res = simulate(ssp, stop_time=0.1, step=0.01, progress=False, integrator_tolerance=["M=1e-5"])
    assert res.manifest["model_exchange"]["M"]["relative_tolerance"] == 1e-5


def test_fmi3_me_variable_of_an_unsupported_type_is_refused_by_name(tmp_path, me_fmus):
    src = me_fmus[("MEStiffLinear", "3.0")]
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'<Float64 name="u"', b'<Float32 name="u"')
            zout.writestr(info, data)
    with pytest.raises(FMUError, match=r"variable 'u' of FMI 3\.0 type Float32 is not "
                                       r"supported in a Model Exchange component"):
        read_fmu(bad, "M")


def test_integrator_tolerance_from_the_ssd_annotation_and_the_cli(tmp_path, me_fmus):
    """SSD annotation < CLI/simulate option; a bad annotation names the component."""
    ann = ('<ssd:Annotations><ssc:Annotation type="org.orchestrator.integrator">'
           '<Integrator relativeTolerance="{}"/></ssc:Annotation></ssd:Annotations>')
    fmu = me_fmus[("MEStiffLinear", "3.0")]
    ssp = one(tmp_path / "a", fmu, bind=ann.format("1e-7"))
    res = simulate(ssp, stop_time=0.1, step=0.05, progress=False)
    assert res.manifest["model_exchange"]["M"]["relative_tolerance"] == 1e-7
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(ssp), "--step", "0.05",
                        "--stop-time", "0.1", "--quiet", "--out", str(out),
                        "--integrator-tolerance", "M=3e-9"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["model_exchange"]["M"]["relative_tolerance"] == 3e-9
    bad = one(tmp_path / "b", fmu, bind=ann.format("2"))
    with pytest.raises(SSPError, match=r"relativeTolerance=\"RTOL\"/> with RTOL in \(0, 1\), got "
                                       r"'2' \(in Component 'M', Annotation 'org\.orchestrator"
                                       r"\.integrator'\)"):
        simulate(bad, stop_time=0.1, step=0.05, progress=False)


def test_failing_integrator_names_component_interval_and_reason(tmp_path, me_fmus, capfd):
    """T = 1e-300 s makes the slow mode infinitely stiff: CVode gives up at t = 0. One error
    with CVode's reason, the results up to the failure kept, nothing printed by SUNDIALS."""
    ssp = one(tmp_path, me_fmus[("MEStiffLinear", "2.0")], bind=params({"T": 1e-300}))
    capfd.readouterr()
    with pytest.raises(FMUError, match=r"component 'M': the integrator \(CVode, relative "
                                       r"tolerance 1e-06\) failed between t=0 and t=0\.1: "
                                       r"cvHandleFailure: .*corrector convergence") as exc:
        simulate(ssp, stop_time=1.0, step=0.1, progress=False)
    assert exc.value.component == "M" and list(exc.value.result.time) == [0.0]
    assert "cvHandleFailure" not in capfd.readouterr().err
