"""The NewtHalfVehicle SSP on the ADAMS sine_sweep road (``--parameter-set
half-vehicle-sine-sweep``; thesis Fig. 5.13, 7.6/7.7): constant speed, no
lift-off, and the swept response per road cycle agrees with the linear half vehicle's frequency
response (newt_physics.half_vehicle.frequency_response), peaks included.

Tolerance (quasi-stationary sweep): the logarithmic sweep raises the frequency by a factor
exp(d) per cycle, d = (wavelength - wavelength_end) / length = 0.0167. To first order in d the
per-cycle amplitude lags the stationary one by the response's memory T_m (a mode's time
constant 1/(zeta w_n), 0.02-0.2 s, or the wheelbase delay b/v = 0.09 s), over which the
excitation frequency changes by the fraction d f T_m <= 0.04 (at 25 Hz, T_m = 0.09 s). On the
steepest flanks of these gains |d|H|/d ln f| reaches about 3x the peak gain (the notches of the
wheelbase filter), so a deviation of up to 12 % of each response's peak gain is the sweep's, not
a model error; the same sweep 1.5x slower must not be needed for it. The peaks: the swept
maximum within 3 cycles (5 %) of the linear one. The linear peaks themselves lie below the modal
frequencies, as a base-excited damped mode's does (0.90 f_n for the transmissibility at
zeta = 0.36-0.39) and, for the wheels, shifted by the wheelbase interference: within
0.75-1.05 f_n.
"""

from __future__ import annotations

import numpy as np
import pytest

from newt_cosim import sine_sweep as ss
from newt_cosim.ssp import half as ssp_half
from orchestrator import simulate

PEAK_TOL = 0.12   # of each response's peak gain (module docstring)
FREQ_TOL = 0.05   # relative, swept vs linear peak frequency (3 cycles of 1.7 %)
# response -> the mode whose peak it shows
PEAK_MODES = {"y_s": "heave", "y_vr": "heave", "theta": "pitch", "y_uf": "wheel_hop_f",
              "y_ur": "wheel_hop_r"}


@pytest.fixture(scope="module")
def run(native_fmus, tmp_path_factory):
    # over the native twins (held to the PythonFMU set within 1e-9 of range by
    # tests/native/test_system_b2b.py): the same SSD and responses, a tenth of the run time
    archive = ssp_half.pack(native_fmus,
                            tmp_path_factory.mktemp("sweep") / "NewtHalfVehicle-native.ssp")
    return simulate(archive, stop_time=ss.STOP_TIME, step=1e-3, algorithm="jacobi",
                    extrapolation=0, parameter_set=ssp_half.SWEEP_SET, progress=False)


@pytest.fixture(scope="module")
def params():
    return ssp_half.physics_set(ssp_half.SWEEP_SET)


@pytest.fixture(scope="module")
def response(run, params):
    return ss.swept_response(run, params)


def test_constant_speed_no_lift_off_and_the_rear_road_delayed(run):
    v = run["RigidLongitudinal.v"]
    assert np.max(np.abs(v - 100 / 3.6)) < 1e-9  # started at and held at cruise
    assert np.all(run["HalfVehicleBody.contact_f"]) and np.all(run["HalfVehicleBody.contact_r"])
    assert run["HalfVehicleBody.N_f"].min() > 0.0 and run["HalfVehicleBody.N_r"].min() > 0.0
    t = run.time
    on_f = t[np.abs(run["RoadProfile.y_g"]) > 0.0][0]
    on_r = t[np.abs(run["RoadProfileRear.y_g"]) > 0.0][0]
    assert on_r - on_f == pytest.approx(2.5 / (100 / 3.6), abs=2e-3)
    assert len(ss.road_cycles(t, run["RoadProfile.y_g"])) > 150  # whole road cycles


def test_sweep_covers_body_modes_and_wheel_hops(response):
    f, modes = response["f"], response["modes"]
    assert f[0] < 0.5 * modes["heave"] and f[-1] > 1.2 * modes["wheel_hop_f"]
    step = f[1:] / f[:-1] - 1.0
    d = (ss.V / ss.F_START - ss.V / ss.F_END) / 1594.72
    np.testing.assert_allclose(step, np.expm1(d), rtol=0.2)  # the log sweep's constant ratio


@pytest.mark.parametrize("name", ss.SIGNALS)
def test_swept_gain_is_the_linear_frequency_response(response, name):
    g, lin = response["gain"][name], response["linear"][name]
    dev = np.abs(g - lin) / lin.max()
    assert dev.max() <= PEAK_TOL, (name, response["f"][dev.argmax()], dev.max())
    # and on the body modes' side, where the sweep is slow against them, much closer
    low = response["f"] < 1.5
    assert np.all(dev[low] <= 0.02), name


@pytest.mark.parametrize("name", list(PEAK_MODES))
def test_peaks_at_the_modes(response, params, name):
    f = response["f"]
    fs, _ = ss.peak(f, response["gain"][name])
    fl, Hl = ss.dense_linear(params, float(response["v"].mean()), f[0], f[-1], n=2000)
    f_lin = float(fl[np.argmax(Hl[name])])
    if name == "y_vr":  # body at the rear axle: heave peak (the pitch one is lower)
        f_lin = float(fl[np.argmax(np.where(fl < 4.0, Hl[name], 0.0))])
        fs = float(f[np.argmax(np.where(f < 4.0, response["gain"][name], 0.0))])
    assert fs == pytest.approx(f_lin, rel=FREQ_TOL), name
    fn = response["modes"][PEAK_MODES[name]]
    assert 0.75 * fn <= f_lin <= 1.05 * fn, (name, f_lin, fn)


def test_summary_and_plots(run, params, tmp_path):
    from newt_cosim import summary_half

    text = summary_half.write(run, tmp_path, {}, params)
    assert "prints neither its expression nor its road property values" in text
    assert "only qualitatively" in text and "no lift-off" in text
    for png in ("half_sweep_displacements.png", "half_sweep_response.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    import json

    S = json.loads((tmp_path / "summary.json").read_text())["sine_sweep"]
    assert set(S["peaks"]) == set(ss.SIGNALS) and not S["lift_off"]


def test_parameter_set_values_come_from_the_generator():
    """The committed .ssv is the generator's (ssp/ out of date otherwise) and labels every value
    it sets with its reason."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    text = (root / "ssp" / "NewtHalfVehicle" / f"{ssp_half.SWEEP_SET}.ssv").read_text()
    assert text == ssp_half.generated_files()[f"NewtHalfVehicle/{ssp_half.SWEEP_SET}.ssv"]
    for line in text.splitlines():
        if "RoadProfile.amplitude" in line or "RigidLongitudinal.v0" in line:
            assert "sine sweep run (newt_cosim/sine_sweep.py)" in line
