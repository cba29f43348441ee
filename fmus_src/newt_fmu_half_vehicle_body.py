"""HalfVehicleBody FMU: pitch-plane sprung body, rear swing-arm corner and both unsprung masses
(thesis sec. 5.6, 6.1, Table 6.1), exact zero-order-hold stepping.

Maps FMI variables onto ``newt_physics.half_vehicle``; no equation lives here. The front
linkage stays in FrontKinematics (its ``F_u`` is this FMU's ``F_link_f``), the longitudinal
motion in RigidLongitudinal (``a``, ``F_D``, ``F_r``), the road in two RoadProfile instances (the
rear one sees ``x - b``).
"""

from __future__ import annotations

from newt_fmu_base import NewtFmuBase, cparam, inp, out, param, physics_param
from newt_physics import half_vehicle as hv
from newt_physics.parameters import parameter_set

_P = parameter_set("half-vehicle")
_ROAD_F, _ROAD_R = ("y_gf",), ("y_gr",)
_ALL_INPUTS = ("y_gf", "y_gr", "a", "F_D", "F_r", "F_link_f")


class HalfVehicleBody(NewtFmuBase):
    """Sprung body (heave, pitch) on the front corner and the Table 6.1 rear swing arm."""

    DESCRIPTION = ("Newt pitch-plane half vehicle (Lange 2015 sec. 7.2's proposed refinement): "
                   "sprung heave and pitch, front and rear unsprung masses and tyres, rear single "
                   "swing arm of Table 6.1; load transfer from the inertial loads; exact ZOH")
    DEFAULT_STEP = 1e-3
    DEFAULT_STOP = 2.0
    VARIABLES = [
        physics_param("m", _P, note="whole vehicle (= RigidLongitudinal.m)", min=0.0),
        physics_param("g", _P, min=0.0),
        physics_param("x_g", _P, note="whole vehicle", min=0.0),
        physics_param("h_g", _P, note="whole vehicle", min=0.0),
        physics_param("b", _P, min=0.0),
        physics_param("h_p", _P, note="height of the drag force"),
        physics_param("m_uf", _P, min=0.0),
        physics_param("m_ur", _P, min=0.0),
        physics_param("I_y", _P, min=0.0),
        physics_param("k_wf", _P, min=0.0),
        physics_param("c_wf", _P, min=0.0),
        physics_param("k_tf", _P, min=0.0),
        physics_param("k_wr", _P, min=0.0),
        physics_param("c_wr", _P, min=0.0),
        physics_param("k_tr", _P, min=0.0),
        physics_param("yA", _P, note="front wheel centre height", min=0.0),
        physics_param("z_wr", _P, min=0.0),
        physics_param("x_Pr", _P, min=0.0),
        physics_param("z_Pr", _P, min=0.0),
        physics_param("BR_rear", _P, note="only for the calculated ALR", min=0.0, max=1.0),
        param("tyre_lift_off", False,
              description="unilateral tyre contact on both wheels (false: linear tyres)",
              type="Boolean"),
        inp("y_gf", 0.0, "m", "ground height under the front tyre, up (RoadProfile.y_g)"),
        inp("y_gr", 0.0, "m", "ground height under the rear tyre, up (RoadProfile at x - b)"),
        inp("a", 0.0, "m/s2", "longitudinal acceleration (RigidLongitudinal.a)"),
        inp("F_D", 0.0, "N", "aerodynamic drag, acting at h_p (RigidLongitudinal.F_D)"),
        inp("F_r", 0.0, "N", "rear longitudinal tyre force, forward (RigidLongitudinal.F_r)"),
        inp("F_link_f", 0.0, "N", "front linkage jacking force F_f tan(xi_F), up on the wheel, "
            "down on the body (FrontKinematics.F_u)"),
        out("y_s", "m", "sprung CoG height change from static equilibrium, up"),
        out("theta", "rad", "pitch angle, positive nose up", nominal=0.01),
        out("y_uf", "m", "front wheel centre displacement, up"),
        out("y_ur", "m", "rear wheel centre displacement, up"),
        out("z_s", "m/s", "sprung CoG vertical velocity, up"),
        out("omega", "rad/s", "pitch rate, positive nose up", nominal=0.1),
        out("z_uf", "m/s", "front wheel centre velocity, up"),
        out("z_ur", "m/s", "rear wheel centre velocity, up"),
        out("y_vf", "m", "body displacement at the front axle y_s + l_f theta, up"),
        out("y_vr", "m", "body displacement at the rear axle y_s - l_r theta, up"),
        out("wheel_travel_f", "m", "y_vf - y_uf, positive = extension (FrontKinematics input)"),
        out("wheel_travel_r", "m", "y_vr - y_ur, positive = extension"),
        out("F_wf", "N", "front dynamic spring force k_wf wheel_travel_f (eq. 5.62)"),
        out("F_cf", "N", "front damper force (eq. 5.63)"),
        out("F_wr", "N", "rear dynamic spring force k_wr wheel_travel_r"),
        out("F_cr", "N", "rear damper force"),
        out("F_tf", "N", "front dynamic tyre force k_tf (y_uf - y_gf)", depends=_ROAD_F),
        out("F_tr", "N", "rear dynamic tyre force k_tr (y_ur - y_gr)", depends=_ROAD_R),
        out("N_f", "N", "total front tyre load N_f0 - F_tf", depends=_ROAD_F),
        out("N_r", "N", "total rear tyre load N_r0 - F_tr", depends=_ROAD_R),
        out("dN_f", "N", "N_f - N_f0, positive = more front load (FrontKinematics input)",
            depends=_ROAD_F),
        out("dN_r", "N", "N_r - N_r0, positive = more rear load", depends=_ROAD_R),
        out("dN_link_r", "N", "rear load change carried by the swing arm F_r tan(xi_R)",
            depends=("F_r",)),
        out("contact_f", description="front tyre in compression (N_f > 0)", depends=_ROAD_F,
            type="Boolean"),
        out("contact_r", description="rear tyre in compression (N_r > 0)", depends=_ROAD_R,
            type="Boolean"),
        cparam("m_s", "kg", "sprung mass m - m_uf - m_ur"),
        cparam("l_f", "m", "sprung CoG behind the front axle"),
        cparam("h_s", "m", "sprung CoG height above ground"),
        cparam("N_f0", "N", "static front tyre load m g (b - x_g) / b"),
        cparam("N_r0", "N", "static rear tyre load m g x_g / b"),
        cparam("tan_xi_R", "1", "rear anti-lift line slope z_Pr / (b - x_Pr) (IC = pivot)"),
        cparam("ALR", "1", "anti-lift ratio BR_rear tan(xi_R) b / h_g (eq. 6.1)"),
        cparam("f_heave", "Hz", "heave mode frequency of the linear model"),
        cparam("f_pitch", "Hz", "pitch mode frequency of the linear model"),
        cparam("zeta_heave", "1", "heave mode damping ratio"),
        cparam("zeta_pitch", "1", "pitch mode damping ratio"),
        # the time derivatives of the velocity states (Model Exchange's derivatives)
        out("a_s", "m/s2", "sprung CoG vertical acceleration dz_s/dt, up", depends=_ALL_INPUTS),
        out("alpha", "rad/s2", "pitch acceleration domega/dt, positive nose up", nominal=1.0,
            depends=_ALL_INPUTS),
        out("a_uf", "m/s2", "front wheel centre acceleration dz_uf/dt, up", depends=_ALL_INPUTS),
        out("a_ur", "m/s2", "rear wheel centre acceleration dz_ur/dt, up", depends=_ALL_INPUTS),
    ]
    MODEL_EXCHANGE = True
    STATES = (("y_s", "z_s"), ("theta", "omega"), ("y_uf", "z_uf"), ("y_ur", "z_ur"),
              ("z_s", "a_s"), ("omega", "alpha"), ("z_uf", "a_uf"), ("z_ur", "a_ur"))
    EVENT_INDICATORS = (
        ("tyre_gap_f", "m", "front tyre lift-off indicator y_uf - y_gf - N_f0 / k_tf, > 0 "
         "airborne (tyre_lift_off; 1 with linear tyres)"),
        ("tyre_gap_r", "m", "rear tyre lift-off indicator y_ur - y_gr - N_r0 / k_tr, > 0 "
         "airborne (tyre_lift_off; 1 with linear tyres)"))
    EQUATIONS = [
        ("geometry", "m_s = m - m_uf - m_ur, m x_g = m_s l_f + m_ur b, "
                     "m h_g = m_s h_s + m_uf yA + m_ur z_wr"),
        ("corners (eq. 5.62-5.63)", "wheel_travel = y_v - y_u, F_w = k_w wheel_travel, "
                                    "F_c = c_w d(wheel_travel)/dt, F_t = k_t (y_u - y_g)"),
        ("pitch moment", "I_y theta'' = ... + m a h_g + F_D h_p (d'Alembert loads of all "
                         "masses, ground reaction m a + F_D; eq. 5.6/5.8 in steady state)"),
        ("front linkage (sec. 5.3)", "F_link_f = F_f tan(xi_F) up on the wheel, down on the body"),
        ("rear swing arm (sec. 6.1, eq. 6.1)", "tan(xi_R) = z_Pr / (b - x_Pr); "
                                               "dN_link_r = F_r tan(xi_R) up on the body"),
        ("integration", "exact zero-order hold x(t+h) = e^(A h) x + int e^(A s) ds B u, cached "
                        "per step size and contact mode"),
    ]
    CONVENTIONS = [
        "Displacements from static equilibrium, positive up; theta positive nose up.",
        "wheel_travel positive = extension; element forces positive = extension.",
        "F_link_f, F_r, a: as FrontKinematics.F_u, RigidLongitudinal.F_r, RigidLongitudinal.a.",
        "Flat-road longitudinal model: incline and aerodynamic lift are not in the pitch moment.",
    ]

    def _build(self):
        p = hv.HalfVehicleParams.from_mapping(self._parameter_map())
        self._p = p
        self._disc = hv.Discretisation(p, type(self).DEFAULT_STEP,
                                       tyre_lift_off=bool(self.tyre_lift_off))
        self._disc.matrices()  # the default-step matrices now, not in the first step
        g = self._disc.geom
        self.m_s, self.l_f, self.h_s = g.m_s, g.l_f, g.h_s
        self.N_f0, self.N_r0, self.tan_xi_R = g.N_f0, g.N_r0, g.tan_xi_R
        self.ALR = hv.anti_lift_ratio(p, self.BR_rear)
        modes = hv.eigenmodes(p)
        self.f_heave, self.zeta_heave = modes["heave"]
        self.f_pitch, self.zeta_pitch = modes["pitch"]

    def _initial_state(self):
        self._state = (0.0,) * 8  # static equilibrium
        self._h = type(self).DEFAULT_STEP

    def _inputs(self):
        return (self.y_gf, self.y_gr, self.a, self.F_D, self.F_r, self.F_link_f)

    def _advance(self, t, h):
        if h != self._h:
            # a step formed as a difference of float times: keep the cached matrices
            if abs(h - self._h) <= 1e-9 * self._h:
                h = self._h
            else:
                self._h = h
        x = self._disc.step(self._state, self._inputs(), h)
        self._state = tuple(float(v) for v in x)

    def _get_internal(self):
        return list(self._state) + [self._h]

    def _set_internal(self, internal):
        self._state = tuple(internal[:8])
        self._h = internal[8]

    def _evaluate(self):
        s = self._state
        (self.y_s, self.theta, self.y_uf, self.y_ur,
         self.z_s, self.omega, self.z_uf, self.z_ur) = s
        o = self._disc.outputs(s, self._inputs())
        (self.y_vf, self.y_vr, self.wheel_travel_f, self.wheel_travel_r, self.F_wf, self.F_cf,
         self.F_wr, self.F_cr, self.F_tf, self.F_tr, self.N_f, self.N_r, self.dN_f, self.dN_r,
         self.dN_link_r, self.contact_f, self.contact_r) = o
        d = self._disc.derivatives(s, self._inputs())
        self.a_s, self.alpha, self.a_uf, self.a_ur = d[4:]
        return s + o[:15] + tuple(d[4:])
