"""Pitch-plane half vehicle: sprung body in heave and pitch on two corners (thesis sec. 7.2's
proposed refinement; rear end of sec. 6.1, Table 6.1).

Coordinates (all from static equilibrium, gravity cancelled by the static preload as in the
quarter car, sec. 5.6): ``y_s`` sprung-mass CoG height change (up), ``theta`` pitch (positive
**nose up**), ``y_uf``, ``y_ur`` front and rear wheel-centre height changes (up). The sprung CoG
lies ``l_f`` behind the front axle and ``l_r = b - l_f`` ahead of the rear axle, so the body at the
axles moves ``y_vf = y_s + l_f theta`` and ``y_vr = y_s - l_r theta``. Wheel travel (positive =
extension, as the quarter car's ``y_v - y_u``) ``wt_f = y_vf - y_uf``, ``wt_r = y_vr - y_ur``.

Forces (positive up; element forces positive = extension, eq. 5.62-5.63 per corner)::

    F_wf = k_wf wt_f,  F_cf = c_wf d(wt_f)/dt,  F_tf = k_tf (y_uf - y_gf),  N_f = N_f0 - F_tf
    (rear alike)

Load transfer is not imposed: every mass carries its d'Alembert force ``-m_i a`` at its own
height, the drag ``F_D`` acts at ``h_p``. Taken about the sprung CoG for a rigid-body pitch, these
horizontal forces and the ground's reaction (whose sum is ``m a + F_D`` on a flat road, the
longitudinal model's equation of motion) give the pitch moment ``m a h_g + F_D h_p`` (nose up in
acceleration): exactly the moment of eq. 5.6/5.8, so the steady tyre loads are the rigid model's.
The corners' linkages add the longitudinal tyre force's jacking on the relative (suspension)
coordinate, derived by virtual work about each carrier's instant centre (``antidive.load_split``):

* front: ``F_link_f = F_f tan(xi_F)`` up on the wheel and down on the body at the front axle
  (``FrontKinematics.F_u``, travel-dependent; anti-dive in braking, anti-lift in traction);
* rear single swing arm (Table 6.1), IC = its front pivot ``(x_Pr, z_Pr)`` (behind the front
  contact patch, above ground), constant (sec. 6.1): ``tan(xi_R) = z_Pr / (b - x_Pr)``; the
  linkage carries ``dN_link_r = F_r tan(xi_R)`` of the rear load change (anti-lift in braking,
  anti-squat in traction), the rear spring the rest.

As in ``antidive.load_split`` the carriers' own horizontal inertia acting through the linkage is
neglected (at most m_u a (z_w - z_IC) / L, 14 N at the rear in the 4 m/s2 acceleration phase; it
would move only the spring/link share, not the tyre loads).

Equations of motion ``M q'' + C q' + K q = Bq u`` with ``q = [y_s, theta, y_uf, y_ur]``,
``M = diag(m_s, I_y, m_uf, m_ur)`` and inputs ``u = [y_gf, y_gr, a, F_D, F_r, F_link_f]``. State
``x = [q, q']`` (8), stepped by the exact zero-order hold (matrix exponential cached per step)
so the result does not depend on the communication step for held inputs.

Optional unilateral tyres (``tyre_lift_off``): each tyre is airborne while ``k_t (y_u - y_g)``
exceeds its static load; its dynamic force then stays at ``N_t0`` (total load 0). Contact
changes are located inside a step by ``lift_off``, as in ``quarter_car``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping, NamedTuple

import numpy as np

from . import lift_off
from .errors import ParameterError, check_finite, check_positive

__all__ = [
    "HalfVehicleParams",
    "STATE_NAMES",
    "INPUT_NAMES",
    "Geometry",
    "geometry",
    "matrices",
    "state_space",
    "eigenmodes",
    "ride_rates",
    "anti_lift_ratio",
    "steady_state",
    "Outputs",
    "outputs",
    "energy",
    "Discretisation",
    "simulate",
    "RESPONSE_NAMES",
    "frequency_response",
]

STATE_NAMES = ("y_s", "theta", "y_uf", "y_ur", "z_s", "omega", "z_uf", "z_ur")
INPUT_NAMES = ("y_gf", "y_gr", "a", "F_D", "F_r", "F_link_f")


@dataclass(frozen=True)
class HalfVehicleParams:
    """Half-vehicle parameters, SI (sources in ``parameters.HALF_VEHICLE``).

    Attributes
    ----------
    m, g, x_g, h_g, b, h_p : whole vehicle as the rigid model (Table 5.1)
    m_uf, m_ur : front and rear unsprung masses, kg
    I_y : pitch inertia of the sprung mass about its CoG, kg.m2
    k_wf, c_wf, k_tf : front wheel-centre rate, damping, tyre stiffness
    k_wr, c_wr, k_tr : rear wheel-centre rate, damping, tyre stiffness
    yA : front wheel-centre height (rolling radius), m
    z_wr : rear wheel-centre height, m (Table 6.1)
    x_Pr, z_Pr : rear swing-arm front pivot, behind the front contact patch / above ground, m
    """

    m: float
    g: float
    x_g: float
    h_g: float
    b: float
    h_p: float
    m_uf: float
    m_ur: float
    I_y: float
    k_wf: float
    c_wf: float
    k_tf: float
    k_wr: float
    c_wr: float
    k_tr: float
    yA: float
    z_wr: float
    x_Pr: float
    z_Pr: float

    def __post_init__(self):
        units = {"m": "kg", "g": "m/s2", "x_g": "m", "h_g": "m", "b": "m", "m_uf": "kg",
                 "m_ur": "kg", "I_y": "kg.m2", "k_wf": "N/m", "k_tf": "N/m", "k_wr": "N/m",
                 "k_tr": "N/m", "yA": "m", "z_wr": "m", "x_Pr": "m", "z_Pr": "m"}
        for name, unit in units.items():
            object.__setattr__(self, name, check_positive(name, getattr(self, name), unit))
        for name in ("c_wf", "c_wr"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), "N.s/m",
                                                          allow_zero=True))
        object.__setattr__(self, "h_p", check_finite("h_p", self.h_p, "m"))
        if not 0.0 < self.x_g < self.b:
            raise ParameterError("x_g", self.x_g, f"must lie strictly between 0 and b = {self.b:g}"
                                 " m", "m")
        if not 0.0 < self.x_Pr < self.b:
            raise ParameterError("x_Pr", self.x_Pr, "must lie between the axles (0 < x_Pr < b = "
                                 f"{self.b:g} m): the IC of the rear swing arm", "m")
        if self.m_uf + self.m_ur >= self.m:
            raise ParameterError("m_uf", self.m_uf, f"m_uf + m_ur = {self.m_uf + self.m_ur:g} kg "
                                 f"must be < m = {self.m:g} kg (a sprung mass must remain)", "kg")
        g = geometry(self)
        if not 0.0 < g.l_f < self.b:
            raise ParameterError("x_g", self.x_g, f"puts the sprung CoG at l_f = {g.l_f:g} m, "
                                 f"outside the wheelbase b = {self.b:g} m", "m")

    @classmethod
    def from_mapping(cls, p: Mapping[str, float]) -> "HalfVehicleParams":
        """Build from any mapping (e.g. ``parameter_set('half-vehicle')``); extra keys ignored."""
        names = [f.name for f in fields(cls)]
        for n in names:
            if n not in p:
                raise ParameterError(n, None, "is missing from the parameter mapping")
        return cls(**{n: float(p[n]) for n in names})


class Geometry(NamedTuple):
    """Derived mass geometry: sprung mass, its CoG (``l_f`` behind the front axle, ``h_s`` above
    ground), static tyre loads and the rear anti-lift angle."""

    m_s: float
    l_f: float
    l_r: float
    h_s: float
    N_f0: float
    N_r0: float
    tan_xi_R: float


def geometry(p: HalfVehicleParams) -> Geometry:
    """Sprung mass and CoG from the whole vehicle (Table 5.1) minus the wheels at the axles.

    ``m x_g = m_s l_f + m_ur b`` and ``m h_g = m_s h_s + m_uf yA + m_ur z_wr`` (the rigid model's
    x_g, h_g stay the whole vehicle's, so the static loads are eq. 5.6/5.8's). With Table 4.1's
    wheels this gives Table 4.2's CoG without wheels (1432 / 595 mm).
    """
    m_s = p.m - p.m_uf - p.m_ur
    l_f = (p.m * p.x_g - p.m_ur * p.b) / m_s
    h_s = (p.m * p.h_g - p.m_uf * p.yA - p.m_ur * p.z_wr) / m_s
    N_r0 = p.m * p.g * p.x_g / p.b
    return Geometry(m_s, l_f, p.b - l_f, h_s, p.m * p.g - N_r0, N_r0,
                    p.z_Pr / (p.b - p.x_Pr))


def anti_lift_ratio(p: HalfVehicleParams, BR_rear: float) -> float:
    """ALR = BR_rear tan(xi_R) b / h_g (eq. 6.1), tan(xi_R) = z_Pr / (b - x_Pr) (IC = pivot)."""
    return BR_rear * geometry(p).tan_xi_R * p.b / p.h_g


def matrices(p: HalfVehicleParams, lift_f: bool = False, lift_r: bool = False):
    """``(M, C, K, Bq)`` of ``M q'' + C q' + K q = Bq u``; ``lift_f``/``lift_r`` drop that
    tyre's spring (airborne; its constant force ``N_t0`` then enters as an extra input)."""
    g = geometry(p)
    Gf = np.array([-1.0, -g.l_f, 1.0, 0.0])  # d(-wt_f)/dq: front jounce
    Gr = np.array([-1.0, g.l_r, 0.0, 1.0])
    M = np.diag([g.m_s, p.I_y, p.m_uf, p.m_ur])
    ktf = 0.0 if lift_f else p.k_tf
    ktr = 0.0 if lift_r else p.k_tr
    K = p.k_wf * np.outer(Gf, Gf) + p.k_wr * np.outer(Gr, Gr) + np.diag([0.0, 0.0, ktf, ktr])
    C = p.c_wf * np.outer(Gf, Gf) + p.c_wr * np.outer(Gr, Gr)
    t = g.tan_xi_R
    # columns: y_gf, y_gr, a, F_D, F_r, F_link_f, and the airborne tyres' constant forces
    Bq = np.array([
        [0.0, 0.0, 0.0, 0.0, t, -1.0, 0.0, 0.0],
        [0.0, 0.0, p.m * p.h_g, p.h_p, -g.l_r * t, -g.l_f, 0.0, 0.0],
        [ktf, 0.0, 0.0, 0.0, 0.0, 1.0, -1.0, 0.0],
        [0.0, ktr, 0.0, 0.0, -t, 0.0, 0.0, -1.0],
    ])
    return M, C, K, Bq


