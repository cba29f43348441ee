"""``--tolerance X`` alone on the default scenario: the error-controlled master's defaults
(orchestrator.adaptive: the SSD's errorControl max step, a soft minimum step four decades
below it, extrapolation order 1) complete at every tolerance, the error falls as the
tolerance falls, and 1e-3 is within 1 % of the peak with at least 4x fewer steps than a
fixed step needs for the same error. Measured on the native set (the same FMU interfaces as
the PythonFMU set, and fast) against the monolithic reference ODE, never against numbers of
our own runs."""

import numpy as np
import pytest

from newt_cosim.reference import reference
from newt_cosim.scenario import ADAPTIVE_MAX_STEP
from newt_cosim.ssp import generate as ssp_gen
from newt_cosim.ssp import pack as ssp_pack
from orchestrator import simulate

STOP = 30.0


@pytest.fixture(scope="module")
def ssp(native_fmus, tmp_path_factory):
    missing = set(ssp_gen.COMPONENTS) - set(native_fmus)
    if missing:
        pytest.skip(f"no native twin of {sorted(missing)} yet")
    return ssp_pack.pack_ssp(native_fmus, tmp_path_factory.mktemp("tol") / "Newt.ssp")


@pytest.fixture(scope="module")
def ref():
    r = reference(stop_time=STOP, step=1e-4)
    return r, float(np.max(np.abs(r["y_v"])))


def _error(res, ref):
    r, peak = ref
    t, y = np.asarray(res.time), np.asarray(res["QuarterCar.y_v"])
    return float(np.max(np.abs(y - np.interp(t, r.time, r["y_v"])))) / peak


def _adaptive(ssp, tol):
    res = simulate(ssp, tolerance=tol, record=["QuarterCar.y_v"], progress=False)
    assert res.status == "ok" and res.time[-1] == pytest.approx(STOP)
    a = res.manifest["adaptive"]
    # the defaults it ran with: the SSD's max step, the soft floor, order 1
    assert a["max_step"] == ADAPTIVE_MAX_STEP
    assert a["min_step"] == pytest.approx(ADAPTIVE_MAX_STEP / 1e4)
    assert res.manifest["settings"]["extrapolation"] == 1
    return res, len(res.steps["accepted"])


@pytest.fixture(scope="module")
def runs(ssp, ref):
    return {tol: (_error(res, ref), n) for tol in (1e-2, 1e-3, 1e-4)
            for res, n in [_adaptive(ssp, tol)]}


def test_every_tolerance_completes_and_the_error_falls_with_it(runs):
    errors = [runs[t][0] for t in (1e-2, 1e-3, 1e-4)]
    assert errors[0] > errors[1] > errors[2], errors
    steps = [runs[t][1] for t in (1e-2, 1e-3, 1e-4)]
    assert steps[0] < steps[1] < steps[2], steps


def test_1e3_within_1_percent_with_4x_fewer_steps_than_fixed_for_the_same_error(ssp, ref, runs):
    e_a, n_a = runs[1e-3]
    assert e_a <= 0.01
    # the fixed-step runs' error (Jacobi, extrapolation 0, the fixed-step defaults) measured
    # at two steps; its order from them gives the steps a fixed run needs for e_a
    fixed = {}
    for h in (1e-3, 5e-4):
        res = simulate(ssp, step=h, record=["QuarterCar.y_v"], progress=False)
        fixed[h] = (_error(res, ref), len(res.time) - 1)
    (e1, n1), (e2, _) = fixed[1e-3], fixed[5e-4]
    order = np.log2(e1 / e2)
    assert 0.5 < order < 2.5, fixed                 # the fixed runs converge as they should
    n_fixed = n1 * (e1 / e_a) ** (1.0 / order)
    assert 4 * n_a <= n_fixed, (n_a, n_fixed, fixed)
    assert e_a < e1          # and more accurate than the fixed 1 ms run itself


@pytest.mark.long
def test_1e5_completes_more_accurate_than_1e4(ssp, ref, runs):
    res, n = _adaptive(ssp, 1e-5)
    assert _error(res, ref) < runs[1e-4][0] and n > runs[1e-4][1]
