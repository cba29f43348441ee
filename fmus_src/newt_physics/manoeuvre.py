"""Wheel-torque profiles and the thesis's straight-line manoeuvre (sec. 7.1, Fig. 7.1-7.4).

:class:`TorqueTable` is a piecewise-linear ``t -> (T_f, T_r)`` table (the TorqueProfile FMU's
data, CSV columns ``time,T_f,T_r``). :func:`thesis_manoeuvre` builds the validation manoeuvre
from the models themselves (no hard-coded torques): standstill, 0-100 kph with the Table 5.3
acceleration torques, cruise at 100 kph with the steady-speed torques, verge-of-skidding braking
with the Table 5.6 torques to standstill, a short hold, release. Torque changes are ramped
(sec. 7.1.1 ramps them to avoid transients).
"""

from __future__ import annotations

import bisect
import csv
import math
import os
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .braking import verge_of_skidding
from .csv_columns import read_columns
from .errors import ParameterError, check_finite, check_positive
from .longitudinal import VehicleParams, inverse, propagate, riccati_coefficients, time_to_stop

__all__ = ["TorqueTable", "Manoeuvre", "forward_state", "thesis_manoeuvre"]

_COLUMNS = ("time", "T_f", "T_r")


class TorqueTable:
    """Piecewise-linear wheel torques over time, constant before the first and after the last point.

    Parameters
    ----------
    t : strictly increasing times, s
    T_f, T_r : front/rear wheel torques at those times, N.m (positive tractive, negative braking)
    source : name used in error messages (file name)
    """

    def __init__(self, t, T_f, T_r, source: str = "torque table"):
        ts = np.asarray(t, dtype=float).ravel()
        fs = np.asarray(T_f, dtype=float).ravel()
        rs = np.asarray(T_r, dtype=float).ravel()
        if ts.size < 1:
            raise ParameterError("time", "[]", f"needs at least one point ({source})", "s")
        for name, arr in (("T_f", fs), ("T_r", rs)):
            if arr.shape != ts.shape:
                raise ParameterError(name, f"{arr.size} values", "must have as many values as "
                                     f"time ({ts.size}) ({source})", "N.m")
        for name, arr, unit in (("time", ts, "s"), ("T_f", fs, "N.m"), ("T_r", rs, "N.m")):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ParameterError(name, arr[bad[0]],
                                     f"must be finite ({source}, point {bad[0]})", unit)
        bad = np.flatnonzero(np.diff(ts) <= 0.0)
        if bad.size:
            i = bad[0] + 1
            raise ParameterError("time", ts[i], f"must be strictly increasing ({source}, point "
                                 f"{i}: {ts[i]:g} after {ts[i - 1]:g})", "s")
        self.source = source
        self.t, self.T_f, self.T_r = ts, fs, rs
        self._t = ts.tolist()
        self._f = fs.tolist()
        self._r = rs.tolist()
        self._i = 0  # last interval: sequential co-simulation queries skip the bisection

    def __len__(self) -> int:
        return len(self._t)

    def __call__(self, t: float) -> tuple[float, float]:
        """``(T_f, T_r)`` at time ``t`` (linear interpolation), N.m."""
        tl = self._t
        if t <= tl[0]:
            return self._f[0], self._r[0]
        if t >= tl[-1]:
            return self._f[-1], self._r[-1]
        i = self._i
        if not (tl[i] <= t < tl[i + 1]):
            i = bisect.bisect_right(tl, t) - 1
            self._i = i
        w = (t - tl[i]) / (tl[i + 1] - tl[i])
        return (self._f[i] + w * (self._f[i + 1] - self._f[i]),
                self._r[i] + w * (self._r[i + 1] - self._r[i]))

    def scaled(self, torque_scale: float = 1.0, time_scale: float = 1.0) -> "TorqueTable":
        """Copy with torques multiplied by ``torque_scale`` and times by ``time_scale`` (> 0)."""
        torque_scale = check_finite("torque_scale", torque_scale)
        time_scale = check_positive("time_scale", time_scale)
        return TorqueTable(self.t * time_scale, self.T_f * torque_scale, self.T_r * torque_scale,
                           self.source)

    def breakpoints(self) -> list[float]:
        return list(self._t)

    @classmethod
    def read_csv(cls, path: str | os.PathLike) -> "TorqueTable":
        """Read a CSV with header ``time,T_f,T_r`` (s, N.m; other columns ignored).

        Raises :class:`ParameterError` naming the file, row and column of any bad entry.
        """
        path = os.fspath(path)

        def increasing(row_no, vals, cols):
            if cols["time"] and vals[0] <= cols["time"][-1]:
                raise ParameterError("table_file", path, f"row {row_no}, column 'time': "
                                     f"{vals[0]:g} is not greater than the previous "
                                     f"{cols['time'][-1]:g}")

        cols = read_columns(path, _COLUMNS, increasing)
        return cls(cols["time"], cols["T_f"], cols["T_r"], source=path)

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write the table as CSV ``time,T_f,T_r`` (repr precision, reads back exactly)."""
        with open(os.fspath(path), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(_COLUMNS)
            for t, f, r in zip(self._t, self._f, self._r, strict=True):
                w.writerow((repr(t), repr(f), repr(r)))

    def __repr__(self):
        return (f"TorqueTable({self.source!r}, {len(self)} points, "
                f"t = {self._t[0]:g}..{self._t[-1]:g} s)")


def forward_state(table: TorqueTable, veh: VehicleParams, t: float, t0: float = 0.0,
                  x0: float = 0.0, v0: float = 0.0, psi: float = 0.0,
                  ramp_dt: float = 1e-3) -> tuple[float, float]:
    """Position and speed at ``t`` driving the forward model with ``table`` from ``(t0, x0, v0)``.

    Segments where the torques are constant are propagated exactly in one call; ramps are
    sub-stepped with the torque at each sub-step's midpoint (second order, sub-steps <= ramp_dt).
    """
    x, v = x0, v0
    knots = [tk for tk in table.breakpoints() if t0 < tk < t] + [t]
    ta = t0
    for tb in knots:
        if tb <= ta:
            continue
        Tf0, Tr0 = table(ta)
        Tf1, Tr1 = table(tb)
        if Tf0 == Tf1 and Tr0 == Tr1:  # linear between knots: equal ends = held
            x, v = propagate(x, v, Tf0, Tr0, psi, tb - ta, veh)
        else:
            if v == 0.0:
                # Held until the ramping tractive force breaks away: a0 is linear in t, so the
                # instant is exact (a sub-step straddling it would lose the kink to first order).
                a0a = riccati_coefficients(Tf0, Tr0, psi, veh)[0]
                a0b = riccati_coefficients(Tf1, Tr1, psi, veh)[0]
                if a0b <= 0.0:
                    ta = tb
                    continue
                if a0a < 0.0:
                    ta = ta + (tb - ta) * (-a0a) / (a0b - a0a)
            n = max(1, math.ceil((tb - ta) / ramp_dt))
            h = (tb - ta) / n
            for i in range(n):
                Tf, Tr = table(ta + (i + 0.5) * h)
                x, v = propagate(x, v, Tf, Tr, psi, h, veh)
        ta = tb
    return x, v


@dataclass
class Manoeuvre:
    """A torque table plus the phase times it was built from.

    Attributes
    ----------
    table : the torques
    phases : phase name -> (t_start, t_end), s
    events : named instants (``t_100kph`` cruise speed reached, ``t_stop`` standstill...), s
    torques : named torque pairs used (``accel``, ``cruise``, ``brake``), N.m
    notes : how it was built
    """

    table: TorqueTable
    veh: VehicleParams
    phases: dict[str, tuple[float, float]]
    events: dict[str, float]
    torques: dict[str, tuple[float, float]]
    notes: list[str] = field(default_factory=list)

    def state_at(self, t: float) -> tuple[float, float]:
        """``(x, v)`` of the forward model at time ``t`` from rest at x = 0, t = 0."""
        return forward_state(self.table, self.veh, t)

    def position_at(self, t: float) -> float:
        """Position x (m) at time ``t`` (e.g. to put the pothole mid-cruise)."""
        return self.state_at(t)[0]

    def velocity_at(self, t: float) -> float:
        """Speed v (m/s) at time ``t``."""
        return self.state_at(t)[1]

    def write_csv(self, path: str | os.PathLike) -> None:
        self.table.write_csv(path)


def _ramped(points: list[tuple[float, float, float]], t: float, T: tuple[float, float],
            ramp: float):
    """Append a change to torques ``T`` starting at ``t`` and completed at ``t + ramp``."""
    last = points[-1]
    if t > last[0]:
        points.append((t, last[1], last[2]))
    points.append((t + ramp, T[0], T[1]))


def thesis_manoeuvre(params: Mapping[str, float] | None = None, t_accel: float = 5.0,
                     t_brake: float = 19.5, t_end: float = 30.0, ramp: float = 0.2,
                     t_hold: float = 0.5, v_cruise: float = 100.0 / 3.6,
                     t_0_100: float = 5.0) -> Manoeuvre:
    """The thesis's straight-line validation manoeuvre (Fig. 7.1), built from the models.

    * 0 .. t_accel: standstill (zero torque);
    * acceleration with the Table 5.3 torques (``inverse`` at v_cruise, a = v_cruise/t_0_100,
      front share from the parameters) until the forward model reaches ``v_cruise`` at the end of
      the ramp to the cruise torques (switch time solved with the forward model);
    * cruise with the steady-speed torques (``inverse`` at v_cruise, a = 0): a = 0 there;
    * from ``t_brake``: the Table 5.6 verge-of-skidding torques until the forward model stops,
      held ``t_hold`` more, then released (ramped to 0); standstill to ``t_end``.

    Every change is a linear ramp of ``ramp`` seconds, starting at the named instant.

    Parameters
    ----------
    params : mapping with the vehicle parameters, ``front_torque_share`` and ``mu_t``
        (default ``parameter_set('baseline')``)
    """
    from scipy.optimize import brentq

    if params is None:
        from .parameters import parameter_set

        params = parameter_set("baseline")
    veh = VehicleParams.from_mapping(params)
    share = params["front_torque_share"]
    mu_t = params["mu_t"]
    ramp = check_positive("ramp", ramp, "s")
    t_accel = check_positive("t_accel", t_accel, "s", allow_zero=True)
    t_hold = check_positive("t_hold", t_hold, "s", allow_zero=True)
    v_cruise = check_positive("v_cruise", v_cruise, "m/s")

    acc = inverse(v_cruise, v_cruise / check_positive("t_0_100", t_0_100, "s"), 0.0, veh, share)
    cru = inverse(v_cruise, 0.0, 0.0, veh, share)
    brk = verge_of_skidding(veh, mu_t, v_cruise)
    T_acc, T_cru, T_brk = (acc.T_f, acc.T_r), (cru.T_f, cru.T_r), (brk.T_f, brk.T_r)

    def accel_table(t_sw):
        pts = [(0.0, 0.0, 0.0)]
        _ramped(pts, t_accel, T_acc, ramp)
        _ramped(pts, t_sw, T_cru, ramp)
        return TorqueTable(*zip(*pts, strict=True))

    def speed_error(t_sw):
        return forward_state(accel_table(t_sw), veh, t_sw + ramp)[1] - v_cruise

    lo = t_accel + ramp
    hi = lo + 4.0 * t_0_100
    if speed_error(lo) >= 0.0 or speed_error(hi) <= 0.0:
        raise ParameterError("v_cruise", v_cruise, "is not reached by the acceleration torques")
    t_sw = brentq(speed_error, lo, hi, xtol=1e-12)
    t_cruise = t_sw + ramp
    if t_brake < t_cruise:
        raise ParameterError("t_brake", t_brake, "must be >= the time cruise speed is reached "
                             f"({t_cruise:.3f} s)", "s")

    pts = [(0.0, 0.0, 0.0)]
    _ramped(pts, t_accel, T_acc, ramp)
    _ramped(pts, t_sw, T_cru, ramp)
    _ramped(pts, t_brake, T_brk, ramp)
    table = TorqueTable(*zip(*pts, strict=True))
    # Standstill: ramp-in sub-stepped, then the held braking torques stop it (exactly).
    x_b, v_b = forward_state(table, veh, t_brake + ramp)
    if v_b <= 0.0:
        raise ParameterError("ramp", ramp, "too long: the vehicle stops during the brake ramp", "s")
    t_stop = t_brake + ramp + time_to_stop(v_b, *T_brk, 0.0, veh)
    t_release = t_stop + t_hold
    if t_release + ramp > t_end:
        raise ParameterError("t_end", t_end, "must be >= the end of the brake release "
                             f"({t_release + ramp:.3f} s)", "s")
    _ramped(pts, t_release, (0.0, 0.0), ramp)
    if t_end > pts[-1][0]:
        pts.append((t_end, 0.0, 0.0))
    table = TorqueTable(*zip(*pts, strict=True), source="thesis_manoeuvre")
    return Manoeuvre(
        table=table, veh=veh,
        phases={"standstill": (0.0, t_accel), "acceleration": (t_accel, t_cruise),
                "cruise": (t_cruise, t_brake), "braking": (t_brake, t_stop),
                "hold": (t_stop, t_release), "released": (t_release, t_end)},
        events={"t_accel": t_accel, "t_switch": t_sw, "t_100kph": t_cruise, "t_brake": t_brake,
                "t_stop": t_stop, "t_release": t_release, "t_end": t_end},
        torques={"accel": T_acc, "cruise": T_cru, "brake": T_brk},
        notes=[f"accel torques from inverse(v={v_cruise:.4g} m/s, a={v_cruise / t_0_100:.4g} "
               f"m/s2), front share {share:g} (Table 5.3)",
               "cruise torques from inverse(v, a=0): steady state at v_cruise (Table 5.3)",
               f"brake torques from verge_of_skidding(mu_t={mu_t:.4g}) (Table 5.6); drag and "
               "rolling resistance add to the deceleration in the forward model",
               f"all changes ramped over {ramp:g} s (sec. 7.1.1); switch and stop times from the "
               "forward model"])


def cruise_table(params: Mapping[str, float] | None = None,
                 v_cruise: float = 100.0 / 3.6) -> TorqueTable:
    """Constant steady-speed torques at ``v_cruise`` (``inverse`` at a = 0, front share from
    the parameters; the cruise torques of :func:`thesis_manoeuvre`): a vehicle started at
    ``v_cruise`` keeps it (a = 0). Default ``parameter_set('baseline')``."""
    if params is None:
        from .parameters import parameter_set

        params = parameter_set("baseline")
    veh = VehicleParams.from_mapping(params)
    cru = inverse(check_positive("v_cruise", v_cruise, "m/s"), 0.0, 0.0, veh,
                  params["front_torque_share"])
    return TorqueTable([0.0, 1.0], [cru.T_f, cru.T_f], [cru.T_r, cru.T_r],
                       source=f"cruise at {3.6 * v_cruise:g} km/h")
