"""The FMI 3.0 native twins in the plain C host (``hosts/c_host.c`` built with -DHOST_FMI3): no
Python in the process, the FMI 3.0 calls, the same loop as the FMI 2.0 host of test_hosts.py.

What the FMI 2.0 twins survive there, the FMI 3.0 twins survive too: 1000 steps with inputs and
every output read (bit-identical to the same calls through FMPy's FMU3Slave, and to the FMI 2.0
twin in the FMI 2.0 host), all of them in one process, 200 consecutive processes, valgrind, the
win64 DLLs under wine.
"""

from __future__ import annotations

import os
import shutil

import pytest
from test_hosts import (
    MINGW,
    PROCESSES,
    VALGRIND,
    _wine,
    compile_host,
    fmpy_reference,
    host_fmu,
    parse_outputs,
    run_host,
)
from test_hosts import c_host as c_host  # noqa: F401 - the FMI 2.0 host, for the comparison
from test_hosts import host_fmus as host_fmus  # noqa: F401
from test_hosts import host_results as host_results  # noqa: F401


@pytest.fixture(scope="session")
def c_host3(tmp_path_factory):
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler (cc/gcc) found: the C host test needs one")
    return compile_host(cc, tmp_path_factory.mktemp("c_host3") / "c_host3", ["-ldl"], fmi=3)


@pytest.fixture(scope="session")
def host3_fmus(native_fmi3_fmus, tmp_path_factory):
    root = tmp_path_factory.mktemp("host3_fmus")
    specs = {name: host_fmu(path, root / name) for name, path in native_fmi3_fmus.items()}
    assert all(s.fmi == 3 for s in specs.values())
    return specs


@pytest.fixture(scope="session")
def host3_results(c_host3, host3_fmus) -> dict:
    results = {}
    for name, spec in host3_fmus.items():
        proc = run_host(c_host3, spec.args())
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{proc.stderr}"
        assert proc.stdout.endswith("ok\n"), proc.stdout
        results[name] = parse_outputs(proc.stdout)
    return results


def test_every_fmi3_twin_steps_in_the_c_host_as_in_fmpy_and_as_its_fmi2_twin(
        host3_fmus, host3_results, host_results):
    """1000 steps with inputs, every output read each step, no libpython mapped; the final
    outputs equal FMPy's FMU3Slave doing the same calls, and the FMI 2.0 twin in the FMI 2.0
    host, bit for bit (the same model code, the same inputs)."""
    for name, spec in host3_fmus.items():
        got = host3_results[name]
        assert got and got == fmpy_reference(spec), name
        assert got == host_results[name], name


def test_all_fmi3_twins_in_one_c_process(c_host3, host3_fmus, host3_results):
    """Every FMI 3.0 twin loaded into one process, two instances of the first side by side."""
    names = sorted(host3_fmus)
    first = host3_fmus[names[0]]
    args = first.args() + ["-k", "2"]
    for name in names[1:]:
        args += ["-e", host3_fmus[name].extra()]
    proc = run_host(c_host3, args)
    assert proc.returncode == 0, proc.stderr
    assert parse_outputs(proc.stdout) == host3_results[names[0]]


@pytest.mark.long
def test_200_consecutive_fmi3_processes_per_fmu_without_a_crash(c_host3, host3_fmus,
                                                                 host3_results):
    crashes = {}
    for name, spec in host3_fmus.items():
        args = spec.args()
        bad = []
        for _ in range(PROCESSES):
            proc = run_host(c_host3, args)
            if proc.returncode != 0 or parse_outputs(proc.stdout) != host3_results[name]:
                bad.append((proc.returncode, proc.stderr[-300:]))
        crashes[name] = len(bad)
        assert not bad, (name, bad[:3])
    print(f"FMI 3.0 C host, {PROCESSES} processes per FMU, failures:", crashes)


@pytest.mark.long
def test_valgrind_fmi3_no_leak_no_invalid_access(c_host3, host3_fmus, host3_results):
    if not shutil.which("valgrind"):
        pytest.skip("valgrind not installed (apt-get install valgrind)")
    for name, spec in host3_fmus.items():
        proc = run_host(c_host3, spec.args() + ["-k", "2"], timeout=600, prefix=VALGRIND)
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        assert "Invalid" not in proc.stderr and "lost" not in proc.stderr, proc.stderr[-3000:]
        assert parse_outputs(proc.stdout) == host3_results[name], name


@pytest.fixture(scope="session")
def wine_host3(tmp_path_factory):
    if not shutil.which(MINGW):
        pytest.skip(f"{MINGW} not installed (apt-get install gcc-mingw-w64-x86-64): "
                    "no win64 host")
    wine = _wine()
    if not wine:
        pytest.skip("wine not installed (.ci/run tries apt-get install wine wine64; it needs "
                    "root and the Debian archive)")
    root = tmp_path_factory.mktemp("wine3")
    exe = compile_host(MINGW, root / "c_host3.exe", fmi=3)
    env = {**os.environ, "WINEPREFIX": str(root / "prefix"), "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml="}
    env.pop("DISPLAY", None)
    return wine, exe, env


@pytest.mark.long
def test_fmi3_win64_dlls_step_in_the_c_host_under_wine(wine_host3, host3_fmus, host3_results):
    """binaries/x86_64-windows of every FMI 3.0 twin in the mingw-w64 FMI 3.0 host under wine:
    exit 0, outputs within 1e-12 (relative to max(1, |value|)) of the linux build."""
    wine, exe, env = wine_host3
    worst = {}
    for name, spec in host3_fmus.items():
        if not spec.library("win64").is_file():
            pytest.fail(f"{name}: no binaries/x86_64-windows/{name}.dll in the FMI 3.0 twin")
        proc = run_host(exe, spec.args("win64"), timeout=300, prefix=[wine], env=env)
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{proc.stderr[-2000:]}"
        got, linux = parse_outputs(proc.stdout), host3_results[name]
        assert set(got) == set(linux), name
        worst[name] = 0.0
        for key, value in linux.items():
            if key[0] == "real":
                diff = abs(got[key] - value) / max(1.0, abs(value))
                worst[name] = max(worst[name], diff)
                assert diff <= 1e-12, (name, key, got[key], value)
            else:
                assert got[key] == value, (name, key)
    print("FMI 3.0 win64 under wine vs linux, worst relative difference:", worst)
