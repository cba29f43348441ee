"""FrontKinematics FMU: four-bar front linkage and anti-dive split (thesis sec. 5.2, 5.3).

Maps FMI variables onto ``newt_physics.kinematics`` and ``newt_physics.antidive``; no equation
lives here. Purely algebraic (no state): every output is a function of the current inputs.
"""

from __future__ import annotations

import math

from newt_fmu_base import POSITIVE, NewtFmuBase, inp, out, physics_param
from newt_physics import antidive as ad
from newt_physics import kinematics as kin
from newt_physics.errors import GeometryError, check_positive, check_range
from newt_physics.parameters import parameter_set

_P = parameter_set("baseline")
_WT = ("wheel_travel",)
_LINK = 0.3  # FMI nominal of the linkage points: the link lengths are 0.2-0.4 m (Table 5.8)
_WT_F = ("wheel_travel", "F_f")
_ALL = ("wheel_travel", "F_f", "dN_f")
_CLOSURE_SAMPLES = 501  # appendix IV resolution for the initialisation closure check


class FrontKinematics(NewtFmuBase):
    """Linkage pose, instant centre, anti-dive ratio and load split at the current wheel travel."""

    DESCRIPTION = ("Newt front four-bar linkage kinematics and anti-dive (Lange 2015, "
                   "sec. 5.2-5.3): hardpoints, angles, instant centre, ADR and the linkage/spring "
                   "split of the front load change")
    DEFAULT_STEP = 1e-3
    DEFAULT_STOP = 1.0
    MODEL_EXCHANGE = True
    VARIABLES = [
        physics_param("L1", _P, min=POSITIVE),
        physics_param("L2", _P, min=POSITIVE),
        physics_param("L3", _P, min=POSITIVE),
        physics_param("L4", _P, min=POSITIVE),
        physics_param("phi", _P),
        physics_param("y0s", _P, min=POSITIVE),
        physics_param("yA", _P, min=POSITIVE),
        physics_param("b", _P, min=POSITIVE),
        physics_param("h_g", _P, note="at ride height", min=POSITIVE),
        physics_param("BR_front", _P, note="used in the ADR (eq. 5.28)", min=0.0, max=1.0),
        physics_param("travel", _P, note="checked for closure at initialisation", min=0.0),
        inp("wheel_travel", 0.0, "m", "wheel travel Delta y0, positive = extension (eq. 5.13)"),
        inp("F_f", 0.0, "N", "front longitudinal tyre force, positive forward"),
        inp("dN_f", 0.0, "N", "front normal load change from static, positive = more load"),
        out("Ax", "m", "wheel centre A, local x (eq. 5.21)", depends=_WT,
            nominal=_LINK),
        out("Ay", "m", "wheel centre A, local y (eq. 5.24)", depends=_WT,
            nominal=_LINK),
        out("Bx", "m", "torque arm/strut joint B, local x (eq. 5.23)", depends=_WT,
            nominal=_LINK),
        out("By", "m", "torque arm/strut joint B, local y (eq. 5.26)", depends=_WT,
            nominal=_LINK),
        out("Cx", "m", "chassis strut pivot C, local x (eq. 5.22)", nominal=_LINK),
        out("Cy", "m", "chassis strut pivot C, local y (eq. 5.25)", nominal=_LINK),
        out("theta1", "rad", "swing arm angle from the downward vertical (eq. 5.14)",
            depends=_WT, nominal=1.0),
        out("theta3", "rad", "torque strut angle (eq. 5.16)",
            depends=_WT, nominal=1.0),
        out("gamma", "rad", "torque arm (steering axis) angle (eq. 5.27)",
            depends=_WT, nominal=1.0),
        out("IC_x", "m", "instant centre behind the contact patch (Fig. 5.5)", depends=_WT,
            nominal=1.0),
        out("IC_y", "m", "instant centre above the wheel centre (Fig. 5.5)", depends=_WT,
            nominal=1.0),
        out("xi_F", "rad", "anti-dive angle (eq. 5.29)", depends=_WT),
        out("ADR", "1", "anti-dive ratio BR_front tan(xi_F) b / (h_g + wheel_travel) (eq. 5.28)",
            depends=_WT),
        out("dN_link", "N", "front load change carried by the linkage, -F_f tan(xi_F)",
            depends=_WT_F),
        out("dN_spring", "N", "front load change carried by the spring, dN_f - dN_link",
            depends=_ALL),
        out("F_v", "N", "force on the sprung mass for QuarterCar, -dN_spring", depends=_ALL),
        out("F_u", "N", "force on the unsprung mass for QuarterCar, -dN_link", depends=_WT_F),
        out("wheel_shift_x", "m", "horizontal wheel centre shift Ax - Ax(ride height)",
            depends=_WT),
        out("dgamma", "rad", "steering axis angle change gamma - gamma(ride height)", depends=_WT),
    ]
    EQUATIONS = [
        ("eq. 5.13-5.14", "y0 = y0s + wheel_travel, cos(theta1) = (y0 - yA) / L1"),
        ("eq. 5.17-5.26", "C = (-L4 sin phi, L4 cos phi); B from |AB| = L2, |CB| = L3 "
                          "(assembly branch of Fig. 5.2)"),
        ("eq. 5.27", "tan(gamma) = (Ax - Bx) / (By - Ay)"),
        ("eq. 5.29-5.40", "IC = line OA x line CB; tan(xi_F) = (IC_y + yA) / IC_x"),
        ("eq. 5.28", "ADR = BR_front tan(xi_F) b / (h_g + wheel_travel)"),
        ("sec. 5.3 (load split)", "dN_link = -F_f tan(xi_F), dN_spring = dN_f - dN_link, "
                                  "F_v = -dN_spring, F_u = -dN_link"),
    ]
    CONVENTIONS = [
        "Local frame (Fig. 5.2): origin at the swing-arm pivot O, x forward, y up.",
        "wheel_travel positive = extension/rebound, negative = jounce/dive.",
        "dN_link positive = the linkage supports the body (braking F_f < 0 gives anti-dive).",
        "F_v, F_u positive up (QuarterCar inputs).",
    ]

    def _build(self):
        geom = kin.Geometry.from_mapping(self._parameter_map())
        check_positive("b", self.b, "m")
        check_positive("h_g", self.h_g, "m")
        check_range("BR_front", self.BR_front, 0.0, 1.0)
        travel = check_positive("travel", self.travel, "m", allow_zero=True)
        if travel >= self.h_g:
            raise GeometryError(f"travel = {travel:g} m reaches the CoG height "
                                f"h_g = {self.h_g:g} m")
        # the linkage must close over the whole +-travel range (raises naming the travel)
        kin.sweep(geom, travel, _CLOSURE_SAMPLES)
        self._geom = geom
        self._ride = kin.ride_height_pose(geom)
        self.Cx = geom.Cx
        self.Cy = geom.Cy

    def _initial_state(self):
        self._state = ()  # algebraic: no state

    def _advance(self, t, h):
        pass

    def _evaluate(self):
        geom = self._geom
        wt = self.wheel_travel
        pose = kin.solve(geom, wt)
        self.Ax = pose.Ax
        self.Ay = pose.Ay
        self.Bx = pose.Bx
        self.By = pose.By
        self.theta1 = pose.theta1
        self.theta3 = pose.theta3
        self.gamma = pose.gamma
        self.IC_x, self.IC_y, t = ad.instant_centre_and_tan_xi_F(pose, geom.yA)
        self.xi_F = math.atan(t)  # = antidive.xi_F(pose, yA), without recomputing tan(xi_F)
        self.ADR = ad.adr_from_tan(t, wt, self.BR_front, self.b, self.h_g)
        self.dN_link, self.dN_spring, self.F_v, self.F_u = ad.load_split(t, self.F_f, self.dN_f)
        self.wheel_shift_x = kin.wheel_shift_x(pose, geom)
        self.dgamma = kin.steering_axis_change(pose, geom)
        return pose + (self.IC_x, self.IC_y, self.xi_F, self.ADR, self.F_v, self.F_u,
                       self.wheel_shift_x, self.dgamma)
