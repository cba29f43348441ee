"""The FMI 3.0 native twins (build_native, newt_fmi3.c) against their FMI 2.0 twins.

Each pair is one build of one model (same C model, same shared layer, same generated header):
the FMI 3.0 twin validates, declares the same interface in FMI 3.0 terms, computes the same
bits under ``fmpy.simulate_fmu`` with the same inputs and step size, says the same things about
bad parameters and failed steps, keeps no NaN/Inf, saves and restores its state exactly (in the
same serialized bytes), enforces the FMI 3.0 co-simulation state table (LayerProbe), and many
of them run in one FMPy process that then exits normally.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from layer_util import LayerProbe, extract
from layer_util3 import ALLOWED, ERROR, STATES, Raw3
from test_hosts import INPUT_AMP, INPUT_BASE

import build_native

HERE = Path(__file__).resolve().parent
STOP, H = 2.0, 1e-3
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def pairs(native_fmus, native_fmi3_fmus):
    assert set(native_fmus) == set(native_fmi3_fmus) and native_fmus
    return [(name, native_fmus[name], native_fmi3_fmus[name]) for name in sorted(native_fmus)]


# ---------------------------------------------------------------------------------- packaging

def test_every_fmi3_twin_validates_without_a_message(native_fmi3_fmus):
    for name, path in native_fmi3_fmus.items():
        assert validate_fmu(str(path)) == [], name
        assert read_model_description(str(path)).fmiVersion == "3.0", name


def test_same_interface_and_token_as_the_fmi2_twin(native_fmus, native_fmi3_fmus):
    """instantiationToken = the FMI 2.0 GUID; every variable with the same value reference,
    causality, variability, initial, start, unit, min, max, nominal and description, its type
    in FMI 3.0 terms; the same output dependencies and default experiment; plus the
    independent variable time after the declared ones."""
    def interface(path, fmi3):
        md = read_model_description(str(path))
        variables = [v for v in md.modelVariables if v.causality not in ("independent", "local")]
        rows = [(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial,
                 str(v.start), v.unit, v.min, v.max, v.nominal, v.description)
                for v in variables]
        if not fmi3:
            rows = [(r[0], r[1], FMI3_TYPES[r[2]], *r[3:]) for r in rows]
        deps = [(u.variable.name, [d.name for d in u.dependencies]) for u in md.outputs]
        return md, rows, deps, (md.defaultExperiment.stopTime, md.defaultExperiment.stepSize)

    for name, p2, p3 in pairs(native_fmus, native_fmi3_fmus):
        md2, *facts2 = interface(p2, False)
        md3, *facts3 = interface(p3, True)
        assert md3.guid == md2.guid, name
        assert facts3 == facts2, name
        # FMI 3.0 names each event indicator by a local variable after time
        locals3 = [v for v in md3.modelVariables if v.causality == "local"]
        assert [v.name for v in locals3] == [e.variable.name for e in md3.eventIndicators], name
        assert len(locals3) == int(md2.numberOfEventIndicators or 0), name
        assert [v.valueReference for v in locals3] == list(
            range(len(facts2[0]) + 1, len(facts2[0]) + 1 + len(locals3))), name
        (time,) = [v for v in md3.modelVariables if v.causality == "independent"]
        assert (time.name, time.valueReference, time.unit) == ("time", len(facts2[0]), "s")
        cs = md3.coSimulation
        assert cs.needsExecutionTool is False and cs.canGetAndSetFMUstate  # FMPy's spelling
        assert cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
        assert cs.hasEventMode is False and cs.mightReturnEarlyFromDoStep is False
        assert [u.name for u in md3.unitDefinitions] == sorted(
            {u.name for u in md2.unitDefinitions} | {"s"})


def test_sources_build_description_and_binaries_are_complete(native_fmi3_fmus):
    for name, path in native_fmi3_fmus.items():
        with zipfile.ZipFile(path) as zf:
            files = set(zf.namelist())
            build = ET.fromstring(zf.read("sources/buildDescription.xml"))
        assert build.get("fmiVersion") == "3.0"
        (config,) = build.findall("BuildConfiguration")
        assert config.get("modelIdentifier") == name
        listed = [f.get("name") for f in config.iter("SourceFile")]
        assert "newt_fmi3.c" in listed and "newt_fmi2.c" not in listed
        c_files = {f[len("sources/"):] for f in files if f.startswith("sources/") and
                   f.endswith(".c")}
        assert set(listed) == c_files, name
        assert "sources/model_interface.h" in files and "sources/newt_layer.h" in files
        assert f"binaries/x86_64-linux/{name}.so" in files
        if shutil.which(build_native.MINGW):
            assert f"binaries/x86_64-windows/{name}.dll" in files
        assert not any(f.startswith(("binaries/linux64", "binaries/win64")) for f in files)


@pytest.mark.skipif(shutil.which("x86_64-w64-mingw32-objdump") is None,
                    reason="x86_64-w64-mingw32-objdump (binutils-mingw-w64) not installed")
def test_fmi3_win64_dlls_import_only_the_system_runtime(native_fmi3_fmus, tmp_path):
    for name, path in native_fmi3_fmus.items():
        with zipfile.ZipFile(path) as zf:
            dll = zf.extract(f"binaries/x86_64-windows/{name}.dll", tmp_path)
        out = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", dll], capture_output=True,
                             text=True, check=True).stdout
        dlls = {d.lower() for d in re.findall(r"DLL Name: (\S+)", out)}
        assert dlls <= {"kernel32.dll", "msvcrt.dll"}, (name, dlls)
        exported = set(re.findall(r"\]\s+(fmi[23]\w+)", out))
        assert {"fmi3DoStep", "fmi3InstantiateCoSimulation"} <= exported
        assert not any(e.startswith("fmi2") for e in exported), name


# ---------------------------------------------------------------------------------- bits

def _inputs(path) -> np.ndarray | None:
    """BASE + AMP sin(2 pi t) on every Real input the host tests drive (test_hosts), sampled at
    every communication point."""
    md = read_model_description(str(path))
    names = [v.name for v in md.modelVariables if v.causality == "input" and
             v.type in ("Real", "Float64") and INPUT_AMP.get(v.name)]
    if not names:
        return None
    t = np.arange(0.0, STOP + H / 2, H)
    cols = [("time", t)] + [(n, INPUT_BASE.get(n, 0.0) + INPUT_AMP[n] *
                             np.sin(2 * math.pi * t)) for n in names]
    return np.array(list(zip(*[c for _, c in cols], strict=True)),
                    dtype=[(n, float) for n, _ in cols])


def test_fmi3_twin_equals_the_fmi2_twin_bit_for_bit_under_fmpy(native_fmus, native_fmi3_fmus):
    """fmpy.simulate_fmu, the same inputs and step size: every output at every communication
    point equal bit for bit (np.array_equal on the float64 values)."""
    for name, p2, p3 in pairs(native_fmus, native_fmi3_fmus):
        signals = _inputs(p2)
        kw = dict(stop_time=STOP, step_size=H, output_interval=H, input=signals)
        a, b = simulate_fmu(str(p2), **kw), simulate_fmu(str(p3), **kw)
        assert a.dtype.names == b.dtype.names and len(a) == len(b) == round(STOP / H) + 1
        for out in a.dtype.names:
            assert np.array_equal(a[out], b[out]), (name, out)
            if a[out].dtype.kind == "f":
                assert np.all(np.isfinite(b[out])), (name, out)


# ---------------------------------------------------------------------------------- behaviour

def _collect_fmi2(fmu_dir, params: dict, inputs: dict, steps=3):
    """(messages, statuses) of an FMI 2.0 run with FMPy's FMU2Slave and a recording logger."""
    from fmpy.fmi1 import FMICallException
    from layer_util import Collector, set_values, slave

    col = Collector()
    fmu, variables = slave(fmu_dir, col)
    statuses = []
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        set_values(fmu, variables, params)
        try:
            fmu.exitInitializationMode()
            statuses.append(0)
            set_values(fmu, variables, inputs)
            for k in range(steps):
                try:
                    fmu.doStep(k * H, H)
                    statuses.append(0)
                except FMICallException as exc:
                    statuses.append(exc.status)
        except FMICallException as exc:
            statuses.append(exc.status)
    finally:
        fmu.freeInstance()
    return [m[1] for m in col.messages], statuses


