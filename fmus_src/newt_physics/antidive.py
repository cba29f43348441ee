"""Anti-dive model of the front linkage (thesis sec. 5.3, eq. 5.28-5.40, Fig. 5.5).

The instant centre (IC) of the wheel carrier relative to the chassis is the intersection of the
swing-arm line O-A and the torque-strut line C-B. The thesis expresses it through two virtual
links (L_V1 along C-B beyond B, L_V2 along O-A from A, eq. 5.30-5.40); here the same point is
found by a 2x2 line intersection, and ``tan(xi_F)`` (eq. 5.29) is written so that it stays
finite when the two lines are parallel (IC at infinity): it then tends to the common slope of
the links. ``xi_F`` is the angle of the line contact patch -> IC above the ground.

Thesis definitions (sec. 5.3): ``IC_x`` is the horizontal distance from the contact point (below
A) back to the IC, positive when the IC is behind the wheel; ``IC_y`` is the vertical distance
from the wheel centre A up to the IC. Then ``tan(xi_F) = (IC_y + yA) / IC_x``.
"""

from __future__ import annotations

import math

import numpy as np

from . import parameters as _par
from .errors import GeometryError, check_finite, check_positive
from .kinematics import Geometry, Pose, Sweep, solve, sweep

__all__ = [
    "instant_centre",
    "tan_xi_F",
    "xi_F",
    "adr",
    "adr_from_tan",
    "adr_curve",
    "AdrCurve",
    "load_split",
    "instant_centre_and_tan_xi_F",
]

_BR_FRONT = _par.ANTIDIVE["BR_front"].value
_B = _par.VEHICLE["b"].value
_H_G = _par.VEHICLE["h_g"].value


def _cross_terms(Ax, Ay, Bx, By, Cx, Cy):
    """``det = cross(A, B - C)`` and ``q = cross(A - C, B - C)`` of the line pair OA / CB.

    The IC is ``s * A`` with ``1 - s = q / det``. On the assembly branch of
    :func:`kinematics.solve` ``q = L_d L3 sin(beta) > 0``; ``det = 0`` means parallel links.
    """
    ux, uy = Bx - Cx, By - Cy
    det = Ax * uy - Ay * ux
    q = (Ax - Cx) * uy - (Ay - Cy) * ux
    return det, q


def instant_centre(pose: Pose) -> tuple[float, float]:
    """Instant centre distances ``(IC_x, IC_y)`` in m (thesis definitions, Fig. 5.5).

    Intersection of line O-A with line C-B: ``IC = s A`` with ``s = cross(C, B-C) / cross(A, B-C)``.

    Returns ``(inf, +-inf)`` for exactly parallel links (the IC is at infinity; use
    :func:`tan_xi_F`, which is finite there). Works for a :class:`Sweep` too (arrays).
    """
    if isinstance(pose, Sweep):
        det, q = _cross_terms(pose.Ax, pose.Ay, pose.Bx, pose.By, pose.Cx, pose.Cy)
        par = det == 0.0
        k = q / np.where(par, 1.0, det)  # = 1 - s
        IC_x = np.where(par, np.inf, pose.Ax * k)
        IC_y = np.where(par, np.copysign(np.inf, -pose.Ay), -pose.Ay * k)
        return IC_x, IC_y
    det, q = _cross_terms(pose.Ax, pose.Ay, pose.Bx, pose.By, pose.Cx, pose.Cy)
    return _ic(pose.Ax, pose.Ay, det, q)


def _ic(Ax, Ay, det, q):
    """Scalar :func:`instant_centre` from the cross terms."""
    if det == 0.0:
        return math.inf, math.copysign(math.inf, -Ay)
    k = q / det  # = 1 - s: IC - A = -k A, so IC_x = k Ax, IC_y = -k Ay
    return Ax * k, -Ay * k


