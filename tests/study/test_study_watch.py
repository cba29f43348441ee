"""A study whose cluster is left without workers: a worker dies and its nanny fails to start
it again (as it may on a loaded machine), so the remaining runs would wait forever.

Our own LocalCluster's workers are started anew and every run finishes; a cluster that cannot
be restarted (not ours, or after the allowed restarts) ends the study with a ClusterError
saying how many runs were not run, the finished ones kept in the journal, and the same command
resumes them.
"""
from __future__ import annotations

import json
import time

import pytest
from distributed.nanny import Nanny

from inproc_crash.crash_lib import crash_fmu, crash_system  # noqa: F401 (fixture)
from newt_cosim import study
from newt_cosim.study import watch


@pytest.fixture
def failing_restart(monkeypatch):
    """The first restart of a worker by its nanny fails (the nannies live in this process)."""
    original = Nanny.instantiate
    failed = []

    async def instantiate(self):
        if getattr(self, "_test_started", False) and not failed:
            failed.append(self.name)
            raise RuntimeError("test: the worker process did not come back")
        self._test_started = True
        return await original(self)

    monkeypatch.setattr(Nanny, "instantiate", instantiate)
    monkeypatch.setattr(watch, "GRACE", 2.0)
    return failed


def _study(tmp_path, crash_fmu):
    ssp = crash_system(tmp_path / "s", crash_fmu, "none", "fmi2DoStep", fail_time=0.5)
    return ssp, {
        "study": {"name": "lost", "application": "generic", "system": str(ssp),
                  "kpis": ["max(F.y)"]},
        "simulation": {"stop_time": 1.0, "step": 0.01},
        # the segfault first, then healthy runs that need a worker after it
        "parameters": {"F.mode": [1, 0], "A.fail_time": [10.0, 20.0, 30.0]}}


@pytest.mark.long  # the default tier has the watch's detection below (the cluster not ours)
def test_a_cluster_without_workers_is_started_anew(tmp_path, crash_fmu, failing_restart,
                                                   monkeypatch):
    # longer than a nanny's healthy restart of a worker on a loaded machine
    monkeypatch.setattr(watch, "GRACE", 8.0)
    _, spec = _study(tmp_path, crash_fmu)
    st = study.study_from_dict(spec)
    res = study.run_study(st, tmp_path / "out", max_workers=1, progress=False, plots=False,
                          batch_size=1)
    assert failing_restart, "the nanny's restart was not made to fail"
    assert res.timing["worker_restarts"] == 1
    status = {(int(r["F.mode"]), r["A.fail_time"]): r["status"] for r in res.rows}
    assert len(status) == 6
    for (mode, _), s in status.items():
        assert s == ("crashed" if mode == 1 else "ok"), status


def test_a_cluster_that_stays_without_workers_ends_the_study(tmp_path, crash_fmu,
                                                              failing_restart, monkeypatch):
    monkeypatch.setattr(watch, "RESTARTS", 0)
    _, spec = _study(tmp_path, crash_fmu)
    st = study.study_from_dict(spec)
    with pytest.raises(study.ClusterError, match=r"no worker for 2 s; (\d) of 6 runs were not "
                                                 r"run: the same command resumes them"):
        study.run_study(st, tmp_path / "out", max_workers=1, progress=False, plots=False,
                        batch_size=1)
    journal = [json.loads(line) for line in
               (tmp_path / "out" / "runs.jsonl").read_text().splitlines() if line.strip()]
    assert journal and all(r["status"] in ("ok", "crashed") for r in journal)
    assert any(r["status"] == "crashed" for r in journal)


class _Futures:
    """Pending futures as the dispatcher's ``live`` dict holds them: one finishes per look."""

    def __init__(self, n, finishing):
        self.keys, self.finishing = [f"runs-{i}" for i in range(n)], finishing

    def __call__(self):
        if self.finishing and len(self.keys) > 1:
            self.keys.pop(0)
        return [type("Future", (), {"key": k})() for k in self.keys]


class _Scheduler:
    """A client and our own cluster whose scheduler never shows a worker when it is looked at."""

    workers: dict = {}

    def __init__(self):
        self.scaled = []

    def scheduler_info(self):
        return {"workers": {}}

    def scale(self, n):
        self.scaled.append(n)

    def wait_for_workers(self, n, timeout):
        pass


@pytest.mark.parametrize("finishing", [True, False])
def test_the_watch_restarts_a_cluster_only_when_no_run_finishes(finishing):
    """Workers that a segfault ends soon after their nanny restarted them may come and go
    between two looks: while runs keep finishing the cluster works and is left alone; with
    no worker and no run finishing for the grace it is started anew."""
    sched = _Scheduler()
    w = watch.WorkerWatch(sched, _Futures(1000, finishing), cluster=sched, n_workers=2,
                          grace=0.05, restarts=1, poll=0.005)
    with w:
        time.sleep(0.5)
    if finishing:
        assert (w.restarted, sched.scaled, w.lost) == (0, [], None)
    else:
        assert (w.restarted, sched.scaled) == (1, [0, 2])
        assert w.lost == "the Dask cluster has had no worker for 0.05 s, after starting its " \
                         "workers anew 1 times"
