"""Road profiles ``y_g(x)`` for the quarter car (thesis sec. 5.6.2, eq. 5.66; sec. 6.2 pothole).

Every profile is a small class with a vectorised ``__call__(x)`` (ground height, m, positive
up) and ``slope(x)`` (dy_g/dx, -). A Python float argument takes a pure-``math`` path (the
RoadProfile FMU evaluates one point per step); arrays use numpy. :func:`make_profile` is the
factory used by the FMU.

Kinds: flat, bump (cosine), pothole (sharp edges, thesis 0.5 m x 50 mm), washboard (sine),
sine_sweep (ADAMS/COSIN ``sine_sweep``: linear or logarithmic sweep from wavelength to
wavelength_end, amplitude linear from start to end), iso8608 (random road of ISO 8608 class
A-H), table (CSV).
:class:`RigidWheelEnvelope` filters any profile through a rigid circle of the tyre radius.
"""

from __future__ import annotations

import bisect
import csv
import math
import os
from typing import Callable

import numpy as np

from .errors import ParameterError, check_finite, check_positive

__all__ = [
    "Profile",
    "Flat",
    "Bump",
    "Pothole",
    "Washboard",
    "SineSweep",
    "ISO8608",
    "ISO8608_GD_N0",
    "Table",
    "read_table_csv",
    "RigidWheelEnvelope",
    "MAX_GRID_POINTS",
    "PROFILE_PARAMETERS",
    "profile_parameters",
    "make_profile",
]

_TWO_PI = 2.0 * math.pi

#: Largest grid a profile tabulates when it is built (the ISO 8608 road, the rigid-wheel
#: envelope): bounds the work and memory of one initialisation (~0.5 s, ~50 MB here).
MAX_GRID_POINTS = 1_000_000


def _is_scalar(x) -> bool:
    return isinstance(x, (float, int)) and not isinstance(x, bool)


class Profile:
    """Base class: subclasses implement ``_y``/``_dy`` (scalar, math) and ``_Y``/``_DY`` (arrays).

    ``extent`` is ``(x_lo, x_hi)`` outside which the profile is constant (None: everywhere flat).
    """

    extent: tuple[float, float] | None = None

    def steps(self) -> list[tuple[float, float]]:
        """Discontinuities as ``(x, upper value)``: the corners a rigid wheel can rest on."""
        return []

    def __call__(self, x):
        if _is_scalar(x):
            return self._y(float(x))
        return self._Y(np.asarray(x, dtype=float))

    def slope(self, x):
        """dy_g/dx at ``x`` (piecewise definitions return the one-sided value at kinks)."""
        if _is_scalar(x):
            return self._dy(float(x))
        return self._DY(np.asarray(x, dtype=float))

    # default array paths: loop the scalar one (subclasses override with numpy)
    def _Y(self, x):
        return np.vectorize(self._y, otypes=[float])(x)

    def _DY(self, x):
        return np.vectorize(self._dy, otypes=[float])(x)


class Flat(Profile):
    """Flat road, y_g = 0."""

    def _y(self, x):
        return 0.0

    def _dy(self, x):
        return 0.0

    def _Y(self, x):
        return np.zeros_like(x)

    _DY = _Y

    def __repr__(self):
        return "Flat()"


