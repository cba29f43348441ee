"""Isolated components (orchestrator.isolation): an FMU in a child process.

The crash double ``tests/doubles/crash_fmus/isocrash`` dies by a segmentation fault, abort(),
exit(3) or an endless loop, in fmi2DoStep, fmi2ExitInitializationMode or fmi2GetReal; its FMI
3.0 twin ``isocrash3`` the same in fmi3DoStep, fmi3ExitInitializationMode or fmi3GetFloat64. Run
isolated from the command line, each case must end with exit code 19 (ComponentCrashError), one
line on stderr naming the component, the FMI call, the simulation time and the signal, the rows
up to the last completed step in results.csv and a manifest saying 'failed' with the same facts.
An isolated FMU must give bit-identical results to the in-process run (the crash double's
no-fault run; the native Newt set, fixed step and error-controlled).
"""
import csv
import json
import math
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from c_fmus.conftest_helpers import cs_fmus  # noqa: F401 (fixture)
from crash_fmus.crash_lib import (  # noqa: F401 (the fixtures)
    CAUSES,
    TIMEOUT,
    crash_fmu,
    crash_fmu3,
    crash_system,
)
from orch_testlib import fmus, write_ssp  # noqa: F401 (fixture)
from orchestrator import ComponentCrashError, SimulationError, simulate
from orchestrator.cli import EXIT_CODES
from orchestrator.isolation import ANNOTATION_TYPE
from reltest_lib import fault_system, rel_fault_fmu  # noqa: F401 (fixture)

PY = sys.executable
H = 0.1
# where -> (the FMU's call named, the master's call it travelled with, time, rows kept)
WHERE = {
    "doStep": ("fmi2DoStep", "fmi2DoStep", 0.5, 6),
    "getReal": ("fmi2GetReal", "fmi2DoStep", 0.6, 6),     # read with the doStep ending at 0.6
    "init": ("fmi2ExitInitializationMode", "fmi2ExitInitializationMode", 0.0, 0),
}


# the crash double's calls in FMI 3.0 (WHERE names their FMI 2.0 functions)
FMI3_CALLS = {"fmi2DoStep": "fmi3DoStep", "fmi2GetReal": "fmi3GetFloat64",
              "fmi2ExitInitializationMode": "fmi3ExitInitializationMode"}


def _crash(request, version):
    """``(crash double of that FMI version, its name of an FMI 2.0 call)``."""
    if version == 2:
        return request.getfixturevalue("crash_fmu"), lambda name: name
    return request.getfixturevalue("crash_fmu3"), lambda name: FMI3_CALLS.get(name, name)


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def crash(request):
    return _crash(request, request.param)


#: every fault in every call for FMI 2.0; for FMI 3.0 (the same proxy and host, its own op
#: table) every fault in fmi3DoStep in the default tier, in the other calls in the long tier
CRASH_CASES = [pytest.param(v, fault, where, id=f"fmi{v}-{fault}-{where}",
                            marks=pytest.mark.long if v == 3 and where != "doStep" else ())
               for v in (2, 3) for fault in CAUSES for where in WHERE]


@pytest.fixture(scope="module")
def osc(fmus):
    return fmus["orchtest_oscillator"]


