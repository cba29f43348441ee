"""Transient quarter car ("half vehicle") model (thesis sec. 5.6, eq. 5.62-5.71).

Coordinates (architecture): ``y_v`` sprung mass, ``y_u`` unsprung mass, ``y_g`` ground, all
positive up from static equilibrium (gravity cancelled by the static preload, sec. 5.6).
Dynamic element forces (eq. 5.62-5.63), positive = extension of the element:
``F_w = k_w (y_v - y_u)``, ``F_c = c_w (z_v - z_u)``, ``F_t = k_t (y_u - y_g)``.
Equations of motion (eq. 5.64) plus external vertical forces ``F_v`` (sprung) and ``F_u``
(unsprung), positive up::

    m_v dz_v/dt = -F_w - F_c + F_v
    m_u dz_u/dt =  F_w + F_c - F_t + F_u

State ``[y_v, y_u, z_v, z_u]``, inputs ``[y_g, F_v, F_u]``.

Optional unilateral tyre (``tyre_lift_off``): the total tyre load ``N_t = N_t0 - F_t`` cannot
pull, so when ``k_t (y_u - y_g)`` would exceed the static load ``N_t0`` the wheel is airborne and
the dynamic tyre force stays at ``N_t0`` (total load 0) until it touches down. The contact test
is a function of the state only (no hidden discrete state), so FMU state save/restore is the
4-vector. Linear (bilateral, the thesis's) tyre is the default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Callable, Mapping, NamedTuple

import numpy as np

from . import lift_off
from .errors import ParameterError, check_finite, check_positive

__all__ = [
    "QuarterCarParams",
    "STATE_NAMES",
    "INPUT_NAMES",
    "OUTPUT_NAMES",
    "state_space",
    "ride_rate",
    "natural_frequency",
    "natural_angular_frequency",
    "damping_ratio",
    "damped_frequency",
    "stiffness_ratio",
    "DerivedOutputs",
    "derived_outputs",
    "energy",
    "Discretisation",
    "frequency_response",
    "simulate",
]

STATE_NAMES = ("y_v", "y_u", "z_v", "z_u")
INPUT_NAMES = ("y_g", "F_v", "F_u")
#: Rows of the output matrices ``C``, ``D`` of :func:`state_space`.
OUTPUT_NAMES = ("y_v", "y_u", "z_v", "z_u", "a_v", "a_u", "wheel_travel", "F_t", "F_w", "F_c")


@dataclass(frozen=True)
class QuarterCarParams:
    """Quarter car parameters (Table 5.10), SI.

    Attributes
    ----------
    m_v : sprung mass on the wheel, kg
    m_u : unsprung mass, kg
    k_w : wheel centre rate, N/m
    c_w : equivalent damping rate at the wheel centre, N.s/m (>= 0)
    k_t : tyre vertical stiffness, N/m
    """

    m_v: float
    m_u: float
    k_w: float
    c_w: float
    k_t: float

    def __post_init__(self):
        units = {"m_v": "kg", "m_u": "kg", "k_w": "N/m", "c_w": "N.s/m", "k_t": "N/m"}
        for name in ("m_v", "m_u", "k_w", "k_t"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), units[name]))
        object.__setattr__(self, "c_w", check_positive("c_w", self.c_w, units["c_w"],
                                                       allow_zero=True))
        # the rates of the state-space model (eq. 5.65) must be finite: a tiny (e.g. subnormal)
        # mass or a huge stiffness overflows them
        kw, c, kt = self.k_w, self.c_w, self.k_t  # the masses are read by name below
        k_big = "k_w" if kw >= kt else "k_t"
        for rate, num, num_name, den_name in (("k_w / m_v", kw, "k_w", "m_v"),
                                              ("c_w / m_v", c, "c_w", "m_v"),
                                              ("1 / m_v", 1.0, None, "m_v"),
                                              ("(k_w + k_t) / m_u", kw + kt, k_big, "m_u"),
                                              ("c_w / m_u", c, "c_w", "m_u"),
                                              ("1 / m_u", 1.0, None, "m_u")):
            value = num / getattr(self, den_name)
            if not math.isfinite(value):
                name = den_name if math.isfinite(num) else num_name  # k_w + k_t overflowed
                raise ParameterError(name, getattr(self, name), f"makes {rate} = {value!r} "
                                     "overflow (the model's rates must be finite)", units[name])

    @classmethod
    def from_mapping(cls, p: Mapping[str, float]) -> "QuarterCarParams":
        """Build from any mapping (e.g. ``parameter_set('baseline')``); extra keys are ignored."""
        names = [f.name for f in fields(cls)]
        for n in names:
            if n not in p:
                raise ParameterError(n, None, "is missing from the parameter mapping")
        return cls(**{n: p[n] for n in names})


def state_space(p: QuarterCarParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Continuous state-space matrices ``(A, B, C, D)`` of eq. 5.65 with external forces.

    ``dx/dt = A x + B u``, ``y = C x + D u`` with x = ``STATE_NAMES``, u = ``INPUT_NAMES``,
    y = ``OUTPUT_NAMES`` (states, accelerations a_v, a_u, wheel_travel = y_v - y_u, F_t, F_w, F_c).
    """
    mv, mu, kw, c, kt = p.m_v, p.m_u, p.k_w, p.c_w, p.k_t
    A = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-kw / mv, kw / mv, -c / mv, c / mv],
        [kw / mu, -(kw + kt) / mu, c / mu, -c / mu],
    ])
    B = np.array([
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 1.0 / mv, 0.0],
        [kt / mu, 0.0, 1.0 / mu],
    ])
    C = np.zeros((len(OUTPUT_NAMES), 4))
    D = np.zeros((len(OUTPUT_NAMES), 3))
    C[0:4, 0:4] = np.eye(4)
    C[4], D[4] = A[2], B[2]
    C[5], D[5] = A[3], B[3]
    C[6] = [1.0, -1.0, 0.0, 0.0]
    C[7], D[7, 0] = [0.0, kt, 0.0, 0.0], -kt
    C[8] = [kw, -kw, 0.0, 0.0]
    C[9] = [0.0, 0.0, c, -c]
    return A, B, C, D