class Bump(Profile):
    """Cosine bump ``y = h/2 (1 - cos(2 pi (x - x_start)/L))`` on ``[x_start, x_start + L]``.

    Parameters
    ----------
    x_start : m; length : bump length L, m (> 0); height : h, m (negative = dip)
    """

    def __init__(self, x_start: float = 0.0, length: float = 0.5, height: float = 0.05):
        self.x_start = check_finite("x_start", x_start, "m")
        self.length = check_positive("length", length, "m")
        self.height = check_finite("height", height, "m")
        self.extent = (self.x_start, self.x_start + self.length)

    def _y(self, x):
        s = x - self.x_start
        if s <= 0.0 or s >= self.length:
            return 0.0
        return 0.5 * self.height * (1.0 - math.cos(_TWO_PI * s / self.length))

    def _dy(self, x):
        s = x - self.x_start
        if s <= 0.0 or s >= self.length:
            return 0.0
        return 0.5 * self.height * _TWO_PI / self.length * math.sin(_TWO_PI * s / self.length)

    def _Y(self, x):
        s = x - self.x_start
        inside = (s > 0.0) & (s < self.length)
        return np.where(inside, 0.5 * self.height * (1.0 - np.cos(_TWO_PI * s / self.length)), 0.0)

    def _DY(self, x):
        s = x - self.x_start
        inside = (s > 0.0) & (s < self.length)
        return np.where(inside, 0.5 * self.height * _TWO_PI / self.length
                        * np.sin(_TWO_PI * s / self.length), 0.0)

    def __repr__(self):
        return f"Bump(x_start={self.x_start}, length={self.length}, height={self.height})"


class Pothole(Profile):
    """Rectangular pothole with sharp edges: ``y = -depth`` for ``x_start <= x < x_start + length``.

    Thesis sec. 6.2: 0.5 m long, 50 mm deep, hit at 100 kph. ``slope`` is 0 everywhere (the edges
    are steps); use :class:`RigidWheelEnvelope` for the geometric filtering of a real tyre.

    Parameters
    ----------
    x_start : m; length : m (> 0); depth : m (> 0 = hole, positive down)
    """

    def __init__(self, x_start: float = 0.0, length: float = 0.5, depth: float = 0.05):
        self.x_start = check_finite("x_start", x_start, "m")
        self.length = check_positive("length", length, "m")
        self.depth = check_finite("depth", depth, "m")
        self.extent = (self.x_start, self.x_start + self.length)

    def steps(self):
        up = max(0.0, -self.depth)
        return [(self.x_start, up), (self.x_start + self.length, up)]

    def _y(self, x):
        return -self.depth if self.x_start <= x < self.x_start + self.length else 0.0

    def _dy(self, x):
        return 0.0

    def _Y(self, x):
        return np.where((x >= self.x_start) & (x < self.x_start + self.length), -self.depth, 0.0)

    def _DY(self, x):
        return np.zeros_like(x)

    def __repr__(self):
        return f"Pothole(x_start={self.x_start}, length={self.length}, depth={self.depth})"


class Washboard(Profile):
    """Washboard (corrugated) road: ``y = amplitude sin(2 pi (x - x_start)/wavelength)`` on a
    section.

    The section holds a whole number of wavelengths, ``n = max(1, round(length/wavelength))``, so
    the profile is continuous at both ends; ``x_end`` gives the actual end.
    """

    def __init__(self, x_start: float = 0.0, length: float = 10.0, amplitude: float = 0.01,
                 wavelength: float = 0.5):
        self.x_start = check_finite("x_start", x_start, "m")
        length = check_positive("length", length, "m")
        self.amplitude = check_finite("amplitude", amplitude, "m")
        self.wavelength = check_positive("wavelength", wavelength, "m")
        self.n_waves = max(1, round(length / self.wavelength))
        self.x_end = self.x_start + self.n_waves * self.wavelength
        self.extent = (self.x_start, self.x_end)

    def _y(self, x):
        if x <= self.x_start or x >= self.x_end:
            return 0.0
        return self.amplitude * math.sin(_TWO_PI * (x - self.x_start) / self.wavelength)

    def _dy(self, x):
        if x <= self.x_start or x >= self.x_end:
            return 0.0
        return (self.amplitude * _TWO_PI / self.wavelength
                * math.cos(_TWO_PI * (x - self.x_start) / self.wavelength))

    def _Y(self, x):
        inside = (x > self.x_start) & (x < self.x_end)
        y = self.amplitude * np.sin(_TWO_PI * (x - self.x_start) / self.wavelength)
        return np.where(inside, y, 0.0)

    def _DY(self, x):
        inside = (x > self.x_start) & (x < self.x_end)
        return np.where(inside, self.amplitude * _TWO_PI / self.wavelength
                        * np.cos(_TWO_PI * (x - self.x_start) / self.wavelength), 0.0)

    def __repr__(self):
        return (f"Washboard(x_start={self.x_start}, n_waves={self.n_waves}, "
                f"amplitude={self.amplitude}, wavelength={self.wavelength})")