def _collect_fmi3(fmu_dir, params: dict, inputs: dict, steps=3):
    """The same as :func:`_collect_fmi2` through the raw FMI 3.0 calls (layer_util3)."""
    raw = Raw3(fmu_dir)
    inst = raw.instance("inst", logging=True)
    statuses = []
    try:
        st = inst.init(**params)
        statuses.append(st)
        if st == 0:
            for n, value in inputs.items():
                assert inst.set(raw.types[n], [n], [value]) == 0
            statuses += [inst.step(k * H, H) for k in range(steps)]
    finally:
        inst.free()
    return raw.texts(), statuses


def _bad_parameter(path):
    """A Real parameter with a declared min and a value below it."""
    md = read_model_description(str(path))
    for v in md.modelVariables:
        if v.causality == "parameter" and v.type == "Float64" and v.min is not None:
            return v.name, float(v.min) - 1.0
    return None


def test_same_messages_as_the_fmi2_twin(native_fmus, native_fmi3_fmus, tmp_path):
    """An invalid parameter (below its declared min) and a NaN input: the FMI 3.0 twin logs
    the FMI 2.0 twin's text, word for word, and returns the same statuses (Error at exit
    initialisation; Discard for the step where the NaN reaches an output)."""
    checked = discards = 0
    for name, p2, p3 in pairs(native_fmus, native_fmi3_fmus):
        d2, d3 = extract(p2, tmp_path / name / "2"), extract(p3, tmp_path / name / "3")
        bad = _bad_parameter(p3)
        if bad:
            m2, s2 = _collect_fmi2(d2, {bad[0]: bad[1]}, {})
            m3, s3 = _collect_fmi3(d3, {bad[0]: bad[1]}, {})
            assert s2 == s3 == [ERROR], (name, s2, s3)
            assert m3 == m2 and any(f"'{bad[0]}'" in m for m in m3), (name, m2, m3)
            checked += 1
        md = read_model_description(str(p3))
        real_inputs = [v.name for v in md.modelVariables if v.causality == "input" and
                       v.type == "Float64"]
        if real_inputs:  # one step: after a discard FMI 2.0 is in stepFailed, FMI 3.0 not
            m2, s2 = _collect_fmi2(d2, {}, {real_inputs[0]: float("nan")}, steps=1)
            m3, s3 = _collect_fmi3(d3, {}, {real_inputs[0]: float("nan")}, steps=1)
            assert s3 == s2, (name, s2, s3)
            assert m3 == m2, (name, m2, m3)
            discards += s3 == [0, 2]  # fmi2Discard / fmi3Discard, with the same message
            checked += 1
    assert checked >= 6 and discards >= 3, (checked, discards)


