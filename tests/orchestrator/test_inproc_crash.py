"""In-process FMUs that hang or take the process down (no isolation).

The crash double (``tests/doubles/inproc_crash``) hangs, segfaults, aborts or exits in
fmi2DoStep, fmi2ExitInitializationMode or fmi2GetReal. For a hang, SIGTERM and SIGINT still
end ``python -m orchestrator run`` promptly (the run is stepped in a worker thread; the
supervising main thread writes the rows completed so far and the process exits 130, naming
the call that did not return). For a crash of the whole process (and ``kill -9``) the run
folder keeps every row flushed before it (results.csv appended at least every 0.5 s) and
manifest.json says ``incomplete``. Liveness bounds are generous (the machine is shared); no
timing is asserted beyond them.
"""
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from inproc_crash.crash_lib import check_rows, crash_fmu, crash_system  # noqa: F401 (fixture)
from orchestrator import breadcrumbs
from orchestrator.cli import EXIT_CODES

PY = sys.executable
H = 0.001
LIVENESS_S = 5.0     # "within a second", with room for a loaded machine


def _start(ssp, out, stop=10.0, *extra):
    return subprocess.Popen([PY, "-m", "orchestrator", "run", str(ssp), "--step", str(H),
                             "--stop-time", str(stop), "--out", str(out), "--quiet", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(pred, proc, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        if proc.poll() is not None:
            raise AssertionError(f"run ended early ({proc.returncode}): {proc.stderr.read()}")
        time.sleep(0.02)
    proc.kill()
    raise AssertionError("timed out")


def _manifest(out):
    try:
        return json.loads((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return {}


def _rows_flushed(out, n):
    return lambda: (_manifest(out).get("results_written") or {}).get("rows", 0) >= n


def _table(out):
    return np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("where", ["fmi2DoStep", "fmi2GetReal"])
def test_signal_ends_a_run_hanging_in_an_fmu_call_with_its_results(tmp_path, crash_fmu, sig,
                                                                   where):
    ssp = crash_system(tmp_path / "s", crash_fmu, "hang", where, fail_time=2.0)
    out = tmp_path / "run"
    proc = _start(ssp, out)
    _wait_for(_rows_flushed(out, 1), proc)     # stepping, and the hang reached (t = 2 s: ms)
    time.sleep(0.3)
    t = time.monotonic()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    took = time.monotonic() - t
    name = signal.Signals(sig).name
    assert took < LIVENESS_S, took
    assert proc.returncode == EXIT_CODES["SimulationInterrupted"], err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"error[SimulationInterrupted]: interrupted by {name}; the run did not stop"), err
    assert f"in {where} of component 'F' at t=2" in lines[0], err
    m = _manifest(out)
    assert m["status"] == "interrupted" and m["failure"]["component"] == "F"
    # the hang is in the step from t = 2 s: 2000 steps completed (GetReal: after F's doStep)
    assert m["steps_completed"] == 2000 and m["last_good_time"] == pytest.approx(2.0)
    data = _table(out)
    assert data.shape == (2001, 5)
    check_rows(data, H)
    assert (out / "results.mat").is_file()


def test_sigterm_ends_a_run_hanging_in_initialisation(tmp_path, crash_fmu):
    ssp = crash_system(tmp_path / "s", crash_fmu, "hang", "fmi2ExitInitializationMode")
    out = tmp_path / "run"
    crumbs = tmp_path / "crumbs"
    proc = _start(ssp, out, 10.0, "--breadcrumbs", str(crumbs))
    _wait_for(lambda: (breadcrumbs.read(crumbs) or {}).get("call")
              == "fmi2ExitInitializationMode", proc)
    time.sleep(0.3)
    t = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert time.monotonic() - t < LIVENESS_S
    assert proc.returncode == EXIT_CODES["SimulationInterrupted"], err
    assert "in fmi2ExitInitializationMode of component 'F' at t=0 (initialising)" in err, err
    m = _manifest(out)
    assert m["status"] == "interrupted" and m["steps_completed"] == 0
    assert (out / "results.csv").read_text() == "time\n"


def test_kill_9_leaves_the_flushed_rows_and_an_incomplete_manifest(tmp_path, crash_fmu):
    # no fault: a run slowed to ~2 ms a step, killed while it steps
    ssp = crash_system(tmp_path / "s", crash_fmu, "none", delay=0.002)
    out = tmp_path / "run"
    proc = _start(ssp, out, stop=100.0)
    _wait_for(_rows_flushed(out, 100), proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    m = _manifest(out)
    assert m["status"] == "incomplete"
    text = (out / "results.csv").read_text()
    assert text.endswith("\n")                 # whole rows: each flush writes whole lines
    data = _table(out)
    assert data.shape[0] >= m["results_written"]["rows"] >= 100
    assert data[m["results_written"]["rows"] - 1, 0] == pytest.approx(
        m["results_written"]["time"])
    check_rows(data, H)
    assert not (out / "results.mat").exists()


@pytest.mark.parametrize("mode, code", [("segfault", -signal.SIGSEGV),
                                        ("abort", -signal.SIGABRT), ("exit", 3)])
def test_a_crash_in_process_leaves_the_flushed_rows(tmp_path, crash_fmu, mode, code):
    # ~2 ms a step: 1.5 s of stepping (several flushes) before the fault at t = 0.75 s
    ssp = crash_system(tmp_path / "s", crash_fmu, mode, "fmi2DoStep", fail_time=0.75,
                       delay=0.002)
    out = tmp_path / "run"
    proc = _start(ssp, out)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    m = _manifest(out)
    assert m["status"] == "incomplete"
    written = m["results_written"]["rows"]
    data = _table(out)
    assert 0 < written <= data.shape[0] <= 751     # rows up to t = 0.75 s at most
    check_rows(data, H)


def test_an_in_process_hang_is_named_in_the_python_api(tmp_path, crash_fmu):
    """The same supervision in a library call: the signal arrives (here from a timer), the
    call raises SimulationInterrupted with the rows completed, naming the call under way."""
    import threading

    from orchestrator import SimulationInterrupted, simulate
    ssp = crash_system(tmp_path / "s", crash_fmu, "hang", "fmi2DoStep", fail_time=1.0)
    before = signal.getsignal(signal.SIGTERM)
    timer = threading.Timer(1.0, lambda: signal.raise_signal(signal.SIGTERM))
    timer.start()
    try:
        with pytest.raises(SimulationInterrupted) as info:
            simulate(ssp, stop_time=10.0, step=H, progress=False, out_dir=tmp_path / "run")
    finally:
        timer.cancel()
    err = info.value
    assert "in fmi2DoStep of component 'F' at t=1" in str(err)
    res = err.result
    assert res.status == "interrupted" and len(res.time) == 1001
    check_rows(np.column_stack([res.time, res.data]), H)
    assert signal.getsignal(signal.SIGTERM) is before    # handlers restored
