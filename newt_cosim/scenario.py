"""The default Newt scenario: the thesis's straight-line manoeuvre over a pothole (sec. 6.2, 7.1).

* torques: ``newt_physics.manoeuvre.thesis_manoeuvre`` (standstill 0-5 s, 0-100 kph with the
  Table 5.3 torques, cruise at 100 kph, verge-of-skidding braking from 19.5 s to standstill,
  standstill to 30 s), the TorqueProfile FMU's bundled ``thesis_manoeuvre.csv``;
* road: flat with the thesis pothole (0.5 m long, 50 mm deep, sec. 6.2) placed mid-cruise, at
  the position the forward model reaches half way between reaching 100 kph and braking. The
  edges are filtered by a rigid circle of the unloaded tyre radius r (Table 5.1): a point
  contact would feed the 300 kN/m tyre a 50 mm *step* in y_g, which no tyre sees (the ADAMS tyre
  envelops the edge too); set ``RoadProfile.envelope_radius = 0`` for point contact;
* tyre: unilateral (``tyre_lift_off = true``): identical to the thesis's linear tyre (eq. 5.64)
  while the tyre is loaded, but it cannot pull. In the pothole the linear tyre would pull the
  wheel down with about -12.7 kN (N_t < 0) and then peak at 12 kN; the unilateral tyre lets the
  wheel leave the ground and peaks at about 3.3 kN, near the thesis's ADAMS ~2800 N (sec. 6.2).
  Set ``QuarterCar.tyre_lift_off = false`` for the bilateral thesis tyre;
* ``QuarterCar.N_t0`` = the rigid model's static front load ``N_f0`` (Table 5.3: 1355 N);
* stop 30 s, step 1 ms.

Everything set here goes into the SSP parameter sets (:mod:`newt_cosim.ssp.generate`) so a plain
run of the SSP is this scenario; :func:`component_values` lists it as
``Component.variable -> value``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Mapping

from newt_fmu_torque_profile import DEFAULT_TABLE
from newt_physics import longitudinal, manoeuvre
from newt_physics.parameters import VEHICLE, parameter_set

__all__ = ["Scenario", "thesis_scenario", "DEFAULT", "component_values", "TORQUE_TABLE_FILE",
           "ADAPTIVE_MAX_STEP"]

TORQUE_TABLE_FILE = DEFAULT_TABLE  # the TorqueProfile FMU's bundled resource (its declaration)

#: Largest macro step of an error-controlled Newt run (``--tolerance``, studies, benchmark),
#: written into every Newt SSD as its errorControl annotation: no step spans the pothole
#: (0.5 m, 18 ms at 100 kph), so at least one sample falls in it and the error control sees it.
ADAPTIVE_MAX_STEP = 0.010


@dataclass(frozen=True)
class Scenario:
    """A run setup: manoeuvre, road, tyre model, initial state, stop time and step.

    Attributes
    ----------
    man : the torque manoeuvre (phases, events, table)
    road : RoadProfile parameters (``kind``, ``x_start``...), SI
    tyre_lift_off : QuarterCar unilateral tyre
    x0, v0 : initial position (m) and speed (m/s)
    stop_time, step : s
    """

    name: str
    man: manoeuvre.Manoeuvre
    road: dict = field(default_factory=dict)
    tyre_lift_off: bool = True
    x0: float = 0.0
    v0: float = 0.0
    stop_time: float = 30.0
    step: float = 1e-3

    @property
    def phases(self) -> dict[str, tuple[float, float]]:
        """Tables 7.1/7.2 phases (standstill, acceleration, constant speed, deceleration), s."""
        p = self.man.phases
        return {"standstill": p["standstill"], "acceleration": p["acceleration"],
                "constant speed": p["cruise"], "deceleration": p["braking"]}

    @property
    def pothole_time(self) -> float | None:
        """Time the forward model reaches the pothole's start, s (None without a road event)."""
        if "x_start" not in self.road or self.road.get("kind") == "flat":
            return None
        return _time_at(self.man, self.road["x_start"])

    def component_values(self, params: Mapping[str, float]) -> dict[str, object]:
        """``{"Component.variable": value}`` this scenario sets, for parameter set ``params``."""
        veh = longitudinal.VehicleParams.from_mapping(params)
        N_f0, _ = longitudinal.static_loads(veh)
        out: dict[str, object] = {
            "TorqueProfile.table_file": TORQUE_TABLE_FILE,
            "TorqueProfile.torque_scale": 1.0,
            "TorqueProfile.time_scale": 1.0,
            "RigidLongitudinal.x0": self.x0,
            "RigidLongitudinal.v0": self.v0,
            "QuarterCar.N_t0": N_f0,
            "QuarterCar.tyre_lift_off": self.tyre_lift_off,
        }
        out.update({f"RoadProfile.{k}": v for k, v in self.road.items()})
        return out


def _time_at(man: manoeuvre.Manoeuvre, x: float) -> float:
    """Time the forward model reaches position ``x`` (bisection on the monotone x(t))."""
    from scipy.optimize import brentq

    t_end = man.events["t_stop"]
    if man.position_at(t_end) < x:
        return float("nan")
    return brentq(lambda t: man.position_at(t) - x, 0.0, t_end, xtol=1e-9)


def thesis_scenario(params: Mapping[str, float] | None = None, pothole: bool = True,
                    envelope_radius: float | None = None) -> Scenario:
    """The thesis straight-line manoeuvre with the sec. 6.2 pothole mid-cruise.

    Parameters
    ----------
    params : physics parameters (default ``parameter_set('baseline')``)
    pothole : False for a flat road
    envelope_radius : tyre envelope radius, m (default the unloaded tyre radius ``r``)
    """
    params = parameter_set("baseline") if params is None else params
    man = manoeuvre.thesis_manoeuvre(params)
    if not pothole:
        return Scenario("thesis straight line, flat road", man, road={"kind": "flat"})
    t_mid = 0.5 * (man.events["t_100kph"] + man.events["t_brake"])
    # rounded to 1 cm so the .ssv reads well; it stays mid-cruise either way
    x_start = round(man.position_at(t_mid), 2)
    R = VEHICLE["r"].value if envelope_radius is None else float(envelope_radius)
    road = {"kind": "pothole", "x_start": x_start, "length": 0.5, "depth": 0.05,
            "envelope_radius": R}
    return Scenario("thesis straight line with pothole", man, road=road)


@lru_cache(maxsize=None)
def _default() -> Scenario:
    return thesis_scenario()


DEFAULT = _default()


def component_values(params: Mapping[str, float]) -> dict[str, object]:
    """:meth:`Scenario.component_values` of the default scenario."""
    return DEFAULT.component_values(params)