def test_a_discarded_fmi3_step_leaves_the_fmu_as_before_and_can_be_repeated(native_fmi3_fmus,
                                                                            tmp_path):
    """fmi3Discard: the FMU is as before the call (outputs unchanged, finite) and still in
    StepMode, so the importer repeats the step with a finite input and gets what an
    undisturbed run gets."""
    name = "QuarterCar"
    raw = Raw3(extract(native_fmi3_fmus[name], tmp_path / name))
    outs = [v.name for v in raw.md.modelVariables if v.causality == "output" and
            v.type == "Float64"]
    a, b = raw.instance("a"), raw.instance("b")
    try:
        for inst in (a, b):
            assert inst.init() == 0 and inst.step(0.0, H) == 0
        before = a.get("Float64", outs)
        assert a.set("Float64", ["y_g"], [float("nan")]) == 0
        assert a.step(H, H) == 2
        # the input is what the importer set; with the earlier input back, the earlier outputs
        assert a.set("Float64", ["y_g"], [0.0]) == 0
        assert a.get("Float64", outs) == before and all(map(math.isfinite, before[1]))
        assert a.step(H, H) == 0
        assert b.step(H, H) == 0
        assert a.get("Float64", outs) == b.get("Float64", outs)
        assert a.last_step == ([False, False, False], 2 * H)
    finally:
        a.free()
        b.free()


def test_fmu_state_round_trip_and_the_same_bytes_as_the_fmi2_twin(native_fmus, native_fmi3_fmus,
                                                                 tmp_path):
    """Get, serialize, step on, deserialize into a second instance, set, step: bitwise the
    first continuation; and the serialized state equals the FMI 2.0 twin's after the same
    calls (one format, one GUID)."""
    from layer_util import Raw

    for name, p2, p3 in pairs(native_fmus, native_fmi3_fmus):
        raw3 = Raw3(extract(p3, tmp_path / name / "3"))
        raw2 = Raw(extract(p2, tmp_path / name / "2"))
        outs = [v.name for v in raw3.md.modelVariables if v.causality == "output" and
                v.type == "Float64"]
        a, b = raw3.instance("a"), raw3.instance("b")
        i2 = raw2.instance("a")
        try:
            assert a.init() == 0 and b.init() == 0
            assert i2.init() == 0
            for k in range(5):
                assert a.step(k * H, H) == 0 and i2.step(k * H, H) == 0
            st, handle = a.get_state()
            assert st == 0
            st, data = a.serialize(handle)
            assert st == 0
            st2, h2 = i2.get_state()
            assert i2.serialize(h2)[1] == data, name
            first = []
            for k in range(5, 10):
                assert a.step(k * H, H) == 0
                first.append(a.get("Float64", outs)[1])
            st, restored = b.deserialize(data)
            assert st == 0 and b.set_state(restored) == 0
            again = []
            for k in range(5, 10):
                assert b.step(k * H, H) == 0
                again.append(b.get("Float64", outs)[1])
            assert np.array(first).tobytes() == np.array(again).tobytes(), name
            for inst, hd in ((a, handle), (b, restored)):
                assert inst.free_state(hd) == 0
            assert i2.free_state(h2) == 0
        finally:
            a.free()
            b.free()
            i2.free()


