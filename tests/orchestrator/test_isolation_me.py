"""Isolated Model Exchange components (orchestrator.isolation_me): the master integrates, the
FMU runs in a child process.

The crash double's Model Exchange build (``tests/doubles/crash_fmus/isocrash_me``, the source of
the co-simulation double ``isocrash``) dies by a segmentation fault, abort(), exit(3) or an
endless loop in fmi2GetDerivatives (inside CVode's right-hand side), fmi2GetReal or
fmi2ExitInitializationMode, its FMI 3.0 twin (``isocrash3_me``) in the same calls of FMI 3.0:
run isolated from the command line, each case must end as the co-simulation doubles do
(tests/orchestrator/test_isolation.py): exit code 19, one line naming the component, the call,
the time and the signal, the rows up to the last completed step, the manifest 'failed' with the
same facts. Without a fault an isolated ME component must give the in-process bits: every ME
double of tests/doubles/c_fmus/me (state, time, step and input events, a stiff system, FMI 2.0
and 3.0) and the native QuarterCar twin through its ME interface.
"""
import csv
import json
import re
import subprocess
import sys

import numpy as np
import pytest
from fmpy import read_model_description

from c_fmus.me.build import FMIS, build_all
from c_fmus.me.models import MODELS
from crash_fmus.crash_lib import (  # noqa: F401 (the fixtures)
    CAUSES,
    TIMEOUT,
    crash_fmu3_me,
    crash_fmu_me,
    crash_system,
)
from orch_testlib import fmus, write_ssp  # noqa: F401 (fixture)
from orchestrator import simulate
from orchestrator.cli import EXIT_CODES
from orchestrator.isolation_me import IsolatedModelExchangeInstance
from orchestrator.model_exchange import ModelExchangeInstance
from shared_build import shared_build

H = 0.1
# where -> (the call named, its time: a number or CVode's first time past 0.5 in the step
# from 0.5, rows kept)
WHERE = {
    "derivatives": ("fmi2GetDerivatives", None, 6),
    "getReal": ("fmi2GetReal", 0.6, 6),
    "init": ("fmi2ExitInitializationMode", 0.0, 0),
}
# the FMI 3.0 double's names of those calls
FMI3_CALLS = {"fmi2GetDerivatives": "fmi3GetContinuousStateDerivatives",
              "fmi2GetReal": "fmi3GetFloat64",
              "fmi2ExitInitializationMode": "fmi3ExitInitializationMode"}
#: FMI 2.0: every fault in GetDerivatives in the default tier, in the other calls in the long
#: tier; FMI 3.0 (the same proxy, host and master, its own names): a segfault in its
#: derivatives in the default tier, the rest in the long tier
CASES = [pytest.param(v, fault, where, id=f"fmi{v}-{fault}-{where}",
                      marks=() if where == "derivatives" and (v == 2 or fault == "segv")
                      else pytest.mark.long)
         for v in (2, 3) for fault in CAUSES for where in WHERE]


@pytest.fixture(scope="module")
def osc(fmus):
    return fmus["orchtest_oscillator"]


def _rows(out):
    with open(out / "results.csv") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(x) for x in r] for r in rows[1:]]


