"""The in-process crash double and its test system.

``crash_fmu`` (fixture): ``tests/doubles/inproc_crash/crash_fmu`` compiled by the C
test-double builder (FMI 2.0 CS, linux64): the source of the isolation tests' crash double
(``tests/doubles/crash_fmus/isocrash/isocrash.c``) with y = t + 0.5 u. ``crash_system`` puts it
into a loop of two instances, ``A`` (healthy) and ``F`` (the fault): ``F.u = A.y``,
``A.u = F.y``, so that every recorded row obeys ``y(t_n) = t_n + 0.5 u(t_(n-1))`` (Jacobi),
which the tests check.
"""
from pathlib import Path

import pytest

from orch_testlib import binding, connector, write_ssp

HERE = Path(__file__).resolve().parent
MODES = {"none": 0, "segfault": 1, "abort": 2, "exit": 3, "hang": 4}
WHERE = {"fmi2DoStep": 0, "fmi2ExitInitializationMode": 1, "fmi2GetReal": 2}
CONNECTORS = [connector("u", "input", unit="m"), connector("y", "output", unit="m")]


@pytest.fixture(scope="session")
def crash_fmu(tmp_path_factory):
    from c_fmus.build import build_c_fmu
    from shared_build import shared_build
    return shared_build(tmp_path_factory, "inproc_crash",
                        lambda out: build_c_fmu(HERE / "crash_fmu", out))


def crash_system(folder, fmu, mode="none", where="fmi2DoStep", fail_time=2.0, delay=0.0):
    """The SSP of A <-> F with F's fault set in ``resources/p.ssv``."""
    from orchestrator.ssv import write_ssv
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    write_ssv(folder / "resources" / "p.ssv",
              {"F.mode": MODES[mode], "F.where": WHERE[where], "F.fail_time": fail_time,
               "F.delay": delay})
    components = [("A", "crash", CONNECTORS, ""), ("F", "crash", CONNECTORS, "")]
    return write_ssp(folder, components, [("A", "y", "F", "u"), ("F", "y", "A", "u")],
                     fmus={"crash": fmu}, bindings=binding("resources/p.ssv"))


def check_rows(data, h):
    """Every row of a results table (time, A.u, A.y, F.u, F.y) as the loop computes it."""
    import numpy as np
    t, a_y, f_y = data[:, 0], data[:, 2], data[:, 4]
    n = np.arange(len(t))
    assert np.array_equal(t, n * h), "time column"
    assert np.allclose(a_y[1:], t[1:] + 0.5 * f_y[:-1], rtol=0, atol=1e-12)
    assert np.allclose(f_y[1:], t[1:] + 0.5 * a_y[:-1], rtol=0, atol=1e-12)
