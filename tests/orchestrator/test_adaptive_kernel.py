"""The adaptive C kernel (orchestrator/_adaptive_kernel.c) against the Python loop of
AdaptiveMaster, which stays the reference: the same bits in every recorded value, the same step
history, coupling trace and manifest, the same failures; and the runs it leaves to Python."""
import json

import numpy as np
import pytest

from mass_lib import mass_ssp
from orchestrator import SimulationError, adaptive_kernel, simulate
from orchestrator.adaptive import mean_weights

pytestmark = pytest.mark.skipif(adaptive_kernel.load()[0] is None,
                                reason="the adaptive kernel cannot be built here")


@pytest.fixture(scope="module")
def ssp(mass_system):
    return mass_system


def _run(monkeypatch, mode, ssp, **kw):
    monkeypatch.setenv("ORCHESTRATOR_STEP_KERNEL", mode)
    monkeypatch.setattr(adaptive_kernel, "_STATE", {})
    return simulate(ssp, progress=False, raise_on_failure=False, trace_coupling=True, **kw)


def _both(monkeypatch, ssp, **kw):
    py, c = _run(monkeypatch, "python", ssp, **kw), _run(monkeypatch, "auto", ssp, **kw)
    assert py.manifest["adaptive"]["kernel"].startswith("python (ORCHESTRATOR_STEP_KERNEL")
    assert c.manifest["adaptive"]["kernel"] == "c"
    return py, c


def _assert_same(py, c):
    assert py.names == c.names and py.time.tobytes() == c.time.tobytes()
    for name in py.names:
        assert np.asarray(py[name]).tobytes() == np.asarray(c[name]).tobytes(), name
    assert py.steps.keys() == c.steps.keys()
    for key in ("time", "step", "error", "accepted", "limiting", "iterations", "note"):
        a, b = np.asarray(py.steps[key]), np.asarray(c.steps[key])
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), key
    for key, value in py.steps["coupling"].items():
        other = c.steps["coupling"][key]
        assert np.asarray(value).tobytes() == np.asarray(other).tobytes(), key
    ma, mb = dict(py.manifest["adaptive"]), dict(c.manifest["adaptive"])
    ma.pop("kernel"), mb.pop("kernel")
    assert json.dumps(ma, sort_keys=True) == json.dumps(mb, sort_keys=True)
    assert py.manifest["status"] == c.manifest["status"]
    assert py.manifest.get("failure", {}).get("message") == \
        c.manifest.get("failure", {}).get("message")


def test_mean_weights_by_lagrange_integrals():
    """The weights the kernel repeats: exact for polynomials up to the node count - 1."""
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 4):
        for _ in range(20):
            H = rng.uniform(1e-4, 1.0)
            nodes = [H] + list(-np.cumsum(rng.uniform(0.1, 2.0, n - 1) * H))
            w = mean_weights(nodes[:n], H)
            for p in range(n):
                assert np.dot(w, np.array(nodes[:n]) ** p) == \
                    pytest.approx(H ** p / (p + 1), rel=1e-9, abs=1e-12 * H ** p)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("k", [0, 1, 2])
def test_same_bits_as_the_python_loop(monkeypatch, ssp, algorithm, k):
    py, c = _both(monkeypatch, ssp, tolerance=1e-3, max_step=0.02, step=0.02,
                  algorithm=algorithm, extrapolation=k)      # first step at the maximum
    assert py.manifest["adaptive"]["steps_rejected"] > 0      # the rejection path ran
    _assert_same(py, c)


def test_discard_retries_the_same(monkeypatch, mass_fmus, tmp_path):
    s = mass_ssp(tmp_path / "d", mass_fmus, params={"A.h_discard": 0.004, "A.t_discard": 0.5})
    py, c = _both(monkeypatch, s, tolerance=1e-2, max_step=0.02, extrapolation=1)
    assert "discard" in list(c.steps["note"]) and c.manifest["adaptive"]["discard_retries"]
    _assert_same(py, c)


