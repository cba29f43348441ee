"""Multi-rate stepping (orchestrator.algorithms / orchestrator.multirate) and foreign FMUs.

The semantics (docs/multirate.md) are checked exactly on clock-like test FMUs: the fault FMU's
output is y = (end time of its last step) + u, so what a component saw and when it stepped can
be read off its recorded output. Foreign FMUs: the C test doubles (fixed 5 ms step, no state
get/set, Integer/Boolean ports; model-exchange only) through simulate() and the CLI.
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from c_fmus.conftest_helpers import c_fmus  # noqa: F401 (fixture)
from orch_testlib import (
    binding,
    connector,
    fmus,  # noqa: F401 (fixture)
    write_ssp,
)
from orchestrator import ParameterError, SimulationError, SSPError, simulate
from orchestrator.algorithms import newest_sample, step_mean_weights
from orchestrator.cli import EXIT_CODES
from orchestrator.multirate import ANNOTATION_TYPE, fixed_step
from orchestrator.ssv import write_ssv

H = 0.1          # base step of the clock systems
M = 5            # B's communication step in base steps
FAULT = [connector("u", "input", unit="m"), connector("y", "output")]
GAIN = [connector("u", "input", unit="m"), connector("y", "output", unit="m")]


def annotation(step):
    return (f'<ssd:Annotations><ssc:Annotation type="{ANNOTATION_TYPE}">'
            f'<CommunicationStep stepSize="{step}"/></ssc:Annotation></ssd:Annotations>')


def chain_ssp(folder, fmus, b_extra=""):
    """A (fault FMU, clock y = t) -> B (fault FMU, y = t_end + u) -> C (gain, y = u)."""
    return write_ssp(folder, [("A", "orchtest_fault", FAULT, ""),
                              ("B", "orchtest_fault", FAULT, b_extra),
                              ("C", "orchtest_gain", GAIN, "")],
                     [("A", "y", "B", "u"), ("B", "y", "C", "u")], fmus=fmus)


@pytest.fixture(scope="module")
def chain(tmp_path_factory, fmus):
    return chain_ssp(tmp_path_factory.mktemp("chain") / "s", fmus)


def run_chain(ssp, algorithm, k, stop=3.0, **kw):
    kw.setdefault("component_steps", {"B": M * H})
    return simulate(ssp, stop_time=stop, step=H, algorithm=algorithm, extrapolation=k,
                    progress=False, **kw)


# --------------------------------------------------------------------------- weights, rules

@pytest.mark.parametrize("nodes,length", [((0,), 1), ((0, -1), 1), ((1, 0), 1), ((0, -5), 1),
                                          ((0, -1, -2), 5), ((1, 0, -1), 5), ((-3, -8), 1)])
def test_step_mean_weights_are_exact_for_polynomials(nodes, length):
    """The held value is the mean of the interpolating polynomial: exact for degree <= order."""
    rng = np.random.default_rng(1)
    w = step_mean_weights(nodes, length)
    coeffs = rng.normal(size=len(nodes))
    y = [np.polyval(coeffs, x) for x in nodes]
    integ = np.polyint(coeffs)
    exact = (np.polyval(integ, length) - np.polyval(integ, 0.0)) / length
    assert np.dot(w, y) == pytest.approx(exact, rel=1e-12, abs=1e-12)


def test_newest_usable_sample_rules():
    # Jacobi: samples at or before the consumer's step start
    assert [newest_sample(n, 5, 1, True, False) for n in range(11)] == \
        [0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 2]
    # Gauss-Seidel, slow source first: its new sample only from the step that ends at it
    assert [newest_sample(n, 5, 1, False, True) for n in range(11)] == \
        [0, 0, 0, 0, 1, 1, 1, 1, 1, 2, 2]
    # single rate: Jacobi t_n, GS fresh t_(n+1), GS stale t_n
    assert [newest_sample(n, 1, 1, False, True) for n in range(3)] == [1, 2, 3]
    assert [newest_sample(n, 1, 1, False, False) for n in range(3)] == [0, 1, 2]
    # slow consumer (5) of a fast source first in GS: the source's end of this base step
    assert newest_sample(10, 1, 5, False, True) == 11


# --------------------------------------------------------------------------- semantics

def held_b(t, k):
    """B.y recorded at t: its sample at the last communication point tau <= t (exact)."""
    tau = np.floor(np.round(t / H, 9) / M) * M * H
    if k == 0:     # u_B = A(t_n) = t_n  ->  sample(tau) = 2 (tau - 5h) + 5h
        return np.where(tau > 0, 2 * tau - M * H, 0.0)
    # k = 1: u_B = mean of A's line over B's step = t_n + 2.5 h -> sample(tau) = 2 tau - 2.5 h,
    # except B's first step, where A has one sample only (order lowered): u = A(0) = 0
    return np.where(tau > M * H, 2 * tau - 2.5 * H, np.where(tau > 0, M * H, 0.0))


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_slow_component_steps_at_its_rate_and_holds(chain, algorithm):
    r = run_chain(chain, algorithm, 0)
    b = r["B.y"]
    assert r.manifest["settings"]["step_multiples"] == {"A": 1, "B": M, "C": 1}
    assert r.manifest["settings"]["communication_steps"]["B"] == \
        {"step": pytest.approx(M * H), "multiple": M, "source": "argument"}
    changes = np.flatnonzero(np.diff(b)) + 1
    assert set(changes % M) == {0}            # outputs change only at its communication points
    if algorithm == "jacobi":                 # B sees A at its step start: u = t_n
        np.testing.assert_allclose(b, held_b(r.time, 0), atol=1e-12)
    else:                                     # GS, A first: u = A(t_n + h) = t_n + h
        tau = np.floor(np.round(r.time / H, 9) / M) * M * H
        np.testing.assert_allclose(b, np.where(tau > 0, 2 * tau - M * H + H, 0.0), atol=1e-12)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_fast_consumer_sees_slow_output_when_it_is_due(chain, algorithm):
    r = run_chain(chain, algorithm, 0)
    b, c = r["B.y"], r["C.y"]
    if algorithm == "jacobi":   # the sample at tau is seen from the step starting at tau
        np.testing.assert_array_equal(c[1:], b[:-1])
    else:                       # GS: from the step ending at tau (no base-step delay)
        np.testing.assert_array_equal(c[1:], b[1:])


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_extrapolation_across_rates_is_exact_for_linear_signals(chain, algorithm):
    """k = 1: B's input is A's line averaged over B's 5-step interval; C's input is B's samples
    (5 steps apart) extrapolated to the middle of C's 1-step interval."""
    r = run_chain(chain, algorithm, 1)
    t, b, c = r.time, r["B.y"], r["C.y"]
    if algorithm == "jacobi":
        np.testing.assert_allclose(b, held_b(t, 1), atol=1e-12)
    else:
        tau = np.floor(np.round(t / H, 9) / M) * M * H
        np.testing.assert_allclose(b, np.where(tau > 0, 2 * tau - 2.5 * H, 0.0), atol=1e-12)
    n = np.arange(len(t) - 1)
    start = 15 if algorithm == "jacobi" else 9     # two samples of B's line available
    tn = t[:-1]
    np.testing.assert_allclose(c[1:][n >= start], (2 * tn - 1.5 * H)[n >= start], atol=1e-12)


