"""Study runs in batches on workers that keep their FMUs (newt_cosim.study.worker,
dispatch, orchestrator.reuse).

* The KPIs of runs that share a worker process (kept instances, reset between runs; serially
  and in one Dask batch) are bit for bit those of the same runs each in a fresh process,
  also for the runs right after a failed one.
* A worker that dies in one run of a batch: that run is ``crashed`` with its cause, run once;
  the batch's other runs are run again and end ``ok`` with the KPIs of a serial run.
* An interrupted study resumes: the journal's finished runs are kept, only the rest run.
"""
from __future__ import annotations

import math
import multiprocessing

import pytest

from inproc_crash.crash_lib import crash_fmu, crash_system  # noqa: F401 (fixture)
from newt_cosim import study
from newt_cosim.ssp import pack as ssp_pack
from orch_testlib import fmus, oscillator_ssp  # noqa: F401 (fixture)

KPIS = ["dive_braking", "spring_share_braking", "max(QuarterCar.F_t)"]


@pytest.fixture(scope="module")
def ssp(built_fmus, tmp_path_factory):
    return ssp_pack.pack_ssp(built_fmus, tmp_path_factory.mktemp("batches") / "Newt.ssp")


def _newt_study(ssp, k_w):
    return study.study_from_dict({
        "study": {"name": "b", "application": "newt", "system": str(ssp), "scenario": "braking",
                  "kpis": KPIS},
        "simulation": {"step": 0.002, "stop_time": 20.5},
        "parameters": {"QuarterCar.k_w": k_w}})


def _one_run_per_process(tasks):
    """Each task's row from :func:`execute_run` in a new process of its own."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1, maxtasksperchild=1) as pool:
        return [pool.apply(study.worker.execute_run, (t,)) for t in tasks]


def _same(a, b, names):
    return all(a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])) for k in names)


@pytest.mark.parametrize("k_w", [
    pytest.param([22000.0, -1000.0, 30000.0], id="3"),
    pytest.param([22000.0, -1000.0, 30000.0, 22000.5, 26000.0], id="5",
                 marks=pytest.mark.long)])
def test_kept_instances_give_the_kpis_of_one_run_per_process(ssp, tmp_path, k_w):
    # the second run fails in its FMU (a negative spring rate) after the first run's
    # instances were reset and taken; the runs after it must not see anything of it
    st = _newt_study(ssp, k_w)
    ref = _one_run_per_process(study.plan_runs(st))
    assert [r["status"] for r in ref] == ["ok", "failed"] + ["ok"] * (len(k_w) - 2)
    assert "k_w" in ref[1]["error"]
    assert len({r["dive_braking"] for r in ref if r["status"] == "ok"}) == len(k_w) - 1
    serial = study.run_study(st, tmp_path / "serial", serial=True, progress=False, plots=False)
    assert len({r["worker"] for r in serial.rows}) == 1           # all in this process
    from dask.distributed import Client

    cluster = study.dispatch.local_cluster(1)
    try:
        with Client(cluster) as c:
            batched = study.run_study(st, tmp_path / "dask", client=c, batch_size=len(k_w),
                                      progress=False, plots=False)
    finally:
        cluster.close()
    assert len({r["worker"] for r in batched.rows}) == 1          # one batch, one process
    for rows in (serial.rows, batched.rows):
        for a, b in zip(ref, rows, strict=True):
            assert a["key"] == b["key"] and a["status"] == b["status"], (a, b)
            assert a["error"] == b["error"]
            assert _same(a, b, KPIS), (a, b)                       # bit for bit


def test_a_crash_in_a_batch_loses_no_other_run(tmp_path, crash_fmu, monkeypatch):
    from dask.distributed import Client

    strikes = tmp_path / "strikes.txt"
    monkeypatch.setenv("CRASH_FMU_STRIKES", str(strikes))    # inherited by the workers
    ssp = crash_system(tmp_path / "s", crash_fmu, "none", "fmi2DoStep", fail_time=0.5)
    modes = [0, 0, 1, 0, 0, 2, 0]

    def spec(params):
        return study.study_from_dict({
            "study": {"name": "crashes", "application": "generic", "system": str(ssp),
                      "kpis": ["max(F.y)", "max(A.y)"]},
            "simulation": {"stop_time": 1.0, "step": 0.01},
            "parameters": params, "sampling": {"method": "zip"}})

    st = spec({"F.mode": modes, "A.fail_time": [10.0 + i for i in range(7)]})
    healthy = spec({"F.mode": [0] * 5,
                    "A.fail_time": [10.0 + i for i, m in enumerate(modes) if m == 0]})
    ref = study.run_study(healthy, tmp_path / "ref", serial=True, progress=False, plots=False)
    cluster = study.dispatch.local_cluster(1)
    try:
        with Client(cluster) as c:        # all seven runs in one batch on one worker
            res = study.run_study(st, tmp_path / "out", client=c, batch_size=7,
                                  progress=False, plots=False)
    finally:
        cluster.close()
    where = "in fmi2DoStep of component 'F' at t=0.5 (stepping)"
    cause = {1: "the worker process died of SIGSEGV (Segmentation fault) ",
             2: "the worker process died of SIGABRT (Aborted) "}
    ok = iter(ref.rows)
    for r, mode in zip(res.rows, modes, strict=True):
        if mode:
            assert r["status"] == "crashed" and r["error"].startswith(cause[mode] + where), r
        else:
            assert r["status"] == "ok", r
            assert _same(r, next(ok), ["max(F.y)", "max(A.y)"])
    # each crashing run was attempted once; the healthy ones were run again, never marked
    assert sorted(strikes.read_text().splitlines()) == ["F mode 1 in fmi2DoStep at t=0.5",
                                                        "F mode 2 in fmi2DoStep at t=0.5"]
    assert not (tmp_path / "out" / ".crashes").exists()


def test_an_interrupted_study_resumes_with_the_runs_it_lacks(tmp_path, fmus):
    ssp = oscillator_ssp(tmp_path / "osc", fmus)
    st = study.study_from_dict({
        "study": {"name": "r", "application": "generic", "system": str(ssp),
                  "kpis": ["min(A.x)"]},
        "simulation": {"stop_time": 1.0, "step": 0.01},
        "parameters": {"A.k": [2.0, 3.0, 4.0, 5.0, 6.0, 7.0]}})
    full = study.run_study(st, tmp_path / "a", serial=True, progress=False, plots=False)
    # an interruption: three rows journaled, the fourth cut in the middle of its line
    journal = (tmp_path / "a" / "runs.jsonl").read_text().splitlines()
    out = tmp_path / "b"
    out.mkdir()
    (out / "runs.jsonl").write_text("\n".join(journal[:3]) + "\n" + journal[3][:40])
    again = study.run_study(st, out, serial=True, progress=False, plots=False)
    assert (again.executed, again.skipped) == (3, 3)
    assert [r["min(A.x)"] for r in again.rows] == [r["min(A.x)"] for r in full.rows]
    assert len({r["min(A.x)"] for r in again.rows}) == 6