def _run_cli(ssp, out, *extra, timeout=120):
    cmd = [PY, "-m", "orchestrator", "run", str(ssp), "--step", str(H), "--stop-time", "1",
           "--out", str(out), "--quiet", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def _rows(out):
    with open(out / "results.csv") as f:
        return [r for r in csv.reader(f)][1:]


@pytest.mark.parametrize("version,fault,where", CRASH_CASES)
def test_crash_of_an_isolated_fmu_is_a_clear_error_with_results_kept(tmp_path, osc, request,
                                                                     version, fault, where):
    crash_fmu, named = _crash(request, version)
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc, fault=fault, where=where)
    extra = ["--isolate", "F"] + (["--call-timeout", str(TIMEOUT)] if fault == "hang" else [])
    p = _run_cli(ssp, tmp_path / "out", *extra)
    sig, cause = CAUSES[fault]
    call, sent_with, t, nrows = WHERE[where]
    call, sent_with = named(call), named(sent_with)
    assert p.returncode == EXIT_CODES["ComponentCrashError"] == 19, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error[ComponentCrashError]: "), p.stderr
    verb = "hung" if fault == "hang" else "crashed"
    where_txt = call if call == sent_with else f"{call} (sent with {sent_with})"
    assert f"component 'F' {verb} in {where_txt} at t={t:g}: " in lines[0], lines[0]
    assert cause in lines[0], lines[0]
    assert re.search(r"\(pid \d+\)", lines[0]), lines[0]
    out = tmp_path / "out"
    rows = _rows(out)
    assert len(rows) == nrows
    if nrows:
        times = [float(r[0]) for r in rows]
        assert times == pytest.approx([H * k for k in range(nrows)], abs=1e-12)
        y = [float(r[1 + _header(out).index("F.y")]) for r in rows]
        assert y[1:] == pytest.approx([tk + x for tk, x in zip(times[1:], _osc(out), strict=False)])
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "failed"
    f = m["failure"]
    assert (f["type"], f["component"], f["call"], f["signal"]) == \
        ("ComponentCrashError", "F", call, sig)
    assert f["cause"] == ("timeout" if fault == "hang" else "exit" if fault == "exit"
                          else "signal")
    assert f["time"] == pytest.approx(t)
    assert m["last_good_time"] == (pytest.approx(0.5) if nrows else None)
    assert m["settings"]["isolated"] == {"F": TIMEOUT if fault == "hang" else None}
    assert any("isolated process" in line for line in m["fmu_log"]["F"])


def _header(out):
    with open(out / "results.csv") as f:
        return next(csv.reader(f))[1:]


def _osc(out):
    """A.x at the start of each step (F.u = A.x, zero-order hold), rows 0..n-2."""
    col = _header(out).index("A.x")
    return [float(r[1 + col]) for r in _rows(out)[:-1]]


def test_isolated_run_is_bit_identical_and_keeps_rollback(tmp_path, osc, crash):
    """No fault: same bits in-process and isolated, fixed step and error-controlled (the
    double can get/set its state, and isolation forwards that)."""
    crash_fmu, _ = crash
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc, fault="none")
    for kw in ({"step": H}, {"step": 0.01, "tolerance": 1e-4}):
        a = simulate(ssp, stop_time=1.0, progress=False, **kw)
        b = simulate(ssp, stop_time=1.0, progress=False, isolate=["F"], **kw)
        assert a.time.tobytes() == b.time.tobytes()
        assert a.data.tobytes() == b.data.tobytes()
        assert b.manifest["settings"]["isolated"] == {"F": None}
        if "tolerance" in kw:
            # an isolated FMU keeps its capabilities: F can still roll back
            assert "F" not in b.manifest["adaptive"]["cannot_roll_back"]



def test_cache_folder_deleted_between_two_runs_is_made_again(tmp_path, osc, crash_fmu,
                                                             monkeypatch):
    """The cache folder may be deleted between two runs of one process: the second run
    extracts and builds the proxy anew (no stale path of the first), with the same bits."""
    import shutil

    from orchestrator import isolation
    cache = tmp_path / "cache"
    monkeypatch.setenv("ORCHESTRATOR_CACHE_DIR", str(cache))
    monkeypatch.setattr(isolation, "_STATE", {})
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc, fault="none")
    a = simulate(ssp, stop_time=0.2, step=H, progress=False, isolate=["F"])
    assert any(cache.glob("isolate_proxy-*.so")) and any((cache / "extract").iterdir())
    shutil.rmtree(cache)
    b = simulate(ssp, stop_time=0.2, step=H, progress=False, isolate=["F"])
    assert a.status == b.status == "ok"
    assert a.data.tobytes() == b.data.tobytes()
    assert any(cache.glob("isolate_proxy-*.so"))