def test_step_from_ssd_annotation_and_argument_precedence(tmp_path, fmus):
    ssp = chain_ssp(tmp_path / "s", fmus, b_extra=annotation(0.5))
    r = simulate(ssp, stop_time=2.0, step=H, progress=False)
    cs = r.manifest["settings"]["communication_steps"]
    assert cs["B"]["multiple"] == 5 and cs["B"]["source"] == "ssd-annotation"
    assert cs["A"] == {"step": H, "multiple": 1, "source": "base-step"}
    r = simulate(ssp, stop_time=2.0, step=H, progress=False, component_steps=["B=0.2"])
    assert r.manifest["settings"]["communication_steps"]["B"]["multiple"] == 2
    assert set((np.flatnonzero(np.diff(r["B.y"])) + 1) % 2) == {0}


def test_bad_step_settings_are_refused_before_running(tmp_path, chain, fmus):
    with pytest.raises(ParameterError, match="unknown component 'Q'"):
        run_chain(chain, "jacobi", 0, component_steps={"Q": 0.5})
    with pytest.raises(SimulationError, match="'B'.*0.25 s is not a whole multiple of the base"):
        run_chain(chain, "jacobi", 0, component_steps={"B": 0.25})
    with pytest.raises(SimulationError, match="'B'.*not a whole number of its communication"):
        run_chain(chain, "jacobi", 0, stop=1.2)
    with pytest.raises(ParameterError, match="positive"):
        run_chain(chain, "jacobi", 0, component_steps=["B=-1"])
    bad = chain_ssp(tmp_path / "bad", fmus, b_extra=annotation("fast"))
    with pytest.raises(SSPError, match="CommunicationStep"):
        simulate(bad, stop_time=1.0, step=H, progress=False)


def test_non_finite_output_of_a_slow_component_is_named(tmp_path, fmus):
    (tmp_path / "s" / "resources").mkdir(parents=True)
    write_ssv(tmp_path / "s" / "resources" / "p.ssv", {"B.mode": 3, "B.fail_time": 0.7})
    ssp = write_ssp(tmp_path / "s", [("A", "orchtest_fault", FAULT, ""),
                                     ("B", "orchtest_fault", FAULT, "")],
                    [("A", "y", "B", "u")], fmus=fmus, bindings=binding("resources/p.ssv"))
    with pytest.raises(SimulationError, match="non-finite.*'B.y'") as exc:
        simulate(ssp, stop_time=2.0, step=H, progress=False, component_steps={"B": 0.5})
    assert exc.value.time == pytest.approx(1.0)       # B's step 0.5 -> 1.0 produced it


