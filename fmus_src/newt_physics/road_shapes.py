"""Closed-form road profiles (thesis sec. 5.6.2, 6.2, 7.2): flat, bump (cosine), pothole (sharp
edges), washboard (sine), sine_sweep (ADAMS/COSIN ``sine_sweep``); built by
:func:`newt_physics.road.make_profile`."""

from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError, check_finite, check_positive
from .road_base import _TWO_PI, Profile, _is_scalar

__all__ = ["Flat", "Bump", "Pothole", "Washboard", "SineSweep"]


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