def state_space(p: HalfVehicleParams, lift_f: bool = False, lift_r: bool = False):
    """Continuous ``(A, B)``: ``dx/dt = A x + B [u, Fair_f, Fair_r]`` (8 states, 8 inputs)."""
    M, C, K, Bq = matrices(p, lift_f, lift_r)
    Mi = np.diag(1.0 / np.diag(M))
    A = np.zeros((8, 8))
    A[:4, 4:] = np.eye(4)
    A[4:, :4] = -Mi @ K
    A[4:, 4:] = -Mi @ C
    B = np.zeros((8, Bq.shape[1]))
    B[4:] = Mi @ Bq
    return A, B


def eigenmodes(p: HalfVehicleParams) -> dict[str, tuple[float, float]]:
    """Damped modes of the linear model: ``{name: (f in Hz, damping ratio)}``, f = |lambda| / 2 pi.

    The two slowest complex pairs are the body modes: ``pitch`` is the one with the larger pitch
    share of kinetic energy, ``heave`` the other; the two fastest are ``wheel_hop_f`` / ``_r``
    by their front/rear wheel share. An overdamped body mode (real eigenvalues) is reported
    with its slower real eigenvalue and damping ratio 1.
    """
    A, _ = state_space(p)
    M = np.diag(matrices(p)[0])
    lam, V = np.linalg.eig(A)
    order = np.argsort(np.abs(lam))
    pairs = [k for k in order if lam[k].imag > 0.0]
    if len(pairs) < 4:  # overdamped body mode(s): take the slowest real eigenvalues instead
        reals = [k for k in order if lam[k].imag == 0.0]
        pairs = sorted(pairs + reals[:2 * (4 - len(pairs)):2], key=lambda k: abs(lam[k]))
    share = [M * np.abs(V[4:, k]) ** 2 / np.sum(M * np.abs(V[4:, k]) ** 2) for k in pairs]

    def fz(k):
        wn = abs(lam[k])
        return (wn / (2.0 * math.pi), min(1.0, -lam[k].real / wn))

    body, hop = [0, 1], [2, 3]
    pi = max(body, key=lambda i: share[i][1])
    hi = body[1 - body.index(pi)]
    fi = max(hop, key=lambda i: share[i][2])
    ri = hop[1 - hop.index(fi)]
    return {"heave": fz(pairs[hi]), "pitch": fz(pairs[pi]), "wheel_hop_f": fz(pairs[fi]),
            "wheel_hop_r": fz(pairs[ri])}