@pytest.mark.parametrize("version,fault,where", CASES)
def test_crash_of_an_isolated_me_fmu_is_a_clear_error_with_results_kept(tmp_path, osc, request,
                                                                        version, fault, where):
    fmu = request.getfixturevalue("crash_fmu_me" if version == 2 else "crash_fmu3_me")
    ssp = crash_system(tmp_path / "sys", fmu, osc, fault=fault, where=where)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "orchestrator", "run", str(ssp), "--step", str(H),
           "--stop-time", "1", "--out", str(out), "--quiet", "--isolate", "F"]
    if fault == "hang":
        cmd += ["--call-timeout", str(TIMEOUT)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    sig, cause = CAUSES[fault]
    call, t, nrows = WHERE[where]
    if version == 3:
        call = FMI3_CALLS[call]
    assert p.returncode == EXIT_CODES["ComponentCrashError"] == 19, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error[ComponentCrashError]: "), p.stderr
    verb = "hung" if fault == "hang" else "crashed"
    m = re.search(rf"component 'F' {verb} in {call} at t=([0-9.e+-]+): ", lines[0])
    assert m, lines[0]
    assert cause in lines[0] and re.search(r"\(pid \d+\)", lines[0]), lines[0]
    man = json.loads((out / "manifest.json").read_text())
    f = man["failure"]
    if t is None:            # inside CVode's step from 0.5 to 0.6, after its first point
        assert 0.5 < f["time"] < 0.6 + 1e-12
    else:
        assert f["time"] == pytest.approx(t)
    assert float(m.group(1)) == pytest.approx(f["time"], rel=1e-5)
    header, rows = _rows(out)
    assert len(rows) == nrows
    if nrows:
        data = np.array(rows)
        assert np.allclose(data[:, 0], H * np.arange(nrows), rtol=0, atol=1e-12)
        # y = x + u with x the FMU's time (x' = 1) and u = A.x held from the step before
        y, ax = data[:, 1 + header[1:].index("F.y")], data[:, 1 + header[1:].index("A.x")]
        np.testing.assert_allclose(y[1:], data[1:, 0] + ax[:-1], rtol=0, atol=1e-9)
    assert man["status"] == "failed"
    assert (f["type"], f["component"], f["call"], f["signal"]) == \
        ("ComponentCrashError", "F", call, sig)
    assert f["cause"] == ("timeout" if fault == "hang" else "exit" if fault == "exit"
                          else "signal")
    assert man["last_good_time"] == (pytest.approx(0.5) if nrows else None)
    assert man["settings"]["isolated"] == {"F": TIMEOUT if fault == "hang" else None}
    assert man["fmus"]["F"]["kind"] == f"fmi{version}-me"
    assert any("isolated process" in line for line in man["fmu_log"]["F"])


def test_isolated_me_crash_double_gives_the_in_process_bits_and_rolls_back(tmp_path, osc,
                                                                          crash_fmu_me):
    ssp = crash_system(tmp_path / "sys", crash_fmu_me, osc, fault="none")
    for kw in ({"step": H}, {"step": 0.01, "tolerance": 1e-4}):
        a = simulate(ssp, stop_time=1.0, progress=False, **kw)
        b = simulate(ssp, stop_time=1.0, progress=False, isolate=["F"], **kw)
        assert a.data.tobytes() == b.data.tobytes() and a.time.tobytes() == b.time.tobytes()
        assert b.manifest["settings"]["isolated"] == {"F": None}
        assert b.manifest["model_exchange"]["F"] == a.manifest["model_exchange"]["F"]
        if "tolerance" in kw:
            assert "F" not in b.manifest["adaptive"]["cannot_roll_back"]


def test_one_right_hand_side_evaluation_is_one_round_trip(crash_fmu_me, tmp_path):
    """SetTime and SetContinuousStates travel with the GetDerivatives (or GetEventIndicators)
    after them, so CVode's right-hand side costs one round trip to the child."""
    import ctypes
    md = read_model_description(str(crash_fmu_me))
    inst = IsolatedModelExchangeInstance("F", crash_fmu_me, md)
    try:
        inst.instantiate()
        inst.setup_experiment(0.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        x, dx = (ctypes.c_double * 1)(0.25), (ctypes.c_double * 1)()
        for k in range(1, 4):
            before = inst.requests()
            assert inst._set_time(0.25 * k) == 0 and inst._set_x(x, 1) == 0
            assert inst.requests() == before                    # deferred
            assert inst._get_dx(dx, 1) == 0 and dx[0] == 1.0
            assert inst.requests() == before + 1
        inst.set_real([0], [2.0])                              # u, deferred as well
        assert inst.get_real([1]) == [0.25 + 2.0]              # y = x + u, one round trip
    finally:
        inst.close()


@pytest.fixture(scope="session")
def me_fmus(tmp_path_factory):
    return shared_build(tmp_path_factory, "me_fmus", build_all)


START = {"MEFeedthrough": {"u": 1.5, "n_in": 3, "b_in": True},
         "MEGyroStabilizer": {"phi0": 0.02}}


@pytest.mark.parametrize("fmi", FMIS)
@pytest.mark.parametrize("model", list(MODELS))
def test_me_doubles_isolated_give_the_in_process_bits(tmp_path, me_fmus, model, fmi):
    fmu = me_fmus[(model, fmi)]
    ssp = write_ssp(tmp_path / "s", [("M", "m", [], "")], [], fmus={"m": fmu})
    kw = dict(stop_time=MODELS[model].stop_time, step=0.01, progress=False, record="all",
              overrides={f"M.{k}": v for k, v in START.get(model, {}).items()},
              integrator_tolerance=1e-9)
    a = simulate(ssp, **kw)
    b = simulate(ssp, isolate=["M"], **kw)
    assert a.names == b.names and len(a.time) > 10
    assert a.data.tobytes() == b.data.tobytes() and a.time.tobytes() == b.time.tobytes()
    assert b.manifest["model_exchange"]["M"] == a.manifest["model_exchange"]["M"]
    assert b.manifest["fmus"]["M"]["kind"] == ("fmi3-me" if fmi == "3.0" else "fmi2-me")


def _run_quarter_car(cls, fmu):
    """The native QuarterCar through its Model Exchange interface: a road step down and up
    again (the wheel lifts off and lands: state events), 1 ms steps, a state saved and
    restored half-way; returns (outputs per step, events)."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type in ("Real", "Float64")]
    inst = cls("qc", fmu, md, tolerance=1e-8)
    rows = []
    try:
        inst.instantiate()
        inst.setup_experiment(0.0)
        inst.set_boolean([vr["tyre_lift_off"]], [True])
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        saved = None
        for k in range(300):
            t = k * 1e-3
            inst.set_real([vr["y_g"]], [-0.15 if 0.05 <= t < 0.12 else 0.0])
            if k == 150:
                saved = inst.get_state(t)
            rows.append(inst.get_real(outs))
            inst.do_step(t, 1e-3)
            if k == 160:                   # redo 150..160 from the saved state
                inst.set_state(saved, 0.150)
                inst.free_state(saved)
                for j in range(150, 161):
                    tj = j * 1e-3
                    inst.set_real([vr["y_g"]], [0.0])
                    rows.append(inst.get_real(outs))
                    inst.do_step(tj, 1e-3)
        return np.array(rows), inst.n_events
    finally:
        inst.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_native_twin_through_me_isolated_gives_the_in_process_bits(native_fmus,
                                                                   native_fmi3_fmus, fmi):
    fmu = (native_fmus if fmi == 2 else native_fmi3_fmus)["QuarterCar"]
    a, na = _run_quarter_car(ModelExchangeInstance, fmu)
    b, nb = _run_quarter_car(IsolatedModelExchangeInstance, fmu)
    assert a.shape == b.shape and a.tobytes() == b.tobytes()
    assert na == nb >= 2                          # lift-off and landing


def test_in_process_me_crash_is_named_by_the_breadcrumbs(tmp_path, osc, crash_fmu_me):
    """Not isolated, a segfault in fmi2GetDerivatives takes the process down (as a
    co-simulation FMU's does: tests/orchestrator/test_inproc_crash.py). The run is long
    enough (5000 macro steps before the fault: several flushes) for its rows to be flushed
    first: results.csv keeps whole rows, each the bits of the same run without the fault,
    the manifest says 'incomplete' and how many rows it flushed; the breadcrumbs name the
    component, its integration and the step."""
    from orchestrator import breadcrumbs
    h, fail = 1e-3, 5.0
    ssp = crash_system(tmp_path / "sys", crash_fmu_me, osc, fault="segv", where="derivatives",
                       fail_time=fail)
    out, crumbs = tmp_path / "out", tmp_path / "crumbs"
    p = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(ssp), "--step", str(h),
                        "--stop-time", "6", "--out", str(out), "--quiet", "--breadcrumbs",
                        str(crumbs)], capture_output=True, text=True, timeout=120)
    assert p.returncode == -11, p.stderr                        # SIGSEGV
    where = breadcrumbs.describe(breadcrumbs.read(crumbs))
    assert where == ("in the integration of its states (fmi2SetTime, fmi2GetDerivatives, ...) "
                     "of component 'F' at t=5 (stepping)"), where
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "incomplete"
    written = man["results_written"]["rows"]
    text = (out / "results.csv").read_text()
    assert text.endswith("\n")                  # whole rows: each flush writes whole lines
    header, rows = _rows(out)
    assert 0 < written <= len(rows) <= round(fail / h) + 1      # rows up to t = 5 s at most
    assert rows[written - 1][0] == pytest.approx(man["results_written"]["time"])
    ok = simulate(crash_system(tmp_path / "ok", crash_fmu_me, osc, fault="none"),
                  stop_time=fail, step=h, progress=False)
    assert header == ["time", *ok.names]
    kept = np.array(rows)
    want = np.column_stack([ok.time, ok.data])[:len(kept)]
    assert kept.tobytes() == want.tobytes()      # the flushed rows are the run's own bits


def test_sigterm_ends_an_in_process_me_hang_with_its_results(tmp_path, osc, crash_fmu_me):
    """Not isolated, an endless loop in fmi2GetDerivatives: SIGTERM ends the run (exit 130)
    with the rows before the hang and a message naming the component and the step."""
    import signal
    import time
    ssp = crash_system(tmp_path / "sys", crash_fmu_me, osc, fault="hang", where="derivatives")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", str(ssp), "--step",
                             str(H), "--stop-time", "1", "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "manifest.json").is_file() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)                        # well inside the endless loop by now
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == EXIT_CODES["SimulationInterrupted"], err
    assert ("in the integration of its states (fmi2SetTime, fmi2GetDerivatives, ...) of "
            "component 'F' at t=0.5") in err, err
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "interrupted" and man["last_good_time"] == pytest.approx(0.5)
    assert len(_rows(out)[1]) == 6
