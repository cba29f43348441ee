"""Rigid longitudinal vehicle model (thesis sec. 5.1, eq. 5.1-5.12), inverse and forward.

Frame (architecture): origin at the front contact patch, x forward; the CoG lies ``x_g`` behind
the front contact patch and ``h_g`` above ground, so at standstill ``N_r = m g x_g / b``.
Torques ``T_f``, ``T_r`` are positive tractive, negative braking. Incline ``psi`` positive uphill.

Two directions of use:

* :func:`inverse` - the thesis's use (Table 5.3): given speed, acceleration and incline, return
  normal loads, total tractive force (eq. 5.10), torque (eq. 5.11) and power per wheel.
* the forward model - given wheel torques, return the acceleration (:func:`acceleration`) and
  propagate speed and position *exactly* over a step with held inputs (:func:`propagate`).

Forward model
-------------
Summing eq. 5.9 with ``N_f + N_r = m g cos(psi) - F_L`` gives, while rolling (v > 0),

    m dv/dt = (T_f + T_r)/r_t - m g (C_R cos(psi) + sin(psi)) - 1/2 rho A (C_D - C_R C_L) v^2

i.e. ``dv/dt = a0 - k v^2`` with ``k = rho A (C_D - C_R C_L) / (2 m)`` (k >= 0 is enforced).
This Riccati equation has a closed-form solution for held inputs, used by :func:`propagate`.

At standstill (v = 0) brake torques and rolling resistance are *holding* forces: they resist up
to their capacity ``|T|/r_t`` and ``C_R N`` but never push the vehicle backwards. The vehicle
moves off only when the tractive force exceeds gravity plus these capacities, which is exactly
``a0 > 0``. The model moves forward only (architecture): if gravity would roll the vehicle back
on an incline, it is held (reverse motion is outside the thesis's model).

All scalar functions use ``math`` and plain floats: the RigidLongitudinal FMU calls them every
co-simulation step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping, NamedTuple

from .errors import ParameterError, check_finite, check_positive

__all__ = [
    "VehicleParams",
    "InverseResult",
    "LongitudinalOutputs",
    "drag",
    "lift",
    "normal_loads",
    "static_loads",
    "inverse",
    "riccati_coefficients",
    "acceleration",
    "propagate",
    "time_to_stop",
    "outputs",
]

# Argument of tanh/tan below which the log1p forms are used (better precision for small k*t).
_U_SMALL = 20.0


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of the rigid vehicle model (Table 5.1), SI units.

    Attributes
    ----------
    m : vehicle mass with wheels, kg
    g : gravitational acceleration, m/s^2
    A : frontal area, m^2
    C_D, C_L : drag and lift coefficients (-)
    C_R : rolling resistance coefficient (-)
    rho : air density, kg/m^3
    r_t : tyre rolling radius, m
    x_g : horizontal distance front contact patch -> CoG, m (0 < x_g < b)
    h_g : CoG height above ground, m
    b : wheelbase, m
    x_p, h_p : centre of pressure, measured like x_g, h_g (thesis: = CoG), m
    """

    m: float
    g: float
    A: float
    C_D: float
    C_L: float
    C_R: float
    rho: float
    r_t: float
    x_g: float
    h_g: float
    b: float
    x_p: float
    h_p: float

    def __post_init__(self):
        units = {"m": "kg", "g": "m/s2", "A": "m2", "rho": "kg/m3", "r_t": "m", "x_g": "m",
                 "h_g": "m", "b": "m", "x_p": "m", "h_p": "m"}
        def unit(name):
            return units.get(name, "")

        for name in ("m", "g", "b", "r_t", "h_g"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), unit(name)))
        for name in ("A", "C_D", "C_R", "rho"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), unit(name),
                                                          allow_zero=True))
        for name in ("C_L", "x_g", "x_p", "h_p"):
            object.__setattr__(self, name, check_finite(name, getattr(self, name), unit(name)))
        if not 0.0 < self.x_g < self.b:
            raise ParameterError("x_g", self.x_g, "must lie strictly between 0 and the wheelbase "
                                 f"b = {self.b:g} m", "m")
        if self.C_R * self.C_L > self.C_D:
            # k < 0 would mean the air pushes the vehicle forward harder the faster it goes.
            raise ParameterError("C_L", self.C_L, f"must satisfy C_R*C_L <= C_D = {self.C_D:g} "
                                 "(net aerodynamic force must oppose motion)")
        # the input-free terms of riccati_coefficients (outside the fields: not compared,
        # not parameters), computed once instead of twice per co-simulation step
        object.__setattr__(self, "_r_t_m", self.r_t * self.m)
        object.__setattr__(self, "_k", self.rho * self.A * (self.C_D - self.C_R * self.C_L)
                           / (2.0 * self.m))

    @classmethod
    def from_mapping(cls, p: Mapping[str, float]) -> "VehicleParams":
        """Build from any mapping (e.g. ``parameter_set('baseline')``); extra keys are ignored."""
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in p]
        if missing:
            raise ParameterError(missing[0], None, "is missing from the parameter mapping")
        return cls(**{n: p[n] for n in names})