def test_crash_through_the_api_raises_with_the_partial_result(tmp_path, osc, crash):
    crash_fmu, named = crash
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc, fault="segv")
    with pytest.raises(ComponentCrashError) as info:
        simulate(ssp, stop_time=1.0, step=H, progress=False, isolate="all")
    e = info.value
    assert (e.component, e.call, e.signal, e.exit_code) == \
        ("F", named("fmi2DoStep"), "SIGSEGV", 19)
    assert e.result.status == "failed"
    assert len(e.result.time) == 6 and e.result.time[-1] == pytest.approx(0.5)
    # the process that ran the crash goes on: a new run in it works
    ok = simulate(crash_system(tmp_path / "ok", crash_fmu, osc), stop_time=1.0, step=H,
                  progress=False, isolate=["F"])
    assert ok.status == "ok" and len(ok.time) == 11


def test_ssd_annotation_isolates_a_component(tmp_path, osc, crash_fmu):
    ann = (f'<ssd:Annotations><ssc:Annotation type="{ANNOTATION_TYPE}">'
           '<Isolation isolated="true" callTimeout="1"/></ssc:Annotation></ssd:Annotations>')
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc, fault="hang",
                       annotation=ann)
    with pytest.raises(ComponentCrashError) as info:
        simulate(ssp, stop_time=1.0, step=H, progress=False)
    assert info.value.cause == "timeout" and info.value.call == "fmi2DoStep"
    assert info.value.result.manifest["settings"]["isolated"] == {"F": 1.0}


def test_bad_isolation_requests_are_refused_by_name(tmp_path, osc, crash_fmu):
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc)
    with pytest.raises(SimulationError, match=r"cannot isolate component 'X': .*it has A, F"):
        simulate(ssp, stop_time=1.0, step=H, progress=False, isolate=["X"])
    with pytest.raises(SimulationError, match="call timeout needs isolated components"):
        simulate(ssp, stop_time=1.0, step=H, progress=False, call_timeout=2)
    with pytest.raises(SimulationError, match="must be a positive number"):
        simulate(ssp, stop_time=1.0, step=H, progress=False, isolate=["F"], call_timeout=-1)


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def native_ssp(request, tmp_path_factory):
    """The front suspension over the session's native twins of one FMI version."""
    from newt_cosim.ssp import pack as ssp_pack
    out = tmp_path_factory.mktemp("iso_native")
    if request.param == 2:
        return ssp_pack.pack_ssp(request.getfixturevalue("native_fmus"),
                                 out / "NewtFrontSuspension-native.ssp")
    return ssp_pack.pack_ssp(request.getfixturevalue("native_fmi3_fmus"),
                             out / "NewtFrontSuspension-fmi3.ssp")


@pytest.mark.parametrize("kw", [{"step": 1e-3}, {"step": 1e-3, "tolerance": 1e-3}],
                         ids=["fixed", "adaptive"])
def test_native_newt_set_isolated_gives_identical_bits(native_ssp, kw):
    a = simulate(native_ssp, stop_time=1.5, progress=False, **kw)
    b = simulate(native_ssp, stop_time=1.5, progress=False, isolate="all", **kw)
    assert a.names == b.names and len(a.time) > 100
    assert a.time.tobytes() == b.time.tobytes()
    assert np.array_equal(a.data, b.data) and a.data.tobytes() == b.data.tobytes()
    assert set(b.manifest["settings"]["isolated"]) == set(b.manifest["fmus"])
    kinds = {f["kind"] for f in b.manifest["fmus"].values()}
    assert kinds == ({"fmi3-cs"} if native_ssp.stem.endswith("fmi3") else {"fmi2-cs"})


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_ends_a_hanging_isolated_call_with_results(tmp_path, osc, crash, sig):
    """No call timeout: SIGTERM/SIGINT while the isolated FMU loops forever in fmi2DoStep
    ends the run as interrupted (exit 130), the steps before the hang kept."""
    crash_fmu, named = crash
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc, fault="hang")
    out = tmp_path / "out"
    cmd = [PY, "-m", "orchestrator", "run", str(ssp), "--step", str(H), "--stop-time", "1",
           "--out", str(out), "--quiet", "--isolate", "F"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "manifest.json").is_file() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)        # well inside the endless fmi2DoStep by now
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == EXIT_CODES["SimulationInterrupted"], err
    assert f"interrupted by {sig.name} while component 'F' was in {named('fmi2DoStep')}" in err
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "interrupted" and m["last_good_time"] == pytest.approx(0.5)
    assert len(_rows(out)) == 6