def ride_rates(p: HalfVehicleParams) -> tuple[float, float]:
    """Ride rates RR = k_w k_t / (k_w + k_t) front and rear (eq. 5.67), N/m."""
    return (p.k_wf * p.k_tf / (p.k_wf + p.k_tf), p.k_wr * p.k_tr / (p.k_wr + p.k_tr))


class Outputs(NamedTuple):
    """Algebraic outputs at one instant (HalfVehicleBody FMU outputs besides the state)."""

    y_vf: float
    y_vr: float
    wheel_travel_f: float
    wheel_travel_r: float
    F_wf: float
    F_cf: float
    F_wr: float
    F_cr: float
    F_tf: float
    F_tr: float
    N_f: float
    N_r: float
    dN_f: float
    dN_r: float
    dN_link_r: float
    contact_f: bool
    contact_r: bool


def _tyre(k_t, y_u, y_g, N0, lift_off):
    F = k_t * (y_u - y_g)
    if lift_off and F > N0:
        return N0
    return F


def outputs(p: HalfVehicleParams, state, inputs, tyre_lift_off: bool = False,
            geom: Geometry | None = None) -> Outputs:
    """Outputs for ``state`` (``STATE_NAMES``) and ``inputs`` (``INPUT_NAMES``)."""
    g = geom or geometry(p)
    y_s, th, y_uf, y_ur, z_s, om, z_uf, z_ur = state
    y_gf, y_gr, _a, _FD, F_r, _Fl = inputs
    y_vf, y_vr = y_s + g.l_f * th, y_s - g.l_r * th
    wt_f, wt_r = y_vf - y_uf, y_vr - y_ur
    F_tf = _tyre(p.k_tf, y_uf, y_gf, g.N_f0, tyre_lift_off)
    F_tr = _tyre(p.k_tr, y_ur, y_gr, g.N_r0, tyre_lift_off)
    N_f, N_r = g.N_f0 - F_tf, g.N_r0 - F_tr
    cf = (N_f > 0.0) if tyre_lift_off else (g.N_f0 - p.k_tf * (y_uf - y_gf) > 0.0)
    cr = (N_r > 0.0) if tyre_lift_off else (g.N_r0 - p.k_tr * (y_ur - y_gr) > 0.0)
    return Outputs(y_vf, y_vr, wt_f, wt_r, p.k_wf * wt_f,
                   p.c_wf * (z_s + g.l_f * om - z_uf), p.k_wr * wt_r,
                   p.c_wr * (z_s - g.l_r * om - z_ur), F_tf, F_tr, N_f, N_r,
                   N_f - g.N_f0, N_r - g.N_r0, F_r * g.tan_xi_R, cf, cr)