def ride_rate(p: QuarterCarParams) -> float:
    """Ride rate RR = k_w k_t / (k_w + k_t) (eq. 5.67), N/m."""
    return p.k_w * p.k_t / (p.k_w + p.k_t)


def natural_angular_frequency(p: QuarterCarParams) -> float:
    """omega_n = sqrt(RR / m_v) (eq. 5.68), rad/s."""
    return math.sqrt(ride_rate(p) / p.m_v)


def natural_frequency(p: QuarterCarParams) -> float:
    """f_n = sqrt(RR / m_v) / (2 pi) (eq. 5.68), Hz.

    A 1-DOF approximation: the 2-DOF body-mode frequency tends to it as m_u -> 0.
    """
    return natural_angular_frequency(p) / (2.0 * math.pi)


def damping_ratio(p: QuarterCarParams) -> float:
    """zeta = c_w / sqrt(4 k_w m_v) (eq. 5.69), -.

    Uses k_w, not RR (as the thesis): exact for the body mode only as k_t -> infinity.
    """
    return p.c_w / math.sqrt(4.0 * p.k_w * p.m_v)


def damped_frequency(p: QuarterCarParams) -> float:
    """omega_d = omega_n sqrt(1 - zeta^2) (eq. 5.70), rad/s; 0 if zeta >= 1 (no oscillation)."""
    z = damping_ratio(p)
    return natural_angular_frequency(p) * math.sqrt(1.0 - z * z) if z < 1.0 else 0.0


def stiffness_ratio(p: QuarterCarParams) -> float:
    """r_k = k_t / k_w (eq. 5.71), -."""
    return p.k_t / p.k_w


class DerivedOutputs(NamedTuple):
    """Algebraic outputs at one instant (QuarterCar FMU outputs besides the state)."""

    a_v: float
    a_u: float
    wheel_travel: float
    F_t: float
    F_w: float
    F_c: float
    N_t: float
    contact: bool


def _tyre_force(p: QuarterCarParams, y_u: float, y_g: float, lift_off: bool, N_t0: float) -> float:
    F_t = p.k_t * (y_u - y_g)
    if lift_off and F_t > N_t0:
        return N_t0  # airborne: total tyre load N_t0 - F_t = 0
    return F_t


