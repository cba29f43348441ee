"""The road profile base: :class:`Profile` (``y_g(x)`` and its slope, scalar and vectorised)
and the constants the profiles share (:mod:`newt_physics.road` is the package's entry point)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Profile", "MAX_GRID_POINTS"]

_TWO_PI = 2.0 * math.pi

#: Largest grid a profile tabulates when it is built (the ISO 8608 road, the rigid-wheel
#: envelope): bounds the work and memory of one initialisation (under a second, tens of MB).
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

    def height_and_slope(self, x: float) -> tuple[float, float]:
        """``(y_g, dy_g/dx)`` at a float ``x``: ``self(x), self.slope(x)`` without the array
        dispatch (the RoadProfile FMU's every step)."""
        return self._y(x), self._dy(x)

    # default array paths: loop the scalar one (subclasses override with numpy)
    def _Y(self, x):
        return np.vectorize(self._y, otypes=[float])(x)

    def _DY(self, x):
        return np.vectorize(self._dy, otypes=[float])(x)