def instant_centre_and_tan_xi_F(pose: Pose, yA: float) -> tuple[float, float, float]:
    """``(IC_x, IC_y, tan_xi_F)`` of a scalar pose: :func:`instant_centre` and
    :func:`tan_xi_F` from one evaluation of the cross terms (the FMU's every step)."""
    Ax, Ay = pose.Ax, pose.Ay
    det, q = _cross_terms(Ax, Ay, pose.Bx, pose.By, pose.Cx, pose.Cy)
    return (*_ic(Ax, Ay, det, q), _tan(pose, yA, det, q))


def _tan_xi_unchecked(pose, yA: float):
    """:func:`tan_xi_F` without the degeneracy check (optimiser use; q floored, Ax > 0)."""
    det, q = _cross_terms(pose.Ax, pose.Ay, pose.Bx, pose.By, pose.Cx, pose.Cy)
    return (-pose.Ay + yA * det / np.maximum(q, 1e-15)) / np.maximum(pose.Ax, 1e-12)


def tan_xi_F(pose, yA: float):
    """``tan(xi_F) = (IC_y + yA) / IC_x`` (eq. 5.29), finite for parallel links.

    With ``IC_x = k Ax``, ``IC_y = -k Ay`` and ``k = q / det`` (see :func:`instant_centre`):
    ``tan xi_F = -Ay / Ax + yA det / (Ax q)``. ``q > 0`` on the assembly branch, so this is
    regular where ``det -> 0`` (IC at infinity) and tends to ``-Ay / Ax``, the slope of the
    swing arm (and of the parallel strut).

    Raises
    ------
    GeometryError
        if the swing arm is vertical (``Ax = 0``: the IC lies above the contact patch) or the
        torque triangle is flat (``q = 0``).
    """
    det, q = _cross_terms(pose.Ax, pose.Ay, pose.Bx, pose.By, pose.Cx, pose.Cy)
    if isinstance(pose, Sweep):
        bad = (pose.Ax == 0.0) | (q == 0.0)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise GeometryError(
                f"anti-dive line undefined at wheel_travel = {pose.wheel_travel[i]:+.4f} m: "
                f"Ax = {pose.Ax[i]:.5f} m, cross(A-C, B-C) = {q[i]:.3e} m^2",
                float(pose.wheel_travel[i]))
        return (-pose.Ay + yA * det / q) / pose.Ax
    return _tan(pose, yA, det, q)


def _tan(pose, yA, det, q):
    """Scalar :func:`tan_xi_F` from the cross terms."""
    if pose.Ax == 0.0 or q == 0.0:
        raise GeometryError(
            f"anti-dive line undefined at wheel_travel = {pose.wheel_travel:+.4f} m: "
            f"Ax = {pose.Ax:.5f} m, cross(A-C, B-C) = {q:.3e} m^2", pose.wheel_travel)
    return (-pose.Ay + yA * det / q) / pose.Ax


def xi_F(pose, yA: float):
    """Anti-dive angle ``xi_F`` in rad (eq. 5.29; atan as appendix IV, negative if IC in front)."""
    t = tan_xi_F(pose, yA)
    return np.arctan(t) if isinstance(pose, Sweep) else math.atan(t)


def adr(geom: Geometry, wheel_travel: float, BR_front: float = _BR_FRONT, b: float = _B,
        h_g: float = _H_G) -> float:
    """Anti-dive ratio at one wheel travel (eq. 5.28), scalar.

    ``ADR = BR_front tan(xi_F) b / (h_g + wheel_travel)``: the CoG rises with the chassis in
    extension (appendix IV ``yCoG = yCoGs + delta``).
    """
    pose = solve(geom, wheel_travel)
    return adr_from_tan(tan_xi_F(pose, geom.yA), pose.wheel_travel, BR_front, b, h_g)


def adr_from_tan(tan_xi: float, wheel_travel: float, BR_front: float = _BR_FRONT, b: float = _B,
                 h_g: float = _H_G) -> float:
    """eq. 5.28 from an already computed ``tan(xi_F)`` (the FMU has the pose at hand)."""
    h = h_g + wheel_travel
    if h <= 0.0:
        raise GeometryError(f"CoG height h_g + wheel_travel = {h:.4f} m <= 0 at wheel_travel = "
                            f"{wheel_travel:+.4f} m", wheel_travel)
    return BR_front * tan_xi * b / h