def test_kinds_the_proxy_does_not_forward_are_refused_by_name():
    """FMI 2.0 and 3.0, co-simulation and Model Exchange, pass; an FMU of another version or
    without either interface gets a clear refusal before anything is loaded, naming the
    component and its version."""
    from types import SimpleNamespace

    from orchestrator import FMUError
    from orchestrator.isolation import check_isolatable
    for version, cs, me in (("1.0", object(), None), ("2.0", None, None)):
        comp = SimpleNamespace(name="G", model_description=SimpleNamespace(
            fmiVersion=version, coSimulation=cs, modelExchange=me))
        with pytest.raises(FMUError, match=rf"component 'G' cannot be isolated: .*FMI 2\.0 "
                                           rf"and 3\.0 co-simulation and Model Exchange only, "
                                           rf"this is FMI {version}"):
            check_isolatable(comp)
    for version in ("2.0", "3.0"):
        for cs, me in ((object(), None), (None, object()), (object(), object())):
            check_isolatable(SimpleNamespace(name="G", model_description=SimpleNamespace(
                fmiVersion=version, coSimulation=cs, modelExchange=me)))


def test_bad_isolation_annotation_names_file_and_component(tmp_path, osc, crash_fmu):
    from orchestrator import SSPError
    ann = (f'<ssd:Annotations><ssc:Annotation type="{ANNOTATION_TYPE}">'
           '<Isolation callTimeout="soon"/></ssc:Annotation></ssd:Annotations>')
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc, annotation=ann)
    with pytest.raises(SSPError, match=r"SystemStructure\.ssd: callTimeout='soon' must be a "
                                       r"positive number of seconds .*Component 'F'"):
        simulate(ssp, stop_time=1.0, step=H, progress=False)


def test_study_row_of_a_crashed_isolated_run_names_the_cause(tmp_path, osc, crash_fmu):
    """A study with isolate: the crashed run's row names component, call, time and signal;
    the other run succeeds."""
    from newt_cosim import study
    ssp = crash_system(tmp_path / "sys", crash_fmu, osc, fault="segv")
    s = study.study_from_dict(
        {"study": {"name": "iso", "application": "generic", "system": str(ssp),
                   "kpis": ["max(F.y)"]},
         "simulation": {"step": H, "stop_time": 1.0, "isolate": ["F"]},
         "parameters": {"F.fail_time": [0.35, 10.0]}}, "spec.toml")
    res = study.run_study(s, tmp_path / "study", serial=True, progress=False, plots=False)
    crashed, ok = res.rows
    assert crashed["status"] == "failed"
    assert crashed["error"].startswith("ComponentCrashError: component 'F' crashed in "
                                       "fmi2DoStep at t=0.3: ")  # the step 0.3 -> 0.4
    assert "killed by SIGSEGV" in crashed["error"]
    # F.y = t + A.x at the start of the step (zero-order hold), A.x = cos t (x0 = 1, k = m = 1):
    # the largest is at t = 1, 1 + cos(0.9)
    assert ok["status"] == "ok"
    assert ok["max(F.y)"] == pytest.approx(max(k * H + math.cos((k - 1) * H)
                                               for k in range(1, 11)), rel=1e-9)


