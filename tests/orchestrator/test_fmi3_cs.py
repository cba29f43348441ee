"""FMI 3.0 co-simulation components and FMU-requested termination (docs/orchestrator.md,
"Components").

References: FMPy's own ``simulate_fmu`` of the same FMU (co-simulation: equal at the same
communication points; the only difference allowed is the rounding of the time grid, FMPy
accumulating ``t += h`` and the master computing ``t0 + n h``, 1e-12 of the range), and
closed forms (the mixed FMI 2.0 + 3.0 system is a ramp integrated by a zero-order hold).
"""
import json
import re
import zipfile

import fmpy
import numpy as np
import pytest

from c_fmus.conftest_helpers import cs_fmus  # noqa: F401 (fixture)
from orch_testlib import connector, write_ssp
from orchestrator import ConnectionError_, FMUError, ParameterError, SimulationError, simulate
from orchestrator.cli import main as orchestrator_main
from orchestrator.component import FMI2_CS, FMI3_CS
from orchestrator.system import read_fmu

GRID = 1e-12     # time-grid rounding (module docstring), relative to the signal's range


def one(tmp_path, fmus, name, cons=(), tag=""):
    return write_ssp(tmp_path / f"{name}{tag}", [("A", name, list(cons), "")], [], fmus=fmus)


def run(ssp, **kw):
    kw.setdefault("progress", False)
    return simulate(ssp, **kw)


def fmpy_run(fmu, stop, h, start_values=None):
    return fmpy.simulate_fmu(str(fmu), stop_time=stop, output_interval=h,
                             fmi_type="CoSimulation", start_values=start_values or {})


def assert_same_points(ours, ref, names, n=None):
    """Every output of FMPy's run equals ours at the common communication points."""
    n = n if n is not None else len(ref)
    np.testing.assert_allclose(ours.time[:n], ref["time"][:n], rtol=0, atol=1e-12)
    for name in names:
        a, b = np.asarray(ours[f"A.{name}"][:n], float), np.asarray(ref[name][:n], float)
        scale = max(1.0, float(np.ptp(b)), float(np.abs(b).max()))
        assert np.abs(a - b).max() <= GRID * scale, name


# --------------------------------------------------------------------------- against FMPy

@pytest.mark.parametrize("name, h, start, outputs", [
    ("fmi3_stair", 0.01, {}, ["y", "n"]),
    ("fmi3_stair", 0.1, {"period": 0.07}, ["y", "n"]),     # several events in one step
    ("fmi3_gain", 0.01, {"u": 1.5, "k": -3.0}, ["y", "x"]),
    ("fmi3_early", 0.1, {"period": 0.27}, ["y", "n"]),
    ("fmi3_types", 0.1, {}, ["y_f32", "y_f64", "y_i8", "y_u8", "y_i16", "y_u16", "y_i32",
                             "y_u32", "y_i64", "y_u64", "y_bool", "n_label", "blob_sum"]),
])
def test_fmi3_double_equals_fmpy_at_the_communication_points(cs_fmus, tmp_path, name, h,
                                                              start, outputs):
    ssp = one(tmp_path, cs_fmus, name)
    ours = run(ssp, stop_time=1.0, step=h, record="all",
               overrides=[f"A.{k}={v}" for k, v in start.items()])
    ref = fmpy_run(cs_fmus[name], 1.0, h, start)
    assert ours.status == "ok" and len(ours.time) == len(ref)
    assert ours.manifest["fmus"]["A"]["kind"] == FMI3_CS
    assert_same_points(ours, ref, outputs)
    if name == "fmi3_stair":     # the stair itself: y = height floor(t / period)
        period = start.get("period", 0.25)
        want = 1.5 * np.floor(ours.time / period + 1e-9)
        np.testing.assert_allclose(ours["A.y"], want, rtol=0, atol=1e-12)


def test_early_returns_are_continued_to_the_communication_point(cs_fmus, tmp_path):
    """fmi3_early may return early (mightReturnEarlyFromDoStep): the master lets it and
    continues from lastSuccessfulTime, so the sawtooth is exact at every point; FMPy, which
    does not allow early return, gives the same values (test above)."""
    ours = run(one(tmp_path, cs_fmus, "fmi3_early"), stop_time=1.0, step=0.1, record="all",
               overrides=["A.period=0.27"])
    assert ours.manifest["early_returns"] == {"A": 3}     # at 0.27, 0.54, 0.81: inside steps
    np.testing.assert_allclose(ours["A.y"], ours.time - 0.27 * np.floor(ours.time / 0.27),
                               rtol=0, atol=1e-12)
    assert list(ours["A.n"][[2, 3, 5, 6, 8, 9]]) == [0, 1, 1, 2, 2, 3]


