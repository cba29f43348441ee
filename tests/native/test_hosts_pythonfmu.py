"""The PythonFMU set in the plain C host (cause and figures: docs/native_hosts.md, section 1).

A C host with no Python of its own can run a PythonFMU FMU only with libpython preloaded and
numpy/scipy on PYTHONPATH. Every FMU then steps correctly; at exit PythonFMU 0.7's ELF
destructor resets its already destroyed static ``shared_ptr<PyState>`` (a use-after-free), which
aborts the process (``free(): corrupted unsorted chunks``) for the FMUs whose physics loads
scipy. The exit guard in ``newt_fmu_exit`` (``_reset_pythonfmu_states``) releases that static
first; these tests check that it does.
"""

from __future__ import annotations

import os
import shutil
import sysconfig
from pathlib import Path

import pytest
from test_hosts import VALGRIND, build_c_host, host_fmu, parse_outputs, run_host

from child_process import run_script


def _python_env() -> dict:
    """What a C host needs for PythonFMU: libpython preloaded, numpy/scipy importable."""
    import numpy
    import scipy

    libdir = Path(sysconfig.get_config_var("LIBDIR") or "")
    lib = next((libdir / n for n in (sysconfig.get_config_var("INSTSONAME"),
                                     sysconfig.get_config_var("LDLIBRARY"))
                if n and (libdir / n).is_file() and ".so" in n), None)
    if lib is None:
        pytest.skip(f"no shared libpython in {libdir}: a C host cannot load PythonFMU FMUs")
    paths = dict.fromkeys(str(Path(m.__file__).parents[1]) for m in (numpy, scipy))
    return {**os.environ, "LD_PRELOAD": str(lib), "PYTHONPATH": os.pathsep.join(paths)}


@pytest.fixture(scope="module")
def pythonfmu_runs(python_fmus, tmp_path_factory) -> dict:
    """{name: (exit status, outputs, stderr tail)}: each PythonFMU FMU alone in a C host
    process, 1000 steps with the inputs of test_hosts, unloaded, normal exit."""
    env = _python_env()
    c_host = build_c_host(tmp_path_factory)
    root = tmp_path_factory.mktemp("pythonfmu_host")
    runs = {}
    for name, fmu in python_fmus.items():
        spec = host_fmu(fmu, root / name)
        proc = run_host(c_host, spec.args() + ["-P"], timeout=300, env=env)
        runs[name] = (proc.returncode, parse_outputs(proc.stdout), proc.stdout,
                      proc.stderr[-500:])
    return runs


def test_every_pythonfmu_fmu_steps_in_the_c_host(pythonfmu_runs):
    """With libpython preloaded every call returns fmi2OK up to the end of the run ("ok" is
    printed after the library was unloaded, before exit)."""
    for name, (_, outputs, stdout, err) in pythonfmu_runs.items():
        assert outputs and stdout.endswith("ok\n"), (name, err)


def test_every_pythonfmu_fmu_exits_cleanly_from_the_c_host(pythonfmu_runs):
    """Measured without the guard: QuarterCar, FrontKinematics, TorqueProfile abort at exit in
    every process (SIGABRT), the other three do not; with it none does."""
    failed = {n: (rc, err) for n, (rc, _, _, err) in pythonfmu_runs.items() if rc != 0}
    assert not failed


@pytest.mark.long
def test_fmpy_two_pythonfmu_fmus_no_invalid_access_at_exit(python_fmus):
    """Under valgrind (memcheck on a whole Python process: the long tier), fmpy.simulate_fmu on
    QuarterCar then RigidLongitudinal, normal exit. Without the guard memcheck reports the
    read-modify-write of the freed PyState block in finalizePythonInterpreter in every run."""
    if not shutil.which("valgrind"):
        pytest.skip("valgrind not installed (apt-get install valgrind)")
    proc = run_script(Path(__file__).parent / "fmpy_exit_run.py", "--stop", "0.1",
                      python_fmus["QuarterCar"], python_fmus["RigidLongitudinal"], timeout=900,
                      prefix=VALGRIND[:1])
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "finalizePythonInterpreter" not in proc.stderr, proc.stderr[-3000:]
