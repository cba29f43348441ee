"""orchestrator.reuse.RunCache: checked systems and reset FMU instances kept between runs.

A run through the cache must give the results of a run in a fresh cache-less process: the
same arrays to the bit, for other parameter values than the run before, and also right after
a failed run, whose instances are freed (never reset and handed on). The FMUs: the PythonFMU
oscillator ``A`` and the C fault double ``F`` (fmi2Error in fmi2DoStep once past fail_time).
"""
import numpy as np
import pytest

from orch_testlib import fmus  # noqa: F401 (fixture)
from orchestrator import simulate
from orchestrator.fmu_instance import FMUInstance
from orchestrator.reuse import RunCache
from reltest_lib import MODES, fault_system, rel_fault_fmu  # noqa: F401 (fixture)


@pytest.fixture
def loads(monkeypatch):
    """Names of the FMUInstances loaded (library opened), in order."""
    seen = []
    init = FMUInstance.__init__

    def spy(self, *a, **k):
        init(self, *a, **k)
        seen.append(self.name)

    monkeypatch.setattr(FMUInstance, "__init__", spy)
    return seen


def _run(ssp, cache=None, **overrides):
    return simulate(ssp, stop_time=1.0, step=0.01, progress=False, raise_on_failure=False,
                    cache=cache, overrides=overrides)


def test_kept_instances_give_fresh_results_also_after_a_failed_run(tmp_path, fmus,
                                                                  rel_fault_fmu, loads):
    ssp = fault_system(tmp_path / "s", rel_fault_fmu, fmus["orchtest_oscillator"], "none")
    runs = [{"A.k": 1.0}, {"A.k": 4.0, "F.mode": MODES["error"]}, {"A.k": 2.0},
            {"A.k": 1.0}, {"A.x0": 0.5}]
    fresh = [_run(ssp, **o) for o in runs]
    assert [r.status for r in fresh] == ["ok", "failed", "ok", "ok", "ok"]
    assert "injected" in fresh[1].manifest["failure"]["message"]
    # the runs differ, so equal results below cannot come from a frozen instance
    assert not np.array_equal(fresh[0]["A.x"], fresh[2]["A.x"])
    assert fresh[4]["A.x"][0] == 0.5 and fresh[0]["A.x"][0] == 1.0
    loads.clear()
    with RunCache() as cache:
        for o, ref in zip(runs, fresh, strict=True):
            n = len(loads)
            got = _run(ssp, cache, **o)
            assert got.status == ref.status
            assert got.names == ref.names and np.array_equal(got.data, ref.data), o
            assert got.manifest["parameters"] == ref.manifest["parameters"]
            assert got.manifest.get("failure") == ref.manifest.get("failure")
            o["loaded"] = loads[n:]
        # loaded: both at the first run; the failed run took the kept ones and freed them, so
        # the run after it loads both again; the last two take the kept instances
        assert [sorted(o["loaded"]) for o in runs] == [["A", "F"], [], ["A", "F"], [], []]
        assert cache.instance_reuses == 2 * 3 and cache.system_reuses == 4
        root = cache.root
    assert not root.exists()          # closing freed the kept instances and their folders


def test_kept_instances_are_freed_when_the_cache_closes(tmp_path, fmus, rel_fault_fmu,
                                                       monkeypatch):
    freed = []
    close = FMUInstance.close

    def spy(self, terminate=True):
        freed.append(self.name)
        close(self, terminate)

    monkeypatch.setattr(FMUInstance, "close", spy)
    ssp = fault_system(tmp_path / "s", rel_fault_fmu, fmus["orchtest_oscillator"], "none")
    cache = RunCache()
    assert _run(ssp, cache).status == "ok"
    assert freed == []                 # kept for the next run, not freed
    cache.close()
    assert sorted(freed) == ["A", "F"]


@pytest.mark.parametrize("algorithm,extrapolation,kernel", [
    ("jacobi", 0, "auto"), ("gauss-seidel", 0, "auto"), ("jacobi", 2, "auto"),
    ("gauss-seidel", 2, "auto"), ("gauss-seidel", 2, "python")])
def test_kept_plans_give_fresh_results_also_after_a_failed_run(
        tmp_path, fmus, rel_fault_fmu, monkeypatch, algorithm, extrapolation, kernel):
    # the master's plans and the step kernel's program are kept for the next run over the
    # same kept instances: its results must be a new master's to the bit, with other
    # parameter values and after a failed run (whose freed instances need a new plan)
    from orchestrator import step_kernel

    monkeypatch.setenv(step_kernel.ENV, kernel)
    compiled = []
    compile_program = step_kernel._compile_program

    def spy(master, blas):
        compiled.append(master)
        return compile_program(master, blas)

    monkeypatch.setattr(step_kernel, "_compile_program", spy)
    ssp = fault_system(tmp_path / "s", rel_fault_fmu, fmus["orchtest_oscillator"], "none")
    runs = [{"A.k": 1.0}, {"A.k": 4.0, "F.mode": MODES["error"]}, {"A.k": 2.0},
            {"A.k": 1.0}, {"A.x0": 0.5}]

    def run(cache, o):
        return simulate(ssp, stop_time=1.0, step=0.01, progress=False,
                        raise_on_failure=False, cache=cache, overrides=o,
                        algorithm=algorithm, extrapolation=extrapolation)

    fresh = [run(None, o) for o in runs]
    assert [r.status for r in fresh] == ["ok", "failed", "ok", "ok", "ok"]
    assert not np.array_equal(fresh[0]["A.x"], fresh[2]["A.x"])
    c_kernel = fresh[0].manifest["settings"]["step_kernel"] == "c"
    assert c_kernel == (kernel == "auto")
    compiled.clear()
    with RunCache() as cache:
        for o, ref in zip(runs, fresh, strict=True):
            got = run(cache, o)
            assert got.status == ref.status
            assert got.names == ref.names and np.array_equal(got.data, ref.data), o
            assert got.data.tobytes() == ref.data.tobytes()      # -0.0 and NaN bits too
            assert got.manifest["settings"] == ref.manifest["settings"]
            assert got.manifest.get("failure") == ref.manifest.get("failure")
        # plans built at runs 1 and 3 (new instances after the failed run 2), kept for runs
        # 2, 4 and 5; the kernel's program likewise compiled twice
        assert cache.plan_reuses == 3
        assert len(compiled) == (2 if c_kernel else 0)
        if c_kernel:
            assert compiled[0] is not compiled[1]
            assert compiled[1].program_reuses == 2


def test_a_kept_plan_is_not_used_for_another_structure(tmp_path, fmus, rel_fault_fmu):
    # the same kept instances under other settings or another record list: another plan
    ssp = fault_system(tmp_path / "s", rel_fault_fmu, fmus["orchtest_oscillator"], "none")
    variants = [dict(algorithm="jacobi"), dict(algorithm="gauss-seidel"),
                dict(algorithm="jacobi", extrapolation=2), dict(algorithm="jacobi",
                                                                record=["A.x"])]

    def run(cache, kw):
        return simulate(ssp, stop_time=0.3, step=0.01, progress=False, cache=cache, **kw)

    fresh = [run(None, kw) for kw in variants]
    with RunCache() as cache:
        for _ in range(2):
            for kw, ref in zip(variants, fresh, strict=True):
                got = run(cache, kw)
                assert got.names == ref.names and got.data.tobytes() == ref.data.tobytes(), kw
        assert cache.plan_reuses == len(variants)       # each kept only for its own kind
        assert cache.instance_reuses == 2 * (2 * len(variants) - 1)