class SineSweep(Profile):
    """Swept sine road: the ADAMS/COSIN 2D road type ``sine_sweep`` (Adams Tire road property
    file, COSIN/io; sec. 7.2 of the thesis uses it, without printing its values).

    ADAMS's parameters and ours: ``start`` = ``x_start``, ``end`` = ``x_start + length``,
    ``wave_length_at_start`` / ``_at_end`` = ``wavelength`` / ``wavelength_end`` (end <= start:
    decreasing wavelengths), ``amplitude_at_start`` = ``amplitude``, ``amplitude_at_end`` =
    ``amplitude * amplitude_ratio`` (default 1: constant amplitude), ``sweep_type`` 0 = linear,
    1 = logarithmic (``"linear"``/``"log"`` accepted too). With ``s = x - x_start`` in
    ``[0, length]``, ``L = length``, ``n0 = 1/wavelength``, ``n1 = 1/wavelength_end``::

        y = A(s) sin(phase(s)),  A(s) = amplitude + (amplitude_end - amplitude) s / L
        linear (0): n(s) = n0 + (n1 - n0) s / L,
                    phase = 2 pi (n0 s + (n1 - n0) s^2 / (2 L))
        log (1):    lambda(s) = wavelength - d s,  d = (wavelength - wavelength_end) / L,
                    phase = -(2 pi / d) ln(1 - d s / wavelength)  (2 pi s / wavelength if d = 0)

    Sources: the COSIN/io and TeimOrbit "2D Road Type: sine_sweep" pages of the Altair
    MotionView help (2021-2022) give the parameters above and the definitions in words; their
    formulas are images, so these are derived from the definitions. Linear: "the frequency
    increases linearly with respect to travel distance", the local frequency ``n(s) =
    phase'/(2 pi)`` is not the factor multiplying ``2 pi s`` (hence the 2 in the
    denominator, as the page notes). Logarithmic: "the wave length decreases by a constant
    factor with every cycle", with a travel ``s_inf`` at which the frequency would become
    infinite: ``dlambda/dN = -d lambda`` over the cycle count ``N`` gives the local wavelength
    linear in travel, ``lambda = wavelength (1 - s / s_inf)``, ``s_inf = wavelength / d``, and the
    ratio ``q = exp(-d)`` per cycle. The amplitude's variation between its start and end
    values is not described in words ("slowly varying"); here it is linear in travel.
    Zero outside the section (the end may be a small step unless the phase there is a multiple
    of pi).
    """

    def __init__(self, x_start: float = 0.0, length: float = 100.0, amplitude: float = 0.01,
                 wavelength: float = 10.0, wavelength_end: float = 0.5,
                 amplitude_ratio: float = 1.0, sweep_type=0):
        self.x_start = check_finite("x_start", x_start, "m")
        self.length = check_positive("length", length, "m")
        self.amplitude = check_finite("amplitude", amplitude, "m")
        self.wavelength = check_positive("wavelength", wavelength, "m")
        self.wavelength_end = check_positive("wavelength_end", wavelength_end, "m")
        if self.wavelength_end > self.wavelength:
            raise ParameterError("wavelength_end", wavelength_end,
                                 f"must be <= wavelength = {self.wavelength:g} m "
                                 "(decreasing wavelengths)", "m")
        self.amplitude_ratio = check_positive("amplitude_ratio", amplitude_ratio,
                                              allow_zero=True)
        self.sweep_type = _sweep_type(sweep_type)
        self.n0 = 1.0 / self.wavelength
        self.n1 = 1.0 / self.wavelength_end
        self.amplitude_end = self.amplitude * self.amplitude_ratio
        self._da = self.amplitude_end - self.amplitude
        self.d = (self.wavelength - self.wavelength_end) / self.length  # log: -dlambda/ds
        self.extent = (self.x_start, self.x_start + self.length)

    @property
    def ratio_per_cycle(self) -> float:
        """Logarithmic sweep: wavelength of one cycle / that of the cycle before, ``exp(-d)``."""
        return math.exp(-self.d)

    def frequency(self, x):
        """Local spatial frequency ``phase'/(2 pi)`` (cycles/m) at ``x`` inside the section."""
        s = np.clip(np.asarray(x, dtype=float) - self.x_start, 0.0, self.length)
        if self.sweep_type == 1:
            return 1.0 / (self.wavelength - self.d * s)
        return self.n0 + (self.n1 - self.n0) * s / self.length

    def amplitude_at(self, x):
        """Local amplitude ``A(s)`` (m) at ``x`` inside the section."""
        s = np.clip(np.asarray(x, dtype=float) - self.x_start, 0.0, self.length)
        return self.amplitude + self._da * s / self.length

    def _phase(self, s):
        if self.sweep_type == 1:
            if self.d == 0.0:
                return _TWO_PI * s / self.wavelength
            log1p = math.log1p if _is_scalar(s) else np.log1p
            return -(_TWO_PI / self.d) * log1p(-self.d * s / self.wavelength)
        return _TWO_PI * (self.n0 * s + (self.n1 - self.n0) * s * s / (2.0 * self.length))

    def _n(self, s):
        if self.sweep_type == 1:
            return 1.0 / (self.wavelength - self.d * s)
        return self.n0 + (self.n1 - self.n0) * s / self.length

    def _y(self, x):
        s = x - self.x_start
        if s <= 0.0 or s >= self.length:
            return 0.0
        return (self.amplitude + self._da * s / self.length) * math.sin(self._phase(s))

    def _dy(self, x):
        s = x - self.x_start
        if s <= 0.0 or s >= self.length:
            return 0.0
        ph = self._phase(s)
        return ((self.amplitude + self._da * s / self.length) * _TWO_PI * self._n(s)
                * math.cos(ph) + self._da / self.length * math.sin(ph))

    def _Y(self, x):
        s = x - self.x_start
        inside = (s > 0.0) & (s < self.length)
        y = (self.amplitude + self._da * s / self.length) * np.sin(self._phase(s))
        return np.where(inside, y, 0.0)

    def _DY(self, x):
        s = x - self.x_start
        inside = (s > 0.0) & (s < self.length)
        with np.errstate(divide="ignore", invalid="ignore"):  # log sweep beyond the end
            ph = self._phase(s)
            d = ((self.amplitude + self._da * s / self.length) * _TWO_PI * self._n(s)
                 * np.cos(ph) + self._da / self.length * np.sin(ph))
        return np.where(inside, d, 0.0)

    def __repr__(self):
        return (f"SineSweep(x_start={self.x_start}, length={self.length}, "
                f"amplitude={self.amplitude}, wavelength={self.wavelength}, "
                f"wavelength_end={self.wavelength_end}, amplitude_ratio={self.amplitude_ratio}, "
                f"sweep_type={self.sweep_type})")


