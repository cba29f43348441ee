"""QuarterCar FMU: transient quarter car (thesis sec. 5.6), exact zero-order-hold stepping.

Maps FMI variables onto ``newt_physics.quarter_car``; no equation lives here.
"""

from __future__ import annotations

from newt_fmu_base import POSITIVE, NewtFmuBase, cparam, inp, out, param, physics_param
from newt_physics import quarter_car as qc
from newt_physics.longitudinal import VehicleParams, static_loads
from newt_physics.parameters import parameter_set

_P = parameter_set("baseline")
_N_T0 = static_loads(VehicleParams.from_mapping(_P))[0]  # static front tyre load, N
_ALL = ("y_g", "F_v", "F_u")


class QuarterCar(NewtFmuBase):
    """Two-mass quarter car with external forces on both masses (eq. 5.62-5.65)."""

    DESCRIPTION = ("Newt front quarter car (Lange 2015, sec. 5.6): sprung mass m_v on wheel centre "
                   "rate k_w and damper c_w, unsprung mass m_u on tyre k_t; exact ZOH stepping")
    DEFAULT_STEP = 1e-3
    DEFAULT_STOP = 2.0
    MODEL_EXCHANGE = True
    STATES = (("y_v", "z_v"), ("y_u", "z_u"), ("z_v", "a_v"), ("z_u", "a_u"))
    EVENT_INDICATORS = (("tyre_gap", "m", "tyre lift-off indicator y_u - y_g - N_t0 / k_t, > 0 "
                         "airborne (tyre_lift_off; 1 with the linear tyre)"),)
    VARIABLES = [
        physics_param("m_v", _P, min=POSITIVE),
        physics_param("m_u", _P, min=POSITIVE),
        physics_param("k_w", _P, min=POSITIVE),
        physics_param("c_w", _P, min=0.0),
        physics_param("k_t", _P, min=POSITIVE),
        param("N_t0", _N_T0, "N", "static tyre load (= RigidLongitudinal.N_f0)"),
        param("tyre_lift_off", False,
              description="unilateral tyre contact (false: linear thesis tyre)", type="Boolean"),
        inp("y_g", 0.0, "m", "ground height under the tyre, up, from the static level"),
        inp("F_v", 0.0, "N", "external vertical force on the sprung mass, up"),
        inp("F_u", 0.0, "N", "external vertical force on the unsprung mass, up"),
        out("y_v", "m", "sprung mass displacement from static equilibrium, up"),
        out("y_u", "m", "unsprung mass displacement from static equilibrium, up"),
        out("z_v", "m/s", "sprung mass velocity, up"),
        out("z_u", "m/s", "unsprung mass velocity, up"),
        out("a_v", "m/s2", "sprung mass acceleration, up (eq. 5.64)", depends=("F_v",)),
        out("a_u", "m/s2", "unsprung mass acceleration, up (eq. 5.64)", depends=("y_g", "F_u")),
        out("wheel_travel", "m", "y_v - y_u; positive = extension/rebound (eq. 5.13)"),
        out("F_t", "N", "dynamic tyre force k_t (y_u - y_g) (eq. 5.62)", depends=("y_g",)),
        out("F_w", "N", "dynamic spring force k_w (y_v - y_u) (eq. 5.62)"),
        out("F_c", "N", "damper force c_w (z_v - z_u) (eq. 5.63)"),
        out("N_t", "N", "total tyre normal load N_t0 - F_t", depends=("y_g",)),
        out("contact", description="tyre in compression (N_t > 0)", depends=("y_g",),
            type="Boolean"),
        cparam("RR", "N/m", "ride rate k_w k_t / (k_w + k_t) (eq. 5.67)"),
        cparam("f_n", "Hz", "undamped natural frequency sqrt(RR/m_v)/(2 pi) (eq. 5.68)"),
        cparam("zeta", "1", "damping ratio c_w / sqrt(4 k_w m_v) (eq. 5.69)"),
        cparam("omega_d", "rad/s", "damped natural frequency (eq. 5.70)"),
        cparam("r_k", "1", "stiffness ratio k_t / k_w (eq. 5.71)"),
    ]
    EQUATIONS = [
        ("eq. 5.62", "F_w = k_w (y_v - y_u),  F_t = k_t (y_u - y_g)"),
        ("eq. 5.63", "F_c = c_w (z_v - z_u)"),
        ("eq. 5.64 + external forces",
         "m_v a_v = -F_w - F_c + F_v,  m_u a_u = F_w + F_c - F_t + F_u"),
        ("eq. 5.67-5.71", "RR = k_w k_t/(k_w + k_t), f_n = sqrt(RR/m_v)/(2 pi), "
                          "zeta = c_w/sqrt(4 k_w m_v), "
                          "omega_d = 2 pi f_n sqrt(1 - zeta^2), r_k = k_t/k_w"),
        ("integration", "exact zero-order hold: x(t+h) = e^(A h) x(t) + int_0^h e^(A s) ds B u(t), "
                        "matrices cached per step size; result independent of the communication "
                        "step for piecewise-constant inputs"),
        ("tyre_lift_off", "N_t = N_t0 - F_t >= 0: while airborne F_t = N_t0 (contact switches "
                          "located exactly inside a step)"),
    ]
    CONVENTIONS = [
        "y_v, y_u, y_g positive up, from static equilibrium (gravity cancelled by the preload).",
        "Element forces positive = extension from the static state; F_v, F_u positive up.",
        "wheel_travel = y_v - y_u: positive = rebound/extension, negative = jounce/dive.",
        "N_t = N_t0 - F_t is the total tyre load (N_t0 from RigidLongitudinal.N_f0).",
    ]

    def _build(self):
        p = qc.QuarterCarParams.from_mapping(self._parameter_map())
        self._p = p
        self._disc = qc.Discretisation(p, type(self).DEFAULT_STEP,
                                       tyre_lift_off=bool(self.tyre_lift_off), N_t0=self.N_t0)
        self._disc.matrices()  # compute the default-step matrices now, not in the first step
        self.RR = qc.ride_rate(p)
        self.f_n = qc.natural_frequency(p)
        self.zeta = qc.damping_ratio(p)
        self.omega_d = qc.damped_frequency(p)
        self.r_k = qc.stiffness_ratio(p)

    def _initial_state(self):
        # static equilibrium + the step size whose matrices the last step used (part of the
        # state: saved, restored and left unchanged by a discarded step like the rest)
        self._state = (0.0, 0.0, 0.0, 0.0, type(self).DEFAULT_STEP)

    def _advance(self, t, h):
        s = self._state
        h_used = s[4]
        if h != h_used and abs(h - h_used) <= 1e-9 * h_used:
            # A master that forms the step as a difference of float times passes e.g.
            # 0.010000000000000009 for 0.01: use the cached matrices of the step it means
            # (relative difference <= 1e-9) instead of a new matrix exponential per step.
            h = h_used
        self._state = (*self._disc.step(s[:4], self.y_g, self.F_v, self.F_u, h), h)

    def _evaluate(self):
        s = self._state[:4]
        self.y_v, self.y_u, self.z_v, self.z_u = s
        o = self._disc.derived_outputs(s, (self.y_g, self.F_v, self.F_u))
        (self.a_v, self.a_u, self.wheel_travel, self.F_t, self.F_w, self.F_c, self.N_t,
         self.contact) = o
        return s + o[:7]
