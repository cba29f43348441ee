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

from typing import Callable

from .errors import ParameterError, check_positive
from .road_base import MAX_GRID_POINTS, Profile
from .road_grid import ISO8608, ISO8608_GD_N0, RigidWheelEnvelope, Table, read_table_csv
from .road_shapes import Bump, Flat, Pothole, SineSweep, Washboard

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