class AdrCurve:
    """ADR over the wheel travel (arrays), with the sweep it came from.

    Attributes
    ----------
    wheel_travel, ADR, tan_xi_F, xi_F, IC_x, IC_y : np.ndarray
    sweep : kinematics.Sweep
    """

    def __init__(self, sw: Sweep, ADR, tan_xi, IC_x, IC_y):
        self.sweep = sw
        self.wheel_travel = sw.wheel_travel
        self.ADR = ADR
        self.tan_xi_F = tan_xi
        self.xi_F = np.arctan(tan_xi)
        self.IC_x = IC_x
        self.IC_y = IC_y

    @property
    def spread(self) -> float:
        """``max(ADR) - min(ADR)``, the thesis's objective (eq. 5.53)."""
        return float(self.ADR.max() - self.ADR.min())


def adr_curve(geom: Geometry, BR_front: float = _BR_FRONT, b: float = _B, h_g: float = _H_G,
              travel: float = 0.05, n: int = 501) -> AdrCurve:
    """Vectorised ADR over ``linspace(-travel, travel, n)`` (eq. 5.28, Fig. 5.6 / 5.11)."""
    BR_front = check_finite("BR_front", BR_front)
    b = check_positive("b", b, "m")
    h_g = check_positive("h_g", h_g, "m")
    sw = sweep(geom, travel, n)
    h = h_g + sw.wheel_travel
    if np.any(h <= 0.0):
        raise GeometryError(f"CoG height h_g + wheel_travel <= 0 for travel = {travel} m "
                            f"(h_g = {h_g} m)")
    t = tan_xi_F(sw, geom.yA)
    IC_x, IC_y = instant_centre(sw)
    return AdrCurve(sw, BR_front * t * b / h, t, IC_x, IC_y)


def load_split(tan_xi: float, F_f: float, dN_f: float) -> tuple[float, float, float, float]:
    """Split the front load change between linkage and spring (anti-dive, sec. 5.3).

    Derivation (quasi-static, wheel-carrier inertia neglected). For small motions the wheel
    carrier is pinned to the chassis at the instant centre IC, which lies ``IC_x`` behind and
    ``h_IC = IC_y + yA`` above the contact patch. The forces on the carrier are the ground's
    load change ``dN_f`` (up) and longitudinal force ``F_f`` (forward) at the contact patch, the
    spring's force ``S`` from the chassis (vertical, acting at the wheel centre, i.e. at lever
    ``IC_x`` too: the wheel-centre rate is referred there) and the linkage force through IC.
    Moments about IC (counter-clockwise, x forward, z up; the contact patch is at
    ``(IC_x, -h_IC)`` relative to IC)::

        IC_x dN_f + h_IC F_f + IC_x S = 0   =>   -S = dN_f + F_f tan(xi_F)

    so the spring carries ``dN_spring = -S = dN_f - dN_link`` and the linkage carries
    ``dN_link = -F_f tan(xi_F)`` (braking, F_f < 0: anti-dive, > 0; traction: anti-lift).
    With ``F_f = BR_front m a`` and ``dN_f = -m a h_g / b`` this is ``dN_link = ADR dN_f`` with
    ADR of eq. 5.28. Into the quarter car (docs/architecture.md): the chassis is pushed down by
    the spring share, ``F_v = -dN_spring``, the wheel by the linkage share, ``F_u = -dN_link``.

    Parameters
    ----------
    tan_xi : tan(xi_F), from :func:`tan_xi_F`
    F_f : front longitudinal tyre force, N (positive forward)
    dN_f : change of the front normal load from its static value, N (positive = more load)

    Returns
    -------
    (dN_link, dN_spring, F_v, F_u) : floats, N
    """
    dN_link = -F_f * tan_xi
    dN_spring = dN_f - dN_link
    return dN_link, dN_spring, -dN_spring, -dN_link