def test_every_scalar_type_through_connections_parameters_and_records(cs_fmus, tmp_path):
    """A -> B over one connection per type (Float32 .. UInt64, Boolean): B's outputs are A's
    plus one (Float32 doubled, Boolean negated); String and Binary are parameters."""
    kinds = ["f32", "f64", "i8", "u8", "i16", "u16", "i32", "u32", "i64", "u64", "bool"]
    ssp = write_ssp(tmp_path / "types",
                    [("A", "fmi3_types", [], ""), ("B", "fmi3_types", [], "")],
                    [("A", f"y_{k}", "B", f"u_{k}") for k in kinds], fmus=cs_fmus)
    r = run(ssp, stop_time=0.3, step=0.1, record="all",
            overrides=["A.label=hello", "B.blob=0a0b", "A.u_i8=-128", "A.u_u64=41"])
    a, b = {k: r[f"A.y_{k}"][-1] for k in kinds}, {k: r[f"B.y_{k}"][-1] for k in kinds}
    assert a["f32"] == 1.0 and b["f32"] == 2.0                 # 2 * 0.5, 2 * 1.0
    assert a["f64"] == 2.25 and b["f64"] == 3.25
    assert a["i8"] == -127 and b["i8"] == -126
    assert a["u8"] == 201 and b["u8"] == 202 and a["u16"] == 60001 and b["u16"] == 60002
    assert a["i16"] == -299 and a["i32"] == -69999 and b["u32"] == 3000002
    assert a["i64"] == -4 and b["i64"] == -3 and a["u64"] == 42 and b["u64"] == 43
    assert a["bool"] == 0 and b["bool"] == 1
    assert r["A.n_label"][-1] == 5 and r["B.n_label"][-1] == 4        # 'hello', 'newt'
    assert r["A.blob_sum"][-1] == 253 and r["B.blob_sum"][-1] == 21   # 1+2+250, 10+11
    saved = json.loads(json.dumps(r.manifest["parameters"]))       # JSON-ready
    assert saved["A.label"]["value"] == "hello" and saved["B.blob"]["value"] == "0a0b"


@pytest.mark.parametrize("override, words", [
    ("A.u_i8=128", "out of the range -128..127 of Int8 'A.u_i8'"),
    ("A.u_u16=-1", "out of the range 0..65535 of UInt16 'A.u_u16'"),
    ("A.blob=xyz", "is not a valid Binary for 'A.blob'"),
])
def test_integer_ranges_and_binary_values_are_checked(cs_fmus, tmp_path, override, words):
    with pytest.raises(ParameterError, match=re.escape(words)):
        run(one(tmp_path, cs_fmus, "fmi3_types"), stop_time=0.1, step=0.1,
            overrides=[override])


@pytest.mark.parametrize("connection, cons, error, words", [
    (("A", "y_f32", "B", "u_i8"), [], ConnectionError_, "type mismatch: Real (Float32) -> "
                                                        "Integer (Int8)"),
    (("A", "label", "B", "label"), [], ConnectionError_, "must be output"),
    (None, [connector("u_f32", "input", "Integer")], ConnectionError_,
     "connector type Integer differs from FMU variable type Real (Float32)"),
    (None, [connector("u_f64", "input", "Real", "mm")], ConnectionError_,
     "connector unit 'mm' differs from FMU variable unit 'm'"),
])
def test_connector_types_and_units_of_fmi3_variables(cs_fmus, tmp_path, connection, cons,
                                                     error, words):
    ssp = write_ssp(tmp_path / "bad", [("A", "fmi3_types", [], ""),
                                       ("B", "fmi3_types", cons, "")],
                    [connection] if connection else [], fmus=cs_fmus)
    with pytest.raises(error, match=re.escape(words)):
        run(ssp, stop_time=0.1, step=0.1)


def test_ssp_real_connector_on_a_float32_variable_and_unit_conversion(cs_fmus, tmp_path):
    """SSP 1.0 has one Real: a Float32 or Float64 variable is a Real connector; the mm -> m
    conversion of the SSD units applies as for FMI 2.0."""
    ssp = write_ssp(tmp_path / "conv",
                    [("A", "fmi3_types", [connector("y_f32", "output", "Real", "m")], ""),
                     ("B", "fmi3_gain", [connector("u", "input", "Real", "m")], "")],
                    [("A", "y_f32", "B", "u")], fmus=cs_fmus)
    r = run(ssp, stop_time=0.2, step=0.1)
    assert r["B.u"][-1] == 1.0 and r["B.y"][-1] == 2.0