def derived_outputs(p: QuarterCarParams, state, inputs, tyre_lift_off: bool = False,
                    N_t0: float = 0.0) -> DerivedOutputs:
    """Accelerations, wheel travel and element forces for ``state`` and
    ``inputs = (y_g, F_v, F_u)``.

    ``N_t = N_t0 - F_t`` is the total tyre load; ``contact`` is ``N_t > 0`` (tyre in compression;
    in the linear model ``contact`` False flags where the bilateral tyre is pulling the wheel).
    """
    y_v, y_u, z_v, z_u = state
    y_g, F_v, F_u = inputs
    F_w = p.k_w * (y_v - y_u)
    F_c = p.c_w * (z_v - z_u)
    F_t = _tyre_force(p, y_u, y_g, tyre_lift_off, N_t0)
    N_t = N_t0 - F_t
    # positional (a_v, a_u, wheel_travel, F_t, F_w, F_c, N_t, contact): this runs every step
    return DerivedOutputs(
        (-F_w - F_c + F_v) / p.m_v, (F_w + F_c - F_t + F_u) / p.m_u, y_v - y_u, F_t, F_w, F_c,
        N_t, (N_t > 0.0) if tyre_lift_off else (N_t0 - p.k_t * (y_u - y_g) > 0.0))


def energy(p: QuarterCarParams, state, y_g: float) -> float:
    """Mechanical energy of the linear model about equilibrium (kinetic + spring + tyre), J.

    With held ``y_g`` and no external forces ``dE/dt = -c_w (z_v - z_u)^2``.
    """
    y_v, y_u, z_v, z_u = state
    return 0.5 * (p.m_v * z_v * z_v + p.m_u * z_u * z_u
                  + p.k_w * (y_v - y_u) ** 2 + p.k_t * (y_u - y_g) ** 2)


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation via the matrix exponential of
    ``[[A, B], [0, 0]] dt``."""
    from scipy.linalg import expm

    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


def _foh_gamma1(A: np.ndarray, B: np.ndarray, dt: float) -> np.ndarray:
    """``int_0^dt exp(A (dt - s)) B s ds``: response to a unit-rate input ramp (first-order hold).

    Top-right block of ``expm([[A, B, 0], [0, 0, I], [0, 0, 0]] dt)``.
    """
    from scipy.linalg import expm

    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A
    M[:n, n:n + m] = B
    M[n:n + m, n + m:] = np.eye(m)
    return expm(M * dt)[:n, n + m:]


def _flatten(Ad: np.ndarray, Bd: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in Ad.ravel()) + tuple(float(v) for v in Bd.ravel())


class Discretisation(lift_off.LiftOffStepping):
    """Exact zero-order-hold stepping of the quarter car (inputs held over each step).

    Matrices ``exp(A dt)`` and ``int_0^dt exp(A s) ds B`` come from one matrix exponential of the
    augmented matrix and are cached per step size; :meth:`step` then costs 28 multiplications in
    plain floats (no numpy per call).

    Parameters
    ----------
    p : quarter car parameters
    dt : default step size, s
    tyre_lift_off : unilateral tyre (see module docstring); needs ``N_t0 > 0``
    N_t0 : static (total) tyre load, N; only used for ``N_t`` and the lift-off threshold
    detect_dt : with lift-off, steps are split into equal sub-steps no longer than this to look
        for contact changes, which are then located exactly (:mod:`lift_off`: the gap sampled
        in ``SAMPLES`` points of every sub-step, the switch at ``GAP_TOL`` past the boundary,
        the work of a step bounded by ``MAX_SUBSTEPS``, ``MAX_RESOLVES``, ``MAX_SWITCHES``).
        A sub-step without a contact change is the contact mode's cached product.
    """

    def __init__(self, p: QuarterCarParams, dt: float, tyre_lift_off: bool = False,
                 N_t0: float = 0.0, detect_dt: float = 1e-3):
        self.p = p
        self.dt = check_positive("dt", dt, "s")
        self.tyre_lift_off = bool(tyre_lift_off)
        self.N_t0 = check_finite("N_t0", N_t0, "N")
        if self.tyre_lift_off and self.N_t0 <= 0.0:
            raise ParameterError("N_t0", N_t0, "must be > 0 with tyre_lift_off (static tyre load)",
                                 "N")
        self.detect_dt = check_positive("detect_dt", detect_dt, "s")
        self.A, self.B, self.C, self.D = state_space(p)
        # Airborne: no tyre spring; the dynamic tyre force is the constant N_t0 (fed via F_u).
        self.A_air = self.A.copy()
        self.A_air[3, 1] = -p.k_w / p.m_u
        self.B_air = self.B.copy()
        self.B_air[3, 0] = 0.0
        self._cache: dict[tuple, tuple[float, ...]] = {}
        self._stacks: dict[tuple, tuple] = {}
        # contact while y_u - y_g < N_t0 / k_t: the gap of state y_u (1), z_u (3), input y_g (0)
        self.contacts = (lift_off.Contact(pos=1, vel=3, road=0, gap0=self.N_t0 / p.k_t),)

    # -- matrices ---------------------------------------------------------------------------
    def matrices(self, dt: float | None = None,
                 airborne: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(Ad, Bd)`` as numpy arrays for step ``dt`` (contact or airborne mode)."""
        flat = self._flat(self.dt if dt is None else dt, airborne)
        return np.array(flat[:16]).reshape(4, 4), np.array(flat[16:]).reshape(4, 3)

    def _flat(self, dt: float, airborne: bool) -> tuple[float, ...]:
        key = (dt, airborne)
        flat = self._cache.get(key)
        if flat is None:
            check_positive("dt", dt, "s", allow_zero=True)
            Ad, Bd = _zoh(self.A_air if airborne else self.A, self.B_air if airborne else self.B,
                          dt)
            flat = _flatten(Ad, Bd)
            if not math.isfinite(sum(flat)) and not all(map(math.isfinite, flat)):
                raise ArithmeticError(f"the zero-order-hold matrices of a {dt:g} s step are not "
                                      "finite: the rates k/m, c/m are too large for it")
            if len(self._cache) > 64:  # variable step sizes: keep the cache bounded
                self._cache.clear()
            self._cache[key] = flat
        return flat

    # -- stepping ---------------------------------------------------------------------------
    @staticmethod
    def _apply(M: tuple[float, ...], s, u) -> tuple[float, float, float, float]:
        (a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33,
         b00, b01, b02, b10, b11, b12, b20, b21, b22, b30, b31, b32) = M
        x0, x1, x2, x3 = s
        u0, u1, u2 = u
        return (a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3 + b00 * u0 + b01 * u1 + b02 * u2,
                a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3 + b10 * u0 + b11 * u1 + b12 * u2,
                a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3 + b20 * u0 + b21 * u1 + b22 * u2,
                a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3 + b30 * u0 + b31 * u1 + b32 * u2)

    def step(self, state, y_g: float, F_v: float, F_u: float, dt: float | None = None):
        """State after one step of ``dt`` (default ``self.dt``) with inputs held; tuple of 4
        floats."""
        if dt is None:
            dt = self.dt
        if not self.tyre_lift_off:
            return self._apply(self._flat(dt, False), state, (y_g, F_v, F_u))
        return self._step_lift_off(tuple(state), (y_g, F_v, F_u), dt)

    def step_ramp(self, state, y_g: float, F_v: float, F_u: float, dy_g: float, dF_v: float = 0.0,
                  dF_u: float = 0.0, dt: float | None = None):
        """Exact step for inputs varying linearly over the step, ``u(t) = u + du t`` (first-order
        hold).

        For a master that knows input rates (FMI ``fmi2SetRealInputDerivatives``; for the road,
        ``dy_g = slope(x) * v``): removes the half-step lag of the zero-order hold on smooth
        inputs. Linear tyre only (with lift-off the hold-input :meth:`step` is used).
        """
        if dt is None:
            dt = self.dt
        if self.tyre_lift_off:
            raise ParameterError("tyre_lift_off", True, "step_ramp supports the linear tyre only")
        key = (dt, "ramp")
        G = self._cache.get(key)
        if G is None:
            G = tuple(float(v) for v in _foh_gamma1(self.A, self.B, dt).ravel())
            self._cache[key] = G
        x0, x1, x2, x3 = self._apply(self._flat(dt, False), state, (y_g, F_v, F_u))
        (g00, g01, g02, g10, g11, g12, g20, g21, g22, g30, g31, g32) = G
        return (x0 + g00 * dy_g + g01 * dF_v + g02 * dF_u,
                x1 + g10 * dy_g + g11 * dF_v + g12 * dF_u,
                x2 + g20 * dy_g + g21 * dF_v + g22 * dF_u,
                x3 + g30 * dy_g + g31 * dF_v + g32 * dF_u)

    def contact(self, state, y_g: float) -> bool:
        """True if the tyre is (or, at the boundary, stays) in compression:
        N_t0 - k_t (y_u - y_g) > 0."""
        return lift_off.in_contact(self.contacts[0], state, (y_g,))

    def _stack(self, h: float, airborne: bool) -> tuple[tuple[float, ...], tuple]:
        """Cached ``(M, G)`` of a lift-off sub-step ``h``: ``M`` its :meth:`_flat` matrices, ``G``
        for the interior samples k = 1 .. SAMPLES - 1 the rows ``(g_0, .., g_3, b_0, b_1, b_2,
        lim)`` of :func:`lift_off.gap_rows`."""
        return self._stack_for(h, (airborne,))

    # -- the model's side of lift_off.LiftOffStepping -----------------------------------------
    def _mode_inputs(self, u, mode):
        y_g, F_v, F_u = u
        return (y_g, F_v, F_u - self.N_t0 if mode[0] else F_u)

    def _substep_matrices(self, h, mode):
        return self._flat(h, mode[0])

    _end = _apply

    def _sample_matrices(self, tau, mode):
        A, B = _zoh(self.A_air if mode[0] else self.A, self.B_air if mode[0] else self.B, tau)
        return A.tolist(), B.tolist()

    def _exact_flow(self, x, tau, mode, u):
        return self._flow(x, tau, mode[0], *u)

    def _flow(self, s, tau, airborne, y_g, F_v, F_u):
        """Exact flow over an arbitrary ``tau`` (uncached; used only around contact switches)."""
        if tau <= 0.0:
            return s
        Ad, Bd = _zoh(self.A_air if airborne else self.A, self.B_air if airborne else self.B, tau)
        u = np.array([y_g, F_v, F_u - self.N_t0 if airborne else F_u])
        return tuple(float(v) for v in Ad @ np.asarray(s) + Bd @ u)

    # -- outputs ----------------------------------------------------------------------------
    def derived_outputs(self, state, inputs) -> DerivedOutputs:
        """:func:`derived_outputs` with this discretisation's tyre model."""
        return derived_outputs(self.p, state, inputs, self.tyre_lift_off, self.N_t0)

    def energy(self, state, y_g: float) -> float:
        """:func:`energy` (linear model)."""
        return energy(self.p, state, y_g)


