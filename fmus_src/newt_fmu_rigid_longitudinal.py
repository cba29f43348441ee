"""RigidLongitudinal FMU: rigid vehicle model (thesis sec. 5.1) driven by wheel torques.

Maps FMI variables onto ``newt_physics.longitudinal``; no equation lives here.
"""

from __future__ import annotations

from newt_fmu_base import POSITIVE, NewtFmuBase, cparam, inp, out, param, physics_param
from newt_physics import longitudinal as lo
from newt_physics.errors import check_finite, check_positive
from newt_physics.parameters import parameter_set

_P = parameter_set("baseline")
_TQ = ("T_f", "T_r", "psi")
# FMI nominal of the position: the thesis manoeuvre covers some 500 m (speed: 100 kph)
_X_NOMINAL = 100.0


class RigidLongitudinal(NewtFmuBase):
    """Rigid 2D vehicle: x, v from wheel torques (exact for held inputs), loads and forces."""

    DESCRIPTION = ("Newt rigid longitudinal vehicle model (Lange 2015, sec. 5.1): speed and "
                   "position from wheel torques, normal loads, load transfer, tyre forces, power")
    DEFAULT_STEP = 1e-3
    DEFAULT_STOP = 10.0
    MODEL_EXCHANGE = True
    STATES = (("x", "v"), ("v", "a"))
    EVENT_INDICATORS = (("stop_indicator", "m/s", "the speed v: the stop into the braking "
                         "hold where it reaches 0"),)
    VARIABLES = [
        physics_param("m", _P, min=POSITIVE),
        physics_param("g", _P, min=POSITIVE),
        physics_param("A", _P, min=0.0),
        physics_param("C_D", _P, min=0.0),
        physics_param("C_L", _P),
        physics_param("C_R", _P, min=0.0),
        physics_param("rho", _P, min=0.0),
        physics_param("r_t", _P, min=POSITIVE),
        physics_param("x_g", _P, min=POSITIVE),
        physics_param("h_g", _P, min=POSITIVE),
        physics_param("b", _P, min=POSITIVE),
        physics_param("x_p", _P),
        physics_param("h_p", _P),
        param("x0", 0.0, "m", "initial position"),
        param("v0", 0.0, "m/s", "initial speed (>= 0)", min=0.0),
        inp("T_f", 0.0, "N.m", "front wheel torque (positive tractive, negative braking)"),
        inp("T_r", 0.0, "N.m", "rear wheel torque (positive tractive, negative braking)"),
        inp("psi", 0.0, "rad", "road incline (positive uphill)"),
        out("x", "m", "position, forward", nominal=_X_NOMINAL),
        out("v", "m/s", "speed (>= 0)", nominal=27.8),
        out("a", "m/s2", "acceleration (eq. 5.10 solved for x'')", depends=_TQ),
        out("N_f", "N", "front normal load (eq. 5.8)", depends=_TQ),
        out("N_r", "N", "rear normal load (eq. 5.6)", depends=_TQ),
        out("dN", "N", "dynamic load transfer m a h_g / b (eq. 5.12), positive in acceleration",
            depends=_TQ),
        out("dN_f", "N", "N_f - N_f0: front load change from static, positive = more front load",
            depends=_TQ),
        out("F_D", "N", "aerodynamic drag (eq. 5.1)"),
        out("F_f", "N", "front longitudinal tyre force (T_f / r_t while rolling)", depends=_TQ),
        out("F_r", "N", "rear longitudinal tyre force (T_r / r_t while rolling)", depends=_TQ),
        out("P_f", "W", "front wheel power T_f v / r_t", depends=("T_f",)),
        out("P_r", "W", "rear wheel power T_r v / r_t", depends=("T_r",)),
        out("mu_f", "1", "front adhesion utilisation F_f / N_f", depends=_TQ),
        out("mu_r", "1", "rear adhesion utilisation F_r / N_r", depends=_TQ),
        cparam("N_f0", "N", "static flat-road front load m g (b - x_g) / b"),
        cparam("N_r0", "N", "static flat-road rear load m g x_g / b"),
    ]
    EQUATIONS = [
        ("eq. 5.1-5.2", "F_D = 1/2 rho v^2 A C_D,  F_L = 1/2 rho v^2 A C_L"),
        ("eq. 5.6, 5.8",
         "N_r = (m g (h_g sin psi + x_g cos psi) + F_D h_p - F_L x_p)/b + m a h_g/b; "
         "N_f = (m g ((b - x_g) cos psi - h_g sin psi) - F_D h_p - F_L (b - x_p))/b - m a h_g/b"),
        ("eq. 5.9-5.10", "m a = (T_f + T_r)/r_t - C_R (N_f + N_r) - m g sin psi - F_D"),
        ("eq. 5.12", "dN = m a h_g / b"),
        ("integration", "dv/dt = a0 - k v^2 solved in closed form for held T_f, T_r, psi (tanh/tan "
                        "solution), so x, v do not depend on the communication step; at standstill "
                        "brakes and rolling resistance hold (never drive backwards)"),
    ]
    CONVENTIONS = [
        "x forward, v >= 0 (the model moves forward only).",
        "T_f, T_r positive = tractive, negative = braking; F_f, F_r positive forward.",
        "dN positive in acceleration (load to the rear); dN_f positive = more load on the front.",
        "psi positive uphill.",
    ]

    def _build(self):
        veh = lo.VehicleParams.from_mapping(self._parameter_map())
        self._veh = veh
        check_finite("x0", self.x0, "m")
        check_positive("v0", self.v0, "m/s", allow_zero=True)
        self.N_f0, self.N_r0 = lo.static_loads(veh)

    def _initial_state(self):
        self._state = (float(self.x0), float(self.v0))

    def _advance(self, t, h):
        x, v = self._state
        self._state = lo.propagate(x, v, self.T_f, self.T_r, self.psi, h, self._veh)

    def _evaluate(self):
        x, v = self._state
        self.x = x  # x, v are checked by propagate (finite, v >= 0)
        self.v = v
        o = lo.outputs(x, v, self.T_f, self.T_r, self.psi, self._veh)
        # in LongitudinalOutputs' field order; F_L, R_f, R_r are not outputs of the FMU
        (self.a, self.N_f, self.N_r, self.dN, self.dN_f, self.F_D, _, self.F_f, self.F_r, _, _,
         self.P_f, self.P_r, self.mu_f, self.mu_r) = o
        return o
