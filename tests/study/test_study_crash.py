"""A study whose runs take their worker process down (in-process FMUs, no isolation).

The crash double (``tests/doubles/inproc_crash``) segfaults, aborts or calls exit(3) in
fmi2DoStep at t = 0.5 s, in some runs of a sweep over its ``mode``. Each such row is
``crashed`` and names the cause from the run's crash record (component, FMI call, time,
signal), not Dask's ``KilledWorker`` text alone; the crashing runs are attempted once each
(the FMU counts its strikes in a file), and the healthy runs all finish.
"""
from __future__ import annotations

import math

from inproc_crash.crash_lib import crash_fmu, crash_system  # noqa: F401 (fixture)
from newt_cosim import study


def test_crashing_runs_name_their_cause_and_are_not_retried(tmp_path, crash_fmu, monkeypatch):
    from dask.distributed import Client

    strikes = tmp_path / "strikes.txt"
    monkeypatch.setenv("CRASH_FMU_STRIKES", str(strikes))   # inherited by the workers
    ssp = crash_system(tmp_path / "s", crash_fmu, "none", "fmi2DoStep", fail_time=0.5)
    st = study.study_from_dict({
        "study": {"name": "crashes", "application": "generic", "system": str(ssp),
                  "kpis": ["max(F.y)"]},
        "simulation": {"stop_time": 1.0, "step": 0.01},
        "parameters": {"F.mode": [0, 1, 2, 3], "A.fail_time": [10.0]}})
    cluster = study.dispatch.local_cluster(2)
    try:
        with Client(cluster) as c:
            res = study.run_study(st, tmp_path / "out", client=c, progress=False, plots=False)
    finally:
        cluster.close()
    where = "in fmi2DoStep of component 'F' at t=0.5 (stepping)"
    cause = {1: "the worker process died of SIGSEGV (Segmentation fault) ",
             2: "the worker process died of SIGABRT (Aborted) ",
             3: "the worker process ended without a fatal signal (exit() or SIGKILL) "}
    assert len(res.rows) == 4
    for r in res.rows:
        mode = int(r["F.mode"])
        if mode == 0:
            assert r["status"] == "ok", r
            # y = t + 0.5 u around the loop: F.y at t = 1 s is finite and > 1
            assert math.isfinite(r["max(F.y)"]) and r["max(F.y)"] > 1.0
        else:
            assert r["status"] == "crashed", r
            assert r["error"].startswith(cause[mode] + where), r["error"]
            assert math.isnan(r["max(F.y)"])
    lines = strikes.read_text().splitlines()
    assert sorted(lines) == sorted(f"F mode {m} in fmi2DoStep at t=0.5" for m in (1, 2, 3))
    assert not (tmp_path / "out" / ".crashes").exists()     # every record read and removed


def test_the_crash_record_of_a_run_that_returns_is_removed(tmp_path):
    """While a run is in the worker its record says where it is; a run that returns (ok or
    failed) leaves nothing, and the client finds no cause for it."""
    from newt_cosim.study.worker import crash_cause, crash_record

    path = str(tmp_path / "rec" / "key")
    with crash_record(path) as crumbs:
        assert crumbs == path
        from orchestrator.breadcrumbs import read
        assert read(path)["phase"].startswith("preparing the run")
    assert crash_cause(path) is None
    assert list((tmp_path / "rec").iterdir()) == []
