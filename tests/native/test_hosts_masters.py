"""The native set in other masters.

(c) ``fmpy.simulate_fmu`` on every native FMU in one Python process, then a normal interpreter
exit (no ``os._exit``), FMI 2.0 and 3.0, co-simulation and Model Exchange: 100 processes each
in the long tier, 2 in the default tier, 0 crashes (the
PythonFMU set's exit teardown is the reason for this test: docs/native_hosts.md). (d) libcosim
runs the native SSP, packed with ``newt_cosim.ssp.pack.pack_ssp``, with no value set through
its API: every Real output equals our master's run of the same SSP within 1e-9 of the signal's
range; so does the native half-vehicle SSP (``newt_cosim.ssp.half.pack``). (e) FMPy's
``simulate_ssp`` runs it with the two shims of ``newt_cosim.bench.runners.fmpy_shims`` (both
still needed: checked here) and agrees with our master within 1e-9 of range.
"""

from __future__ import annotations

import ast
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from child_process import run_script

H = 1e-3
EXIT_RUNS = 100            # long tier
QUICK_EXIT_RUNS = 2        # default tier
HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def native_ssp(native_fmus, tmp_path_factory) -> Path:
    from newt_cosim.ssp import generate as ssp_gen
    from newt_cosim.ssp import pack as ssp_pack

    missing = set(ssp_gen.COMPONENTS) - set(native_fmus)
    if missing:
        pytest.skip(f"no native twin of {sorted(missing)} yet")
    return ssp_pack.pack_ssp(native_fmus, tmp_path_factory.mktemp("native_ssp") /
                             "NewtFrontSuspensionNative.ssp")


@pytest.fixture(scope="module")
def ours_native(native_ssp):
    """Our master on the native SSP, its DefaultExperiment at 1 ms, Jacobi with inputs held
    (the scheme libcosim's fixed-step algorithm and FMPy's loop use)."""
    from orchestrator import simulate

    return simulate(native_ssp, step=H, algorithm="jacobi", extrapolation=0, progress=False)


def _real_outputs() -> list[str]:
    """``Component.variable`` of every Real output of the system's components."""
    from newt_cosim.ssp import generate as ssp_gen

    return [f"{c}.{name}" for c, variables in ssp_gen.COMPONENTS.items()
            for name, causality, vtype, _ in variables
            if causality == "output" and vtype == "Real"]


def _agreement(ours, theirs: dict, what: str, rel=1e-9) -> dict:
    """Max |difference| / range per signal; asserts rel (a constant signal: absolute 1e-12)."""
    worst = {}
    for name, values in theirs.items():
        mine = np.asarray(ours[name])[:len(values)]
        diff = float(np.max(np.abs(np.asarray(values) - mine)))
        span = float(np.ptp(mine))
        worst[name] = diff / span if span > 0 else diff
        assert diff <= (rel * span if span > 0 else 1e-12), (what, name, diff, span)
    return worst


# --------------------------------------------------------------------------- (c) FMPy + exit

# (FMI version, interface, processes): every shape, a few processes in the default tier, many
# in the long tier
EXIT_CASES = [pytest.param(v, i, QUICK_EXIT_RUNS, id=f"fmi{v}-{i}-{QUICK_EXIT_RUNS}")
              for v in (2, 3) for i in ("CoSimulation", "ModelExchange")] + \
             [pytest.param(v, i, EXIT_RUNS, id=f"fmi{v}-{i}-{EXIT_RUNS}", marks=pytest.mark.long)
              for v in (2, 3) for i in ("CoSimulation", "ModelExchange")]


@pytest.mark.parametrize("version,interface,runs", EXIT_CASES)
def test_fmpy_simulate_fmu_on_all_native_fmus_then_a_normal_exit(request, version, interface,
                                                                  runs):
    """``runs`` processes (two at a time), each simulating every native FMU of the FMI
    ``version`` set in turn through ``interface`` for 1 s at 1 ms and ending with a normal
    interpreter exit: exit 0 every time, nothing on stderr about the heap."""
    fmus = request.getfixturevalue("native_fmus" if version == 2 else "native_fmi3_fmus")
    paths = [str(p) for p in fmus.values()]

    def one(_):
        proc = run_script(HERE / "fmpy_exit_run.py", "--fmi-type", interface, *paths,
                          timeout=300)
        return proc.returncode, proc.stdout.strip(), proc.stderr[-500:]

    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(one, range(runs)))
    bad = [r for r in results if r[0] != 0 or r[1] != f"simulated {len(paths)}"]
    print(f"fmpy.simulate_fmu ({interface}) on {len(paths)} FMI {version}.0 native FMUs + "
          f"normal exit: "
          f"{len(bad)} of {runs} processes failed")
    assert not bad, bad[:3]
    assert not any("corrupted" in r[2] or "free()" in r[2] for r in results)


# --------------------------------------------------------------------------- (d) libcosim

