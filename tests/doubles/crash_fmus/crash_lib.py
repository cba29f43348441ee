"""The crashing C FMU of the isolation tests (``isocrash``) and a two-FMU system around it.

Fixture ``crash_fmu``: ``tests/doubles/crash_fmus/isocrash`` compiled by the C test-double builder
of ``tests/doubles/c_fmus/build.py`` (FMI 2.0 CS, linux64); ``crash_fmu_me``: the same source as an
FMI 2.0 Model Exchange FMU (``isocrash_me``); ``crash_fmu3``: its FMI 3.0 twin ``isocrash3`` (the
same variables and faults), ``crash_fmu3_me`` that one's Model Exchange build
(``isocrash3_me``). ``crash_system(folder, ...)``: the orchtest oscillator A driving the crash
FMU F (``F.u = A.x``), parameters in an .ssv.
"""
from pathlib import Path

import pytest

from orch_testlib import OSC_CONNECTORS, binding, connector, write_ssp

HERE = Path(__file__).resolve().parent

FAULTS = {"none": 0, "segv": 1, "abort": 2, "exit": 3, "hang": 4}
WHERE = {"doStep": 0, "init": 1, "getReal": 2, "derivatives": 3}
# the call timeout the tests isolate a hanging double with, s
TIMEOUT = 1.0
# fault -> (signal name in the message and manifest, text of the cause) of an isolated double
CAUSES = {
    "segv": ("SIGSEGV", "killed by SIGSEGV"),
    "abort": ("SIGABRT", "killed by SIGABRT"),
    "exit": (None, "exited with status 3"),
    "hang": ("SIGKILL", f"did not return within {TIMEOUT:g} s (call timeout); the isolated "
                        "process"),
}
CONNECTORS = [connector("u", "input", unit="m"), connector("y", "output", unit="m")]


@pytest.fixture(scope="session")
def crash_fmu(tmp_path_factory):
    from c_fmus.build import build_c_fmu
    from shared_build import shared_build
    return shared_build(tmp_path_factory, "crash_fmus",
                        lambda out: build_c_fmu(HERE / "isocrash", out))


@pytest.fixture(scope="session")
def crash_fmu_me(tmp_path_factory):
    from c_fmus.build import build_c_fmu
    from shared_build import shared_build
    return shared_build(tmp_path_factory, "crash_fmus_me",
                        lambda out: build_c_fmu(HERE / "isocrash_me", out))


@pytest.fixture(scope="session")
def crash_fmu3(tmp_path_factory):
    from c_fmus.build import build_c_fmu
    from shared_build import shared_build
    return shared_build(tmp_path_factory, "crash_fmus3",
                        lambda out: build_c_fmu(HERE / "isocrash3", out))


def crash_system(folder, crash_fmu, osc_fmu, fault="none", where="doStep", fail_time=0.5,
                 annotation=""):
    """A (orchtest oscillator) -> F (isocrash): F.u = A.x; ``annotation``: XML put into F's
    ssd:Component (e.g. an isolation annotation)."""
    from orchestrator.ssv import write_ssv
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    write_ssv(folder / "resources" / "p.ssv",
              {"F.fault": FAULTS[fault], "F.where": WHERE[where], "F.fail_time": fail_time,
               "A.x0": 1.0, "A.k": 1.0, "A.m": 1.0})
    components = [("A", "osc", OSC_CONNECTORS, ""), ("F", "crash", CONNECTORS, annotation)]
    return write_ssp(folder, components, [("A", "x", "F", "u")],
                     fmus={"osc": osc_fmu, "crash": crash_fmu},
                     bindings=binding("resources/p.ssv"))


@pytest.fixture(scope="session")
def crash_fmu3_me(tmp_path_factory):
    from c_fmus.build import build_c_fmu
    from shared_build import shared_build
    return shared_build(tmp_path_factory, "crash_fmus3_me",
                        lambda out: build_c_fmu(HERE / "isocrash3_me", out))
