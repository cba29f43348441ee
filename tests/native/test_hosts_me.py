"""The native FMUs' FMI 2.0 Model Exchange interface in the plain C host (``c_host -x``): one
instance integrated by forward Euler with the host's inputs, every call fmi2OK, every output
finite, state and time events handled (the host prints how many), no Python in the process;
the end values near the co-simulation host's (Euler at 0.1 ms against the exact ZOH at 1 ms);
under valgrind no leak and no invalid access; the win64 DLLs likewise under wine (long tier).
"""

from __future__ import annotations

import shutil

import pytest
from fmpy import read_model_description
from test_hosts import (  # noqa: F401  (fixtures)
    VALGRIND,
    c_host,
    host_fmus,
    host_results,
    parse_outputs,
    run_host,
    wine_host,
)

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


@pytest.mark.parametrize("name", ME_NAMES)
def test_me_in_the_c_host_ends_near_cs(c_host, host_fmus, host_results, name):  # noqa: F811
    spec = host_fmus[name]
    args = _me_args(spec)
    proc = run_host(c_host, args, timeout=300)
    assert proc.returncode == 0 and proc.stdout.endswith("ok\n"), proc.stderr[-3000:]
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


def test_me_under_valgrind(c_host, host_fmus):  # noqa: F811
    """RigidLongitudinal: the host's torques start it, stop it and start it again (state
    events), the event iteration and the state reset included."""
    if not shutil.which("valgrind"):
        pytest.skip("valgrind not installed (apt-get install valgrind)")
    spec = host_fmus["RigidLongitudinal"]
    args = _me_args(spec)
    args[args.index("-n") + 1] = "3000"
    args[args.index("-h") + 1] = "1e-3"
    proc = run_host(c_host, args, timeout=600, prefix=VALGRIND)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Invalid" not in proc.stderr and "lost" not in proc.stderr, proc.stderr[-3000:]
    assert _events(proc.stdout) >= 2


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