def test_cli_component_step(tmp_path, chain):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(chain), "--step", "0.1",
                        "--stop-time", "1", "--component-step", "B=0.5", "--out", str(out),
                        "--quiet"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "manifest.json").read_text())
    assert m["settings"]["step_multiples"]["B"] == 5
    p = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(chain), "--step", "0.1",
                        "--stop-time", "1", "--component-step", "B=0.3", "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == EXIT_CODES["SimulationError"], p.stderr
    assert "error[SimulationError]" in p.stderr and "'B'" in p.stderr


# --------------------------------------------------------------------------- foreign FMUs

DOUBLE_IO = [connector("enable", "input", "Boolean"), connector("mode", "output", "Integer"),
             connector("phi", "output", unit="rad")]
GAIN_Z = [connector("n_in", "input", "Integer"), connector("n_out", "output", "Integer"),
          connector("positive", "output", "Boolean")]


def double_ssp(folder, c_fmus, fmus, gain_b=-1.0):
    """The C gyro double (fixed 5 ms, foreign) with Boolean and Integer links to a gain FMU:
    G.positive -> D.enable, D.mode -> G.n_in; D starts tilted (phi0) so it moves."""
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    write_ssv(folder / "resources" / "p.ssv", {"G.b": gain_b, "D.phi0": 0.01})
    components = [("D", "gyro_double", DOUBLE_IO, ""), ("G", "orchtest_gain", GAIN_Z, "")]
    return write_ssp(folder, components,
                     [("G", "positive", "D", "enable"), ("D", "mode", "G", "n_in")],
                     fmus={**fmus, "gyro_double": c_fmus["gyro_double"]},
                     bindings=binding("resources/p.ssv"))


def test_fixed_step_is_read_from_the_model_description(c_fmus, fmus):
    assert fixed_step(read_model_description(str(c_fmus["gyro_double"]))) == 0.005
    assert fixed_step(read_model_description(str(fmus["orchtest_gain"]), validate=False)) is None


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("gain_b,enabled", [(1.0, 1), (-1.0, 0)])
def test_foreign_fixed_step_fmu_runs_at_its_own_step(tmp_path, c_fmus, fmus, algorithm, gain_b,
                                                     enabled):
    """The double errors on any other step size or a time it is not at, so a finished run
    means it was stepped only at 5 ms; its Boolean input and Integer output travel."""
    ssp = double_ssp(tmp_path / "s", c_fmus, fmus, gain_b)
    r = simulate(ssp, stop_time=0.1, step=0.001, algorithm=algorithm, progress=False)
    assert r.manifest["settings"]["communication_steps"]["D"] == \
        {"step": 0.005, "multiple": 5, "source": "fmu-fixed-step"}
    phi = r["D.phi"]
    assert set((np.flatnonzero(np.diff(phi)) + 1) % 5) == {0}
    assert np.all(r["D.enable"] == enabled) and np.all(r["D.mode"] == enabled)
    assert np.all(r["G.n_out"][6:] == enabled + 1)      # mode seen by the gain
    if enabled:
        assert abs(phi[-1]) < abs(phi[0])               # balancing pulls the tilt back
    else:
        assert abs(phi[-1]) > abs(phi[0])               # uncontrolled: it falls


@pytest.mark.parametrize("kw,match", [
    (dict(step=0.002), "fixed step of the FMU 0.005 s is not a whole multiple of the base step"),
    (dict(step=0.01), "not a whole multiple"),
    (dict(step=0.001, component_steps={"D": 0.01}), "fixed-step FMU.*cannot be stepped at 0.01"),
])
def test_fixed_step_fmu_at_an_impossible_step_is_refused(tmp_path, c_fmus, fmus, kw, match):
    ssp = double_ssp(tmp_path / "s", c_fmus, fmus)
    with pytest.raises(SimulationError, match=match) as exc:
        simulate(ssp, stop_time=0.1, progress=False, **kw)
    assert exc.value.component == "D"


def test_model_exchange_only_fmu_runs_as_a_model_exchange_component(tmp_path, c_fmus, fmus):
    """The ME-only double (x' = (u - x) / tau, u = 1, tau = 0.5) is integrated by the master:
    y = 1 - exp(-t / tau); the C step kernel leaves it to the Python loop. Also from the CLI."""
    ssp = write_ssp(tmp_path / "s", [("M", "me_only", [], "")], [],
                    fmus={"me_only": c_fmus["me_only"]})
    res = simulate(ssp, stop_time=0.1, step=0.01, progress=False, integrator_tolerance=1e-10)
    assert res["M.y"] == pytest.approx(1.0 - np.exp(-res.time / 0.5), abs=1e-8)
    assert "no C entry points" in res.manifest["settings"]["step_kernel"]
    p = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(ssp), "--step", "0.01",
                        "--stop-time", "0.1", "--quiet", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