class InverseResult(NamedTuple):
    """Output of :func:`inverse` (Table 5.3 columns and intermediate terms), SI units."""

    N_f: float
    N_r: float
    dN: float
    F_D: float
    F_L: float
    R_f: float
    R_r: float
    F_tot: float
    T_tot: float
    T_f: float
    T_r: float
    P_f: float
    P_r: float


class LongitudinalOutputs(NamedTuple):
    """Outputs of the forward model at one instant (the RigidLongitudinal FMU's outputs)."""

    a: float
    N_f: float
    N_r: float
    dN: float
    dN_f: float
    F_D: float
    F_L: float
    F_f: float
    F_r: float
    R_f: float
    R_r: float
    P_f: float
    P_r: float
    mu_f: float
    mu_r: float


def drag(v: float, veh: VehicleParams) -> float:
    """Aerodynamic drag force F_D = 1/2 rho v^2 A C_D (eq. 5.1), N."""
    return 0.5 * veh.rho * v * v * veh.A * veh.C_D


def lift(v: float, veh: VehicleParams) -> float:
    """Aerodynamic lift force F_L = 1/2 rho v^2 A C_L (eq. 5.2), N."""
    return 0.5 * veh.rho * v * v * veh.A * veh.C_L


def normal_loads(a: float, v: float, psi: float, veh: VehicleParams) -> tuple[float, float]:
    """Front and rear normal loads (eq. 5.8 and 5.6), N.

    Parameters
    ----------
    a : longitudinal acceleration, m/s^2 (negative when braking)
    v : speed, m/s (sets drag and lift)
    psi : road incline, rad (positive uphill)
    """
    return _normal_loads(a, psi, drag(v, veh), lift(v, veh), veh)


def _normal_loads(a: float, psi: float, F_D: float, F_L: float,
                  veh: VehicleParams) -> tuple[float, float]:
    """:func:`normal_loads` from the aerodynamic forces at hand (:func:`outputs` has them)."""
    mg = veh.m * veh.g
    c, s = math.cos(psi), math.sin(psi)
    dN = veh.m * a * veh.h_g / veh.b
    N_r = (mg * (veh.h_g * s + veh.x_g * c) + F_D * veh.h_p - F_L * veh.x_p) / veh.b + dN
    N_f = (mg * ((veh.b - veh.x_g) * c - veh.h_g * s) - F_D * veh.h_p
           - F_L * (veh.b - veh.x_p)) / veh.b - dN
    return N_f, N_r


def static_loads(veh: VehicleParams) -> tuple[float, float]:
    """Static flat-road loads (N_f0, N_r0) = (m g (b - x_g)/b, m g x_g/b), N."""
    return normal_loads(0.0, 0.0, 0.0, veh)


def inverse(v: float, a: float, psi: float, veh: VehicleParams,
            front_share: float) -> InverseResult:
    """Inverse rigid vehicle model: loads, force, torque and power for a prescribed motion.

    Eq. 5.6/5.8 for the loads, eq. 5.10 for ``F_tot = C_R (N_r + N_f) + m g sin(psi) + m a + F_D``,
    eq. 5.11 for ``T_tot = F_tot r_t``. The torque is split ``front_share`` to the front wheel;
    power per wheel is ``P = F v`` (Table 5.3).

    Parameters
    ----------
    v : speed, m/s (>= 0)
    a : acceleration, m/s^2
    psi : incline, rad
    veh : vehicle parameters
    front_share : fraction of the total torque on the front wheel, in [0, 1]
    """
    v = check_positive("v", v, "m/s", allow_zero=True)
    a = check_finite("a", a, "m/s2")
    psi = check_finite("psi", psi, "rad")
    front_share = check_finite("front_share", front_share)
    if not 0.0 <= front_share <= 1.0:
        raise ParameterError("front_share", front_share, "must lie in [0, 1]")
    N_f, N_r = normal_loads(a, v, psi, veh)
    F_D = drag(v, veh)
    F_L = lift(v, veh)
    R_f, R_r = veh.C_R * N_f, veh.C_R * N_r
    F_tot = R_f + R_r + veh.m * veh.g * math.sin(psi) + veh.m * a + F_D
    T_tot = F_tot * veh.r_t
    T_f = front_share * T_tot
    T_r = T_tot - T_f
    return InverseResult(N_f=N_f, N_r=N_r, dN=veh.m * a * veh.h_g / veh.b, F_D=F_D, F_L=F_L,
                         R_f=R_f, R_r=R_r, F_tot=F_tot, T_tot=T_tot, T_f=T_f, T_r=T_r,
                         P_f=T_f / veh.r_t * v, P_r=T_r / veh.r_t * v)