# ---------------------------------------------------------------------------------- state table

@pytest.fixture(scope="module")
def probe3_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("newt_probe3")
    fmu = build_native.build_fmu(LayerProbe, HERE / "probe" / "LayerProbe.c", out / "fmu",
                                 skip_win64=True, fmi_version=3)
    return extract(fmu, out / "LayerProbe")


def test_fmi3_state_table_is_enforced_without_a_crash(probe3_dir):
    """Every call in every state on a fresh LayerProbe instance (in a subprocess: a crash
    fails this test): where the FMI 3.0 co-simulation state machine allows the call it does
    not fail with fmi3Error; elsewhere it returns fmi3Error with a message naming the call,
    and the instance is then Terminated (fmi3EnterInitializationMode refused)."""
    run = subprocess.run([sys.executable, str(HERE / "layer_util3.py"), "table", str(probe3_dir)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    rows = json.loads(run.stdout)
    assert len(rows) == len(STATES) * len(ALLOWED)
    for row in rows:
        where = (row["call"], row["state"], row["status"], row["messages"])
        if row["state"] in ALLOWED[row["call"]]:
            assert row["status"] != ERROR, where
        else:
            assert row["status"] == ERROR, where
            assert any(row["call"] in m for m in row["messages"]), where
            assert row["then_enter"] == ERROR, where


def test_fmi3_getters_in_instantiated_give_start_values_not_outputs(probe3_dir):
    raw = Raw3(probe3_dir)
    inst = raw.instance("probe")
    try:
        assert inst.get("Float64", ["k", "u"]) == (0, [2.0, 0.0])
        assert inst.get("String", ["label"]) == (0, ["abc"])
        since = len(raw.messages)
        assert inst.get("Float64", ["x"])[0] == ERROR
        assert any("has no value before the initialisation" in m for m in raw.texts(since))
    finally:
        inst.free()


def test_fmi3_instantiation_refusals_are_clear(probe3_dir):
    """Event mode, a wrong token, a blank name and Model Exchange: NULL with a message."""
    raw = Raw3(probe3_dir)
    cases = [dict(event_mode=True), dict(token="{nope}"), dict(name=" ")]
    expected = ["eventModeUsed must be false", "instantiationToken {nope} does not match",
                "instanceName must not be NULL or blank"]
    for kw, text in zip(cases, expected, strict=True):
        since = len(raw.messages)
        inst = raw.instance(**{"name": "probe", **kw})
        assert not inst.c, kw
        assert any(text in m for m in raw.texts(since)), (kw, raw.texts(since))
    since = len(raw.messages)
    assert not raw.fmi3InstantiateModelExchange(b"me", raw.token.encode(), None, False, True,
                                                None, raw._logger)
    assert any("co-simulation FMU only" in m for m in raw.texts(since))


# ---------------------------------------------------------------------------------- FMPy + exit

EXIT_SCRIPT = """
import sys
import fmpy
for path in sys.argv[1:]:
    result = fmpy.simulate_fmu(path, stop_time=1.0, output_interval=1e-3)
    assert len(result) == 1001, (path, len(result))
print("simulated", len(sys.argv) - 1)
"""


def test_fmpy_simulates_every_fmi3_and_fmi2_twin_in_one_process_then_exits_normally(
        native_fmus, native_fmi3_fmus):
    paths = [str(p) for p in native_fmi3_fmus.values()] + [str(p) for p in native_fmus.values()]
    proc = subprocess.run([sys.executable, "-c", EXIT_SCRIPT, *paths], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == f"simulated {len(paths)}"