def _sweep_type(value) -> int:
    """ADAMS ``sweep_type``: 0 / ``"linear"`` or 1 / ``"log"`` (``"logarithmic"``)."""
    if isinstance(value, str):
        key = value.strip().lower()
        if key in ("linear", "log", "logarithmic"):
            return 0 if key == "linear" else 1
    elif isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value in (0, 1):
        return int(value)
    raise ParameterError("sweep_type", value, "must be 0 (linear) or 1 (logarithmic)")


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
    try:
        fh = open(path, newline="")
    except OSError as e:
        raise ParameterError("table_file", path, f"cannot be read: {e.strerror}") from None
    xs: list[float] = []
    ys: list[float] = []
    with fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        reader.fieldnames = header
        for col in ("x", "y_g"):
            if col not in header:
                raise ParameterError("table_file", path, f"has no column '{col}' "
                                     f"(header: {', '.join(header) or 'none'})")
        for row_no, row in enumerate(reader, start=2):  # row 1 is the header
            vals = []
            for col in ("x", "y_g"):
                txt = (row.get(col) or "").strip()
                try:
                    v = float(txt)
                except ValueError:
                    raise ParameterError("table_file", path, f"row {row_no}, column '{col}': "
                                         f"{txt!r} is not a number") from None
                if not math.isfinite(v):
                    raise ParameterError("table_file", path, f"row {row_no}, column '{col}': "
                                         f"{txt!r} is not finite")
                vals.append(v)
            if xs and vals[0] <= xs[-1]:
                raise ParameterError("table_file", path, f"row {row_no}: x = {vals[0]:g} is not "
                                     f"greater than the previous x = {xs[-1]:g} (x must increase "
                                     "strictly)")
            xs.append(vals[0])
            ys.append(vals[1])
    if not xs:
        raise ParameterError("table_file", path, "has no data rows")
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


