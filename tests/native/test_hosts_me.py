"""The native FMUs' Model Exchange interface in the plain C host (``c_host -x``): one instance
integrated by forward Euler with the host's inputs, every call OK, every output finite, state
and time events handled (the host prints how many), no Python in the process; the end values
near the co-simulation host's (Euler at 0.1 ms against the exact ZOH at 1 ms); under valgrind
no leak and no invalid access; the win64 DLLs likewise under wine (long tier).

The FMI 3.0 twins run the same loop in the FMI 3.0 host (``-DHOST_FMI3``: the FMI 3.0 calls,
fmi3InstantiateModelExchange ... fmi3UpdateDiscreteStates ... fmi3EnterEventMode) and must give
the FMI 2.0 twin's outputs and events bit for bit: one model, one loop, two call layers. Both
versions also run in PROCESSES consecutive processes per twin (long tier).
"""

from __future__ import annotations

import shutil

import pytest
from fmpy import read_model_description
from test_hosts import (  # noqa: F401  (fixtures)
    PROCESSES,
    VALGRIND,
    c_host,
    host_fmus,
    host_results,
    parse_outputs,
    run_host,
    wine_host,
)
from test_hosts_fmi3 import c_host3, host3_fmus, wine_host3  # noqa: F401  (fixtures)

H_ME, STEPS_ME = 1e-4, 10_000  # to the co-simulation host's end, 1000 steps of 1 ms
ME_NAMES = ("QuarterCar", "RigidLongitudinal", "HalfVehicleBody", "TorqueProfile",
            "RoadProfile", "FrontKinematics", "GyroStabilizer")


def _me_args(spec):
    """The host's arguments; a model without states at the co-simulation host's 1 ms steps
    (its outputs are those of the same inputs: equal)."""
    md = read_model_description(str(spec.root))
    nx = md.numberOfContinuousStates
    h, n = (H_ME, STEPS_ME) if nx else (1e-3, 1000)
    return spec.args() + ["-x", f"{nx}:{md.numberOfEventIndicators}", "-h", repr(h),
                          "-n", str(n)]


def _events(stdout: str) -> int:
    return next(int(line.split()[1]) for line in stdout.splitlines()
                if line.startswith("events "))


def _fmi3_args(spec3, args: list[str]) -> list[str]:
    """The FMI 2.0 twin's ME arguments for its FMI 3.0 twin (same value references, same
    options; its library, instantiation token and resources path)."""
    return spec3.args() + args[args.index("-x"):]


@pytest.fixture(scope="session")
def me_results(c_host, host_fmus) -> dict:  # noqa: F811
    """One FMI 2.0 ME host process per twin: {name: CompletedProcess}."""
    out = {}
    for name in ME_NAMES:
        proc = run_host(c_host, _me_args(host_fmus[name]), timeout=300)
        assert proc.returncode == 0 and proc.stdout.endswith("ok\n"), \
            f"{name}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        out[name] = proc
    return out


@pytest.mark.parametrize("name", ME_NAMES)
def test_me_in_the_c_host_ends_near_cs(host_fmus, host_results, me_results, name):  # noqa: F811
    spec = host_fmus[name]
    args = _me_args(spec)
    proc = me_results[name]
    me = parse_outputs(proc.stdout)
    cs = host_results[name]
    reals = {k: v for k, v in cs.items() if k[0] == "real"}
    assert set(reals) <= set(me)
    scale = max(abs(v) for v in reals.values()) or 1.0
    worst = max(abs(me[k] - v) for k, v in reals.items()) / scale
    h = args[args.index("-h") + 1]
    print(f"\n{name}: ME (Euler, h = {h} s) vs CS host at 1 s: {worst:.3g} of the largest "
          f"output, {_events(proc.stdout)} events")
    if args[args.index("-x") + 1].startswith("0:"):
        assert worst == 0.0  # no states: the outputs of the same inputs and time
    else:
        assert worst < 1e-2


@pytest.mark.parametrize("name", ME_NAMES)
def test_fmi3_me_in_the_fmi3_c_host_as_fmi2(c_host3, host3_fmus, host_fmus, me_results,  # noqa: F811
                                            name):
    """The FMI 3.0 twin through the FMI 3.0 calls of the same loop: exit 0, the FMI 2.0 twin's
    outputs bit for bit and the same number of events (the state and time events of the
    co-simulation twin's model, seen through either version's event interface)."""
    args = _fmi3_args(host3_fmus[name], _me_args(host_fmus[name]))
    proc = run_host(c_host3, args, timeout=300)
    assert proc.returncode == 0 and proc.stdout.endswith("ok\n"), proc.stderr[-3000:]
    want = me_results[name]
    assert _events(proc.stdout) == _events(want.stdout), name
    got, expected = parse_outputs(proc.stdout), parse_outputs(want.stdout)
    assert got and got == expected, name


