"""Iterative (strong) coupling with IQN-ILS (Anderson) acceleration, on two masses joined by a
stiff spring split across two FMUs (tests/doubles/orch_fmus/orchtest_mass.py): explicit coupling
blows up at a 5 ms step, the converged iterative scheme stays within the held-input accuracy; plain
fixed-point iteration needs about three times the iterations of Anderson, and at 10 ms does not
converge at all (a clear error, results kept)."""

import numpy as np
import pytest

from mass_lib import mass_reference, mass_ssp  # noqa: E402
from orchestrator import SimulationError, simulate  # noqa: E402
from orchestrator.anderson import FixedPoint  # noqa: E402

# k_c = 1e5 N/m between 1 kg and 2 kg: the relative mode has 387 rad/s, 2.0 rad per 5 ms step
STIFF = {"A.k_c": 1e5, "B.k_c": 1e5, "A.c_c": 20.0, "B.c_c": 20.0, "A.c": 5.0, "B.c": 5.0,
         "B.x0": 1.0}


@pytest.fixture(scope="module")
def stiff(mass_fmus, tmp_path_factory):
    return mass_ssp(tmp_path_factory.mktemp("stiff") / "sys", mass_fmus, params=STIFF)


def _err(res):
    return float(np.max(np.abs(res["A.x"] - mass_reference(res.time, STIFF)[:, 0])))


def test_anderson_solves_a_linear_fixed_point_in_n_plus_one():
    rng = np.random.default_rng(1)
    M = rng.normal(size=(4, 4)) * 0.9           # spectral radius > 1: plain iteration diverges
    b = rng.normal(size=4)
    F = lambda x: M @ x + b                     # noqa: E731
    x_star = np.linalg.solve(np.eye(4) - M, b)
    fp, x = FixedPoint(np.ones(4)), np.zeros(4)
    for _ in range(6):
        x = fp.update(x, F(x))
    assert np.allclose(x, x_star, atol=1e-9)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_explicit_fails_where_iterative_is_accurate(stiff, k):
    res = simulate(stiff, step=5e-3, extrapolation=k, progress=False,
                   raise_on_failure=False)
    assert res.status == "failed" or _err(res) > 1e3      # blows up (measured >= 1e29)
    it = simulate(stiff, step=5e-3, extrapolation=k, coupling="iterative", progress=False)
    assert _err(it) < 0.25                                # measured 0.18 (amplitude 1 m)
    a = it.manifest["adaptive"]
    assert a["coupling"] == "iterative" and a["rollback"] is True
    assert a["iterations_max"] <= 6


def test_anderson_needs_fewer_iterations_than_fixed_point(stiff):
    counts = {}
    for acc in ("anderson", "none"):
        res = simulate(stiff, step=5e-3, coupling="iterative", acceleration=acc,
                       progress=False)
        counts[acc] = res.manifest["adaptive"]["iterations_mean"]
        assert _err(res) < 0.25
    # measured: Anderson 5.0, plain fixed point 13.9 per macro step
    assert counts["none"] > 2 * counts["anderson"]


def test_fixed_point_non_convergence_is_a_clear_error(stiff, tmp_path):
    out = tmp_path / "run"
    with pytest.raises(SimulationError) as ei:
        simulate(stiff, step=1e-2, coupling="iterative", acceleration="none",
                 out_dir=out, progress=False)
    msg = str(ei.value)
    assert "did not converge at t=" in msg and "in 50 iterations" in msg
    assert "worst connection '" in msg
    assert ei.value.result.status == "failed"
    assert (out / "results.csv").is_file() and (out / "steps.csv").is_file()
    # Anderson converges at the same step
    res = simulate(stiff, step=1e-2, coupling="iterative", progress=False)
    assert res.manifest["adaptive"]["iterations_max"] <= 6


def test_iterative_with_tolerance(stiff):
    res = simulate(stiff, tolerance=1e-2, max_step=5e-3, coupling="iterative", progress=False)
    assert res.status == "ok" and _err(res) < 0.25


def test_iterative_needs_rollback(mass_fmus, tmp_path):
    s = mass_ssp(tmp_path / "s", mass_fmus, kinds=("orchtest_mass", "orchtest_mass_fixed"))
    with pytest.raises(SimulationError, match="B cannot get and set its state"):
        simulate(s, step=1e-2, coupling="iterative", progress=False)