def frequency_response(p: QuarterCarParams, f) -> np.ndarray:
    """Magnitude ``|y_v / y_g|`` of the sprung-mass response to ground motion at frequencies
    ``f`` (Hz).

    Fig. 5.13-like; from the state space: ``C_yv (j w I - A)^-1 B_yg``.
    """
    A, B, _, _ = state_space(p)
    f = np.atleast_1d(np.asarray(f, dtype=float))
    if not np.all(np.isfinite(f)) or np.any(f < 0.0):
        raise ParameterError("f", f, "must be finite and >= 0", "Hz")
    w = 2.0 * np.pi * f
    M = 1j * w[:, None, None] * np.eye(4)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B[:, 0].astype(complex), (len(w), 4))[..., None])[..., 0]
    return np.abs(X[:, 0])


def simulate(p: QuarterCarParams, t, y_g, F_v=None, F_u=None, x0=None,
             tyre_lift_off: bool = False, N_t0: float = 0.0, rtol: float = 1e-10,
             atol: float = 1e-13, max_step: float = np.inf) -> np.ndarray:
    """Reference solution with ``scipy.integrate.solve_ivp`` (for tests), states at times ``t``.

    Parameters
    ----------
    t : increasing output times, s
    y_g, F_v, F_u : callables of time, or arrays over ``t`` (linearly interpolated), or None (0)
    x0 : initial state (default equilibrium)
    tyre_lift_off, N_t0 : unilateral tyre as in :class:`Discretisation`

    Returns
    -------
    ndarray (len(t), 4) of ``[y_v, y_u, z_v, z_u]``
    """
    from scipy.integrate import solve_ivp

    t = np.asarray(t, dtype=float)

    def as_fun(u) -> Callable[[float], float]:
        if u is None:
            return lambda _t: 0.0
        if callable(u):
            return u
        ua = np.asarray(u, dtype=float)
        return lambda tt: float(np.interp(tt, t, ua))

    fy, fv, fu = as_fun(y_g), as_fun(F_v), as_fun(F_u)
    mv, mu, kw, c = p.m_v, p.m_u, p.k_w, p.c_w

    def rhs(tt, x):
        yg = fy(tt)
        F_w = kw * (x[0] - x[1])
        F_c = c * (x[2] - x[3])
        F_t = _tyre_force(p, x[1], yg, tyre_lift_off, N_t0)
        return [x[2], x[3], (-F_w - F_c + fv(tt)) / mv, (F_w + F_c - F_t + fu(tt)) / mu]

    x0 = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
    sol = solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, rtol=rtol, atol=atol, method="DOP853",
                    max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"reference integration failed: {sol.message}")
    return sol.y.T
