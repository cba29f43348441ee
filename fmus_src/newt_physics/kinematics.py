"""Planar kinematics of Newt's front four-bar linkage (thesis sec. 5.2, eq. 5.13-5.27, Fig. 5.2).

Local frame (Fig. 5.2): origin at the chassis swing-arm pivot O, x forward, y up. The ground is
displaced instead of the chassis: the ground-to-pivot distance is ``y0 = y0s + wheel_travel``
(eq. 5.13, positive = extension/rebound, see docs/architecture.md).

Links: swing arm O-A (``L1``, A = wheel centre), torque arm A-B (``L2``, rigid with the steering
axis), torque strut C-B (``L3``), chassis O-C (``L4`` at angle ``phi`` from the vertical,
C = (-L4 sin phi, L4 cos phi), eq. 5.22/5.25). The wheel centre is ``yA`` above the ground.

Differences to the thesis's Matlab code (appendix IV), on purpose:

* B is the intersection of circle(A, L2) and circle(C, L3) with an explicit assembly branch
  (B counter-clockwise of C->A, i.e. cross(A - C, B - C) > 0: torque arm above the wheel centre,
  the branch of Fig. 5.2 and appendix I). The thesis gets alpha from an arcsine (eq. 5.18) and
  patches it with eq. 5.19 when alpha passes 90 deg; that patch mislabels the sample next to
  90 deg (the linkage then misses |AB| = L2 by ~0.1 mm). Here every angle comes from atan2 of
  the closed linkage, so |AB| = L2 and |CB| = L3 hold to rounding everywhere.
* gamma (eq. 5.27) is the signed atan2 angle; appendix IV overwrites its atan with
  ``acos((By - Ay)/L2)``, which loses the sign (identical while gamma > 0).

``solve`` is the scalar hot path (plain ``math``, called every co-simulation step); ``sweep``
is the vectorised numpy version for curves and the optimiser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, NamedTuple, Union

import numpy as np

from .errors import GeometryError, ParameterError, check_finite, check_positive

__all__ = [
    "Geometry",
    "Pose",
    "Sweep",
    "GlobalPoints",
    "solve",
    "sweep",
    "to_global",
    "wheel_shift_x",
    "steering_axis_change",
    "ride_height_pose",
    "closure_margin",
    "GEOMETRY_FIELDS",
]

GEOMETRY_FIELDS = ("L1", "L2", "L3", "L4", "phi", "y0s", "yA")


@dataclass(frozen=True)
class Geometry:
    """Four-bar geometry of Fig. 5.2 (SI: m, rad).

    Parameters
    ----------
    L1 : swing arm length |OA|, m
    L2 : torque arm length |AB|, m
    L3 : torque strut length |CB|, m
    L4 : chassis pivot distance |OC|, m
    phi : pivot points angle, rad (C = (-L4 sin phi, L4 cos phi))
    y0s : ground to pivot O at ride height, m
    yA : wheel centre height above ground (tyre rolling radius), m

    Raises
    ------
    ParameterError
        if a length is not finite and > 0, or ``phi`` is not finite.
    """

    L1: float
    L2: float
    L3: float
    L4: float
    phi: float
    y0s: float
    yA: float
    # C is fixed to the chassis: cache it (the hot path needs it every step).
    Cx: float = field(init=False, repr=False, compare=False)
    Cy: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in ("L1", "L2", "L3", "L4", "y0s", "yA"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), "m"))
        object.__setattr__(self, "phi", check_finite("phi", self.phi, "rad"))
        object.__setattr__(self, "Cx", -self.L4 * math.sin(self.phi))
        object.__setattr__(self, "Cy", self.L4 * math.cos(self.phi))

    @classmethod
    def from_mapping(cls, p: Mapping[str, float]) -> "Geometry":
        """Build from a mapping with keys ``L1 L2 L3 L4 phi y0s yA`` (e.g. a ``ParameterSet``).

        Extra keys are ignored; a missing key raises :class:`ParameterError`.
        """
        values = {}
        for name in GEOMETRY_FIELDS:
            try:
                values[name] = p[name]
            except KeyError:
                raise ParameterError(name, None, "is required for the linkage geometry") from None
        return cls(**values)

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name in GEOMETRY_FIELDS}

    def replace(self, **changes: float) -> "Geometry":
        """A copy with some parameters changed."""
        d = self.as_dict()
        d.update(changes)
        return Geometry(**d)


class Pose(NamedTuple):
    """Linkage state at one wheel travel (SI; angles in rad, points in the local frame)."""

    wheel_travel: float
    theta1: float   # swing arm angle from the downward vertical (eq. 5.14)
    theta2: float   # pi - theta1 (eq. 5.15)
    theta3: float   # torque strut angle: B = C + L3 (sin theta3, -cos theta3) (eq. 5.23/5.26)
    alpha: float    # angle O-C-A, ccw from CO to CA (eq. 5.18)
    beta: float     # angle A-C-B, ccw from CA to CB (eq. 5.20)
    gamma: float    # torque arm angle, signed (eq. 5.27)
    L_d: float      # diagonal |AC| (eq. 5.17)
    Ax: float
    Ay: float
    Bx: float
    By: float
    Cx: float
    Cy: float


@dataclass(frozen=True)
class Sweep:
    """The same quantities as :class:`Pose`, as numpy arrays over ``wheel_travel``."""

    wheel_travel: np.ndarray
    theta1: np.ndarray
    theta2: np.ndarray
    theta3: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    L_d: np.ndarray
    Ax: np.ndarray
    Ay: np.ndarray
    Bx: np.ndarray
    By: np.ndarray
    Cx: np.ndarray
    Cy: np.ndarray

    def __len__(self) -> int:
        return len(self.wheel_travel)

    def at(self, i: int) -> Pose:
        """The :class:`Pose` of sample ``i``."""
        return Pose(*(float(getattr(self, f)[i]) for f in Pose._fields))


def _fmt_travel(wheel_travel: float) -> str:
    return f"{wheel_travel:+.4f} m"


def _closure_error(geom: Geometry, wheel_travel: float, d_y: float, L_d: float) -> GeometryError:
    """Explain why the linkage cannot be assembled (swing arm or triangle ABC)."""
    where = f"linkage cannot close at wheel_travel = {_fmt_travel(wheel_travel)}"
    if abs(d_y) > geom.L1:
        msg = (f"{where}: swing arm cannot reach the wheel centre, |y0 - yA| = {abs(d_y):.5f} m "
               f"> L1 = {geom.L1:.5f} m")
    elif L_d > geom.L2 + geom.L3:
        msg = (f"{where}: |AC| = {L_d:.5f} m > L2 + L3 = {geom.L2 + geom.L3:.5f} m "
               f"(triangle A-B-C)")
    else:
        msg = (f"{where}: |AC| = {L_d:.5f} m < |L2 - L3| = {abs(geom.L2 - geom.L3):.5f} m "
               f"(triangle A-B-C)")
    return GeometryError(msg, wheel_travel)


def solve(geom: Geometry, wheel_travel: float) -> Pose:
    """Linkage pose at one wheel travel (scalar, plain ``math``).

    Parameters
    ----------
    geom : Geometry
    wheel_travel : float
        Delta y0 in m (positive = extension, eq. 5.13).

    Returns
    -------
    Pose

    Raises
    ------
    GeometryError
        if the swing arm cannot reach the wheel centre or triangle A-B-C cannot close.
    """
    wt = float(wheel_travel)
    if wt != wt:
        raise ParameterError("wheel_travel", wheel_travel, "must be a finite number", "m")
    L1, L2, L3 = geom.L1, geom.L2, geom.L3
    Cx, Cy = geom.Cx, geom.Cy
    d_y = geom.y0s + wt - geom.yA  # eq. 5.14: cos(theta1) = (y0 - yA) / L1
    if abs(d_y) > L1:
        raise _closure_error(geom, wt, d_y, 0.0)
    theta1 = math.acos(d_y / L1)
    Ax = L1 * math.sin(theta1)  # eq. 5.21
    Ay = -d_y                   # eq. 5.24: -L1 cos(theta1)
    ux, uy = Ax - Cx, Ay - Cy
    L_d = math.hypot(ux, uy)    # eq. 5.17 (same value, from the coordinates)
    if not (abs(L2 - L3) <= L_d <= L2 + L3) or L_d == 0.0:
        raise _closure_error(geom, wt, d_y, L_d)
    # Circle-circle intersection: foot of B on CA at distance a from C, height h off the line.
    a = (L3 * L3 - L2 * L2 + L_d * L_d) / (2.0 * L_d)
    h = math.sqrt(max(L3 * L3 - a * a, 0.0))
    ux /= L_d
    uy /= L_d
    # Assembly branch: B to the left of C->A (cross(A - C, B - C) > 0).
    Bx = Cx + a * ux - h * uy
    By = Cy + a * uy + h * ux
    # Angles measured from the downward vertical towards +x (ccw): ang(v) = atan2(v_x, -v_y).
    ang_CO = geom.phi                      # C -> O = (L4 sin phi, -L4 cos phi)
    ang_CA = math.atan2(ux, -uy)
    alpha = _wrap(ang_CA - ang_CO)
    beta = math.atan2(h, a)                # ccw from CA to CB, in (0, pi) on this branch
    theta3 = ang_CO + alpha + beta         # eq. 5.16 analogue: theta3 = phi + alpha + beta
    gamma = math.atan2(Ax - Bx, By - Ay)   # eq. 5.27
    return Pose(wt, theta1, math.pi - theta1, theta3, alpha, beta, gamma, L_d,
                Ax, Ay, Bx, By, Cx, Cy)


def _wrap(x: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    return x - 2.0 * math.pi * math.floor((x + math.pi) / (2.0 * math.pi))


def sweep(geom: Geometry, travel: float = 0.05, n: int = 501,
          wheel_travel: np.ndarray | None = None, check: bool = True) -> Sweep:
    """Vectorised :func:`solve` over ``wheel_travel = linspace(-travel, travel, n)`` (eq. 5.13).

    Appendix IV uses +-50 mm in 500 steps, i.e. ``travel = 0.05``, ``n = 501``. An explicit
    ``wheel_travel`` array overrides ``travel``/``n``.

    ``check=False`` is for optimisers only: instead of raising, samples that cannot close are
    clamped (swing arm to its reach, B onto line CA) so every output stays finite; use
    :func:`closure_margin` to see (and constrain) how far from closing they are.

    Raises
    ------
    GeometryError
        naming the first travel (from -travel upwards) at which the linkage cannot close.
    ParameterError
        for ``travel`` < 0 or ``n`` < 1.
    """
    if wheel_travel is None:
        travel = check_positive("travel", travel, "m", allow_zero=True)
        if int(n) != n or n < 1:
            raise ParameterError("n", n, "must be an integer >= 1")
        wt = np.linspace(-travel, travel, int(n)) if n > 1 else np.zeros(1)
    else:
        wt = np.asarray(wheel_travel, dtype=float).ravel()
        if not np.all(np.isfinite(wt)):
            raise ParameterError("wheel_travel", wheel_travel, "must be finite", "m")
    L1, L2, L3 = geom.L1, geom.L2, geom.L3
    Cx, Cy = geom.Cx, geom.Cy
    d_y = geom.y0s + wt - geom.yA
    ok_swing = np.abs(d_y) <= L1
    c1 = np.clip(d_y / L1, -1.0, 1.0)
    theta1 = np.arccos(c1)
    Ax = L1 * np.sin(theta1)
    Ay = -d_y
    ux, uy = Ax - Cx, Ay - Cy
    L_d = np.hypot(ux, uy)
    ok = ok_swing & (L_d <= L2 + L3) & (L_d >= abs(L2 - L3)) & (L_d > 0.0)
    if not check:
        L_d = np.maximum(L_d, 1e-12)
    elif not np.all(ok):
        i = int(np.argmax(~ok))
        raise _closure_error(geom, float(wt[i]), float(d_y[i]), float(L_d[i]))
    a = (L3 * L3 - L2 * L2 + L_d * L_d) / (2.0 * L_d)
    h = np.sqrt(np.maximum(L3 * L3 - a * a, 0.0))
    ux = ux / L_d
    uy = uy / L_d
    Bx = Cx + a * ux - h * uy
    By = Cy + a * uy + h * ux
    alpha = np.arctan2(ux, -uy) - geom.phi
    alpha = alpha - 2.0 * np.pi * np.floor((alpha + np.pi) / (2.0 * np.pi))
    beta = np.arctan2(h, a)
    theta3 = geom.phi + alpha + beta
    gamma = np.arctan2(Ax - Bx, By - Ay)
    full = np.ones_like(wt)
    return Sweep(wt, theta1, np.pi - theta1, theta3, alpha, beta, gamma, L_d,
                 Ax, Ay, Bx, By, Cx * full, Cy * full)


def closure_margin(sw: Sweep, geom: Geometry) -> np.ndarray:
    """Smallest closure margin per sample in m (>= 0 where the linkage closes).

    ``min(L1 - |y0 - yA|, L2 + L3 - |AC|, |AC| - |L2 - L3|)``: the slack of the swing-arm reach
    and of both triangle inequalities of A-B-C.
    """
    return np.minimum.reduce([geom.L1 - np.abs(sw.Ay), geom.L2 + geom.L3 - sw.L_d,
                              sw.L_d - abs(geom.L2 - geom.L3)])


def ride_height_pose(geom: Geometry) -> Pose:
    """Pose at ride height (wheel_travel = 0), cached on the geometry (an attribute outside its
    fields: the FMU reads it every step, where hashing the geometry for a cache would cost more
    than the lookup)."""
    pose = getattr(geom, "_ride_pose", None)  # not geom.__dict__: it slows every field read
    if pose is None:
        pose = solve(geom, 0.0)
        object.__setattr__(geom, "_ride_pose", pose)
    return pose


class GlobalPoints(NamedTuple):
    """Hardpoints in the global xz-plane (Table 5.9): ``(X, Z)`` pairs, floats or arrays."""

    O: tuple
    A: tuple
    B: tuple
    C: tuple


PoseLike = Union[Pose, Sweep]


def to_global(pose: PoseLike, geom: Geometry) -> GlobalPoints:
    """Hardpoints O, A, B, C in the global frame of Table 5.9 / appendix I.

    ``X = x - Ax(ride height)``, ``Z = y + y0s`` (docs/architecture.md): the global frame of sec.
    4.2 (origin at the front contact patch) at ride height, carried along with the chassis
    during wheel travel (O, C stay put; A moves by the wheel travel).
    """
    x0 = ride_height_pose(geom).Ax
    z0 = geom.y0s

    def g(x, y):
        return (x - x0, y + z0)

    zero = 0.0 * pose.Ax
    return GlobalPoints(g(zero, zero), g(pose.Ax, pose.Ay), g(pose.Bx, pose.By),
                        g(pose.Cx, pose.Cy))


def wheel_shift_x(pose: PoseLike, geom: Geometry):
    """Horizontal wheel-centre displacement ``Ax - Ax(ride height)`` in m (FMU ``wheel_shift_x``).

    For a :class:`Sweep`, ``np.ptp`` of the result is Table 5.8's "total horizontal wheel
    displacement" (eq. 5.58).
    """
    return pose.Ax - ride_height_pose(geom).Ax


def steering_axis_change(pose: PoseLike, geom: Geometry):
    """Steering-axis angle change ``gamma - gamma(ride height)`` in rad (FMU ``dgamma``).

    The steering axis is rigid with the torque arm (sec. 5.5.5), so its angle changes with gamma.
    For a :class:`Sweep`, ``np.ptp`` of the result is Table 5.8's "total angular change of the
    steering axis" (eq. 5.59).
    """
    return pose.gamma - ride_height_pose(geom).gamma
