"""Summary and plots of a NewtHalfVehicle run, beside the thesis's ADAMS results.

Per phase (the flat windows of :func:`newt_cosim.summary.flat_windows`): the median front and
rear tyre loads ``HalfVehicleBody.N_f/N_r`` against the rigid model's (``RigidLongitudinal``)
and Table 7.1; the share of the front load change through the front spring,
``-(F_wf - F_wf,0) / (N_f - N_f,0)``, against Table 7.2; the pitch range over the manoeuvre
against Fig. 7.5 (-0.5 to +0.35 deg); the pothole peaks against sec. 6.2 (~2800 N).

A run on the sine sweep road (``--parameter-set half-vehicle-sine-sweep``,
:mod:`newt_cosim.sine_sweep`) gets instead the swept response per road cycle against the linear
model's frequency response (Fig. 5.13) and the displacements of Fig. 7.6/7.7.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from newt_cosim import sine_sweep
from newt_cosim.results import column as _col
from newt_cosim.summary import (
    PHASES,
    THESIS_POTHOLE_PEAK,
    THESIS_TABLE_7_1,
    THESIS_TABLE_7_2,
    flat_windows,
)

__all__ = ["THESIS_PITCH_RANGE_DEG", "summarise", "format_summary", "plot_all", "is_half_vehicle",
           "write"]

THESIS_PITCH_RANGE_DEG = (-0.5, 0.35)  # Fig. 7.5 (sign convention of the ADAMS measure unknown)
_B = "HalfVehicleBody"


def is_half_vehicle(res) -> bool:
    """Whether the results are of a system with the HalfVehicleBody component."""
    from newt_cosim.results import MissingColumn

    try:
        _col(res, f"{_B}.N_f")
    except MissingColumn:
        return False
    return True


def summarise(res, phases: dict[str, tuple[float, float]], params=None) -> dict:
    """Numbers of one run: ``{"phases", "spring_share", "pitch", "pothole", "notes"}``, or for a
    sine sweep run ``{"sine_sweep", "notes"}`` (``params``: its physics set, default
    ``half-vehicle``)."""
    if sine_sweep.is_sweep(res):
        return _summarise_sweep(res, params)
    masks = flat_windows(res, phases)
    rows = {}
    for name in PHASES:
        if name not in masks:
            continue
        m = masks[name]
        rows[name] = {k: float(np.median(_col(res, c)[m])) for k, c in [
            ("N_f", f"{_B}.N_f"), ("N_r", f"{_B}.N_r"), ("N_f_rigid", "RigidLongitudinal.N_f"),
            ("N_r_rigid", "RigidLongitudinal.N_r"), ("F_wf", f"{_B}.F_wf"),
            ("F_wr", f"{_B}.F_wr"), ("theta", f"{_B}.theta"), ("dN_link_r", f"{_B}.dN_link_r"),
            ("ADR", "FrontKinematics.ADR")]}
    share = {}
    if "standstill" in rows:
        s0 = rows["standstill"]
        for name in ("acceleration", "deceleration"):
            if name in rows:
                r = rows[name]
                dN = r["N_f"] - s0["N_f"]
                dF = -(r["F_wf"] - s0["F_wf"])  # compression positive
                share[name] = {"tyre_load_change": dN, "spring_force_change": dF,
                               "share": dF / dN if dN else math.nan}
    t = _col(res, "time")
    th = np.degrees(_col(res, f"{_B}.theta"))
    out = {"phases": rows, "spring_share": share,
           "pitch": {"min_deg": float(th.min()), "max_deg": float(th.max()),
                     "t_min": float(t[th.argmin()]), "t_max": float(t[th.argmax()])}}
    yg = _col(res, "RoadProfile.y_g")
    on = np.flatnonzero(np.abs(yg) > 1e-12)
    if on.size:
        w = (t >= t[on[0]] - 0.05) & (t <= t[on[0]] + 1.0)
        out["pothole"] = {f"peak_{k}": float(np.max(_col(res, f"{_B}.{k}")[w]))
                          for k in ("N_f", "N_r")}
        out["pothole"]["pitch_range_deg"] = [float(th[w].min()), float(th[w].max())]
    out["notes"] = [
        "Load transfer emerges from the pitch dynamics (d'Alembert loads of all masses); in the "
        "flat phases the tyre loads equal the rigid model's, so the Table 7.1 differences to "
        "ADAMS remain (its acceleration loads differ from its own analytical column by 240 N).",
        "The front spring's steady share is statics of the linkage (anti-dive/anti-lift "
        "geometry), not pitch dynamics: the same as the quarter car's. ADAMS's 57 % / 2.6 % "
        "(Table 7.2) are read off a spring-force curve with peaks ignored; not reproduced.",
        "theta positive nose up; Fig. 7.5 gives only the range, not the sign convention.",
    ]
    return out


_LABELS = {"y_s": "heave y_s", "theta": "pitch theta", "y_vf": "body at front axle y_vf",
           "y_vr": "body at rear axle y_vr", "y_uf": "front wheel y_uf",
           "y_ur": "rear wheel y_ur"}
_UNITS = {"theta": "rad/m"}


def _summarise_sweep(res, params) -> dict:
    from newt_physics.parameters import parameter_set

    params = parameter_set("half-vehicle") if params is None else params
    R = sine_sweep.swept_response(res, params)
    f = R["f"]
    peaks = {}
    for n in sine_sweep.SIGNALS:
        fs, gs = sine_sweep.peak(f, R["gain"][n])
        fl, gl = sine_sweep.peak(f, R["linear"][n])
        dev = np.abs(R["gain"][n] - R["linear"][n]) / gl
        peaks[n] = {"f_swept": fs, "gain_swept": gs, "f_linear": fl, "gain_linear": gl,
                    "max_deviation_of_peak": float(dev.max())}
    disp = {n: 1e3 * float(np.max(np.abs(_col(res, f"{_B}.{n}")))) for n in
            ("y_vf", "y_vr", "y_uf", "y_ur", "y_s")}
    out = {"sine_sweep": {
        "cycles": int(len(f)), "f_range_hz": [float(f[0]), float(f[-1])],
        "road_amplitude_mm": [float(1e3 * R["road"][0]), float(1e3 * R["road"][-1])],
        "speed_kmh": [float(3.6 * R["v"].min()), float(3.6 * R["v"].max())],
        "frequency_step_per_cycle": float(np.median(f[1:] / f[:-1]) - 1.0),
        "peaks": peaks, "modes_hz": {k: float(v) for k, v in R["modes"].items()},
        "max_displacement_mm": disp,
        "min_tyre_load": {k: float(_col(res, f"{_B}.{k}").min()) for k in ("N_f", "N_r")},
        "lift_off": R["lift_off"]}}
    out["notes"] = [
        "The thesis names ADAMS's 2D road sine_sweep (sec. 7.2) but prints neither its "
        "expression nor its road property values. Used here: the documented ADAMS/COSIN "
        "sine_sweep (newt_physics.road.SineSweep), logarithmic, 1 -> 25 Hz at a constant "
        "100 km/h, amplitude 10 -> 1 mm, point contact (choices argued in "
        "newt_cosim/sine_sweep.py).",
        "So Fig. 7.6/7.7 can be compared only qualitatively: the body follows the road below "
        "the heave mode, peaks near it and is isolated above; the wheels follow the road and "
        "peak near their wheel hop.",
        "Swept gain = half the peak-to-peak of a response in one road cycle over the road's; "
        "linear = |H(f)| of newt_physics.half_vehicle.frequency_response with the rear road "
        "delayed by b/v. They differ by the sweep's finite rate (first order in the 1.7 % "
        "frequency step per cycle) and the travel-dependence of the front linkage's jacking "
        "force, which the linear model leaves out.",
    ]
    return out


def _format_sweep(S: dict) -> str:
    s = S["sine_sweep"]
    lo, hi = s["f_range_hz"]
    L = [f"Half vehicle on the sine sweep road: {s['cycles']} road cycles, {lo:.2f} -> "
         f"{hi:.2f} Hz (+{100 * s['frequency_step_per_cycle']:.1f} % per cycle), road "
         f"amplitude {s['road_amplitude_mm'][0]:.1f} -> {s['road_amplitude_mm'][1]:.1f} mm, "
         f"{s['speed_kmh'][0]:.2f} - {s['speed_kmh'][1]:.2f} km/h",
         "Modes of the linear model: " + ", ".join(f"{k} {v:.2f} Hz"
                                                  for k, v in s["modes_hz"].items()),
         "", "Response per m of road (Fig. 5.13): peak of the swept gain vs the linear model",
         f"{'response':<25} {'swept peak':>16} {'linear peak':>16} {'max |diff|':>11}"]
    for n, p in s["peaks"].items():
        u = _UNITS.get(n, "m/m")
        L.append(f"{_LABELS[n]:<25} {p['gain_swept']:6.3f} @{p['f_swept']:5.2f} Hz "
                 f"{p['gain_linear']:6.3f} @{p['f_linear']:5.2f} Hz "
                 f"{100 * p['max_deviation_of_peak']:9.1f} %  ({u})")
    d = s["max_displacement_mm"]
    L += ["", "Largest displacements from equilibrium (Fig. 7.6/7.7): " + ", ".join(
        f"{k} {v:.1f} mm" for k, v in d.items()),
          f"Smallest tyre loads: N_f {s['min_tyre_load']['N_f']:.0f} N, N_r "
          f"{s['min_tyre_load']['N_r']:.0f} N ({'lift-off' if s['lift_off'] else 'no lift-off'})"]
    L += ["", "Notes:"] + [f"- {n}" for n in S["notes"]]
    return "\n".join(L)


def format_summary(S: dict) -> str:
    """Plain-text tables beside Tables 7.1/7.2, Fig. 7.5 and the sec. 6.2 pothole (or, for a
    sine sweep run, the swept response beside the linear model's)."""
    if "sine_sweep" in S:
        return _format_sweep(S)
    L = ["Half vehicle: tyre loads per phase (median over the flat part), N",
         f"{'phase':<15} {'tyre':<6} {'half veh.':>9} {'rigid':>8} {'diff':>7}   "
         f"{'thesis analyt.':>14} {'thesis ADAMS':>12}"]
    for name, r in S["phases"].items():
        th = THESIS_TABLE_7_1[name]
        for tyre, k in (("front", "f"), ("rear", "r")):
            co, rig = r[f"N_{k}"], r[f"N_{k}_rigid"]
            L.append(f"{name if k == 'f' else '':<15} {tyre:<6} {co:9.1f} {rig:8.1f} "
                     f"{100 * (co - rig) / rig:+6.2f}%   {th[tyre][0]:14.0f} {th[tyre][1]:12.0f}")
    if S["spring_share"]:
        L += ["", "Share of the front load change through the front spring",
              f"{'phase':<15} {'dN_f':>8} {'dF_spring':>9} {'share':>7}   {'thesis ADAMS':>12}"]
        for name, s in S["spring_share"].items():
            L.append(f"{name:<15} {s['tyre_load_change']:8.1f} {s['spring_force_change']:9.1f} "
                     f"{100 * s['share']:6.1f}%   {100 * THESIS_TABLE_7_2[name][2]:11.1f}%")
    p = S["pitch"]
    lo, hi = THESIS_PITCH_RANGE_DEG
    L += ["", f"Pitch over the manoeuvre: {p['min_deg']:+.3f} .. {p['max_deg']:+.3f} deg "
              f"(nose up +); thesis ADAMS Fig. 7.5: {lo:+.2f} .. {hi:+.2f} deg"]
    if "pothole" in S:
        q = S["pothole"]
        L.append(f"Pothole: peak N_f = {q['peak_N_f']:.0f} N, peak N_r = {q['peak_N_r']:.0f} N; "
                 f"thesis ADAMS front ~{THESIS_POTHOLE_PEAK:.0f} N")
    L += ["", "Notes:"] + [f"- {n}" for n in S["notes"]]
    return "\n".join(L)


def plot_all(res, out: Path, phases: dict[str, tuple[float, float]], params=None) -> list[Path]:
    """``half_tyre_loads.png``, ``half_pitch.png``, ``half_displacements.png`` and (with a road
    event) ``half_pothole.png`` in ``out``; a sine sweep run: ``half_sweep_displacements.png``
    and ``half_sweep_response.png`` (plus the tyre loads and pitch)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    if sine_sweep.is_sweep(res):
        return _plot_sweep(res, out, params)
    t = _col(res, "time")
    files = []
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for k, c in (("N_f", "C0"), ("N_r", "C3")):
        ax.plot(t, _col(res, f"{_B}.{k}"), c, lw=0.8, label=f"half vehicle {k}")
        ax.plot(t, _col(res, f"RigidLongitudinal.{k}"), c + "--", lw=0.8, label=f"rigid {k}")
    ax.set(xlabel="time, s", ylabel="tyre load, N", ylim=(0, 2600),
           title="Tyre loads, half vehicle vs rigid model (cf. Fig. 7.3)")
    ax.legend(fontsize=8)
    files.append(_save(fig, out / "half_tyre_loads.png"))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(t, np.degrees(_col(res, f"{_B}.theta")), lw=0.8, label="pitch (nose up +)")
    for y in THESIS_PITCH_RANGE_DEG:
        ax.axhline(y, color="grey", ls=":", lw=0.8)
    ax.set(xlabel="time, s", ylabel="pitch, deg", ylim=(-1.0, 1.0),
           title="Pitch angle (dotted: ADAMS range of Fig. 7.5)")
    ax.legend(fontsize=8)
    files.append(_save(fig, out / "half_pitch.png"))
    yg = _col(res, "RoadProfile.y_g")
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(t, 1e3 * yg, color="grey", lw=0.6, label="road under the front tyre")
    for k in ("y_vf", "y_uf", "y_vr", "y_ur"):
        ax.plot(t, 1e3 * _col(res, f"{_B}.{k}"), lw=0.7, label=k)
    ax.set(xlabel="time, s", ylabel="displacement from equilibrium, mm",
           title="Sprung (at the axles) and unsprung displacements (cf. Fig. 7.6/7.7)")
    ax.legend(fontsize=8)
    files.append(_save(fig, out / "half_displacements.png"))
    on = np.flatnonzero(np.abs(yg) > 1e-12)
    if on.size:
        w = (t >= t[on[0]] - 0.05) & (t <= t[on[0]] + 0.4)
        fig, ax = plt.subplots(figsize=(9, 4.5))
        for k in ("N_f", "N_r"):
            ax.plot(t[w], _col(res, f"{_B}.{k}")[w], lw=0.8, label=k)
        ax.axhline(THESIS_POTHOLE_PEAK, color="grey", ls=":", lw=0.8, label="ADAMS ~2800 N")
        ax.set(xlabel="time, s", ylabel="tyre load, N", title="Pothole, front then rear wheel")
        ax.legend(fontsize=8)
        files.append(_save(fig, out / "half_pothole.png"))
    return files


def _plot_sweep(res, out: Path, params) -> list[Path]:
    import matplotlib.pyplot as plt

    from newt_physics.parameters import parameter_set

    params = parameter_set("half-vehicle") if params is None else params
    R = sine_sweep.swept_response(res, params)
    t = _col(res, "time")
    x = _col(res, "RigidLongitudinal.x")
    files = []
    fig, axs = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    axs[0].plot(t, 1e3 * _col(res, "RoadProfile.y_g"), color="grey", lw=0.4, label="road, front")
    for k, c in (("y_uf", "C0"), ("y_ur", "C3")):
        axs[0].plot(t, 1e3 * _col(res, f"{_B}.{k}"), c, lw=0.4, label=k)
    axs[0].set(ylabel="unsprung, mm", title="Sine sweep: unsprung and sprung displacements from "
               "equilibrium (cf. Fig. 7.6/7.7)")
    for k, c in (("y_vf", "C0"), ("y_vr", "C3")):
        axs[1].plot(t, 1e3 * _col(res, f"{_B}.{k}"), c, lw=0.4, label=f"{k} (body at the axle)")
    axs[1].set(ylabel="sprung at the axles, mm")
    axs[2].plot(t, 1e3 * _col(res, f"{_B}.y_s"), "k", lw=0.4, label="heave y_s, mm")
    axs[2].plot(t, np.degrees(_col(res, f"{_B}.theta")) * 10.0, "C2", lw=0.4,
                label="pitch theta x 10, deg")
    axs[2].set(ylabel="heave / pitch", xlabel="time, s")
    sec = axs[0].secondary_xaxis("top", functions=(
        lambda tt: np.interp(tt, t, x), lambda xx: np.interp(xx, x, t)))
    sec.set_xlabel("travel, m")
    for ax in axs:
        ax.legend(fontsize=7, loc="upper right")
    # the local excitation frequency: where the road passes a few round values
    for fk in (1.5, 2.3, 3.0, 5.0, 10.0, 17.0, 22.0):
        if R["f"][0] <= fk <= R["f"][-1]:
            tk = float(np.interp(fk, R["f"], R["t"]))
            for ax in axs:
                ax.axvline(tk, color="grey", ls=":", lw=0.5)
            axs[2].annotate(f"{fk:g} Hz", (tk, axs[2].get_ylim()[0]), fontsize=7,
                            color="grey", ha="center", va="bottom", rotation=90)
    files.append(_save(fig, out / "half_sweep_displacements.png"))
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.5))
    fl, Hl = sine_sweep.dense_linear(params, float(np.mean(R["v"])), R["f"][0], R["f"][-1])
    for n, c in zip(("y_s", "y_vf", "y_vr", "y_uf", "y_ur"), ("k", "C0", "C3", "C1", "C4"),
                    strict=True):
        axs[0].plot(fl, Hl[n], c, lw=0.8, label=f"{n} linear |H|")
        axs[0].plot(R["f"], R["gain"][n], c + ".", ms=3, label=f"{n} swept")
    axs[1].plot(fl, Hl["theta"], "C2", lw=0.8, label="theta linear |H|")
    axs[1].plot(R["f"], R["gain"]["theta"], "C2.", ms=3, label="theta swept")
    for ax, unit in ((axs[0], "m/m"), (axs[1], "rad/m")):
        for fm in R["modes"].values():
            ax.axvline(fm, color="grey", ls=":", lw=0.7)
        ax.set(xscale="log", xlabel="excitation frequency, Hz",
               ylabel=f"response per road, {unit}")
        ax.legend(fontsize=6)
    axs[0].set_title("Swept response vs linear model (cf. Fig. 5.13); dotted: modes")
    files.append(_save(fig, out / "half_sweep_response.png"))
    return files


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(res, out: Path, phases: dict[str, tuple[float, float]], params=None) -> str:
    """Plots, ``summary.txt`` and ``summary.json`` of a half-vehicle run; return the text
    (``params``: its physics set, for the linear model of a sine sweep run)."""
    S = summarise(res, phases, params)
    text = format_summary(S)
    plot_all(res, out, phases, params)
    (Path(out) / "summary.txt").write_text(text + "\n")
    (Path(out) / "summary.json").write_text(json.dumps(S, indent=2, allow_nan=True))
    return text