def energy(p: HalfVehicleParams, state, y_gf: float = 0.0, y_gr: float = 0.0,
           tyre_lift_off: bool = False) -> float:
    """Mechanical energy about equilibrium (kinetic + springs + tyres), J. With held road and
    no external force ``dE/dt = -c_wf (d wt_f/dt)^2 - c_wr (d wt_r/dt)^2``. With
    ``tyre_lift_off`` an airborne tyre's potential continues linearly beyond ``N_t0 / k_t``
    (its force stays ``N_t0``), so the unilateral model's energy obeys the same law."""
    x = np.asarray(state, dtype=float)
    M, _, K, _ = matrices(p)
    q, v = x[:4], x[4:]
    Kt = np.diag([0.0, 0.0, p.k_tf, p.k_tr])
    if not tyre_lift_off:
        yg = np.array([0.0, 0.0, y_gf, y_gr])
        return float(0.5 * v @ M @ v + 0.5 * q @ (K - Kt) @ q + 0.5 * (q - yg) @ Kt @ (q - yg))
    g = geometry(p)
    E = float(0.5 * v @ M @ v + 0.5 * q @ (K - Kt) @ q)
    for d, k_t, N0 in ((q[2] - y_gf, p.k_tf, g.N_f0), (q[3] - y_gr, p.k_tr, g.N_r0)):
        d0 = N0 / k_t
        E += 0.5 * k_t * d * d if d <= d0 else 0.5 * N0 * d0 + N0 * (d - d0)
    return E