# --------------------------------------------------------------------------- refusals

def _patched(tmp_path, fmu, old, new):
    out = tmp_path / fmu.name
    with zipfile.ZipFile(fmu) as zi, zipfile.ZipFile(out, "w") as zo:
        for item in zi.infolist():
            data = zi.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                assert old in text
                data = text.replace(old, new).encode()
            zo.writestr(item, data)
    return out


@pytest.mark.parametrize("old, new, words", [
    ('<Float64 name="k" valueReference="1" causality="parameter" variability="fixed" '
     'start="2" unit="1" description="gain"/>',
     '<Float64 name="k" valueReference="1" causality="parameter" variability="fixed" '
     'start="2 2 2" unit="1" description="gain"><Dimension start="3"/></Float64>',
     "variable 'k' is an array (Float64 with <Dimension>"),
    ('  </ModelVariables>',
     '    <Clock name="tick" valueReference="9" causality="input" variability="discrete" '
     'intervalVariability="triggered"/>\n  </ModelVariables>',
     "variable 'tick' is a clock"),
])
def test_arrays_and_clocks_refused_before_loading(cs_fmus, tmp_path, old, new, words):
    bad = _patched(tmp_path, cs_fmus["fmi3_gain"], old, new)
    with pytest.raises(FMUError, match=re.escape(words)) as ei:
        read_fmu(bad, "G")
    assert ei.value.component == "G"


def test_capabilities_come_from_the_model_description(cs_fmus, tmp_path):
    from orchestrator.loader import capabilities_of
    caps = capabilities_of(read_fmu(cs_fmus["fmi3_early"], "E"))
    assert caps.kind == FMI3_CS and caps.rollback and caps.variable_step
    assert caps.early_return and not caps.c_entry_points
    caps2 = capabilities_of(read_fmu(cs_fmus["fmi2_terminate"], "T"))
    assert caps2.kind == FMI2_CS and caps2.rollback and caps2.c_entry_points
    no_state = _patched(tmp_path, cs_fmus["fmi3_gain"], 'canGetAndSetFMUState="true"',
                        'canGetAndSetFMUState="false"')
    assert not capabilities_of(read_fmu(no_state, "G")).rollback
    ssp = write_ssp(tmp_path / "nostate", [("G", "g", [], "")], [], fmus={"g": no_state})
    with pytest.raises(SimulationError, match="iterative coupling .* 'G'|G cannot get and set"):
        run(ssp, stop_time=0.1, step=0.05, coupling="iterative")


# --------------------------------------------------------------------------- termination

@pytest.mark.parametrize("name", ["fmi2_terminate", "fmi3_terminate"])
@pytest.mark.parametrize("path", ["python", "c", "adaptive-python", "adaptive-c"])
def test_fmu_requested_termination_ends_the_run(cs_fmus, tmp_path, monkeypatch, name, path):
    """The FMU asks to end at t_end = 0.5 (FMI 2.0: discard + fmi2Terminated; FMI 3.0:
    terminateSimulation): status ok, results up to the last completed communication point,
    the manifest names the component and its time; every stepping path."""
    if path.endswith("python"):
        monkeypatch.setenv("ORCHESTRATOR_STEP_KERNEL", "python")
    kw = dict(tolerance=1e-3, max_step=0.04) if path.startswith("adaptive") else dict(step=0.01)
    out = tmp_path / "run"
    r = run(one(tmp_path, cs_fmus, name, tag=path), stop_time=1.0, record="all", out_dir=out,
            **kw)
    end = r.manifest["ended_by"]
    assert r.status == "ok" and end["component"] == "A" and end["time"] == pytest.approx(0.5)
    assert end["end_time"] == r.time[-1] and 0.5 - 0.04 - 1e-9 <= r.time[-1] < 0.5
    np.testing.assert_allclose(r["A.y"], 2.0 * r.time, rtol=0, atol=1e-12)
    saved = json.loads((out / "manifest.json").read_text())
    assert saved["status"] == "ok" and saved["ended_by"]["component"] == "A"
    assert (out / "results.csv").read_text().count("\n") == len(r.time) + 1
    fixed_label = r.manifest["settings"].get("step_kernel")
    adaptive_label = (r.manifest.get("adaptive") or {}).get("kernel")
    label = adaptive_label if path.startswith("adaptive") else fixed_label
    if path.endswith("python"):
        assert label.startswith("python")
    elif name == "fmi2_terminate":
        assert label == "c"                     # the C kernels' path
    else:
        assert "no C entry points" in label     # FMI 3.0: the Python loops
    if not path.startswith("adaptive"):
        ref = fmpy_run(cs_fmus[name], 1.0, 0.01)       # FMPy also ends at the request
        assert ref["time"][-1] == pytest.approx(0.5)
        assert_same_points(r, ref, ["y"], n=len(r.time))