@pytest.mark.parametrize("fmi", [2, pytest.param(3, marks=pytest.mark.long)])
def test_me_under_valgrind(c_host, c_host3, host_fmus, host3_fmus, fmi):  # noqa: F811
    """RigidLongitudinal: the host's torques start it, stop it and start it again (state
    events), the event iteration and the state reset included; FMI 2.0 in the default tier,
    FMI 3.0 in the long one."""
    if not shutil.which("valgrind"):
        pytest.skip("valgrind not installed (apt-get install valgrind)")
    args = _me_args(host_fmus["RigidLongitudinal"])
    args[args.index("-n") + 1] = "3000"
    args[args.index("-h") + 1] = "1e-3"
    host = c_host
    if fmi == 3:
        args, host = _fmi3_args(host3_fmus["RigidLongitudinal"], args), c_host3
    proc = run_host(host, args, timeout=600, prefix=VALGRIND)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Invalid" not in proc.stderr and "lost" not in proc.stderr, proc.stderr[-3000:]
    assert _events(proc.stdout) >= 2


@pytest.mark.long
def test_fmi3_me_under_valgrind_every_twin_with_states(c_host3, host_fmus, host3_fmus):  # noqa: F811
    """Every FMI 3.0 twin with states through the FMI 3.0 ME loop under memcheck (1000 Euler
    steps of 1 ms): no leak, no invalid access, exit 0."""
    if not shutil.which("valgrind"):
        pytest.skip("valgrind not installed (apt-get install valgrind)")
    for name in ME_NAMES:
        args = _me_args(host_fmus[name])
        if args[args.index("-x") + 1].startswith("0:"):
            continue
        args[args.index("-n") + 1] = "1000"
        args[args.index("-h") + 1] = "1e-3"
        proc = run_host(c_host3, _fmi3_args(host3_fmus[name], args), timeout=600,
                        prefix=VALGRIND)
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        assert "Invalid" not in proc.stderr and "lost" not in proc.stderr, proc.stderr[-3000:]


@pytest.mark.long
@pytest.mark.parametrize("fmi", [2, 3])
def test_consecutive_me_processes_per_twin_without_a_crash(c_host, c_host3, host_fmus,  # noqa: F811
                                                           host3_fmus, me_results, fmi):
    """PROCESSES ME host processes per twin one after the other: exit 0 every time and the
    same outputs and events as the first FMI 2.0 run (an uninitialised read or a stale global
    in the ME path would show)."""
    bad = {}
    for name in ME_NAMES:
        args = _me_args(host_fmus[name])
        host = c_host
        if fmi == 3:
            args, host = _fmi3_args(host3_fmus[name], args), c_host3
        want = me_results[name].stdout
        fails = []
        for _ in range(PROCESSES):
            proc = run_host(host, args, timeout=300)
            if proc.returncode != 0 or proc.stdout != want:
                fails.append((proc.returncode, proc.stderr[-300:]))
        bad[name] = len(fails)
        assert not fails, (name, fails[:3])
    print(f"FMI {fmi}.0 ME host, {PROCESSES} processes per twin, failures:", bad)


@pytest.mark.long
def test_me_win64_dlls_under_wine(wine_host, c_host, host_fmus):  # noqa: F811
    """The same Model Exchange loop in the mingw-w64 host on every win64 DLL under wine: the
    linux64 results to 1e-12 (relative to max(1, |value|)), the same number of events."""
    wine, exe, env = wine_host
    for name in ME_NAMES:
        spec = host_fmus[name]
        args = _me_args(spec)
        linux = run_host(c_host, args, timeout=300)
        win = run_host(exe, spec.args("win64") + args[len(spec.args()):], timeout=600,
                       prefix=[wine], env=env)
        assert win.returncode == 0, f"{name}: exit {win.returncode}\n{win.stderr[-2000:]}"
        assert _events(win.stdout) == _events(linux.stdout), name
        got, want = parse_outputs(win.stdout), parse_outputs(linux.stdout)
        assert set(got) == set(want), name
        for key, value in want.items():
            assert abs(got[key] - value) <= 1e-12 * max(1.0, abs(value)), (name, key)


@pytest.mark.long
def test_fmi3_me_win64_dlls_under_wine(wine_host3, c_host3, host_fmus, host3_fmus,  # noqa: F811
                                       me_results):
    """The FMI 3.0 ME loop in the mingw-w64 FMI 3.0 host on every FMI 3.0 win64 DLL under
    wine: the linux64 FMI 2.0 ME results to 1e-12 (relative to max(1, |value|)), the same
    number of events."""
    wine, exe, env = wine_host3
    for name in ME_NAMES:
        spec3 = host3_fmus[name]
        args = _me_args(host_fmus[name])
        win = run_host(exe, spec3.args("win64") + args[args.index("-x"):], timeout=600,
                       prefix=[wine], env=env)
        assert win.returncode == 0, f"{name}: exit {win.returncode}\n{win.stderr[-2000:]}"
        linux = me_results[name].stdout
        assert _events(win.stdout) == _events(linux), name
        got, want = parse_outputs(win.stdout), parse_outputs(linux)
        assert set(got) == set(want), name
        for key, value in want.items():
            assert abs(got[key] - value) <= 1e-12 * max(1.0, abs(value)), (name, key)
