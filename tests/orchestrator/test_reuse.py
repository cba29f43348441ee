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