def test_termination_from_the_cli_exits_0_and_says_who(cs_fmus, tmp_path, capsys):
    ssp = one(tmp_path, cs_fmus, "fmi2_terminate")
    code = orchestrator_main(["run", str(ssp), "--step", "0.01", "--stop-time", "1",
                              "--out", str(tmp_path / "out")])
    assert code == 0
    printed = capsys.readouterr().out
    assert "ended at t=0.49 s by component 'A' (it asked to end at t=0.5 s)" in printed


def test_a_discard_without_termination_still_fails(cs_fmus, tmp_path):
    """Only a discard the FMU confirms as a termination request ends the run cleanly."""
    from orchestrator.fmu_instance import FMUInstance

    def never(self):
        return None
    ssp = one(tmp_path, cs_fmus, "fmi2_terminate")
    mp = pytest.MonkeyPatch()
    mp.setattr(FMUInstance, "requested_termination", never)
    try:
        with pytest.raises(FMUError, match=r"fmi2DoStep returned discard at t=0\.49"):
            run(ssp, stop_time=1.0, step=0.01)
    finally:
        mp.undo()


# --------------------------------------------------------------------------- mixed system

def _mixed(tmp_path, fmus, tag=""):
    """FMI 2.0 ramp r = a t (fmi2_terminate, its end beyond the run) -> FMI 3.0 gain and
    integrator: y = k r, x = the integral of the held r."""
    return write_ssp(tmp_path / f"mixed{tag}",
                     [("R", "fmi2_terminate", [], ""), ("G", "fmi3_gain", [], "")],
                     [("R", "y", "G", "u")], fmus=fmus)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_mixed_fmi2_fmi3_system_is_the_zero_order_hold_of_the_ramp(cs_fmus, tmp_path,
                                                                   algorithm):
    h, a, n = 0.01, 2.0, 100
    r = run(_mixed(tmp_path, cs_fmus, algorithm), stop_time=n * h, step=h, algorithm=algorithm,
            overrides=["R.t_end=1e9"], record="all")
    assert {c: r.manifest["fmus"][c]["kind"] for c in "RG"} == {"R": FMI2_CS, "G": FMI3_CS}
    k = np.arange(n + 1)
    # Jacobi holds r(t_j) over step j; Gauss-Seidel (R first) holds r(t_j+1)
    x = a * h * h * (k * (k - 1) / 2 if algorithm == "jacobi" else k * (k + 1) / 2)
    np.testing.assert_allclose(r["G.x"], x, rtol=1e-12, atol=1e-15)
    # the monolithic answer a t^2 / 2 lies within the hold error a t h / 2
    assert np.all(np.abs(r["G.x"] - a * r.time ** 2 / 2) <= a * r.time * h / 2 + 1e-12)
    np.testing.assert_allclose(r["G.y"], 2.0 * r["G.u"], rtol=0, atol=0)


@pytest.mark.parametrize("kw", [dict(tolerance=1e-4), dict(coupling="iterative", step=0.01)])
def test_mixed_system_with_error_control_and_iterative_coupling(cs_fmus, tmp_path, kw):
    """Both FMUs roll back (FMI 2.0 and 3.0 state get/set): rejected steps and iterations
    restore them; the integral stays within the hold error of the closed form."""
    r = run(_mixed(tmp_path, cs_fmus, "-".join(kw)), stop_time=1.0, overrides=["R.t_end=1e9"],
            record="all", **kw)
    ad = r.manifest["adaptive"]
    assert ad["rollback"] is True and "no C entry points" in ad["kernel"]
    steps = np.diff(r.time)
    bound = 2.0 * r.time[1:] * steps.max() / 2 + 1e-9
    assert np.all(np.abs(r["G.x"][1:] - r.time[1:] ** 2) <= bound)
    if "tolerance" in kw:
        assert ad["steps_rejected"] >= 0 and ad["steps_accepted"] == len(r.time) - 1
    else:
        assert ad["iterations_max"] >= 2        # the gain's input moves: it iterates
        np.testing.assert_allclose(r["G.x"], r.time ** 2, rtol=1e-6, atol=1e-9)
