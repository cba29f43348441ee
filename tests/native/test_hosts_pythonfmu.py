"""The Python FMU set in the plain C host (docs/native_hosts.md, section 1).

A C host with no Python of its own can run a Python FMU only with libpython preloaded and
numpy/scipy on PYTHONPATH. The linux64 binary is our FMI layer (``fmus_src/fmi/newt_py_fmi2.c``):
it starts the interpreter when the host has none and never finalises it, so no library
destructor touches Python at exit. PythonFMU 0.7's own layer aborted such hosts at exit (its
ELF destructor reset an already destroyed static ``shared_ptr<PyState>``), in every process for
the FMUs whose physics loads scipy, and for any host that kept several of its libraries loaded.
"""

from __future__ import annotations

import os
import re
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
    """With PythonFMU 0.7's layer QuarterCar, FrontKinematics and TorqueProfile aborted at exit
    in every process (SIGABRT); with ours none does."""
    failed = {n: (rc, err) for n, (rc, _, _, err) in pythonfmu_runs.items() if rc != 0}
    assert not failed


def test_all_python_fmus_in_one_c_host_kept_loaded_at_exit(python_fmus, pythonfmu_runs,
                                                            tmp_path_factory):
    """Every Python FMU in one C host process (own library each), stepped together, the
    libraries kept loaded at exit (``-K``, as hosts that never unload do): a normal exit, and
    the first FMU's outputs are those it gives alone."""
    root = tmp_path_factory.mktemp("pythonfmu_together")
    specs = {n: host_fmu(f, root / n) for n, f in sorted(python_fmus.items())}
    first, *others = specs
    args = specs[first].args() + ["-P", "-K"]
    for name in others:
        args += ["-e", specs[name].extra()]
    proc = run_host(build_c_host(tmp_path_factory), args, timeout=300, env=_python_env())
    assert proc.returncode == 0 and proc.stdout.endswith("ok\n"), \
        (proc.returncode, proc.stderr[-500:])
    assert parse_outputs(proc.stdout) == pythonfmu_runs[first][1]


@pytest.mark.long
def test_fmpy_two_pythonfmu_fmus_no_invalid_access_at_exit(python_fmus):
    """Under valgrind (memcheck on a whole Python process: the long tier), fmpy.simulate_fmu on
    QuarterCar then RigidLongitudinal, normal exit. Without the guard memcheck reports the
    read-modify-write of the freed PyState block in finalizePythonInterpreter in every run with
    PythonFMU 0.7's layer: no invalid access may have a frame in an FMU's binary."""
    if not shutil.which("valgrind"):
        pytest.skip("valgrind not installed (apt-get install valgrind)")
    proc = run_script(Path(__file__).parent / "fmpy_exit_run.py", "--stop", "0.1",
                      python_fmus["QuarterCar"], python_fmus["RigidLongitudinal"], timeout=900,
                      prefix=VALGRIND[:1])
    assert proc.returncode == 0, proc.stderr[-2000:]
    blocks = re.split(r"==\d+== \n", proc.stderr)
    invalid = [b for b in blocks if re.search(r"==\d+== Invalid ", b) and "/binaries/linux64/" in b]
    assert not invalid, invalid[:3]
