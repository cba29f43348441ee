"""Tabulated road profiles: the ISO 8608 random road, a CSV table and the rigid-wheel envelope
of any profile (piecewise linear on a grid of at most ``MAX_GRID_POINTS``); built by
:func:`newt_physics.road.make_profile`."""

from __future__ import annotations

import bisect
import math
import os

import numpy as np

from .csv_columns import read_columns
from .errors import ParameterError, check_finite, check_positive
from .road_base import _TWO_PI, MAX_GRID_POINTS, Profile

__all__ = ["ISO8608", "ISO8608_GD_N0", "Table", "read_table_csv", "RigidWheelEnvelope"]


class _Tabulated(Profile):
    """Piecewise-linear profile through ``(xs, ys)``; constant beyond the ends. Fast scalar
    bisect."""

    def _set_table(self, xs: np.ndarray, ys: np.ndarray):
        self.xs = np.asarray(xs, dtype=float)
        self.ys = np.asarray(ys, dtype=float)
        self._xl = self.xs.tolist()
        self._yl = self.ys.tolist()
        dx = np.diff(self.xs)
        self._sl = (np.diff(self.ys) / dx).tolist() if len(dx) else []
        self.extent = (self._xl[0], self._xl[-1])

    def _y(self, x):
        xl = self._xl
        if x <= xl[0]:
            return self._yl[0]
        if x >= xl[-1]:
            return self._yl[-1]
        i = bisect.bisect_right(xl, x) - 1
        return self._yl[i] + self._sl[i] * (x - xl[i])

    def _dy(self, x):
        xl = self._xl
        if x < xl[0] or x >= xl[-1]:
            return 0.0
        return self._sl[bisect.bisect_right(xl, x) - 1]

    def _Y(self, x):
        return np.interp(x, self.xs, self.ys)

    def _DY(self, x):
        if len(self.xs) < 2:
            return np.zeros_like(x)
        i = np.clip(np.searchsorted(self.xs, x, side="right") - 1, 0, len(self.xs) - 2)
        inside = (x >= self.xs[0]) & (x < self.xs[-1])
        return np.where(inside, np.asarray(self._sl)[i], 0.0)


#: ISO 8608 displacement PSD at n0 = 0.1 cycles/m, geometric mean of each class, m^3.
ISO8608_GD_N0 = {c: 16e-6 * 4.0 ** i for i, c in enumerate("ABCDEFGH")}


