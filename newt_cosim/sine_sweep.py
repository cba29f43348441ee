"""The half vehicle on the ADAMS ``sine_sweep`` road (thesis sec. 5.6.2 Fig. 5.13,
sec. 7.2 Fig. 7.6/7.7): the road of the ``half-vehicle-sine-sweep`` parameter set and the swept
response per road cycle against the linear model's frequency response.

The thesis names ADAMS's pre-defined 2D road ``sine_sweep`` ("a range of decreasing wavelengths
specified by the road property file") and implemented its expression in Matlab, but prints
neither the expression nor the property file's values. What is chosen here, and why:

* speed: constant 100 kph (the thesis's cruise, sec. 7.1), started at that speed
  (``RigidLongitudinal.v0``) and held by the steady-speed torques of the default manoeuvre's
  cruise (``TorqueProfile`` table ``cruise_100kph.csv``, ``manoeuvre.cruise_table``: a = 0), for
  :data:`STOP_TIME` = 60 s. The default manoeuvre's own cruise (9.6 s) is too short for a slow
  sweep over 1-25 Hz (below);
* the sweep: front wheel on it 2 s after the start (the step of drag and jacking forces at t = 0
  has died out), rear wheel (a wheelbase later) off it 0.5 s before the end: 1595 m;
* frequencies 1 -> 25 Hz at that speed (wavelengths v/1 Hz -> v/25 Hz): from below the body
  modes (heave 2.3 Hz, pitch 5.7 Hz) to past both wheel hops (17.2, 19.2 Hz);
* logarithmic sweep (ADAMS ``sweep_type`` 1): the frequency rises by a constant factor
  ``exp(d)`` per cycle, ``d = (wavelength - wavelength_end) / length`` = 0.0167 here (1.7 % a
  cycle): the sweep rate ``df/dt = d f^2`` grows with f as the modes' bandwidth^2 does, so no
  mode is crossed faster than another in units of its own time constant. Quasi-stationary to
  first order in d: the response lags the excitation by its memory (a mode's time constant, the
  wheelbase delay b/v), over which the frequency changes by a fraction ``d f T_memory`` (<= 3 %
  here); the 9.6 s of the thesis manoeuvre's cruise would need d = 0.11, 7x that;
* amplitude 10 mm at the start falling linearly with travel to 1 mm at the end (ADAMS
  ``amplitude_at_end``; ``amplitude_ratio`` 0.1): a real road's amplitude falls with its
  wavelength (ISO 8608), and at the wheel hops the linear model's dynamic tyre force is
  6.4e5 N per m of road, so 1.2 mm there keeps it below 60 % of the static loads: no lift-off;
* point contact (``envelope_radius`` 0): the shortest wavelength, 1.1 m, is 3.5 tyre radii and
  the road's curvature stays far below the tyre's (1/r), so the rigid-circle envelope would
  change the road by only ~1 % (r slope^2 / 2) while the road fed to both models stays the
  documented formula, as the thesis's Matlab implementation did.

Only a qualitative comparison with Fig. 7.6/7.7 is possible: their road values are unknown.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from newt_physics import half_vehicle as hv

__all__ = ["F_START", "F_END", "AMPLITUDE", "AMPLITUDE_RATIO", "SWEEP_TYPE", "STOP_TIME",
           "V", "run_values",
           "road_cycles", "is_sweep", "swept_response", "SIGNALS", "peak", "dense_linear"]

F_START, F_END = 1.0, 25.0        # Hz at the cruise speed
AMPLITUDE, AMPLITUDE_RATIO = 0.010, 0.1
SWEEP_TYPE = 1                    # ADAMS sweep_type: logarithmic
V = 100.0 / 3.6                   # the thesis cruise, m/s
STOP_TIME = 60.0                  # s
_T_ON, _T_OFF = 2.0, 0.5          # front wheel on after, rear wheel off before the end, s
#: responses compared per cycle (HalfVehicleBody outputs; RESPONSE_NAMES of the linear model)
SIGNALS = ("y_s", "theta", "y_vf", "y_vr", "y_uf", "y_ur")


def run_values(params: Mapping[str, float]) -> dict[str, tuple[object, str]]:
    """``{"Component.variable": (value, source)}`` the sweep run sets (the road, the start at
    cruise speed, the cruise torques) for physics set ``params`` (the module docstring says
    why each)."""
    from newt_fmu_torque_profile import CRUISE_TABLE

    why = "sine sweep run (newt_cosim/sine_sweep.py): "
    x0 = round(_T_ON * V, 2)
    length = round((STOP_TIME - _T_OFF) * V - params["b"] - x0, 2)
    road = {
        "kind": ("sine_sweep", "ADAMS 2D road sine_sweep (thesis sec. 7.2)"),
        "x_start": (x0, f"front wheel on it {_T_ON:g} s after the start"),
        "length": (length, f"rear wheel off it {_T_OFF:g} s before the {STOP_TIME:g} s end"),
        "amplitude": (AMPLITUDE, "10 mm at 1 Hz: the body modes well visible"),
        "amplitude_ratio": (AMPLITUDE_RATIO, "1 mm at the end: no tyre lift-off at the wheel "
                                             "hops"),
        "wavelength": (V / F_START, f"v / {F_START:g} Hz at 100 km/h"),
        "wavelength_end": (V / F_END, f"v / {F_END:g} Hz, past both wheel hops"),
        "sweep_type": (SWEEP_TYPE, "logarithmic: no mode crossed faster than another"),
        "envelope_radius": (0.0, "point contact: the road is the documented formula"),
    }
    out = {f"RoadProfile.{k}": (v, why + s) for k, (v, s) in road.items()}
    out["RigidLongitudinal.x0"] = (0.0, why + "start of the road")
    out["RigidLongitudinal.v0"] = (V, why + "started at the cruise speed, 100 km/h")
    out["TorqueProfile.table_file"] = (CRUISE_TABLE, why + "the steady 100 km/h torques")
    return out


def road_cycles(t, y_g, min_cycles: int = 10) -> list[tuple[int, int]]:
    """Sample index ranges ``[i, j)`` of the road's whole cycles under the front tyre, from
    one upward zero crossing to the next; ``[]`` for fewer than ``min_cycles`` (no sweep)."""
    y = np.asarray(y_g, dtype=float)
    up = np.flatnonzero((y[:-1] <= 0.0) & (y[1:] > 0.0)) + 1
    if len(up) < min_cycles + 1 or np.ptp(y) == 0.0:
        return []
    return [(int(a), int(b)) for a, b in zip(up[:-1], up[1:], strict=True)]


def is_sweep(res) -> bool:
    """Whether the run's front road is a sweep (at least 10 whole cycles)."""
    from newt_cosim.results import column

    return bool(road_cycles(column(res, "time"), column(res, "RoadProfile.y_g")))


