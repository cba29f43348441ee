"""Smoke test of the benchmark (``newt-cosim bench``): every runner runs a few steps, both
tables print.

No timing is asserted (the figures depend on the machine); only that the benchmark keeps working
and reports what it must.
"""

from __future__ import annotations

import json
import math

import pytest

from newt_cosim.bench import adaptive as bench_adaptive
from newt_cosim.bench import master as bench
from newt_cosim.bench import runners as bench_runners
from newt_cosim.ssp import pack as ssp_pack


@pytest.fixture(scope="module")
def bench_ssp(built_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "NewtFrontSuspension.ssp"
    return ssp_pack.pack_ssp(built_fmus, out)


def test_grid_and_steps():
    assert bench._grid([1e-3, 2.5e-3, 5e-3]) == pytest.approx(5e-4)
    assert bench._steps_ok(30.0, 2.5e-3) and not bench._steps_ok(30.0, 7e-3)


#: the default tier's runners: one of ours fixed and error-controlled, the floor, the reference
#: (what tables 1-3 need); the long tier runs every runner
SOME_RUNNERS = ("ours-jacobi-0", "ours-adaptive-jacobi-1", "floor", "reference")


@pytest.mark.parametrize("runners", [
    pytest.param(SOME_RUNNERS, id="some"),
    pytest.param(None, id="every", marks=pytest.mark.long)])
def test_quick_benchmark_runs_every_runner(bench_ssp, tmp_path, capsys, runners):
    out = tmp_path / "bench.json"
    args = [str(bench_ssp), "--quick", "--stop-time", "0.01", "--candidates", "1,5",
            "--json", str(out), "--quiet", "--keep", str(tmp_path / "work")]
    code = bench.main(args + (["--runners", ",".join(runners)] if runners else []))
    text = capsys.readouterr().out
    assert code == 0, text
    res = json.loads(out.read_text())
    chosen = set(runners or bench_runners.RUNNERS)
    rows = {r["runner"]: r for r in res["table1"]}
    fixed = chosen - set(bench_adaptive.ADAPTIVE)
    assert set(rows) == fixed
    for name, r in rows.items():
        assert r["failed"] is None, (name, r["failed"])
        assert math.isfinite(r["wall_s"]) and r["wall_s"] > 0, name
        assert r["n_steps"] == 10, name
        assert r["errors"] is not None and r["errors"]["QuarterCar.y_v"] < 1e-9, name  # standstill
        assert r["label"] in text
    assert "Accuracy per cost" in text
    t2 = {r["runner"]: r for r in res["table2"]["rows"]}
    assert set(t2) == fixed - {"reference"}
    # table 3: the adaptive runners, each at a tolerance that met the limit (standstill: exact)
    t3 = {r["runner"]: r for r in res["table3"]["rows"]}
    assert set(t3) == chosen & set(bench_adaptive.ADAPTIVE)
    for name, r in t3.items():
        assert r["tolerance"] is not None and r["error_y_v"] < 1e-9, name
        assert r["accepted"] >= 1 and r["vs_fixed"]["steps_ratio"] > 0, name
        assert r["label"] in text
    assert "error-controlled macro step" in text
    if "fmpy" in chosen:   # FMPy as is: our String parameters are refused by name
        assert "String" in res["notes"]["fmpy_as_is"]["full parameter set"]
    assert set(res["targets"]) >= set(bench.OURS) & chosen


@pytest.mark.long  # two Dask LocalClusters and the machine-ceiling measurement
def test_sweep_benchmark_runs_and_reports(bench_ssp, tmp_path, capsys):
    """newt_cosim.bench.sweep on a 2-run sweep, one round: the table and the JSON come out
    with consistent figures (no timing asserted)."""
    from newt_cosim.bench import sweep as mod
    out = tmp_path / "bs.json"
    assert mod.main(["--kw", "2", "--cw", "1", "--rounds", "1", "--system", str(bench_ssp),
                     "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "speed-up 2 vs 1 worker per round" in text and "machine ceiling" in text
    res = json.loads(out.read_text())
    (rnd,) = res["rounds"]
    assert rnd["one"]["workers"] == 1 and rnd["two"]["workers"] == 2
    for r in (rnd["one"], rnd["two"]):
        assert r["runs"] == 2 and 0 < r["mean_run_s"] <= r["sweep_wall_s"] * r["workers"]
    assert rnd["speedup"] == pytest.approx(rnd["one"]["sweep_wall_s"] / rnd["two"]["sweep_wall_s"])
    assert len(res["ceiling_per_round"]) == 1 and res["ceiling_per_round"][0] > 0


def test_study_benchmark_prints_both_tables(bench_ssp, native_fmus, tmp_path, capsys):
    """``python -m newt_cosim.bench.study`` on a tiny study (the native and the PythonFMU SSP):
    every row ok and measured, the whole command timed (no figure is asserted)."""
    from newt_cosim.bench import study as bench_study

    native = ssp_pack.pack_ssp(native_fmus, tmp_path / "NewtFrontSuspension-native.ssp")
    out = tmp_path / "study.json"
    code = bench_study.main(["--native", str(native), "--python", str(bench_ssp),
                             "--rounds", "1", "--workers", "1", "--runs", "3",
                             "--python-runs", "2", "--whole", "2", "--json", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    res = json.loads(out.read_text())
    for name, n in (("native", 3), ("pythonfmu", 2)):
        (row,) = res["steady"][name]
        assert row["runs"] == n and row["runs_per_s"] > 0, row
        assert row["in_worker_ms"] > 0 and row["stepping_ms"] > 0, row
        assert row["floor_runs_per_s"] == pytest.approx(1e3 / row["stepping_ms"]), row
        assert row["stepping_cpu_ms"] > 0 and row["run_cpu_ms"] > 0, row
    (wall,) = res["whole"]["native/current"]
    (cpu,) = res["whole_cpu"]["native/current"]
    assert wall > 0 and cpu > 0
    assert "Study throughput" in text and "Whole `python -m newt_cosim sweep` command" in text