class ISO8608(_Tabulated):
    """Random road of ISO 8608 class A-H: superposition of sinusoids with random phases.

    PSD ``Gd(n) = Gd(n0) (n/n0)^-w`` with ``n0 = 0.1`` cycles/m, ``w = 2`` and ``Gd(n0)`` the
    class's geometric mean (:data:`ISO8608_GD_N0`). Harmonics ``n_k = k/length`` in
    ``[n_min, n_max]`` with amplitude ``sqrt(2 Gd(n_k) dn)`` and phases uniform from
    ``numpy.random.default_rng(seed)``: reproducible by seed. The sum is evaluated once by
    inverse FFT on a grid of spacing ``dx`` and interpolated linearly. The section starts and
    ends at zero through cosine tapers of length ``taper`` (the raw, untapered profile is
    ``self.raw``).
    """

    def __init__(self, iso_class: str = "A", length: float = 100.0, seed: int = 0,
                 x_start: float = 0.0, n_min: float = 0.011, n_max: float = 2.83, dx: float = 0.02,
                 taper: float | None = None):
        cls = str(iso_class).strip().upper()
        if cls not in ISO8608_GD_N0:
            raise ParameterError("iso_class", iso_class, "must be one of A-H (ISO 8608 road class)")
        self.iso_class = cls
        self.x_start = check_finite("x_start", x_start, "m")
        self.length = check_positive("length", length, "m")
        try:
            self.seed = int(seed)
        except (TypeError, ValueError):
            raise ParameterError("seed", seed, "must be an integer") from None
        self.n_min = check_positive("n_min", n_min, "1/m")
        self.n_max = check_positive("n_max", n_max, "1/m")
        if self.n_max <= self.n_min:
            raise ParameterError("n_max", n_max, f"must be > n_min = {self.n_min:g} 1/m", "1/m")
        self.dx = check_positive("dx", dx, "m")
        if self.dx > 0.25 / self.n_max:
            raise ParameterError("dx", dx, f"must be <= 1/(4 n_max) = {0.25 / self.n_max:g} m to "
                                 "resolve n_max", "m")
        self.Gd_n0 = ISO8608_GD_N0[cls]
        if not self.length / self.dx <= MAX_GRID_POINTS:
            raise ParameterError("length", length, f"needs more than {MAX_GRID_POINTS} grid points "
                                 f"of dx = {self.dx:g} m (length <= "
                                 f"{MAX_GRID_POINTS * self.dx:g} m)", "m")
        n_grid = int(math.ceil(self.length / self.dx))
        dn = 1.0 / (n_grid * self.dx)  # harmonic spacing of the period n_grid * dx (>= length)
        k = np.arange(n_grid // 2 + 1)
        n = k * dn
        band = (n >= self.n_min) & (n <= self.n_max)
        if not np.any(band):
            raise ParameterError("length", length, "too short to contain a harmonic in "
                                 f"[{self.n_min:g}, {self.n_max:g}] cycles/m", "m")
        amp = np.zeros_like(n)
        amp[band] = np.sqrt(2.0 * self.psd(n[band]) * dn)
        phase = np.random.default_rng(self.seed).uniform(0.0, _TWO_PI, size=n.shape)
        # y_j = sum_k amp_k cos(2 pi k j / N + phase_k)
        #     == irfft with coefficients N/2 amp e^{i phase}
        coef = 0.5 * n_grid * amp * np.exp(1j * phase)
        raw = np.fft.irfft(coef, n=n_grid)
        self.n = n[band]
        self.amplitudes = amp[band]
        xs = self.x_start + self.dx * np.arange(n_grid + 1)
        raw = np.append(raw, raw[0])  # periodic: close the last interval
        self.raw = raw
        self.taper = (min(5.0, 0.1 * self.length) if taper is None
                      else check_positive("taper", taper, "m", allow_zero=True))
        s = xs - self.x_start
        w = np.ones_like(s)
        if self.taper > 0.0:
            L = s[-1]
            w = np.where(s < self.taper, 0.5 * (1.0 - np.cos(np.pi * s / self.taper)), w)
            w = np.where(L - s < self.taper, 0.5 * (1.0 - np.cos(np.pi * (L - s) / self.taper)), w)
        self._set_table(xs, raw * w)

    def psd(self, n):
        """ISO 8608 displacement PSD ``Gd(n)`` of this class, m^3 (n in cycles/m)."""
        return self.Gd_n0 * (np.asarray(n, dtype=float) / 0.1) ** -2.0

    def __repr__(self):
        return (f"ISO8608(iso_class={self.iso_class!r}, length={self.length}, seed={self.seed}, "
                f"x_start={self.x_start})")


class Table(_Tabulated):
    """Piecewise-linear profile through measured points ``(x, y_g)``; constant beyond the ends.

    ``x`` must be strictly increasing and everything finite (:class:`ParameterError` otherwise).
    """

    def __init__(self, x, y_g, source: str = "table"):
        xs = np.asarray(x, dtype=float).ravel()
        ys = np.asarray(y_g, dtype=float).ravel()
        if xs.shape != ys.shape or xs.size < 1:
            raise ParameterError("y_g", f"{ys.size} values", "must have as many values as x "
                                 f"({xs.size}) and at least one ({source})")
        for name, arr in (("x", xs), ("y_g", ys)):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ParameterError(name, arr[bad[0]],
                                     f"must be finite ({source}, point {bad[0]})", "m")
        bad = np.flatnonzero(np.diff(xs) <= 0.0)
        if bad.size:
            i = bad[0] + 1
            raise ParameterError("x", xs[i], f"must be strictly increasing ({source}, point {i}: "
                                 f"{xs[i]:g} after {xs[i - 1]:g})", "m")
        self.source = source
        self._set_table(xs, ys)

    def __repr__(self):
        return f"Table({self.source!r}, {len(self.xs)} points)"


def read_table_csv(path: str | os.PathLike) -> Table:
    """Read a road table CSV with header columns ``x`` and ``y_g`` (m); other columns ignored.

    Raises
    ------
    ParameterError
        naming the file and row for a missing column, a non-number, NaN/inf, or non-increasing x.
    """
    path = os.fspath(path)

    def increasing(row_no, vals, cols):
        if cols["x"] and vals[0] <= cols["x"][-1]:
            raise ParameterError("table_file", path, f"row {row_no}: x = {vals[0]:g} is not "
                                 f"greater than the previous x = {cols['x'][-1]:g} (x must "
                                 "increase strictly)")

    cols = read_columns(path, ("x", "y_g"), increasing)
    xs, ys = cols["x"], cols["y_g"]
    return Table(xs, ys, source=path)


class RigidWheelEnvelope(_Tabulated):
    """Height of a rigid circle of radius ``radius`` rolling over ``profile`` (geometric tyre
    filter).

    ``y_eff(x) = max_{|s| <= r} [ y(x + s) + sqrt(r^2 - s^2) ] - r``, i.e. the lowest point of the
    wheel (its centre minus r) when the circle rests on the profile with its centre above ``x``.
    Always ``y_eff >= y``. Tabulated on a grid of spacing ``dx`` (default r/200) over the
    profile's ``extent`` widened by ``r``; the profile is sampled on the same grid and the corners
    of its steps (``Profile.steps()``, e.g. pothole edges) are added exactly.
    """

    def __init__(self, profile: Profile, radius: float, dx: float | None = None):
        self.profile = profile
        self.radius = r = check_positive("envelope_radius", radius, "m")
        self.dx = r / 200.0 if dx is None else check_positive("dx", dx, "m")
        if profile.extent is None:
            self._set_table(np.array([0.0]), np.array([float(profile(0.0))]))
            return
        x_lo, x_hi = profile.extent
        if not self.dx > 0.0:  # a subnormal radius: r/200 underflows
            raise ParameterError("envelope_radius", radius, "is too small for a grid of r/200",
                                 "m")
        m = int(math.ceil(r / self.dx))
        h = r / m  # offsets s_j = j h, j = -m..m, exactly spanning [-r, r]
        n_float = (x_hi - x_lo + 2.0 * r) / h
        if not n_float + 2 * m <= MAX_GRID_POINTS:
            raise ParameterError("envelope_radius", radius, "is too small for the profile's "
                                 f"{x_hi - x_lo:g} m: its envelope needs more than "
                                 f"{MAX_GRID_POINTS} grid points of r/{m}", "m")
        n = int(math.ceil(n_float))
        xs = (x_lo - r) + h * np.arange(n + 1)
        xe = (x_lo - r - r) + h * np.arange(n + 1 + 2 * m)  # sample grid covering x + s
        ye = np.asarray(profile(xe), dtype=float)
        best = np.full(n + 1, -np.inf)
        for j in range(-m, m + 1):  # loop over offsets, vectorised over x (memory O(n))
            lift_j = math.sqrt(max(r * r - (j * h) ** 2, 0.0))
            cand = ye[m + j: m + j + n + 1] + lift_j
            np.maximum(best, cand, out=best)
        # step corners exactly (sampling would shift them by up to dx)
        for xb, yb in profile.steps():
            near = np.abs(xs - xb) <= r
            cap = yb + np.sqrt(np.clip(r * r - (xs - xb) ** 2, 0.0, None))
            np.maximum(best, np.where(near, cap, -np.inf), out=best)
        self._set_table(xs, best - r)

    def __repr__(self):
        return f"RigidWheelEnvelope({self.profile!r}, radius={self.radius})"