# ------------------------------------------------------------------ FMI 3.0 co-simulation

FMI3_KINDS = ["f32", "f64", "i8", "u8", "i16", "u16", "i32", "u32", "i64", "u64", "bool"]
FMI3_CASES = {
    "stair": ([("A", "fmi3_stair", [], "")], [], {"step": 0.1}, ["A.period=0.07"]),
    "gain": ([("A", "fmi3_gain", [], "")], [], {"step": 0.01}, ["A.u=1.5", "A.k=-3"]),
    "gain-adaptive": ([("A", "fmi3_gain", [], "")], [], {"step": 0.01, "tolerance": 1e-4},
                      ["A.u=1.5"]),
    "early": ([("A", "fmi3_early", [], "")], [], {"step": 0.1}, ["A.period=0.27"]),
    "terminate": ([("A", "fmi3_terminate", [], "")], [], {"step": 0.01}, []),
    "types": ([("A", "fmi3_types", [], ""), ("B", "fmi3_types", [], "")],
              [("A", f"y_{k}", "B", f"u_{k}") for k in FMI3_KINDS], {"step": 0.1},
              ["A.label=hello", "B.blob=0a0b", "A.u_i8=-128", "A.u_u64=41"]),
}


@pytest.mark.parametrize("case", list(FMI3_CASES))
def test_fmi3_doubles_isolated_give_the_in_process_bits(cs_fmus, tmp_path, case):
    """Every FMI 3.0 double through the proxy: the same records bit for bit (every scalar
    type, String and Binary parameters, events inside a step), the same early returns (the
    out-arguments earlyReturn and lastSuccessfulTime forwarded), the same FMU-requested end
    (terminateSimulation forwarded), error-controlled with the state saved every step."""
    components, connections, kw, overrides = FMI3_CASES[case]
    ssp = write_ssp(tmp_path / case, components, connections, fmus=cs_fmus)
    a = simulate(ssp, stop_time=1.0, record="all", overrides=overrides, progress=False, **kw)
    b = simulate(ssp, stop_time=1.0, record="all", overrides=overrides, progress=False,
                 isolate="all", **kw)
    assert a.status == b.status == "ok" and a.names == b.names and len(a.time) > 5
    assert a.time.tobytes() == b.time.tobytes() and a.data.tobytes() == b.data.tobytes()
    assert set(b.manifest["settings"]["isolated"]) == {c[0] for c in components}
    assert b.manifest["fmus"]["A"]["kind"] == "fmi3-cs"
    for key in ("early_returns", "ended_by"):
        assert a.manifest.get(key) == b.manifest.get(key), key
    if case == "early":
        assert b.manifest["early_returns"] == {"A": 3}        # at 0.27, 0.54, 0.81
    if case == "terminate":
        assert b.manifest["ended_by"]["component"] == "A"
        assert b.manifest["ended_by"]["time"] == pytest.approx(0.5)
    if case == "types":       # A's outputs are its inputs plus one, B's A's plus one
        assert b["A.y_u64"][-1] == 42 and b["B.y_u64"][-1] == 43
        assert b["A.y_i8"][-1] == -127 and b["B.n_label"][-1] == 4
        assert b["A.n_label"][-1] == 5 and b["B.blob_sum"][-1] == 21