def _crossing(t, y, i):
    """Time of the upward zero crossing between samples i - 1 and i (linear)."""
    return t[i - 1] + (t[i] - t[i - 1]) * (-y[i - 1]) / (y[i] - y[i - 1])


def swept_response(res, params: Mapping[str, float], skip: int = 2) -> dict:
    """Per road cycle of the sweep (the first ``skip`` left out: the start transient): the
    excitation frequency ``f = 1 / cycle duration``, the road amplitude (half the peak-to-peak
    under the front tyre), each :data:`SIGNALS` amplitude (half its peak-to-peak in the cycle)
    over the road's, and the linear model's ``|H(f)|`` with the rear delayed by ``b / v`` (v
    the cycle's mean ``RigidLongitudinal.v``). Returns ``{"f", "t", "x", "road", "gain":
    {name: array}, "linear": {name: array}, "modes"}``.
    """
    from newt_cosim.results import column

    t = column(res, "time")
    yg = column(res, "RoadProfile.y_g")
    x = column(res, "RigidLongitudinal.x")
    v = column(res, "RigidLongitudinal.v")
    cyc = road_cycles(t, yg)[skip:]
    p = hv.HalfVehicleParams.from_mapping(params)
    sig = {n: column(res, f"HalfVehicleBody.{n}") for n in SIGNALS}
    f, tm, xm, amp, vm = [], [], [], [], []
    gain = {n: [] for n in SIGNALS}
    for i, j in cyc:
        f.append(1.0 / (_crossing(t, yg, j) - _crossing(t, yg, i)))
        tm.append(0.5 * (t[i] + t[j - 1]))
        xm.append(0.5 * (x[i] + x[j - 1]))
        a = 0.5 * np.ptp(yg[i:j])
        amp.append(a)
        vm.append(float(np.mean(v[i:j])))
        for n in SIGNALS:
            gain[n].append(0.5 * np.ptp(sig[n][i:j]) / a)
    f = np.asarray(f)
    linear = {n: np.empty_like(f) for n in SIGNALS}
    for k, (fk, vk) in enumerate(zip(f, vm, strict=True)):
        H = hv.frequency_response(p, fk, p.b / vk)
        for n in SIGNALS:
            linear[n][k] = abs(H[n][0])
    return {"f": f, "t": np.asarray(tm), "x": np.asarray(xm), "road": np.asarray(amp),
            "v": np.asarray(vm), "gain": {n: np.asarray(g) for n, g in gain.items()},
            "linear": linear, "modes": {k: m[0] for k, m in hv.eigenmodes(p).items()},
            "lift_off": bool(np.any(column(res, "HalfVehicleBody.N_f") <= 0.0)
                             or np.any(column(res, "HalfVehicleBody.N_r") <= 0.0))}


def peak(f, g) -> tuple[float, float]:
    """``(frequency, value)`` of the largest value of ``g`` over ``f``."""
    k = int(np.argmax(g))
    return float(f[k]), float(g[k])


def dense_linear(params: Mapping[str, float], v: float, f_lo: float, f_hi: float,
                 n: int = 400) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The linear model's ``|H|`` of :data:`SIGNALS` on a log grid (for the plot)."""
    p = hv.HalfVehicleParams.from_mapping(params)
    f = np.geomspace(f_lo, f_hi, n)
    H = hv.frequency_response(p, f, p.b / v)
    return f, {k: np.abs(H[k]) for k in SIGNALS}
