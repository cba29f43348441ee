"""The whole default scenario over the native set against the same run over the PythonFMU set.

The 30 s default scenario (thesis manoeuvre with the pothole, 1 ms, Jacobi) of
``NewtFrontSuspension.ssp`` co-simulated by our master with the native twins must equal the
PythonFMU run within 1e-9 of each recorded signal's range, and so under Gauss-Seidel with
extrapolation 2 (the long tier). Both SSPs are packed here from the same SSD
(``newt_cosim.ssp.pack``), so the only difference between the two runs is the set of FMU
binaries. The same for the half-vehicle variant (``NewtHalfVehicle.ssp`` against
``NewtHalfVehicle-native.ssp``, packed by ``newt_cosim.ssp.half``).
"""

from __future__ import annotations

import numpy as np
import pytest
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


def _outputs(native_fmus, components) -> set[str]:
    """``Component.output`` of every output of every component (by its FMU's interface)."""
    return {f"{c}.{v.name}" for c, fmu in components.items()
            for v in read_model_description(str(native_fmus[fmu])).modelVariables
            if v.causality == "output"}


@pytest.mark.parametrize("algorithm, extrapolation", [
    ("jacobi", 0), pytest.param("gauss-seidel", 2, marks=pytest.mark.long)])
def test_default_scenario_native_equals_pythonfmu(ssps, native_fmus, algorithm, extrapolation):
    outputs = _outputs(native_fmus, {c: c for c in generate.COMPONENTS})
    _compare("NewtFrontSuspension", ssps, outputs, algorithm, extrapolation)


@pytest.mark.parametrize("algorithm, extrapolation", [
    ("jacobi", 0), pytest.param("gauss-seidel", 2, marks=pytest.mark.long)])
def test_half_vehicle_native_equals_pythonfmu(half_ssps, native_fmus, algorithm, extrapolation):
    outputs = _outputs(native_fmus, {c: cls.__name__ for c, cls in half.CLASSES.items()})
    _compare("NewtHalfVehicle", half_ssps, outputs, algorithm, extrapolation)


def _compare(label, ssps, outputs, algorithm, extrapolation):
    py_ssp, nat_ssp = ssps
    runs = [simulate(str(s), step=1e-3, algorithm=algorithm, extrapolation=extrapolation)
            for s in (py_ssp, nat_ssp)]
    ref, nat = runs
    names = list(ref.names)
    assert names == list(nat.names)
    assert outputs <= set(names)  # every output of every component is compared, not a handful
    np.testing.assert_array_equal(np.asarray(ref.time), np.asarray(nat.time))
    worst = (0.0, "")
    for name in names:
        a, b = np.asarray(ref[name], dtype=float), np.asarray(nat[name], dtype=float)
        assert np.all(np.isfinite(b)), name
        span = float(np.ptp(a)) or max(1.0, float(np.max(np.abs(a))))
        rel = float(np.max(np.abs(a - b))) / span
        worst = max(worst, (rel, name))
        assert rel <= TOL, f"{name}: native differs by {rel:.3g} of its range"
    print(f"\n{label} {algorithm} ex{extrapolation}: worst {worst[0]:.2e} of range ({worst[1]})")