def test_unattainable_tolerance_fails_the_same(monkeypatch, ssp):
    py, c = _both(monkeypatch, ssp, tolerance=1e-9, min_step=1e-3, max_step=1e-2)
    assert c.manifest["status"] == "failed" and len(c.time) >= 2
    assert "cannot be met at the minimum step" in c.manifest["failure"]["message"]
    _assert_same(py, c)
    with pytest.raises(SimulationError, match="cannot be met at the minimum step"):
        simulate(ssp, tolerance=1e-9, min_step=1e-3, max_step=1e-2, progress=False)


def test_force_coupling_feedthrough_the_same(monkeypatch, mass_fmus, tmp_path):
    s = mass_ssp(tmp_path / "f", mass_fmus, mode="force")
    _assert_same(*_both(monkeypatch, s, tolerance=1e-3, max_step=0.02, extrapolation=1,
                        algorithm="gauss-seidel"))


def test_newt_default_the_same(monkeypatch, built_fmus, tmp_path):
    """The Newt system (five PythonFMU FMUs, Boolean outputs recorded) over the first torque
    ramp and the pothole-free acceleration."""
    from newt_cosim.ssp import pack as ssp_pack

    s = ssp_pack.pack_ssp(built_fmus, tmp_path / "Newt.ssp")
    _assert_same(*_both(monkeypatch, s, stop_time=7.0, tolerance=5e-3, max_step=0.01,
                        extrapolation=1))


@pytest.mark.parametrize("kw, reason", [
    (dict(coupling="iterative", step=0.01), "python (iterative coupling)"),
    (dict(tolerance=1e-3, power_bonds=["B.F_c:A.v"]), "python (power bonds)"),
    (dict(tolerance=3e-2, extrapolation=1, component_steps={"B": 0.004}),
     "python (components with their own"),
])
def test_left_to_python(monkeypatch, mass_fmus, tmp_path, kw, reason):
    s = mass_ssp(tmp_path / "p", mass_fmus, mode="force" if "power_bonds" in kw else
                 "displacement")
    res = _run(monkeypatch, "auto", s, max_step=0.02, **kw) if "tolerance" in kw else \
        _run(monkeypatch, "auto", s, **kw)
    assert res.status == "ok"
    assert res.manifest["adaptive"]["kernel"].startswith(reason)


def test_without_a_compiler_the_python_loop_runs(monkeypatch, ssp, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("ORCHESTRATOR_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(adaptive_kernel, "_STATE", {})
    res = simulate(ssp, tolerance=1e-3, max_step=0.02, progress=False)
    assert res.status == "ok"
    assert "no C compiler" in res.manifest["adaptive"]["kernel"]


def test_a_signal_during_a_kernel_chunk_ends_it_at_the_next_macro_step(monkeypatch, ssp):
    """The signal handler's flag is read by the kernel between macro steps: a signal that
    arrives while a chunk (up to 1 % of the run, or 4096 steps) is under way ends the chunk
    at the next step, not at its end. Here the 'signal' arrives just as the kernel's first
    chunk starts: with the flag the run stops with no step done; without it (the signal seen
    only by the Python check after the chunk) the first chunk runs its steps."""
    import sys

    from orchestrator import SimulationInterrupted, supervisor

    def stop_class(set_flag):
        class SignalAsTheChunkStarts(supervisor.Stop):
            kernel_checks = 0

            def check(self, t):
                if sys._getframe(1).f_globals.get("__name__") == adaptive_kernel.__name__:
                    self.kernel_checks += 1
                    if self.kernel_checks == 1 and set_flag:
                        self.flag.value = 1      # the handler's C word, as in __call__
                    elif self.kernel_checks == 2:
                        self.signal = "SIGTERM"
                super().check(t)
        return SignalAsTheChunkStarts

    monkeypatch.setattr(adaptive_kernel, "_STATE", {})
    rows = {}
    for set_flag in (False, True):
        monkeypatch.setattr(supervisor, "Stop", stop_class(set_flag))
        with pytest.raises(SimulationInterrupted, match="interrupted by SIGTERM") as info:
            simulate(ssp, tolerance=1e-3, max_step=0.02, progress=False)
        res = info.value.result
        assert res.manifest["adaptive"]["kernel"] == "c"
        rows[set_flag] = len(res.time)
    assert rows[False] > 2 and rows[True] <= 1, rows
