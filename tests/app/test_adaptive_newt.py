"""``newt-cosim run --tolerance``: the Newt run folder gets steps.csv and steps.png, and the
error-controlled master meets its accuracy-per-step and error-estimate criteria against
the monolithic reference (the timing criteria are the benchmark's: ``newt-cosim bench``)."""
import json

import numpy as np
import pytest

from newt_cosim.bench import adaptive as bench_adaptive
from newt_cosim.reference import reference
from newt_cosim.run import main
from newt_cosim.scenario import ADAPTIVE_MAX_STEP
from newt_cosim.ssp import pack as ssp_pack
from orchestrator import simulate


def test_newt_run_with_tolerance(built_fmus, tmp_path, capsys):
    ssp = ssp_pack.pack_ssp(built_fmus, tmp_path / "Newt.ssp")
    out = tmp_path / "run"
    code = main(["run", str(ssp), "--tolerance", "1e-2", "--stop-time", "6", "--out", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "macro steps: " in printed.out and "limited by: " in printed.out
    man = json.loads((out / "manifest.json").read_text())
    a = man["adaptive"]
    assert a["max_step"] == 0.010 and a["rollback"] is True     # Newt default max step
    assert a["steps_accepted"] < 6 / 0.001                       # fewer than the fixed 1 ms
    assert (out / "steps.csv").is_file() and (out / "steps.png").is_file()
    # the per-connection report in the summary: every connection, with its figures
    text = (out / "summary.txt").read_text()
    assert "Coupling error per connection (tolerance 0.01" in text
    for name, c in a["connections"].items():
        assert name in text
        assert c["max_error"] >= 0 and c["defect_integral"] >= 0
    assert sum(c["limiting_steps"] for c in a["connections"].values()) == a["steps_accepted"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["coupling"]["connections"] == a["connections"]


@pytest.fixture(scope="module")
def default_run(built_fmus, tmp_path_factory):
    """The whole default scenario at --tolerance 5e-3 (Jacobi, extrapolation 1), with the
    coupling trace, and the monolithic reference on a 0.25 ms grid."""
    ssp = ssp_pack.pack_ssp(built_fmus, tmp_path_factory.mktemp("adaptive") / "Newt.ssp")
    res = simulate(ssp, stop_time=30.0, tolerance=5e-3, max_step=ADAPTIVE_MAX_STEP,
                   extrapolation=1, progress=False, trace_coupling=True,
                   record=["QuarterCar.y_v", "QuarterCar.wheel_travel"])
    return res, reference(stop_time=30.0, step=2.5e-4)


def test_adaptive_accuracy_per_step(default_run):
    """The step count: max |e(y_v)| within 1 % of its peak with at least 4x
    fewer macro steps (rejected ones counted) than the best fixed setting (1 ms, 30 000)."""
    res, ref = default_run
    t, y = np.asarray(res.time), np.asarray(res["QuarterCar.y_v"])
    peak = np.max(np.abs(ref["y_v"]))
    assert np.max(np.abs(y - np.interp(t, ref.time, ref["y_v"]))) <= 0.01 * peak
    attempted = len(res.steps["accepted"])
    assert attempted * 4 <= 30_000, attempted


def test_adaptive_estimate_within_factor_3_per_phase(default_run):
    """The estimate: per phase of the manoeuvre the master's estimated
    coupling error of the connection that matters most there is within a factor 3 of the
    same error measured against the reference."""
    res, ref = default_run
    tr = res.steps["coupling"]
    d = {f"trace_{k}": np.asarray(v) for k, v in tr.items()}
    ph = bench_adaptive.phases(30.0)
    assert set(ph) >= {"standstill", "acceleration", "cruise", "pothole", "braking"}
    est = bench_adaptive.estimate_vs_true(d, ref, ph)
    assert set(est) == set(ph)
    for phase, conns in est.items():
        row = bench_adaptive._pick(conns)
        assert 1 / 3 <= row["ratio"] <= 3, (phase, row)
    # the trace agrees with the manifest: the defect integral is the sum of defect x step
    integral = (d["trace_defect"] * d["trace_step"][:, None]).sum(axis=0)
    man = res.manifest["adaptive"]["connections"]
    for j, label in enumerate(tr["labels"]):
        assert integral[j] == pytest.approx(man[label]["defect_integral"], rel=1e-9)
