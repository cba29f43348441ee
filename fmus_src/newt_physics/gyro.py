"""Roll balance of Newt by a control-moment gyroscope: the stand-in for the Simulink gyro model.

The thesis leaves roll out (sec. 6.1: a primitive joint holds the ADAMS model upright; sec. 10.1:
"roll motion need to be implemented ... the balancing algorithms developed in the gyroscopic
Simulink model may be implemented ... by utilizing coupled simulations"). This module is the
smallest physical model that fills that slot until the Simulink FMU arrives (ssp/gyro_slot.md).

Model (body frame x forward, y left, z up, right-handed, as the thesis's global frame)
--------------------------------------------------------------------------------------
* The vehicle is an inverted pendulum rolling about the line through both tyre contact points
  (thin-tyre approximation: tyre crown radius ignored). Roll ``phi`` is positive about +x, i.e.
  leaning to the right (starboard). Mass ``m`` and CoG height ``h_g`` from Tables 4.1/4.2/5.1;
  roll inertia about the contact line ``I_x = m (h_g**2 + k_x**2)`` with an assumed radius of
  gyration ``k_x`` about the CoG (see ``GYRO``).
* One single-gimbal control-moment gyroscope (the 25 kg "gyro unit" of Table 4.1): flywheel spin
  momentum ``H = I_s * Omega_s`` along +z at gimbal angle ``delta = 0``; the gimbal axis is the
  body's lateral axis y, so ``H_vec = H (sin delta, 0, cos delta)``. Because the gimbal axis is
  the pitch axis, the body's pitch rate ``theta_dot`` adds to the gimbal rate.
* Equations (reaction of the rotor on the body = -dH/dt; gimbal inertia ``I_g``)::

      I_x phi_dd   = m g h sin(phi) - H cos(delta) (delta_dot + theta_dot) + M_dist
                     - h cos(phi) F_lat
      I_g delta_dd = T_m + H cos(delta) phi_dot

  ``M_roll = -H cos(delta) (delta_dot + theta_dot)`` is the precession torque on the body's roll
  axis; the motor torque ``T_m`` reacts on the body as a pitch moment ``M_pitch = -T_m`` (front
  load change ``dN_f_gyro = M_pitch / b``, positive = more front load); the yaw moment
  ``M_yaw = H sin(delta) (delta_dot + theta_dot)`` goes to the tyres' side forces.
* Front-end coupling (one-way, from the quarter car): the CoG rises with the front sprung
  displacement for a body pitching about the rear contact point, ``h = h_g + y_v (b - x_g) / b``,
  and the pitch rate (positive about +y = nose down) is ``theta_dot = -z_v / b``. Speed ``v`` and
  acceleration ``a`` are offered by the slot (a Simulink controller may schedule on them) but do
  not enter this straight-line roll model: a longitudinal force has no moment about the contact
  line.
* Control: the gimbal motor is a rate servo of bandwidth ``omega_srv`` that also cancels the
  gyroscopic reaction on the gimbal (usual CMG practice)::

      u   = (K_p phi + K_d phi_dot) / H + K_c delta        (commanded gimbal rate; 0 if disabled)
      T_m = I_g omega_srv (u - delta_dot) - H cos(delta) phi_dot

  PD on roll plus a gimbal-centring term. With an ideal servo the linearised characteristic
  polynomial is ``I_x s^3 + (K_d - I_x K_c) s^2 + (K_p - m g h) s + K_c m g h``: the constant
  term shows that ``K_c`` must be *positive* (the gimbal is re-centred through a small lean, a CMG
  cannot hold a steady torque), and ``K_p > m g h``. ``design_gains`` places the three roots at a
  roll pair (``omega_n``, ``zeta``) and a slow gimbal-return root ``a_c``. After a disturbance
  impulse everything returns to zero; a *steady* disturbance moment M is carried by a lean
  ``phi = -M / (m g h)`` with a constant gimbal offset (bounded, no wind-up).

Integration: inputs are held over a communication step (zero-order hold, the co-simulation
convention) and the ODE is integrated with an embedded Dormand-Prince 5(4) pair with adaptive
internal steps (``rtol`` 1e-9 by default), landing exactly on the step end. So the result for held
inputs does not depend on the communication step size beyond the tolerance (tested).
Scalar hot path in plain ``math``; numpy only for the linearisation.

Validity: ``|phi| < phi_max`` (capsized otherwise) and ``|delta| < delta_max`` (the precession
torque ~ cos(delta) vanishes near 90 deg); leaving either raises :class:`BalanceError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, NamedTuple

import numpy as np

from .errors import ParameterError, check_finite, check_positive, check_range
from .parameters import VEHICLE, Parameter

__all__ = [
    "GYRO",
    "ANGLE_LIMITS",
    "BalanceError",
    "GyroParameters",
    "GyroState",
    "GyroInputs",
    "GyroOutputs",
    "gyro_parameters",
    "design_gains",
    "derivatives",
    "advance",
    "Pulse",
    "advance_interval",
    "outputs",
    "linearise",
    "closed_loop_eigenvalues",
    "ideal_servo_eigenvalues",
    "energy",
    "simulate",
]

_DEG = math.pi / 180.0
_RPM = 2.0 * math.pi / 60.0


def _p(name, value, unit, description, source, display=""):
    return Parameter(name, float(value), unit, description, source, display)


# Gyro-unit and roll parameters. The thesis gives only the unit's mass (Table 4.1) and its
# position "in the rear of the cockpit as low as possible" (sec. 3.1); everything else is a
# documented assumption of the stand-in, to be replaced by the Simulink model's own values.
GYRO = {
    p.name: p
    for p in [
        _p("m_gyro", 25.0, "kg", "gyro unit mass (included in m)", "Table 4.1"),
        _p("k_x", 0.45, "m", "roll radius of gyration of the vehicle about its CoG",
           "assumption: uniform box of frontal area A = 1.169 m2 (Table 5.1), 0.85 m wide, gives "
           "0.47 m; occupants, batteries and gyro sit near the centre line, so a little less"),
        _p("m_s", 15.0, "kg", "flywheel mass (share of the 25 kg unit)", "assumption"),
        _p("r_s", 0.20, "m", "flywheel radius (solid disc, I_s = m_s r_s^2 / 2)",
           "assumption: fits under the rear seat (sec. 3.1)", "mm"),
        _p("Omega_s", 6000.0 * _RPM, "rad/s", "flywheel spin speed", "assumption (6000 rpm)",
           "rpm"),
        _p("I_g", 0.25, "kg.m2", "inertia of flywheel + gimbal frame about the gimbal axis",
           "assumption: flywheel diametral m_s r_s^2/4 = 0.15 plus frame and motor 0.10"),
        _p("omega_srv", 50.0, "rad/s", "gimbal rate servo bandwidth", "assumption"),
        _p("omega_n", 4.0, "rad/s", "design natural frequency of the balanced roll pair",
           "assumption (0.64 Hz, well below the 2 Hz heave mode of Table 5.10)"),
        _p("zeta", 0.7, "1", "design damping ratio of the balanced roll pair", "assumption"),
        _p("a_c", 0.5, "1/s", "design rate of gimbal return (slow real root)", "assumption"),
        _p("phi_max", 45.0 * _DEG, "rad", "roll angle beyond which the vehicle counts as capsized",
           "assumption", "deg"),
        _p("delta_max", 80.0 * _DEG, "rad", "gimbal angle limit (precession torque ~ cos delta)",
           "assumption", "deg"),
    ]
}


#: Admissible range of ``phi_max`` and ``delta_max`` (rad): > 0 and short of 90 deg.
ANGLE_LIMITS = (1e-3, 0.5 * math.pi - 1e-3)


class BalanceError(ValueError):
    """The vehicle capsized or the gimbal left its working range; names the variable and time."""


class GyroState(NamedTuple):
    """Roll and gimbal state (rad, rad/s)."""

    phi: float = 0.0
    phi_dot: float = 0.0
    delta: float = 0.0
    delta_dot: float = 0.0


class GyroInputs(NamedTuple):
    """Inputs held over a communication step (SI; see the module docstring for signs)."""

    y_v: float = 0.0       # front sprung displacement from static equilibrium, m, up
    z_v: float = 0.0       # front sprung velocity, m/s, up
    M_dist: float = 0.0    # disturbance roll moment about +x, N.m
    F_lat: float = 0.0     # lateral disturbance force at CoG height, N, positive to the left (+y)
    enable: bool = True    # balancing controller on


class GyroOutputs(NamedTuple):
    phi: float
    phi_dot: float
    delta: float
    delta_dot: float
    M_roll: float      # gyro precession torque on the body, about +x, N.m
    T_gimbal: float    # gimbal motor torque on the gimbal, N.m
    M_pitch: float     # gyro reaction on the body about +y (nose down), N.m
    M_yaw: float       # gyro reaction on the body about +z, N.m
    dN_f_gyro: float   # front normal load change from M_pitch, N
    mode: int          # 0 = disabled (gimbal held), 1 = balancing


@dataclass(frozen=True)
class GyroParameters:
    """Validated parameters of the roll/CMG model (SI). Build with :func:`gyro_parameters`."""

    m: float
    g: float
    h_g: float
    b: float
    x_g: float
    I_x: float
    H: float
    I_g: float
    omega_srv: float
    K_p: float
    K_d: float
    K_c: float
    phi_max: float
    delta_max: float

    @property
    def mgh(self) -> float:
        return self.m * self.g * self.h_g


def _square(x: float) -> float:
    """``x ** 2``, inf where it overflows (Python's float ** raises OverflowError there; the
    caller's finiteness check then names the parameter)."""
    try:
        return x ** 2
    except OverflowError:
        return math.inf


def design_gains(I_x: float, mgh: float, H: float, omega_n: float, zeta: float,
                 a_c: float) -> tuple[float, float, float]:
    """Gains ``(K_p, K_d, K_c)`` placing the ideal-servo roots at ``-a_c`` and the pair
    ``omega_n``, ``zeta``.

    Matches ``I_x s^3 + (K_d - I_x K_c) s^2 + (K_p - mgh) s + K_c mgh`` with
    ``I_x (s + a_c)(s^2 + 2 zeta omega_n s + omega_n^2)``. ``H`` does not enter (u is scaled by
    1/H).
    """
    K_c = a_c * _square(omega_n) * I_x / mgh
    K_p = mgh + I_x * (_square(omega_n) + 2.0 * zeta * omega_n * a_c)
    K_d = I_x * (2.0 * zeta * omega_n + a_c + K_c)
    return K_p, K_d, K_c


def gyro_parameters(values: Mapping[str, float] | None = None,
                    **overrides: float) -> GyroParameters:
    """Build :class:`GyroParameters` from ``VEHICLE`` + ``GYRO`` defaults, ``values`` and overrides.

    Any table name (``m``, ``h_g``, ``k_x``, ``Omega_s``, ``omega_n``...) may be given; so may the
    derived ``I_x``, ``H``, ``K_p``, ``K_d``, ``K_c``, which then replace the computed value.
    Raises :class:`ParameterError` naming the first invalid parameter.
    """
    known = {n: p.value for n, p in {**VEHICLE, **GYRO}.items()}
    derived = ("I_x", "H", "K_p", "K_d", "K_c")
    given = dict(values or {})
    given.update(overrides)
    for k in given:
        if k not in known and k not in derived:
            raise ParameterError(k, given[k], "unknown gyro-model parameter; known: "
                                 + ", ".join(sorted([*known, *derived])))
    v = {**known, **{k: check_finite(k, x) for k, x in given.items()}}
    m = check_positive("m", v["m"], "kg")
    g = check_positive("g", v["g"], "m/s2", allow_zero=True)
    h_g = check_positive("h_g", v["h_g"], "m")
    b = check_positive("b", v["b"], "m")
    x_g = check_range("x_g", v["x_g"], 0.0, b, "m")
    k_x = check_positive("k_x", v["k_x"], "m", allow_zero=True)
    I_x = check_positive("I_x", v.get("I_x", m * (_square(h_g) + _square(k_x))), "kg.m2")
    m_s = check_positive("m_s", v["m_s"], "kg")
    I_s = 0.5 * m_s * _square(check_positive("r_s", v["r_s"], "m"))
    H = check_positive("H", v.get("H", I_s * check_finite("Omega_s", v["Omega_s"], "rad/s")),
                       "N.m.s", allow_zero=True)
    I_g = check_positive("I_g", v["I_g"], "kg.m2")
    omega_srv = check_positive("omega_srv", v["omega_srv"], "rad/s", allow_zero=True)
    phi_max = check_range("phi_max", v["phi_max"], *ANGLE_LIMITS, "rad")
    delta_max = check_range("delta_max", v["delta_max"], *ANGLE_LIMITS, "rad")
    if all(k in v for k in ("K_p", "K_d", "K_c")):
        K_p, K_d, K_c = v["K_p"], v["K_d"], v["K_c"]
    else:
        if any(k in v for k in ("K_p", "K_d", "K_c")):
            missing = [k for k in ("K_p", "K_d", "K_c") if k not in v]
            raise ParameterError(missing[0], None, "give all of K_p, K_d, K_c or none "
                                 "(then they follow from omega_n, zeta, a_c)")
        mgh = m * g * h_g
        if not mgh > 0.0:  # the design divides by the gravity moment
            raise ParameterError("g", g, "must be > 0 when the gains are designed (K_c = a_c "
                                 "omega_n^2 I_x / (m g h_g))", "m/s2")
        K_p, K_d, K_c = design_gains(
            I_x, mgh, H,
            check_positive("omega_n", v["omega_n"], "rad/s"),
            check_positive("zeta", v["zeta"], "1"),
            check_positive("a_c", v["a_c"], "1/s", allow_zero=True))
        for name, K, unit in (("K_p", K_p, "N.m"), ("K_d", K_d, "N.m.s"), ("K_c", K_c, "1/s")):
            if not math.isfinite(K):  # e.g. a subnormal g or h_g: m g h_g ~ 1e-321 N.m
                raise ParameterError(name, K, f"must be finite; designed from m g h_g = {mgh:g} "
                                     f"N.m and I_x = {I_x:g} kg.m2 (a parameter is too small or "
                                     "too large)", unit)
    if H == 0.0 and (K_p or K_d):
        raise ParameterError("H", H, "must be > 0 when the roll gains K_p, K_d are non-zero",
                             "N.m.s")
    return GyroParameters(m=m, g=g, h_g=h_g, b=b, x_g=x_g, I_x=I_x, H=H, I_g=I_g,
                          omega_srv=omega_srv, K_p=K_p, K_d=K_d, K_c=K_c,
                          phi_max=phi_max, delta_max=delta_max)


def _model(u: GyroInputs, p: GyroParameters):
    """The equations for inputs ``u`` held: returns ``(f, gimbal_torque, theta_dot)``.

    ``f(phi, phi_dot, delta, delta_dot)`` is the state derivative and
    ``gimbal_torque(phi, phi_dot, delta, delta_dot, cos_delta)`` the motor torque T_m. The
    constants are folded once per step so that the integrator's inner loop is plain float math.
    """
    h = p.h_g + u.y_v * (p.b - p.x_g) / p.b        # CoG height (pitch about the rear contact)
    theta_dot = -u.z_v / p.b                        # body pitch rate about +y (nose down)
    H, I_x, I_g = p.H, p.I_x, p.I_g
    mgh = p.m * p.g * h
    F_h = h * u.F_lat
    M_d = u.M_dist
    if u.enable and H > 0.0:
        kp, kd, kc = p.K_p / H, p.K_d / H, p.K_c
    else:
        kp = kd = kc = 0.0                          # disabled: the servo holds the gimbal rate at 0
    srv = I_g * p.omega_srv

    def gimbal_torque(phi, phi_dot, delta, delta_dot, cd):
        if srv == 0.0:
            return 0.0                              # free gimbal (no motor)
        u_cmd = kp * phi + kd * phi_dot + kc * delta
        return srv * (u_cmd - delta_dot) - H * cd * phi_dot

    def f(phi, phi_dot, delta, delta_dot):
        cd = math.cos(delta)
        M_roll = -H * cd * (delta_dot + theta_dot)
        phi_dd = (mgh * math.sin(phi) + M_roll + M_d - F_h * math.cos(phi)) / I_x
        delta_dd = (gimbal_torque(phi, phi_dot, delta, delta_dot, cd) + H * cd * phi_dot) / I_g
        return phi_dot, phi_dd, delta_dot, delta_dd

    return f, gimbal_torque, theta_dot


def derivatives(x: GyroState, u: GyroInputs,
                p: GyroParameters) -> tuple[float, float, float, float]:
    """Time derivative of the state ``(phi_dot, phi_dd, delta_dot, delta_dd)`` for held inputs."""
    return _model(u, p)[0](*x)


def outputs(x: GyroState, u: GyroInputs, p: GyroParameters) -> GyroOutputs:
    """Outputs at state ``x`` with inputs ``u`` (direct feedthrough of z_v and enable)."""
    phi, phi_dot, delta, delta_dot = x
    _, gimbal_torque, theta_dot = _model(u, p)
    cd = math.cos(delta)
    T_m = gimbal_torque(phi, phi_dot, delta, delta_dot, cd)
    rate = delta_dot + theta_dot
    M_pitch = -T_m
    return GyroOutputs(phi, phi_dot, delta, delta_dot,
                       M_roll=-p.H * cd * rate, T_gimbal=T_m, M_pitch=M_pitch,
                       M_yaw=p.H * math.sin(delta) * rate, dN_f_gyro=M_pitch / p.b,
                       mode=1 if u.enable else 0)


def energy(x: GyroState, p: GyroParameters) -> float:
    """Mechanical energy ``I_x phi_dot^2/2 + I_g delta_dot^2/2 + m g h_g cos(phi)`` (J).

    Conserved when the motor torque is zero (``omega_srv = 0``, no gains), inputs are zero:
    gyroscopic torques do no work.
    """
    return (0.5 * p.I_x * x.phi_dot ** 2 + 0.5 * p.I_g * x.delta_dot ** 2
            + p.m * p.g * p.h_g * math.cos(x.phi))


# Dormand-Prince 5(4) tableau (FSAL): a_ij, 5th-order weights b (= last row), error weights e.
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
_E1 = 35 / 384 - 5179 / 57600
_E3 = 500 / 1113 - 7571 / 16695
_E4 = 125 / 192 - 393 / 640
_E5 = -2187 / 6784 + 92097 / 339200
_E6 = 11 / 84 - 187 / 2100
_E7 = -1 / 40

_MAX_SUBSTEPS = 100000


def check_limits(x: GyroState, p: GyroParameters, t: float | None = None) -> None:
    """Raise :class:`BalanceError` if the vehicle capsized or the gimbal left its range."""
    at = f" at t = {t:.4f} s" if t is not None else ""
    if not (abs(x.phi) < p.phi_max):
        raise BalanceError(f"vehicle capsized{at}: roll angle phi = {x.phi:.4g} rad "
                           f"({x.phi / _DEG:.1f} deg) beyond phi_max = {p.phi_max / _DEG:.1f} deg")
    if not (abs(x.delta) < p.delta_max):
        raise BalanceError(f"gimbal out of range{at}: delta = {x.delta:.4g} rad "
                           f"({x.delta / _DEG:.1f} deg) beyond delta_max = "
                           f"{p.delta_max / _DEG:.1f} deg")


def advance(x: GyroState, u: GyroInputs, dt: float, p: GyroParameters, rtol: float = 1e-9,
            atol: float = 1e-12, h0: float | None = None) -> tuple[GyroState, float]:
    """Integrate over ``dt`` with inputs ``u`` held; return ``(new_state, next_internal_step)``.

    Adaptive Dormand-Prince 5(4) (error per component ``atol + rtol |y|``), landing exactly on
    ``dt``; ``h0`` (the previous call's returned step) is the first trial step. Raises
    :class:`BalanceError` if a limit is left, :class:`ParameterError` if ``dt`` < 0.
    """
    if not (dt >= 0.0):
        raise ParameterError("dt", dt, "communication step must be >= 0", "s")
    if dt == 0.0:
        return GyroState(*x), h0 or 0.0
    f = _model(u, p)[0]
    y = tuple(x)
    t = 0.0
    h_try = h0 if h0 else dt
    try:
        k1 = f(*y)
        for _ in range(_MAX_SUBSTEPS):
            last = t + h_try >= dt * (1.0 - 1e-12)
            h = dt - t if last else h_try
            k2 = f(*[a + h * _A21 * d1 for a, d1 in zip(y, k1, strict=True)])
            k3 = f(*[a + h * (_A31 * d1 + _A32 * d2) for a, d1, d2 in zip(y, k1, k2, strict=True)])
            k4 = f(*[a + h * (_A41 * d1 + _A42 * d2 + _A43 * d3)
                     for a, d1, d2, d3 in zip(y, k1, k2, k3, strict=True)])
            k5 = f(*[a + h * (_A51 * d1 + _A52 * d2 + _A53 * d3 + _A54 * d4)
                     for a, d1, d2, d3, d4 in zip(y, k1, k2, k3, k4, strict=True)])
            k6 = f(*[a + h * (_A61 * d1 + _A62 * d2 + _A63 * d3 + _A64 * d4 + _A65 * d5)
                     for a, d1, d2, d3, d4, d5 in zip(y, k1, k2, k3, k4, k5, strict=True)])
            y5 = tuple(a + h * (_B1 * d1 + _B3 * d3 + _B4 * d4 + _B5 * d5 + _B6 * d6)
                       for a, d1, d3, d4, d5, d6 in zip(y, k1, k3, k4, k5, k6, strict=True))
            k7 = f(*y5)                                   # FSAL: k1 of the next step
            err = 0.0
            for a, b, d1, d3, d4, d5, d6, d7 in zip(y, y5, k1, k3, k4, k5, k6, k7, strict=True):
                e = abs(h * (_E1 * d1 + _E3 * d3 + _E4 * d4 + _E5 * d5 + _E6 * d6 + _E7 * d7))
                e /= atol + rtol * max(abs(a), abs(b))
                if e > err:
                    err = e
            fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
            if err <= 1.0:
                if not all(math.isfinite(c) for c in y5):
                    raise BalanceError(f"gyro state became non-finite: {y5}")
                state = GyroState(*y5)
                check_limits(state, p)
                if last:
                    # next guess: what this step proposes, but not less than the untruncated trial
                    return state, max(h * fac, h_try) if h < h_try else h * fac
                t += h
                y, k1 = y5, k7
            h_try = h * fac
        raise BalanceError(f"gyro integrator needed more than {_MAX_SUBSTEPS} internal steps for "
                           f"dt = {dt} s (stiff or diverging state {y})")
    except BalanceError:
        raise
    except ValueError:  # math.sin/cos of an infinite trial state: "math domain error"
        raise BalanceError(f"gyro integration overflowed in a step of {dt} s from the state "
                           f"{tuple(x)} (an input or parameter is too large)") from None


class Pulse(NamedTuple):
    """Rectangular roll-moment pulse ``M`` (N.m) on ``[t_on, t_on + duration)`` (s): a test gust."""

    M: float = 0.0
    t_on: float = 0.0
    duration: float = 0.0

    def moment(self, t: float) -> float:
        return self.M if self.t_on <= t < self.t_on + self.duration else 0.0


def advance_interval(x: GyroState, u: GyroInputs, t: float, dt: float, p: GyroParameters,
                     pulse: Pulse | None = None,
                     h0: float | None = None) -> tuple[GyroState, float]:
    """:func:`advance` from ``t`` to ``t + dt`` with a :class:`Pulse` added to ``u.M_dist``.

    The interval is split at the pulse edges, so the result stays independent of the step size
    (an edge inside a communication step is integrated exactly, not sampled).
    """
    if pulse is None or pulse.M == 0.0 or pulse.duration <= 0.0:
        return advance(x, u, dt, p, h0=h0)
    t_end = t + dt
    cuts = sorted(c for c in (pulse.t_on, pulse.t_on + pulse.duration) if t < c < t_end)
    h = h0
    for a, b in zip([t, *cuts], [*cuts, t_end], strict=True):
        ui = u._replace(M_dist=u.M_dist + pulse.moment(0.5 * (a + b)))
        x, h = advance(x, ui, b - a, p, h0=h)
    return x, h


def linearise(p: GyroParameters, enable: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians ``(A, B)`` at the upright equilibrium, inputs ``(y_v, z_v, M_dist, F_lat)``.

    Analytic small-angle model of :func:`derivatives` (tests compare it with finite differences).
    """
    s = p.omega_srv
    kp, kd, kc = ((p.K_p / p.H, p.K_d / p.H, p.K_c) if (enable and p.H > 0.0) else (0.0, 0.0, 0.0))
    comp = 1.0 if s > 0.0 else 0.0   # the servo cancels H phi_dot only when it is active
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [p.mgh / p.I_x, 0.0, 0.0, -p.H / p.I_x],
        [0.0, 0.0, 0.0, 1.0],
        [s * kp, s * kd + (1.0 - comp) * p.H / p.I_g, s * kc, -s],
    ])
    B = np.zeros((4, 4))
    # column 0 (y_v) stays zero: y_v only scales the gravity moment, which vanishes at phi = 0
    B[1, 1] = p.H / (p.b * p.I_x)       # theta_dot = -z_v / b, M_roll = -H theta_dot
    B[1, 2] = 1.0 / p.I_x
    B[1, 3] = -p.h_g / p.I_x
    return A, B


def closed_loop_eigenvalues(p: GyroParameters) -> np.ndarray:
    """Eigenvalues of the linearised 4-state model with the controller on."""
    return np.linalg.eigvals(linearise(p)[0])


def ideal_servo_eigenvalues(p: GyroParameters) -> np.ndarray:
    """Roots of the ideal-servo cubic
    ``I_x s^3 + (K_d - I_x K_c) s^2 + (K_p - mgh) s + K_c mgh``."""
    return np.roots([p.I_x, p.K_d - p.I_x * p.K_c, p.K_p - p.mgh, p.K_c * p.mgh])


def simulate(p: GyroParameters, t_end: float, dt: float,
             disturbance: Callable[[float], tuple[float, float]] | None = None,
             x0: GyroState = GyroState(),
             front: Callable[[float], tuple[float, float]] | None = None,
             enable: bool = True) -> dict[str, np.ndarray]:
    """Stand-alone run with inputs sampled at the start of each step of ``dt`` (ZOH).

    ``disturbance(t) -> (M_dist, F_lat)``, ``front(t) -> (y_v, z_v)``. Returns arrays ``t`` and
    every :class:`GyroOutputs` field, sampled at the step ends (and t = 0).
    """
    check_positive("dt", dt, "s")
    n = int(round(t_end / dt))
    x = x0
    h = None
    rows = []
    ts = []
    for i in range(n + 1):
        t = i * dt
        M, F = disturbance(t) if disturbance else (0.0, 0.0)
        y_v, z_v = front(t) if front else (0.0, 0.0)
        u = GyroInputs(y_v, z_v, M, F, enable)
        rows.append(outputs(x, u, p))
        ts.append(t)
        if i < n:
            try:
                x, h = advance(x, u, dt, p, h0=h)
            except BalanceError as exc:
                raise BalanceError(f"{exc} (step starting at t = {t:.4f} s)") from None
    out = {"t": np.array(ts)}
    for k, field in enumerate(GyroOutputs._fields):
        out[field] = np.array([r[k] for r in rows])
    return out
