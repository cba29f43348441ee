"""Exceptions raised by the physics package.

Both are ``ValueError`` subclasses so that callers that only know the standard library still catch
them; their messages always name the offending parameter (or travel) and value.
"""

from __future__ import annotations

import math

__all__ = ["ParameterError", "GeometryError", "WorkLimitError", "lift_off_substeps",
           "too_many_resolves", "too_many_switches", "check_positive", "check_finite",
           "check_range"]


class ParameterError(ValueError):
    """A model parameter or input has a value the physics does not admit."""

    def __init__(self, name: str, value, reason: str, unit: str = ""):
        self.name = name
        self.value = value
        self.reason = reason
        self.unit = unit
        unit_txt = f" {unit}" if unit else ""
        super().__init__(f"parameter '{name}' = {value!r}{unit_txt} is invalid: {reason}")


class GeometryError(ValueError):
    """The front four-bar linkage cannot be assembled at some wheel travel."""

    def __init__(self, message: str, wheel_travel: float | None = None):
        self.wheel_travel = wheel_travel
        super().__init__(message)


class WorkLimitError(ValueError):
    """One step would need more work than a step may take (the bound keeps every FMU call short);
    the message names the step and the limit. Shorter steps work."""


def lift_off_substeps(dt: float, detect_dt: float, max_substeps: int) -> int:
    """Number of contact-detection sub-steps of at most ``detect_dt`` for a lift-off step of
    ``dt``; :class:`WorkLimitError` beyond ``max_substeps`` (NaN too)."""
    ratio = dt / detect_dt - 1e-9
    if not ratio <= max_substeps:
        raise WorkLimitError(
            f"a step of {dt:g} s needs {math.ceil(ratio) if math.isfinite(ratio) else ratio} "
            f"contact-detection sub-steps of detect_dt = {detect_dt:g} s; at most "
            f"{max_substeps} per step with tyre_lift_off (steps <= "
            f"{max_substeps * detect_dt:g} s)")
    return max(1, math.ceil(ratio))


def too_many_resolves(limit: int, dt: float) -> str:
    """The :class:`WorkLimitError` text of a lift-off step with more than ``limit`` sub-steps
    re-done on the exact flow (both models, both twins)."""
    return (f"more than {limit} sub-steps with a contact change in a step of {dt:g} s with "
            "tyre_lift_off: use shorter steps")


def too_many_switches(limit: int, dt: float) -> str:
    """The :class:`WorkLimitError` text of a lift-off step with more than ``limit`` contact
    switches (both models, both twins)."""
    return (f"more than {limit} contact switches in a step of {dt:g} s with tyre_lift_off: use "
            "shorter steps")


def check_finite(name: str, value, unit: str = "") -> float:
    """Return ``float(value)`` or raise :class:`ParameterError` if it is not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a number", unit) from None
    if v != v or v in (float("inf"), float("-inf")):
        raise ParameterError(name, value, "must be finite", unit)
    return v


def check_positive(name: str, value, unit: str = "", allow_zero: bool = False) -> float:
    """Return ``float(value)``; raise :class:`ParameterError` unless it is > 0 (or >= 0)."""
    v = check_finite(name, value, unit)
    if allow_zero:
        if v < 0.0:
            raise ParameterError(name, value, "must be >= 0", unit)
    elif v <= 0.0:
        raise ParameterError(name, value, "must be > 0", unit)
    return v


def check_range(name: str, value, lo: float, hi: float, unit: str = "") -> float:
    """Return ``float(value)``; raise :class:`ParameterError` unless lo <= value <= hi."""
    v = check_finite(name, value, unit)
    if not (lo <= v <= hi):
        raise ParameterError(name, value, f"must lie in [{lo:g}, {hi:g}]", unit)
    return v