def _libcosim(ssp: Path, stop: float, names) -> tuple[np.ndarray, dict]:
    """libcosim on the bare archive (bindings applied by libcosim itself): (times, samples)
    of every Real output that our result also records."""
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.FATAL)
    ex = CosimExecution.from_ssp_file(str(ssp), step_size=int(round(H * 1e9)))
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    signals = [(c, v) for c, i in idx.items() for v in ex.slave_variables(i)
               if f"{c}.{v.name.decode()}" in names
               and CosimVariableType(v.type) == CosimVariableType.REAL
               and CosimVariableCausality(v.causality) == CosimVariableCausality.OUTPUT]
    n = int(round(stop / H))
    series = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(series)
    for c, v in signals:
        series.start_time_series(idx[c], v.reference, CosimVariableType.REAL)
    assert ex.simulate_until(int(round(stop * 1e9)))
    out, times = {}, None
    for c, v in signals:
        t, _, values = series.time_series_real_samples(idx[c], v.reference, from_step=0,
                                                      sample_count=n + 1)
        out[f"{c}.{v.name.decode()}"], times = np.asarray(values), np.asarray(t) * 1e-9
    return times, out


def test_libcosim_runs_the_native_ssp_as_our_master(native_ssp, ours_native):
    """The whole default scenario (DefaultExperiment, pothole included): every Real output of
    every component within 1e-9 of its range (measured: <= 2e-10, QuarterCar.N_t)."""
    stop = float(ours_native.time[-1])
    times, lib = _libcosim(native_ssp, stop, set(ours_native.names) & set(_real_outputs()))
    assert len(lib) >= 40 and len(times) >= int(round(stop / H))
    np.testing.assert_allclose(times, ours_native.time[:len(times)], rtol=0, atol=1e-9)
    worst = _agreement(ours_native, lib, "libcosim")
    print("libcosim vs our master on the native SSP, worst |diff|/range:",
          max(worst.items(), key=lambda kv: kv[1]))


def test_libcosim_runs_the_native_half_vehicle_ssp_as_our_master(native_fmus, tmp_path_factory):
    """NewtHalfVehicle over the native twins, its DefaultExperiment at 1 ms: every
    Real output of every component within 1e-9 of its range under libcosim and our master."""
    from newt_cosim.ssp import half
    from orchestrator import simulate

    missing = set(half.fmu_names()) - set(native_fmus)
    if missing:
        pytest.skip(f"no native twin of {sorted(missing)} yet")
    ssp = half.pack(native_fmus, tmp_path_factory.mktemp("native_half") /
                    "NewtHalfVehicleNative.ssp")
    ours = simulate(ssp, step=H, algorithm="jacobi", extrapolation=0, progress=False)
    outputs = {f"{c}.{name}" for c, variables in half.COMPONENTS.items()
               for name, causality, vtype, _ in variables
               if causality == "output" and vtype == "Real"}
    stop = float(ours.time[-1])
    times, lib = _libcosim(ssp, stop, set(ours.names) & outputs)
    assert len(lib) == len(outputs) and len(times) >= int(round(stop / H))
    np.testing.assert_allclose(times, ours.time[:len(times)], rtol=0, atol=1e-9)
    worst = _agreement(ours, lib, "libcosim")
    print("libcosim vs our master on the native half-vehicle SSP, worst |diff|/range:",
          max(worst.items(), key=lambda kv: kv[1]))


# --------------------------------------------------------------------------- (e) FMPy SSP

@pytest.mark.parametrize("whole", [False, pytest.param(True, marks=pytest.mark.long)],
                         ids=["6s", "whole"])
def test_fmpy_simulate_ssp_runs_the_native_ssp_with_the_two_shims(native_ssp, ours_native,
                                                                  tmp_path, monkeypatch, whole):
    """Unmodified, FMPy 0.3.32 fails on the native SSP exactly as on the PythonFMU one (no
    String parameters; the unconnected RigidLongitudinal.psi wired to TorqueProfile.T_r, so
    the step at 5.001 s is discarded: mu_f = inf); with bench_runners.fmpy_shims it runs
    past that step (the first 6 s; the long tier: the whole scenario) and agrees with our
    master within 1e-9 of range (measured: <= 6e-11)."""
    from newt_cosim.bench import runners as bench_runners

    folder = tmp_path / "ssp"
    with zipfile.ZipFile(native_ssp) as zf:
        zf.extractall(folder)
    # a fresh process: fmpy_as_is must run before the shims are installed
    proc = run_script(HERE / "fmpy_ssp_as_is.py", native_ssp, folder, repr(H), "6.0",
                      timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    as_is = ast.literal_eval(proc.stdout.strip().splitlines()[-1])
    assert "Unsupported type: String" in as_is["full parameter set"]
    assert "discard" in as_is["without String parameters"]

    import fmpy.ssp.simulation as fs

    # the shims patch FMPy in this process: undone after the test (monkeypatch restores the
    # values it saw first), so later tests see FMPy as it is
    monkeypatch.setattr(fs, "set_value", fs.set_value)
    monkeypatch.setattr(fs, "get_connections", fs.get_connections)
    bench_runners.fmpy_shims()
    stop = float(ours_native.time[-1]) if whole else 6.0
    res = fs.simulate_ssp(str(native_ssp), stop_time=stop, step_size=H,
                          parameter_set=bench_runners._fmpy_parameter_set(folder))
    assert len(res) >= int(round(stop / H))
    # FMPy's row i: the outputs after the step that starts at res['time'][i]
    theirs = {name: np.asarray(res[name], dtype=float) for name in _real_outputs()
              if name in res.dtype.names and name in ours_native.names}
    assert len(theirs) >= 40
    shifted = {name: ours_native[name][1:] for name in theirs}
    worst = _agreement(shifted, theirs, "fmpy simulate_ssp")
    print("FMPy simulate_ssp (shimmed) vs our master, worst |diff|/range:",
          max(worst.items(), key=lambda kv: kv[1]))