def riccati_coefficients(T_f: float, T_r: float, psi: float,
                         veh: VehicleParams) -> tuple[float, float]:
    """``(a0, k)`` of the rolling equation of motion ``dv/dt = a0 - k v^2`` (module docstring)."""
    # veh._r_t_m = r_t m, veh._k = rho A (C_D - C_R C_L) / (2 m) (VehicleParams.__post_init__)
    a0 = (T_f + T_r) / veh._r_t_m - veh.g * (veh.C_R * math.cos(psi) + math.sin(psi))
    return a0, veh._k


def acceleration(v: float, T_f: float, T_r: float, psi: float, veh: VehicleParams) -> float:
    """Forward model: acceleration for speed ``v`` (>= 0) and wheel torques, m/s^2.

    While rolling ``a = a0 - k v^2``; at standstill the vehicle is held (a = 0) unless the
    tractive force beats gravity and the holding capacities of brakes and rolling resistance.
    """
    a0, k = riccati_coefficients(T_f, T_r, psi, veh)
    if v > 0.0:
        return a0 - k * v * v
    if v < 0.0:
        raise ParameterError("v", v, "must be >= 0 (the model moves forward only)", "m/s")
    return a0 if a0 > 0.0 else 0.0


def time_to_stop(v: float, T_f: float, T_r: float, psi: float, veh: VehicleParams) -> float:
    """Time until the vehicle stops with held inputs, s (``math.inf`` if it never stops)."""
    a0, k = riccati_coefficients(T_f, T_r, psi, veh)
    if v <= 0.0:
        return 0.0
    if a0 >= 0.0:
        return math.inf
    if k == 0.0:
        return v / -a0
    c = math.sqrt(-a0 / k)
    return math.atan(v / c) / math.sqrt(-a0 * k)


def propagate(x: float, v: float, T_f: float, T_r: float, psi: float, dt: float,
              veh: VehicleParams) -> tuple[float, float]:
    """Exact position and speed after ``dt`` with torques and incline held constant.

    Closed-form solution of ``dv/dt = a0 - k v^2`` (module docstring). With ``r = v/c``:

    * a0 > 0: ``c = sqrt(a0/k)``, ``w = sqrt(a0 k)``, ``u = w t``:
      ``v(t) = c (v + c tanh u) / (c + v tanh u)``, ``x(t) = ln(cosh u + r sinh u) / k``
      (covers v below and above the terminal speed c);
    * a0 < 0: ``c = sqrt(-a0/k)``: ``v(t) = c (v - c tan u) / (c + v tan u)``,
      ``x(t) = ln(cos u + r sin u) / k`` until ``u = atan(r)`` where v = 0; then held;
    * a0 = 0: ``v(t) = v / (1 + k v t)``, ``x(t) = ln(1 + k v t) / k``;
    * k = 0: constant acceleration.

    Logarithms use ``log1p`` forms so small ``k t`` keeps full precision. The result does not
    depend on how an interval is split into steps (it is the exact flow of the ODE).

    Parameters
    ----------
    x, v : position (m) and speed (m/s, >= 0) at the start of the step
    T_f, T_r : wheel torques held over the step, N.m
    psi : incline held over the step, rad
    dt : step, s (>= 0)

    Returns
    -------
    (x_new, v_new)
    """
    if v < 0.0:
        raise ParameterError("v", v, "must be >= 0 (the model moves forward only)", "m/s")
    if not dt >= 0.0:
        raise ParameterError("dt", dt, "must be >= 0", "s")
    a0, k = riccati_coefficients(T_f, T_r, psi, veh)
    if v == 0.0 and a0 <= 0.0:
        return x, 0.0  # held at standstill
    if k == 0.0:
        if a0 < 0.0:
            t_stop = v / -a0
            if dt >= t_stop:
                return x + 0.5 * v * t_stop, 0.0
        return x + v * dt + 0.5 * a0 * dt * dt, v + a0 * dt
    if a0 > 0.0:
        c = math.sqrt(a0 / k)
        u = math.sqrt(a0 * k) * dt
        r = v / c
        th = math.tanh(u)
        v_new = c * (v + c * th) / (c + v * th)
        if u < _U_SMALL:
            sh = math.sinh(u)
            sh2 = math.sinh(0.5 * u)
            dx = math.log1p(2.0 * sh2 * sh2 + r * sh) / k
        else:  # cosh u + r sinh u = e^u ((1 + r) + (1 - r) e^{-2u}) / 2, no overflow
            dx = (u + math.log(0.5 * ((1.0 + r) + (1.0 - r) * math.exp(-2.0 * u)))) / k
        return x + dx, v_new
    if a0 < 0.0:
        c = math.sqrt(-a0 / k)
        w = math.sqrt(-a0 * k)
        r = v / c
        u_stop = math.atan(r)
        u = w * dt
        if u >= u_stop:  # stops inside the step: cos + r sin = sqrt(1 + r^2) at u_stop
            return x + 0.5 * math.log1p(r * r) / k, 0.0
        ta = math.tan(u)
        v_new = c * (v - c * ta) / (c + v * ta)
        s2 = math.sin(0.5 * u)
        dx = math.log1p(-2.0 * s2 * s2 + r * math.sin(u)) / k
        return x + dx, (v_new if v_new > 0.0 else 0.0)
    # a0 == 0, k > 0
    return x + math.log1p(k * v * dt) / k, v / (1.0 + k * v * dt)


