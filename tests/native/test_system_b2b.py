"""The whole default scenario over the native set against the same run over the PythonFMU set.

The 30 s default scenario (thesis manoeuvre with the pothole, 1 ms, Jacobi) of
``NewtFrontSuspension.ssp`` co-simulated by our master with the native twins must equal the
PythonFMU run within 1e-9 of each recorded signal's range, and so under Gauss-Seidel with
extrapolation 2 (the long tier). Both SSPs are packed here from the same SSD
(``newt_cosim.ssp.pack``), so the only difference between the two runs is the set of FMU
binaries (the PythonFMU run at Jacobi with inputs held is the one the back-to-back tests take
their inputs from, ``b2b.pythonfmu_run``, made once per test run). The same for the
half-vehicle variant (``NewtHalfVehicle.ssp`` against ``NewtHalfVehicle-native.ssp``, packed
by ``newt_cosim.ssp.half``), and for the gyro variant (``NewtWithGyro.ssp`` against
``NewtWithGyro-native.ssp``, packed by ``newt_cosim.ssp.pack.pack_variant_ssp``: every
component native, the GyroStabilizer stand-in included).
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from b2b import pythonfmu_run
from fmpy import read_model_description

from newt_cosim.ssp import generate, half, pack
from orchestrator import simulate

TOL = 1e-9  # of each signal's range over the run


@pytest.fixture(scope="module")
def ssps(native_fmus, python_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("system_b2b")
    return (pack.pack_ssp(python_fmus, out / "python.ssp"),
            pack.pack_ssp(native_fmus, out / "native.ssp"))


@pytest.fixture(scope="module")
def half_ssps(native_fmus, python_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("system_b2b_half")
    return (half.pack(python_fmus, out / "python.ssp"), half.pack(native_fmus, out / "native.ssp"))


@pytest.fixture(scope="module")
def gyro_ssps(native_fmus, python_fmus, tmp_path_factory):
    """NewtWithGyro.ssp and NewtWithGyro-native.ssp as ``python build_fmus.py`` packs them
    (``pack.pack_all`` into a build root)."""
    build = tmp_path_factory.mktemp("system_b2b_gyro")
    archives = pack.pack_all(python_fmus, build, native_paths=native_fmus)
    ssps = (pack.variant_ssp(build), pack.native_variant_ssp(build))
    assert set(ssps) <= set(archives) and ssps[1].name == "NewtWithGyro-native.ssp", archives
    with zipfile.ZipFile(ssps[1]) as zf:
        assert zf.read("resources/GyroStabilizer.fmu") == native_fmus["GyroStabilizer"].read_bytes()
    return ssps


def _outputs(native_fmus, components) -> set[str]:
    """``Component.output`` of every output of every component (by its FMU's interface)."""
    return {f"{c}.{v.name}" for c, fmu in components.items()
            for v in read_model_description(str(native_fmus[fmu])).modelVariables
            if v.causality == "output"}


@pytest.mark.parametrize("algorithm, extrapolation", [
    ("jacobi", 0), pytest.param("gauss-seidel", 2, marks=pytest.mark.long)])
def test_default_scenario_native_equals_pythonfmu(ssps, native_fmus, python_fmus,
                                                 tmp_path_factory, algorithm, extrapolation):
    outputs = _outputs(native_fmus, {c: c for c in generate.COMPONENTS})
    ref = (pythonfmu_run(python_fmus, tmp_path_factory, "NewtFrontSuspension")
           if (algorithm, extrapolation) == ("jacobi", 0) else None)
    _compare("NewtFrontSuspension", ssps, outputs, algorithm, extrapolation, ref)


@pytest.mark.parametrize("algorithm, extrapolation", [
    ("jacobi", 0), pytest.param("gauss-seidel", 2, marks=pytest.mark.long)])
def test_half_vehicle_native_equals_pythonfmu(half_ssps, native_fmus, python_fmus,
                                              tmp_path_factory, algorithm, extrapolation):
    outputs = _outputs(native_fmus, {c: cls.__name__ for c, cls in half.CLASSES.items()})
    ref = (pythonfmu_run(python_fmus, tmp_path_factory, "NewtHalfVehicle")
           if (algorithm, extrapolation) == ("jacobi", 0) else None)
    _compare("NewtHalfVehicle", half_ssps, outputs, algorithm, extrapolation, ref)


@pytest.mark.parametrize("algorithm, extrapolation", [("jacobi", 0), ("gauss-seidel", 2)])
def test_newt_with_gyro_native_equals_pythonfmu(gyro_ssps, native_fmus, algorithm,
                                                extrapolation):
    outputs = _outputs(native_fmus, {c: c for c in generate.variant_components()})
    assert "GyroStabilizer.M_pitch" in outputs
    _compare("NewtWithGyro", gyro_ssps, outputs, algorithm, extrapolation)


def _compare(label, ssps, outputs, algorithm, extrapolation, ref=None):
    """The native SSP's run against the PythonFMU SSP's (``ref``: that run already made, as
    ``{"time": ..., name: array}``)."""
    py_ssp, nat_ssp = ssps
    if ref is None:
        res = simulate(str(py_ssp), step=1e-3, algorithm=algorithm, extrapolation=extrapolation)
        ref = {"time": res.time, **dict(res.values.items())}
    nat = simulate(str(nat_ssp), step=1e-3, algorithm=algorithm, extrapolation=extrapolation)
    names = [n for n in ref if n != "time"]
    assert names == list(nat.names)
    assert outputs <= set(names)  # every output of every component is compared, not a handful
    np.testing.assert_array_equal(np.asarray(ref["time"]), np.asarray(nat.time))
    worst = (0.0, "")
    for name in names:
        a, b = np.asarray(ref[name], dtype=float), np.asarray(nat[name], dtype=float)
        assert np.all(np.isfinite(b)), name
        span = float(np.ptp(a)) or max(1.0, float(np.max(np.abs(a))))
        rel = float(np.max(np.abs(a - b))) / span
        worst = max(worst, (rel, name))
        assert rel <= TOL, f"{name}: native differs by {rel:.3g} of its range"
    print(f"\n{label} {algorithm} ex{extrapolation}: worst {worst[0]:.2e} of range ({worst[1]})")