def steady_state(p: HalfVehicleParams, a: float = 0.0, F_D: float = 0.0, F_r: float = 0.0,
                 F_link_f: float = 0.0, y_gf: float = 0.0, y_gr: float = 0.0) -> np.ndarray:
    """Equilibrium state for held inputs (linear tyres): ``K q = Bq u``, velocities 0."""
    _, _, K, Bq = matrices(p)
    q = np.linalg.solve(K, Bq[:, :6] @ np.array([y_gf, y_gr, a, F_D, F_r, F_link_f]))
    return np.concatenate([q, np.zeros(4)])


def _zoh(A, B, dt):
    from scipy.linalg import expm

    n, m = B.shape
    Mx = np.zeros((n + m, n + m))
    Mx[:n, :n] = A
    Mx[:n, n:] = B
    E = expm(Mx * dt)
    return E[:n, :n], E[:n, n:]


class Discretisation(lift_off.LiftOffStepping):
    """Exact zero-order-hold stepping (inputs held over each step) with optional lift-off.

    ``(Ad, Bd)`` per step size and contact mode (front, rear airborne) come from one matrix
    exponential and are cached. With lift-off, steps are split into sub-steps no longer than
    ``detect_dt`` and both tyres' contact changes are located by :mod:`lift_off` (as the quarter
    car's; the bounds ``MAX_SUBSTEPS``, ``MAX_RESOLVES``, ``MAX_SWITCHES`` of a step's work count
    both tyres together).
    """

    def __init__(self, p: HalfVehicleParams, dt: float = 1e-3, tyre_lift_off: bool = False,
                 detect_dt: float = 1e-3):
        self.p = p
        self.geom = geometry(p)
        self.dt = check_positive("dt", dt, "s")
        self.tyre_lift_off = bool(tyre_lift_off)
        self.detect_dt = check_positive("detect_dt", detect_dt, "s")
        self._ss = {mode: state_space(p, *mode) for mode in
                    ((False, False), (True, False), (False, True), (True, True))}
        self._cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._stacks: dict[tuple, tuple] = {}
        # tyre i airborne while y_u - y_g > N_t0 / k_t: states y_uf, y_ur (2, 3), their speeds
        # (6, 7), inputs y_gf, y_gr (0, 1)
        self.contacts = (lift_off.Contact(2, 6, 0, self.geom.N_f0 / p.k_tf),
                         lift_off.Contact(3, 7, 1, self.geom.N_r0 / p.k_tr))

    def matrices(self, dt: float | None = None, mode=(False, False)):
        """Cached ``(Ad, Bd)`` for step ``dt`` and airborne ``mode`` (front, rear)."""
        dt = self.dt if dt is None else dt
        key = (dt, mode)
        hit = self._cache.get(key)
        if hit is None:
            check_positive("dt", dt, "s")
            hit = _zoh(*self._ss[mode], dt)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def _u(self, inputs, mode):
        g = self.geom
        return np.array(list(inputs) + [g.N_f0 if mode[0] else 0.0, g.N_r0 if mode[1] else 0.0])

    def step(self, state, inputs, dt: float | None = None) -> np.ndarray:
        """State after ``dt`` (default ``self.dt``) with ``inputs`` (``INPUT_NAMES``) held."""
        dt = self.dt if dt is None else dt
        x = np.asarray(state, dtype=float)
        if not self.tyre_lift_off:
            Ad, Bd = self.matrices(dt)
            return Ad @ x + Bd @ self._u(inputs, (False, False))
        return self._step_lift_off(x, inputs, dt)

    # -- the model's side of lift_off.LiftOffStepping -----------------------------------------
    _mode_inputs = _u

    def _substep_matrices(self, h, mode):
        return self.matrices(h, mode)

    @staticmethod
    def _end(M, x, v):
        return M[0] @ x + M[1] @ v

    def _sample_matrices(self, tau, mode):
        A, B = _zoh(*self._ss[mode], tau)
        return A.tolist(), B.tolist()

    def _flow(self, x, tau, mode, inputs):
        """Exact flow over an arbitrary ``tau`` (uncached; used only around contact switches)."""
        if tau <= 0.0:
            return x
        Ad, Bd = _zoh(*self._ss[mode], tau)
        return Ad @ x + Bd @ self._u(inputs, mode)

    _exact_flow = _flow

    def outputs(self, state, inputs) -> Outputs:
        return outputs(self.p, state, inputs, self.tyre_lift_off, self.geom)

    def derivatives(self, state, inputs) -> tuple:
        """dx/dt = A x + B u of the contact mode of ``state`` (a tyre airborne while its force
        k_t (y_u - y_g) exceeds N_t0, as in :func:`outputs`): the right-hand side the exact
        zero-order hold integrates, as plain floats."""
        x = np.asarray(state, dtype=float)
        g = self.geom
        mode = (bool(self.tyre_lift_off and self.p.k_tf * (x[2] - inputs[0]) > g.N_f0),
                bool(self.tyre_lift_off and self.p.k_tr * (x[3] - inputs[1]) > g.N_r0))
        A, B = self._ss[mode]
        return tuple(float(v) for v in A @ x + B @ self._u(inputs, mode))