def _ratio(F: float, N: float) -> float:
    """Adhesion utilisation F/N; a lifted wheel (N <= 0) reports +-inf if it carries force."""
    if N > 0.0:
        return F / N
    if F == 0.0:
        return 0.0
    return math.copysign(math.inf, F)


def outputs(x: float, v: float, T_f: float, T_r: float, psi: float,
            veh: VehicleParams) -> LongitudinalOutputs:
    """All forward-model outputs at one instant (RigidLongitudinal FMU outputs).

    ``F_f``, ``F_r`` are the actual longitudinal tyre forces: ``T/r_t`` while rolling; at
    standstill, the holding force. When held, the force needed to keep the vehicle still is
    shared by the brakes and rolling resistance in proportion to their capacities (static
    friction is indeterminate; the proportional rule is a choice that keeps every force within
    its capacity). ``x`` is accepted for a uniform signature; the flat-road model does not use it.

    Returns
    -------
    LongitudinalOutputs
        a, N_f, N_r (eq. 5.8/5.6), dN = m a h_g / b (eq. 5.12), dN_f = N_f - N_f0,
        F_D, F_L, F_f, F_r, R_f, R_r, P_f, P_r = T v / r_t, mu_f = F_f/N_f, mu_r = F_r/N_r.
    """
    a = acceleration(v, T_f, T_r, psi, veh)
    F_D = drag(v, veh)
    F_L = lift(v, veh)
    N_f, N_r = _normal_loads(a, psi, F_D, F_L, veh)
    r_t = veh.r_t
    if v > 0.0 or a > 0.0:
        F_f, F_r = T_f / r_t, T_r / r_t
        R_f, R_r = veh.C_R * N_f, veh.C_R * N_r
    else:
        # Held. Tractive torques act fully, brakes and rolling resistance share the hold.
        drive_f = T_f / r_t if T_f > 0.0 else 0.0
        drive_r = T_r / r_t if T_r > 0.0 else 0.0
        B_f = -T_f / r_t if T_f < 0.0 else 0.0
        B_r = -T_r / r_t if T_r < 0.0 else 0.0
        Rc_f = veh.C_R * N_f if N_f > 0.0 else 0.0
        Rc_r = veh.C_R * N_r if N_r > 0.0 else 0.0
        F_act = drive_f + drive_r - veh.m * veh.g * math.sin(psi)  # force that would move it
        cap = B_f + B_r + Rc_f + Rc_r
        s = F_act / cap if cap > 0.0 else 0.0
        if s < -1.0:  # would roll backwards: outside the forward-only model, forces saturate
            s = -1.0
        F_f = drive_f - s * B_f
        F_r = drive_r - s * B_r
        R_f, R_r = s * Rc_f, s * Rc_r
    N_f0 = veh.m * veh.g * (veh.b - veh.x_g) / veh.b
    # positional: this runs every co-simulation step (field order as in LongitudinalOutputs)
    return LongitudinalOutputs(a, N_f, N_r, veh.m * a * veh.h_g / veh.b, N_f - N_f0, F_D,
                               F_L, F_f, F_r, R_f, R_r, T_f * v / r_t, T_r * v / r_t,
                               _ratio(F_f, N_f), _ratio(F_r, N_r))
