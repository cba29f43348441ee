"""Monolithic reference: independent checks, and co-simulation convergence to it (small table)."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from newt_cosim import reference, scenario
from newt_cosim.ssp import pack as ssp_pack
from newt_physics import longitudinal
from newt_physics.parameters import parameter_set


@pytest.fixture(scope="module")
def ref():
    return reference.reference(step=1e-3)


@pytest.fixture(scope="module")
def newt_ssp(built_fmus, tmp_path_factory):
    return ssp_pack.pack_ssp(built_fmus, tmp_path_factory.mktemp("ref_ssp") / "Newt.ssp")


def test_reference_speed_is_the_exact_forward_model(ref):
    """v(t), x(t) equal the manoeuvre's exact propagation (closed-form Riccati, independent
    path)."""
    man = scenario.DEFAULT.man
    for t in (4.0, 7.3, 9.9, 14.0, 19.9, 21.0, 22.5, 25.0):
        i = int(round(t / 1e-3))
        x, v = man.state_at(t)
        assert ref["v"][i] == pytest.approx(v, abs=2e-6), t
        assert ref["x"][i] == pytest.approx(x, abs=2e-5), t


def test_reference_static_and_steady_equilibria(ref):
    """Standstill: no motion, N_t = N_t0. Late cruise: N_t = rigid N_f at the same a, v."""
    veh = longitudinal.VehicleParams.from_mapping(parameter_set("baseline"))
    N_f0, _ = longitudinal.static_loads(veh)
    i = int(4.5 / 1e-3)
    assert ref["N_t"][i] == pytest.approx(N_f0, abs=1e-6)
    assert abs(ref["y_v"][i]) < 1e-12
    j = int(19.0 / 1e-3)  # 4 s after the pothole: settled
    N_f, _ = longitudinal.normal_loads(ref["a"][j], ref["v"][j], 0.0, veh)
    assert ref["N_t"][j] == pytest.approx(N_f, rel=1e-4)


def test_reference_is_converged(ref):
    """A 100x looser tolerance and 2x coarser road steps change it far less than the co-sim
    error."""
    loose = reference.reference(step=1e-3, rtol=1e-8, road_max_step=4e-5)
    for key in ("y_v", "wheel_travel", "v"):
        d = np.max(np.abs(loose[key] - ref[key]))
        assert d < 1e-6 * max(np.ptp(ref[key]), 1e-3), (key, d)


def test_reference_signals_are_there_before_they_are_computed():
    """The coupled signals are computed on first use: the names are known before, and the
    first use fills every one of them on the grid (wheel travel is y_v - y_u, exactly)."""
    r = reference.reference(stop_time=0.5, step=1e-3)
    names = set(r.values)
    assert {"x", "v", "y_v", "y_u", "z_v", "z_u", "wheel_travel", "N_t", "F_t"} <= names
    assert "wheel_travel" in r.values and "no such signal" not in r.values
    assert np.array_equal(r["wheel_travel"], r["y_v"] - r["y_u"])
    assert set(r.values) == names and len(r.values) == len(names)
    assert all(len(r[k]) == len(r.time) and np.isfinite(r[k]).all() for k in names)
    with pytest.raises(KeyError):
        r["no such signal"]


def test_reference_stop_is_held(ref):
    t_stop = scenario.DEFAULT.man.events["t_stop"]
    after = ref.time > t_stop + 1e-3
    assert np.all(ref["v"][after] == 0.0)
    assert np.all(np.diff(ref["x"][after]) == 0.0)


def test_cosimulation_converges_to_reference(newt_ssp, ref):
    """Small error table: errors fall with the step; v converges with order ~1 (ZOH) / ~2
    (linear)."""
    tab = reference.error_table(newt_ssp, steps=(0.010, 0.005, 0.002), algorithms=("gauss-seidel",),
                                extrapolations=(0, 1), ref=ref)
    rows = {(r["extrapolation"], r["step"]): r for r in tab["rows"]}
    for ex in (0, 1):
        e = [rows[(ex, h)]["errors"] for h in (0.010, 0.005, 0.002)]
        for lab in ("y_v", "wheel_travel", "v"):
            assert e[2][lab] < 0.5 * e[0][lab], (ex, lab, e)
    p0 = rows[(0, 0.002)]["order"]["v"]
    p1 = rows[(1, 0.002)]["order"]["v"]
    assert 0.8 < p0 < 1.2
    assert 1.6 < p1 < 2.8
    assert rows[(1, 0.002)]["errors"]["v"] < rows[(0, 0.002)]["errors"]["v"] / 10
    # at 2 ms the suspension follows the reference within 1 mm (pothole included)
    assert rows[(1, 0.002)]["errors"]["y_v"] < 1e-3
    text = reference.format_error_table(tab)
    assert "gauss-seidel" in text and "observed order" in text


def test_reference_rejects_steps_off_grid(newt_ssp, ref):
    with pytest.raises(ValueError, match="multiple"):
        reference.error_table(newt_ssp, steps=(0.0015,), ref=ref)


def test_ssp_has_no_stale_ssv(newt_ssp):
    """The packed parameter set is the committed one (what the reference also uses)."""
    from newt_cosim.ssp import generate as ssp_gen

    with zipfile.ZipFile(newt_ssp) as zf:
        assert zf.read("resources/baseline.ssv").decode() == ssp_gen.ssv_text("baseline")
