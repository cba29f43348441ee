"""TorqueProfile back to back: the native twin against the PythonFMU twin, every output, over
the default scenario (bundled thesis manoeuvre, 30 s at 1 ms) and over random tables, scales,
start times and step sizes (hypothesis). Agreement: within 1e-10 of each signal's range (the
twins compute the same expressions in the same order, so in fact bit for bit)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from b2b import examples_settings, tiers
from hypothesis import given
from hypothesis import strategies as st
from layer_util import extract, simulate

OUTPUTS = ["T_f", "T_r"]


@pytest.fixture(scope="module")
def twins(native_fmus, python_fmus, tmp_path_factory):
    root = tmp_path_factory.mktemp("tp_b2b")
    return (extract(native_fmus["TorqueProfile"], root / "native"),
            extract(python_fmus["TorqueProfile"], root / "python"))


def assert_agree(native, python, what=""):
    a, b = np.asarray(native, dtype=float), np.asarray(python, dtype=float)
    assert a.shape == b.shape
    assert np.isfinite(a).all()
    for j, name in enumerate(OUTPUTS):
        span = np.ptp(b[:, j])
        err = np.max(np.abs(a[:, j] - b[:, j]))
        assert err <= 1e-10 * span, f"{what}{name}: max error {err:g} of range {span:g}"
    return float(np.max(np.abs(a - b)))


def test_default_scenario(twins):
    native, python = twins
    steps = [1e-3] * 30000
    a = simulate(native, {}, 0.0, steps, OUTPUTS)
    b = simulate(python, {}, 0.0, steps, OUTPUTS)
    assert assert_agree(a, b) == 0.0  # bit for bit
    assert np.ptp(np.asarray(b)[:, 0]) > 0  # the manoeuvre does move


def test_scaled_default_table_with_variable_steps(twins):
    native, python = twins
    rng = np.random.default_rng(7)
    steps = list(rng.uniform(1e-4, 0.05, 2000))
    params = {"torque_scale": -0.75, "time_scale": 1.3}
    assert assert_agree(simulate(native, params, 0.5, steps, OUTPUTS),
                        simulate(python, params, 0.5, steps, OUTPUTS)) == 0.0


finite = dict(allow_nan=False, allow_infinity=False)
tables = st.integers(1, 25).flatmap(lambda n: st.tuples(
    st.floats(-50.0, 50.0, **finite),
    st.lists(st.floats(1e-6, 10.0, **finite), min_size=n - 1, max_size=n - 1),
    st.lists(st.tuples(st.floats(-5e3, 5e3, **finite), st.floats(-5e3, 5e3, **finite)),
             min_size=n, max_size=n)))


@pytest.mark.parametrize("tier", tiers(150))
def test_random_tables_scales_and_time_grids(twins, tmp_path_factory, tier):
    @examples_settings(tier)
    @given(table=tables,
           torque_scale=st.floats(-10.0, 10.0, **finite),
           time_scale=st.floats(1e-3, 1e3, **finite),
           start=st.floats(-5.0, 20.0, **finite),
           steps=st.lists(st.floats(1e-5, 3.0, **finite), min_size=1, max_size=60))
    def check(table, torque_scale, time_scale, start, steps):
        native, python = twins
        t0, increments, values = table
        times = [t0]
        for dt in increments:
            times.append(times[-1] + dt)
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):  # rounding ate a step
            return
        path = tmp_path_factory.mktemp("tables") / "table.csv"
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["time", "T_f", "T_r"])
            for t, (f, r) in zip(times, values, strict=True):
                w.writerow([repr(t), repr(f), repr(r)])
        params = {"table_file": str(path), "torque_scale": torque_scale, "time_scale": time_scale}
        assert_agree(simulate(native, params, start, steps, OUTPUTS),
                     simulate(python, params, start, steps, OUTPUTS), f"{params}: ")

    check()