def simulate(p: HalfVehicleParams, t, inputs, x0=None, tyre_lift_off: bool = False,
             rtol: float = 1e-10, atol: float = 1e-12, max_step: float = np.inf) -> np.ndarray:
    """Reference solution with ``solve_ivp`` (tests): states at times ``t``.

    ``inputs``: callable ``t -> sequence of INPUT_NAMES values``.
    """
    from scipy.integrate import solve_ivp

    t = np.asarray(t, dtype=float)
    g = geometry(p)
    M, C, K, Bq = matrices(p, False, False)
    Mi = 1.0 / np.diag(M)
    Kw = K - np.diag([0.0, 0.0, p.k_tf, p.k_tr])

    def rhs(tt, x):
        u = np.asarray(inputs(tt), dtype=float)
        q, v = x[:4], x[4:]
        F_tf = _tyre(p.k_tf, q[2], u[0], g.N_f0, tyre_lift_off)
        F_tr = _tyre(p.k_tr, q[3], u[1], g.N_r0, tyre_lift_off)
        f = -Kw @ q - C @ v + Bq[:, 2:6] @ u[2:6]
        f[2] -= F_tf
        f[3] -= F_tr
        return np.concatenate([v, Mi * f])

    x0 = np.zeros(8) if x0 is None else np.asarray(x0, dtype=float)
    sol = solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, rtol=rtol, atol=atol, method="DOP853",
                    max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"reference integration failed: {sol.message}")
    return sol.y.T


#: Signals of :func:`frequency_response`.
RESPONSE_NAMES = ("y_s", "theta", "y_uf", "y_ur", "y_vf", "y_vr", "F_tf", "F_tr")


def frequency_response(p: HalfVehicleParams, f, delay: float = 0.0) -> dict[str, np.ndarray]:
    """Complex gains of the linear model (tyres in contact) to a road sine of unit amplitude
    under the front tyre, ``y_gf = sin(2 pi f t)``, seen by the rear tyre ``delay`` later,
    ``y_gr(t) = y_gf(t - delay)`` (``delay = b / v`` at speed v): ``{name: H(f)}`` for
    :data:`RESPONSE_NAMES` (m/m, rad/m, N/m). ``H = C (i w - A)^-1 (B_f + B_r e^{-i w delay})``.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    A, B = state_space(p)
    g = geometry(p)
    out = {n: np.empty(f.shape, dtype=complex) for n in RESPONSE_NAMES}
    for k, fk in enumerate(f):
        w = 2.0 * math.pi * fk
        e = np.exp(-1j * w * delay)
        X = np.linalg.solve(1j * w * np.eye(8) - A, B[:, 0] + B[:, 1] * e)
        y_s, th, y_uf, y_ur = X[:4]
        for name, v in zip(RESPONSE_NAMES, (y_s, th, y_uf, y_ur, y_s + g.l_f * th,
                                            y_s - g.l_r * th, p.k_tf * (y_uf - 1.0),
                                            p.k_tr * (y_ur - e)), strict=True):
            out[name][k] = v
    return out
