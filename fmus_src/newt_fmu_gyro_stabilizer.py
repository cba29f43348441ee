"""GyroStabilizer FMU: stand-in for the Simulink gyroscopic balancing model (gyro slot).

Maps FMI variables onto ``newt_physics.gyro``; no equation lives here. Its connectors are the
gyro slot's (``ssp/slots/gyro.json``, ``ssp/gyro_slot.md``), so the Simulink FMU can replace it
without touching the SSD. Unlike a Simulink fixed-step export it accepts any communication step
(adaptive integration inside the step).
"""

from __future__ import annotations

from newt_fmu_base import POSITIVE, NewtFmuBase, cparam, inp, out, param, physics_param
from newt_physics import gyro
from newt_physics.parameters import VEHICLE

_V = VEHICLE
_G = gyro.GYRO
_FEED = ("z_v", "enable")


class GyroStabilizer(NewtFmuBase):
    """Roll of Newt balanced by a single-gimbal control-moment gyroscope (PD + gimbal centring)."""

    DESCRIPTION = ("Newt roll balance by a control-moment gyroscope (stand-in for the Simulink "
                   "gyro model; gyro slot ssp/slots/gyro.json): inverted pendulum on the tyre "
                   "contact line (m, h_g from Tables 4.1/4.2), 25 kg gyro unit (Table 4.1), "
                   "adaptive integration")
    DEFAULT_STEP = 1e-3
    DEFAULT_STOP = 10.0
    VARIABLES = [
        physics_param("m", _V, min=POSITIVE),
        physics_param("g", _V, min=POSITIVE),
        physics_param("h_g", _V, min=POSITIVE),
        physics_param("b", _V, min=POSITIVE),
        physics_param("x_g", _V, min=0.0),
        physics_param("k_x", _G, min=0.0),
        physics_param("m_s", _G, min=POSITIVE),
        physics_param("r_s", _G, min=POSITIVE),
        physics_param("Omega_s", _G),
        physics_param("I_g", _G, min=POSITIVE),
        physics_param("omega_srv", _G, min=0.0),
        physics_param("omega_n", _G, min=POSITIVE),
        physics_param("zeta", _G, min=POSITIVE),
        physics_param("a_c", _G, min=0.0),
        physics_param("phi_max", _G, min=gyro.ANGLE_LIMITS[0], max=gyro.ANGLE_LIMITS[1]),
        physics_param("delta_max", _G, min=gyro.ANGLE_LIMITS[0], max=gyro.ANGLE_LIMITS[1]),
        param("phi0", 0.0, "rad", "initial roll angle (released from rest)"),
        param("M_pulse", 0.0, "N.m", "test gust: rectangular roll-moment pulse added to M_dist"),
        param("t_pulse", 1.0, "s", "test gust start time", min=0.0),
        param("T_pulse", 0.2, "s", "test gust duration", min=0.0),
        inp("v", 0.0, "m/s",
            "forward speed (slot input; not used by this straight-line roll model)"),
        inp("a", 0.0, "m/s2", "longitudinal acceleration (slot input; not used by this model)"),
        inp("y_v", 0.0, "m", "front sprung displacement, up (raises the CoG by y_v (b - x_g)/b)"),
        inp("z_v", 0.0, "m/s", "front sprung velocity, up (pitch rate -z_v/b about +y)"),
        inp("M_dist", 0.0, "N.m", "disturbance roll moment about +x"),
        inp("F_lat", 0.0, "N",
            "lateral disturbance force at CoG height, positive to the left (+y)"),
        inp("enable", True, description="balancing controller on", type="Boolean"),
        out("phi", "rad", "roll angle, positive = leaning right (about +x)"),
        out("phi_dot", "rad/s", "roll rate"),
        out("delta", "rad", "gimbal angle about +y (0 = spin axis vertical)"),
        out("delta_dot", "rad/s", "gimbal rate relative to the body"),
        out("M_roll", "N.m", "gyro precession moment on the body about +x", depends=("z_v",)),
        out("T_gimbal", "N.m", "gimbal motor torque", depends=("enable",)),
        out("M_pitch", "N.m", "gyro reaction on the body about +y (nose down)",
            depends=("enable",)),
        out("M_yaw", "N.m", "gyro reaction on the body about +z", depends=("z_v",)),
        out("dN_f_gyro", "N", "front normal-load change M_pitch / b", depends=("enable",)),
        out("mode", description="0 = disabled (gimbal held), 1 = balancing", depends=("enable",),
            type="Integer"),
        cparam("I_x", "kg.m2", "roll inertia about the contact line m (h_g^2 + k_x^2)"),
        cparam("H", "N.m.s", "flywheel spin momentum m_s r_s^2 / 2 * Omega_s"),
        cparam("K_p", "N.m", "roll gain (N.m per rad), from omega_n, zeta, a_c"),
        cparam("K_d", "N.m.s", "roll-rate gain (N.m per rad/s)"),
        cparam("K_c", "1/s", "gimbal centring gain"),
        # the time derivatives of the rates (Model Exchange's derivatives), with the test gust
        out("phi_ddot", "rad/s2", "roll acceleration dphi_dot/dt", nominal=1.0,
            depends=("y_v", "z_v", "M_dist", "F_lat", "enable")),
        out("delta_ddot", "rad/s2", "gimbal acceleration ddelta_dot/dt", nominal=1.0,
            depends=("y_v", "z_v", "M_dist", "F_lat", "enable")),
    ]
    MODEL_EXCHANGE = True
    STATES = (("phi", "phi_dot"), ("phi_dot", "phi_ddot"), ("delta", "delta_dot"),
              ("delta_dot", "delta_ddot"))
    EQUATIONS = [
        ("roll (inverted pendulum)",
         "I_x phi'' = m g h sin(phi) + M_roll + M_dist - h cos(phi) F_lat, "
         "h = h_g + y_v (b - x_g)/b"),
        ("gyro precession", "M_roll = -H cos(delta) (delta' + theta'), theta' = -z_v / b"),
        ("gimbal", "I_g delta'' = T_gimbal + H cos(delta) phi'"),
        ("control", "u = (K_p phi + K_d phi')/H + K_c delta; T_gimbal = I_g omega_srv (u - delta') "
                    "- H cos(delta) phi'"),
        ("reactions", "M_pitch = -T_gimbal, dN_f_gyro = M_pitch / b, "
                      "M_yaw = H sin(delta) (delta' + theta')"),
        ("integration", "inputs held over the step; Dormand-Prince 5(4), adaptive internal steps "
                        "(rtol 1e-9), split at the test-gust edges: independent of the step size"),
    ]
    CONVENTIONS = [
        "Body frame x forward, y left, z up; phi > 0 = leaning right; delta about +y.",
        "F_lat positive to the left; M_dist, M_roll about +x; M_pitch about +y (nose down).",
        "Leaving |phi| < phi_max (capsize) or |delta| < delta_max fails the step (fmi2Discard, "
        "logged).",
    ]

    def _build(self):
        # the physics-table parameters (not the initial roll and the test gust)
        p = gyro.gyro_parameters({n: v for n, v in self._parameter_map().items()
                                  if n in _V or n in _G})
        self._p = p
        self._pulse = gyro.Pulse(float(self.M_pulse), float(self.t_pulse), float(self.T_pulse))
        self.I_x, self.H, self.K_p, self.K_d, self.K_c = p.I_x, p.H, p.K_p, p.K_d, p.K_c

    def _initial_state(self):
        x = gyro.GyroState(phi=float(self.phi0))
        gyro.check_limits(x, self._p)
        # + last internal step (restored with the state: reproducible) + the state's time
        self._state = (*x, 0.0, float(self._t))

    def _inputs(self) -> gyro.GyroInputs:
        return gyro.GyroInputs(self.y_v, self.z_v, self.M_dist, self.F_lat, bool(self.enable))

    def _advance(self, t, h):
        s = self._state
        x, h_last = gyro.advance_interval(gyro.GyroState(*s[:4]), self._inputs(), t, h, self._p,
                                          self._pulse, s[4] or None)
        self._state = (*x, h_last, t + h)

    def _evaluate(self):
        o = gyro.outputs(gyro.GyroState(*self._state[:4]), self._inputs(), self._p)
        (self.phi, self.phi_dot, self.delta, self.delta_dot, self.M_roll, self.T_gimbal,
         self.M_pitch, self.M_yaw, self.dN_f_gyro, self.mode) = o
        u = self._inputs()  # the right-hand side at the state's time, the gust included
        u = u._replace(M_dist=u.M_dist + self._pulse.moment(self._state[5]))
        d = gyro.derivatives(gyro.GyroState(*self._state[:4]), u, self._p)
        self.phi_ddot, self.delta_ddot = d[1], d[3]