#: Parameters each kind accepts in :func:`make_profile` (``envelope_radius`` is accepted by all).
PROFILE_PARAMETERS: dict[str, tuple[str, ...]] = {
    "flat": (),
    "bump": ("x_start", "length", "height"),
    "pothole": ("x_start", "length", "depth"),
    "washboard": ("x_start", "length", "amplitude", "wavelength"),
    "sine_sweep": ("x_start", "length", "amplitude", "wavelength", "wavelength_end",
                   "amplitude_ratio", "sweep_type"),
    "iso8608": ("x_start", "length", "iso_class", "seed"),
    "table": ("table_file",),
}

_FACTORIES: dict[str, Callable[..., Profile]] = {
    "flat": Flat,
    "bump": Bump,
    "pothole": Pothole,
    "washboard": Washboard,
    "sine_sweep": SineSweep,
    "iso8608": ISO8608,
    "table": lambda table_file: read_table_csv(table_file),
}


def profile_parameters(kind: str) -> tuple[str, ...]:
    """Names of the parameters ``kind`` accepts (plus ``envelope_radius``)."""
    k = _kind(kind)
    return PROFILE_PARAMETERS[k] + ("envelope_radius",)


def _kind(kind) -> str:
    k = str(kind).strip().lower()
    if k not in _FACTORIES:
        raise ParameterError("kind", kind, f"must be one of {', '.join(_FACTORIES)}")
    return k


def make_profile(kind: str, **params) -> Profile:
    """Build a road profile by name (the RoadProfile FMU's factory).

    Parameters
    ----------
    kind : flat, bump, pothole, washboard, sine_sweep, iso8608, table
    **params : the kind's parameters (:data:`PROFILE_PARAMETERS`), SI; ``envelope_radius`` > 0
        wraps the result in :class:`RigidWheelEnvelope` (0 or absent = point contact).

    Raises
    ------
    ParameterError
        for an unknown kind or a parameter the kind does not accept.
    """
    k = _kind(kind)
    params = dict(params)
    radius = params.pop("envelope_radius", 0.0)
    radius = check_positive("envelope_radius", radius, "m", allow_zero=True)
    allowed = PROFILE_PARAMETERS[k]
    for name in params:
        if name not in allowed:
            raise ParameterError(name, params[name], f"is not a parameter of road kind '{k}' "
                                 f"(accepted: {', '.join(allowed + ('envelope_radius',))})")
    if k == "table" and "table_file" not in params:
        raise ParameterError("table_file", None, "is required for road kind 'table'")
    prof = _FACTORIES[k](**params)
    if radius > 0.0:
        prof = RigidWheelEnvelope(prof, radius)
    return prof