@pytest.mark.parametrize("isolated", [False, True], ids=["in-process", "isolated"])
def test_fmi3_state_is_forwarded_for_rollback(cs_fmus, isolated):
    """fmi3_gain (x += u h per step): a state saved at t = 0.1 and restored after a step undoes
    that step, in-process and isolated alike (what the error-controlled master's rollback
    does)."""
    from fmpy import read_model_description

    from orchestrator.fmi3_instance import FMI3Instance
    from orchestrator.isolation import IsolatedFMI3Instance
    path = cs_fmus["fmi3_gain"]
    cls = IsolatedFMI3Instance if isolated else FMI3Instance
    inst = cls("G", path, read_model_description(str(path)))
    assert getattr(inst, "isolated", False) is isolated
    try:
        inst.instantiate()
        inst.setup_experiment(0.0, 1.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        u, x = 0, 3                                     # value references
        inst.set_real([u], [1.5])
        inst.do_step(0.0, 0.1)
        state = inst.get_state()
        inst.do_step(0.1, 0.1)
        assert inst.get_real([x]) == [1.5 * 0.1 + 1.5 * 0.1]
        inst.set_state(state)
        assert inst.get_real([x]) == [1.5 * 0.1]
        inst.set_real([u], [-2.0])
        inst.do_step(0.1, 0.1)
        assert inst.get_real([x]) == [1.5 * 0.1 - 2.0 * 0.1]
        inst.free_state(state)
    finally:
        inst.close()


def test_a_macro_step_is_one_round_trip_in_both_fmi_versions(crash):
    """Inputs, doStep and outputs of a macro step travel as one request to the child (the
    SetReal/SetFloat64 values with the doStep, the outputs read with it), FMI 2.0 and 3.0
    alike; a state save is one more."""
    from fmpy import read_model_description

    from orchestrator.isolation import isolated_class
    path, _ = crash
    md = read_model_description(str(path))
    inst = isolated_class(md)("F", path, md)
    try:
        inst.instantiate()
        inst.setup_experiment(0.0, 1.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        u, y = 0, 1                                     # value references
        before = inst.requests()
        for k in range(100):
            inst.set_real([u], [0.5 * k])
            inst.do_step(0.01 * k, 0.01)
            assert inst.get_real([y]) == [0.01 * k + 0.01 + 0.5 * k]
        # the first get after the first step teaches the child what to read: one more
        assert inst.requests() - before == 100 + 1
        inst.free_state(inst.get_state())
        assert inst.requests() - before == 100 + 1 + 2
    finally:
        inst.close()


def test_serialised_state_round_trips_through_the_child(crash):
    """FMU state serialisation is forwarded (FMI 2.0 and 3.0): a state serialised at t = 0.3
    in the child, deserialised after more steps and set, puts the FMU back at t = 0.3."""
    from fmpy import read_model_description

    from orchestrator.isolation import isolated_class
    path, _ = crash
    md = read_model_description(str(path))
    inst = isolated_class(md)("F", path, md)
    v3 = md.fmiVersion == "3.0"
    try:
        inst.instantiate()
        inst.setup_experiment(0.0, 1.0)
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        u, y = 0, 1
        inst.set_real([u], [2.0])
        for k in range(3):
            inst.do_step(0.1 * k, 0.1)
        at_03 = inst.get_real([y])
        assert at_03 == [0.1 * 2 + 0.1 + 2.0]       # y = t + u after the step ending at 0.3
        state = inst.get_state()
        blob = (inst.fmu.serializeFMUState if v3 else inst.fmu.serializeFMUstate)(state)
        inst.free_state(state)
        assert len(blob) > 8
        for k in range(3, 6):
            inst.do_step(0.1 * k, 0.1)
        assert inst.get_real([y]) != at_03
        back = (inst.fmu.deserializeFMUState if v3 else inst.fmu.deSerializeFMUstate)(blob)
        inst.set_state(back)
        assert inst.get_real([y]) == at_03
        inst.do_step(0.3, 0.1)                      # the FMU's own time is 0.3 again
        assert inst.get_real([y]) == [0.3 + 0.1 + 2.0]
        inst.free_state(back)
    finally:
        inst.close()


@pytest.mark.parametrize("mode", ["discard", "error", "fatal", "nan", "get_error",
                                  "init_error"])
def test_fmu_status_faults_isolated_are_reported_as_in_process(tmp_path, osc, rel_fault_fmu,
                                                               mode):
    """An FMU that returns discard/error/fatal (or NaN) gives the in-process error, word for
    word, when isolated: the doStep the proxy posts without waiting (Jacobi) reports its
    status through the fmi2GetReal that collects it, and the master names fmi2DoStep and the
    step's start time as in-process (the reliability double, tests/doubles/rel_fmus)."""
    from orchestrator import OrchestratorError
    ssp = fault_system(tmp_path / "s", rel_fault_fmu, osc, mode)
    got = []
    for iso in (None, ["F"]):
        with pytest.raises(OrchestratorError) as info:
            simulate(ssp, stop_time=1.0, step=H, progress=False, isolate=iso)
        got.append(info.value)
    a, b = got
    assert type(a) is type(b) and str(a) == str(b)
    assert (a.component, a.status, a.time) == (b.component, b.status, b.time)
    assert a.result.data.tobytes() == b.result.data.tobytes()
    assert b.result.manifest["settings"]["isolated"] == {"F": None}



@pytest.mark.parametrize("posted", [True, False], ids=["posted", "waited"])
def test_a_posted_step_returns_at_once_and_its_collecting_call_tells_its_end(crash, posted):
    """A posted doStep (FMI 2.0 and 3.0 alike) returns before the child has stepped: here the
    child hangs in it, yet do_step returns, and the get of the outputs that collects it ends
    with the call timeout, naming the step; waited for, do_step itself ends so."""
    from fmpy import read_model_description

    from orchestrator.isolation import isolated_class
    path, named = crash
    md = read_model_description(str(path))
    fault, where = (0, 1) if md.fmiVersion == "2.0" else (3, 4)   # value references
    inst = isolated_class(md)("F", path, md, call_timeout=0.5)
    try:
        inst.instantiate()
        inst.setup_experiment(0.0, 1.0)
        inst.set_integer([fault, where], [4, 0])             # hang in doStep from t = 0.5
        inst.set_real([2], [0.5])
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        if posted:
            inst.post_steps()
        for k in range(5):
            inst.do_step(0.1 * k, 0.1)
            inst.get_real([1])
        if posted:
            inst.do_step(0.5, 0.1)        # returns: the child steps (hangs) meanwhile
            with pytest.raises(ComponentCrashError) as info:
                inst.get_real([1])
        else:
            with pytest.raises(ComponentCrashError) as info:
                inst.do_step(0.5, 0.1)
        assert info.value.cause == "timeout" and info.value.call == named("fmi2DoStep")
        assert str(info.value).startswith(f"component 'F' hung in {named('fmi2DoStep')}")
    finally:
        inst.close()


@pytest.mark.parametrize("case", ["gain", "terminate", "types"])
def test_fmi3_posted_steps_give_the_waited_and_the_in_process_bits(cs_fmus, tmp_path, case,
                                                                  monkeypatch):
    """Jacobi posts an isolated FMI 3.0 component's fmi3DoStep; its out-arguments come with
    the call that collects it: terminateSimulation ends the run where in process it does
    (the same rows and ended_by), and every record is the bits of the run whose steps are
    waited for and of the in-process run."""
    components, connections, kw, overrides = FMI3_CASES[case]
    ssp = write_ssp(tmp_path / case, components, connections, fmus=cs_fmus)
    names = [c[0] for c in components]
    runs = []
    for iso, post in ((None, "1"), (names, "1"), (names, "0")):
        monkeypatch.setenv("ORCHESTRATOR_ISOLATE_POST_STEPS", post)
        runs.append(simulate(ssp, stop_time=1.0, record="all", overrides=overrides,
                             progress=False, algorithm="jacobi", isolate=iso, **kw))
    a, b, c = runs
    for r in (b, c):
        assert r.names == a.names and r.time.tobytes() == a.time.tobytes()
        assert r.data.tobytes() == a.data.tobytes()
        assert r.manifest.get("ended_by") == a.manifest.get("ended_by")
    if case == "terminate":
        assert a.manifest["ended_by"]["component"] == "A" and a.time[-1] < 1.0
