"""Error-controlled macro steps (orchestrator --tolerance): accuracy, step history, rollback,
rates, bad settings, unattainable tolerance, discarded steps, power bonds, CLI."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from mass_lib import mass_reference, mass_ssp  # noqa: E402
from orchestrator import FMUError, SimulationError, simulate  # noqa: E402
from orchestrator.adaptive import check_settings, mean_weights  # noqa: E402
from orchestrator.cli import EXIT_CODES  # noqa: E402


@pytest.fixture(scope="module")
def ssp(mass_system):
    return mass_system


def _err(res, params=None, mode="displacement"):
    ref = mass_reference(res.time, params, mode)
    return float(np.max(np.abs(res["A.x"] - ref[:, 0])))


def test_mean_weights_exact_for_polynomials():
    nodes, H = [0.0, -0.3, -0.5], 0.7
    w = mean_weights(nodes, H)
    for p in range(3):     # mean over [0, H] of s^p, exact up to degree 2
        assert np.dot(w, np.array(nodes) ** p) == pytest.approx(H ** p / (p + 1))


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("k", [0, 1, 2])
def test_tolerance_bounds_the_error(ssp, algorithm, k):
    res = simulate(ssp, tolerance=1e-3, algorithm=algorithm, extrapolation=k, progress=False)
    a = res.manifest["adaptive"]
    assert res.status == "ok" and res.time[-1] == 2.0
    assert np.all(np.diff(res.time) > 0)
    # the true error stays near the tolerance (the amplitude is 1 m)
    assert _err(res) < 1e-3
    assert a["rollback"] is True
    steps = res.steps
    acc = [h for h, ok in zip(steps["step"], steps["accepted"], strict=True) if ok]
    assert sum(acc) == pytest.approx(2.0)
    assert len(acc) == len(res.time) - 1


@pytest.mark.long  # 1e-4 takes thousands of Python macro steps; the tolerance bound itself is
# checked in the default tier (test_tolerance_bounds_the_error)
def test_tighter_tolerance_is_more_accurate(ssp):
    errs, counts = [], []
    for tol in (1e-2, 1e-3, 1e-4):
        res = simulate(ssp, tolerance=tol, extrapolation=0, progress=False)
        errs.append(_err(res))
        counts.append(res.manifest["adaptive"]["steps_accepted"])
    assert errs[0] > errs[1] > errs[2]
    assert counts[0] < counts[1] < counts[2]
    assert errs[2] < 1e-4


def test_run_folder_has_step_history(ssp, tmp_path):
    out = tmp_path / "run"
    res = simulate(ssp, tolerance=1e-3, extrapolation=1, out_dir=out, progress=False)
    rows = list(csv.DictReader(open(out / "steps.csv")))
    assert list(rows[0]) == ["time", "step", "error", "accepted", "limiting", "iterations",
                             "note"]
    assert sum(r["accepted"] == "1" for r in rows) == len(res.time) - 1
    assert all(r["limiting"] for r in rows if r["accepted"] == "1")
    man = json.loads((out / "manifest.json").read_text())
    a = man["adaptive"]
    assert a["step_history"] == "steps.csv" and a["tolerance"] == 1e-3
    assert set(a["connections"]) == {"A.x -> B.x_p", "A.v -> B.v_p", "B.x -> A.x_p",
                                     "B.v -> A.v_p"}
    assert sum(c["limiting_steps"] for c in a["connections"].values()) == a["steps_accepted"]
    assert man["settings"]["step"] is None


def test_rejections_only_with_rollback(mass_fmus, tmp_path):
    fixed = mass_ssp(tmp_path / "fixed", mass_fmus, kinds=("orchtest_mass", "orchtest_mass_fixed"))
    # a large first step forces at least one rejection where rollback exists
    res = simulate(fixed, tolerance=1e-3, step=0.02, progress=False)
    a = res.manifest["adaptive"]
    assert a["rollback"] is False and a["cannot_roll_back"] == ["B"]
    assert a["rejection"] is False and a["steps_rejected"] == 0
    assert any(n == "over tolerance (no rollback)" for n in res.steps["note"])
    assert _err(res) < 3e-3
    ssp2 = mass_ssp(tmp_path / "roll", mass_fmus)
    res2 = simulate(ssp2, tolerance=1e-3, step=0.02, progress=False)
    assert res2.manifest["adaptive"]["steps_rejected"] >= 1


def test_component_rate_is_kept(ssp):
    res = simulate(ssp, tolerance=3e-2, extrapolation=1, component_steps={"B": 0.004},
                   progress=False)
    h = np.diff(res.time)
    assert np.allclose(h / 0.004, np.round(h / 0.004), atol=1e-6)
    assert _err(res) < 3e-2
    # at the rate itself the tolerance may be out of reach: the error names that step
    with pytest.raises(SimulationError, match="minimum step 0.004 s"):
        simulate(ssp, tolerance=1e-4, component_steps={"B": 0.004}, progress=False)


@pytest.mark.parametrize("kwargs, text", [
    (dict(tolerance=-1e-3), "tolerance must be a positive"),
    (dict(tolerance=0.0), "tolerance must be a positive"),
    (dict(tolerance=1e-3, min_step=0.1, max_step=0.01), "min step 0.1 s is larger than max"),
    (dict(tolerance=1e-3, max_step=-1.0), "max step must be a positive"),
    (dict(min_step=1e-3, step=1e-2), "need --tolerance"),
    (dict(coupling="bogus", step=1e-2), "unknown coupling"),
])
def test_nonsense_refused_before_loading(ssp, monkeypatch, kwargs, text):
    import orchestrator.execution as sim

    def boom(*a, **k):
        raise AssertionError("an FMU was loaded")
    monkeypatch.setattr(sim, "instantiate", boom)   # the one component factory
    with pytest.raises(SimulationError, match=text):
        simulate(ssp, progress=False, **kwargs)


def test_unattainable_tolerance_names_time_connection_estimate(ssp, tmp_path):
    out = tmp_path / "run"
    with pytest.raises(SimulationError) as ei:
        simulate(ssp, tolerance=1e-9, min_step=1e-3, max_step=1e-2, out_dir=out,
                 progress=False)
    msg = str(ei.value)
    assert "cannot be met at the minimum step 0.001 s at t=" in msg
    assert "connection '" in msg and "x its tolerance" in msg
    res = ei.value.result
    assert res.status == "failed" and len(res.time) >= 2
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "failed" and (out / "steps.csv").is_file()
    assert (out / "results.csv").is_file()


def test_discarded_step_is_retried_shorter(mass_fmus, tmp_path):
    p = {"A.h_discard": 0.004, "A.t_discard": 0.5}
    s = mass_ssp(tmp_path / "d", mass_fmus, params=p)
    res = simulate(s, tolerance=1e-2, max_step=0.02, extrapolation=1, progress=False)
    a = res.manifest["adaptive"]
    assert res.status == "ok" and a["discard_retries"] >= 1
    notes = [(t, n) for t, n in zip(res.steps["time"], res.steps["note"], strict=True)
             if n == "discard"]
    assert notes and notes[0][0] >= 0.5 - 1e-9
    h = np.diff(res.time)[res.time[:-1] >= 0.5 - 1e-12]
    assert h.max() <= 0.004 * (1 + 1e-9)
    # without rollback the discard ends the run, saying why
    s2 = mass_ssp(tmp_path / "d2", mass_fmus, params={"B.h_discard": 0.004, "B.t_discard": 0.5},
                  kinds=("orchtest_mass", "orchtest_mass_fixed"))
    with pytest.raises(FMUError, match="not retried: not every FMU can get and set its state"):
        simulate(s2, tolerance=1e-2, max_step=0.02, extrapolation=1, progress=False)


@pytest.mark.long  # two error-controlled runs down to 1e-4; power bonds themselves are in the
# default tier (test_power_bond_at_a_fixed_step, test_power_bond_from_ssd_annotation)
def test_power_bond_energy_residual(mass_fmus, tmp_path):
    s = mass_ssp(tmp_path / "f", mass_fmus, mode="force")
    resid = []
    for tol in (1e-2, 1e-4):
        res = simulate(s, tolerance=tol, extrapolation=1, power_bonds=["B.F_c:A.v"],
                       progress=False)
        assert _err(res, {"A.k_c": 0.0, "A.c_c": 0.0}, "force") < 30 * tol
        b = res.manifest["adaptive"]["power_bonds"]["B.F_c:A.v"]
        assert b["energy_transferred_J"] > 0.1
        resid.append(b["abs_energy_residual_J"])
    assert resid[1] < resid[0] / 5
    with pytest.raises(Exception, match="needs connections"):
        simulate(s, tolerance=1e-2, power_bonds=["A.x:B.v"], progress=False)


def test_power_bond_at_a_fixed_step(mass_fmus, tmp_path):
    s = mass_ssp(tmp_path / "f", mass_fmus, mode="force")
    res = simulate(s, step=1e-3, extrapolation=1, power_bonds=["B.F_c:A.v"], progress=False)
    assert len(res.time) == 2001 and res.manifest["adaptive"]["steps_rejected"] == 0
    assert "B.F_c:A.v" in res.manifest["adaptive"]["power_bonds"]


def test_power_bond_from_ssd_annotation(mass_fmus, tmp_path):
    ann = ('<ssd:Annotations><ssc:Annotation type="org.orchestrator.powerBonds">'
           '<PowerBond force="B.F_c" velocity="A.v"/></ssc:Annotation></ssd:Annotations>')
    s = mass_ssp(tmp_path / "f", mass_fmus, mode="force", annotation=ann)
    res = simulate(s, tolerance=1e-3, progress=False)
    assert "B.F_c:A.v" in res.manifest["adaptive"]["power_bonds"]


def test_defaults_argued():
    from orchestrator.adaptive import over_limit

    a = check_settings(1e-3, None, None, None, 0.0, 30.0)
    # a hundredth of the run, a soft floor four decades below, first step max/100
    assert a.max_step == pytest.approx(0.3) and a.min_step == pytest.approx(3e-5)
    assert a.initial_step == pytest.approx(3e-3) and not a.hard_floor
    assert over_limit(a, 1, 5) > 10 ** 18            # never fails at the default floor
    # the system's own max step (the SSD's errorControl annotation) replaces the hundredth
    a = check_settings(1e-3, None, None, None, 0.0, 30.0, default_max_step=0.01)
    assert a.max_step == 0.01 and a.min_step == pytest.approx(1e-6)
    # an explicit min step is a hard floor: a jump's echo (k + 1 + components) and no more
    a = check_settings(1e-3, 1e-4, None, None, 0.0, 30.0)
    assert a.min_step == 1e-4 and a.initial_step == pytest.approx(1e-2) and a.hard_floor
    assert over_limit(a, 1, 5) == 7


def test_error_control_annotation(tmp_path):
    from orchestrator.adaptive import ssd_error_control
    from orchestrator.errors import SSPError
    from orchestrator.ssd import read_ssd

    def ssd(inner):
        p = tmp_path / "SystemStructure.ssd"
        p.write_text(
            '<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription '
            'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" name="s" '
            'version="1.0"><ssd:System name="s"/><ssd:DefaultExperiment stopTime="1.0">'
            '<ssd:Annotations><ssc:Annotation type="org.orchestrator.errorControl">'
            f'{inner}</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>'
            '</ssd:SystemStructureDescription>')
        return read_ssd(p)
    assert ssd('<ErrorControl maxStep="0.02"/>') is not None
    assert ssd_error_control(ssd('<ErrorControl maxStep="0.02"/>')) == {"max_step": 0.02}
    for bad in ('<ErrorControl maxStep="-1"/>', '<ErrorControl/>', '<Other maxStep="1"/>'):
        with pytest.raises(SSPError, match="ErrorControl maxStep"):
            ssd_error_control(ssd(bad))


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator", "run", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_cli_tolerance(ssp, tmp_path):
    out = tmp_path / "cli"
    p = _cli(ssp, "--tolerance", "1e-3", "--extrapolation", "1", "--out", out)
    assert p.returncode == 0, p.stderr
    assert "rejected" in p.stdout and (out / "steps.csv").is_file()
    p = _cli(ssp, "--tolerance", "-1", "--out", tmp_path / "bad")
    assert p.returncode == EXIT_CODES["SimulationError"]
    assert p.stderr.strip().count("\n") == 0 and "tolerance must be a positive" in p.stderr
    p = _cli(ssp, "--tolerance", "1e-3", "--min-step", "0.1", "--max-step", "0.01")
    assert p.returncode == EXIT_CODES["SimulationError"] and "larger than max" in p.stderr
