"""Newt's parameters as data: one entry per quantity, with SI value, unit, description and source.

Values are SI (m, kg, s, N, rad). ``display`` gives the unit the thesis prints (mm, deg) so
tables can show the thesis's own numbers. Parameter sets are plain mappings built from the
entries below; the SSP ``.ssv`` files are generated from them (one source of truth).

Derived facts (checked in ``tests/physics/test_parameters.py`` against the thesis, not trusted):

* ``m_v`` = 140 kg and ``k_t`` = 300 kN/m follow from Table 5.10 (f_n = 2.043 Hz, zeta = 0.401,
  r_k = 12 with k_w = 25 kN/m, c_w = 1.5 kNs/m).
* ``mu_t`` = 25/30 (Table 5.5 averages 25 kg pull over 30 kg load; the table prints 0.83).
  Table 5.6's -8.17 m/s^2 and its loads/torques need the unrounded 0.8333.
* ``BR_front`` (front brake ratio used for the anti-dive curve) = 1 - eps_id at the verge of
  skidding. eq. 5.52 prints eps_id = 0.375, eq. 5.49 with Table 5.1/5.5 data gives 0.3769; appendix
  I's objective values pin its ratio to [0.62295, 0.62310], i.e. 1 - 0.377 = 0.623 (``thesis_check``
  rows AppI-f*).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator, Mapping

from .errors import ParameterError

__all__ = [
    "Parameter",
    "ParameterSet",
    "VEHICLE",
    "BRAKING",
    "QUARTER_CAR",
    "GEOMETRY_TEMPORARY",
    "GEOMETRY_OPTIMISED",
    "ANTIDIVE",
    "OPTIMISATION",
    "HALF_VEHICLE",
    "HALF_VEHICLE_ADAMS",
    "PARAMETER_SETS",
    "parameter_set",
    "parameter_set_names",
]


@dataclass(frozen=True)
class Parameter:
    """One model parameter.

    Attributes
    ----------
    name : thesis symbol (``L1``, ``phi``, ``k_w``...)
    value : SI value
    unit : SI unit string used in FMI/SSP (``m``, ``rad``, ``kg``, ``N/m``...); ``"1"`` if none
    description : what it is
    source : where the number comes from (table, equation, derivation)
    display : unit the thesis prints it in, if different (``mm``, ``deg``)
    """

    name: str
    value: float
    unit: str
    description: str
    source: str
    display: str = ""

    def display_value(self) -> float:
        """Value in the thesis's display unit."""
        return to_display(self.value, self.display or self.unit)


def to_display(value: float, display: str) -> float:
    """Convert an SI value to a display unit (mm, deg, kph, kN/m...)."""
    factor = _DISPLAY_FACTORS.get(display, 1.0)
    return value * factor


_DISPLAY_FACTORS = {"mm": 1e3, "deg": 180.0 / math.pi, "kph": 3.6, "kN/m": 1e-3, "kW": 1e-3}


def _p(name, value, unit, description, source, display=""):
    return Parameter(name, float(value), unit, description, source, display)


_DEG = math.pi / 180.0

# ---------------------------------------------------------------------------------------------
# Vehicle (Table 5.1, Tables 4.1/4.2, sec. 5.1.3)
VEHICLE = {
    p.name: p
    for p in [
        _p("m", 316.5, "kg", "vehicle mass with wheels", "Table 5.1 / Table 4.1"),
        _p("g", 9.81, "m/s2", "gravitational acceleration", "Table 5.1"),
        _p("A", 1.169, "m2", "frontal area", "Table 5.1, sec. 4.3.2"),
        _p("C_D", 0.26, "1", "drag coefficient", "Table 5.1"),
        _p("C_L", 0.0, "1", "lift coefficient (lift neglected)", "sec. 5.1.3"),
        _p("C_R", 0.02, "1", "tyre rolling resistance coefficient", "Table 5.1"),
        _p("rho", 1.275, "kg/m3", "air density", "Table 5.1"),
        _p("r", 0.318, "m", "tyre unloaded radius", "Table 5.1", "mm"),
        _p("r_t", 0.3157, "m", "tyre rolling radius", "Table 5.1, sec. 4.3.3", "mm"),
        _p("x_g", 1.409, "m", "horizontal distance front contact patch to CoG", "Table 5.1 / 4.2",
           "mm"),
        _p("h_g", 0.56, "m", "height of CoG above ground", "Table 5.1 / 4.2", "mm"),
        _p("x_p", 1.409, "m", "horizontal distance front contact patch to CoP (= x_g)",
           "sec. 5.1.3", "mm"),
        _p("h_p", 0.56, "m", "height of CoP above ground (= h_g)", "sec. 5.1.3", "mm"),
        _p("b", 2.5, "m", "wheelbase", "Table 5.1", "mm"),
        _p("psi_ramp", 15.0 * _DEG, "rad", "inclined-ramp case road incline", "Table 5.1 / 5.2",
           "deg"),
        _p("front_torque_share", 0.4, "1", "front share of wheel torque in tractive cases",
           "derived from Table 5.3 (26.7/66.8 and 248.8/622.0)"),
    ]
}

# Ideal braking (sec. 5.4)
BRAKING = {
    p.name: p
    for p in [
        _p("mu_t", 25.0 / 30.0, "1", "tyre-road friction coefficient, dry asphalt",
           "Table 5.5 (25 kg / 30 kg, printed 0.83)"),
    ]
}

# Quarter car (sec. 5.6, Table 5.10)
QUARTER_CAR = {
    p.name: p
    for p in [
        _p("m_v", 140.0, "kg", "sprung mass on the front wheel",
           "derived: Table 5.10 f_n = 2.043 Hz with RR(k_w, k_t)"),
        _p("m_u", 20.0, "kg", "unsprung mass (front wheel)", "Table 4.1"),
        _p("k_w", 25000.0, "N/m", "wheel centre rate", "Table 5.10", "kN/m"),
        _p("c_w", 1500.0, "N.s/m", "equivalent damping rate at the wheel centre", "Table 5.10"),
        _p("k_t", 300000.0, "N/m", "tyre vertical stiffness", "derived: Table 5.10 r_k = 12",
           "kN/m"),
    ]
}

# Four-bar geometry. Temporary: Table 5.4. Optimised: appendix I (5 decimals; Table 5.8 rounds).
_GEOM_SRC_T = "Table 5.4"
GEOMETRY_TEMPORARY = {
    p.name: p
    for p in [
        _p("L1", 0.42, "m", "swing arm length |OA|", _GEOM_SRC_T, "mm"),
        _p("L2", 0.15, "m", "torque arm length |AB|", _GEOM_SRC_T, "mm"),
        _p("L3", 0.45, "m", "torque strut length |CB|", _GEOM_SRC_T, "mm"),
        _p("L4", 0.12, "m", "chassis pivot points distance |OC|", _GEOM_SRC_T, "mm"),
        _p("phi", 10.0 * _DEG, "rad", "chassis pivot points angle", _GEOM_SRC_T, "deg"),
        _p("y0s", 0.318, "m", "ground to swing-arm pivot O at ride height", _GEOM_SRC_T, "mm"),
        _p("yA", 0.3157, "m", "wheel centre height above ground (rolling radius)", _GEOM_SRC_T,
           "mm"),
    ]
}
_GEOM_SRC_O = "appendix I (Table 5.8)"
GEOMETRY_OPTIMISED = {
    p.name: p
    for p in [
        _p("L1", 0.46768, "m", "swing arm length |OA|", _GEOM_SRC_O, "mm"),
        _p("L2", 0.19222, "m", "torque arm length |AB|", _GEOM_SRC_O, "mm"),
        _p("L3", 0.36120, "m", "torque strut length |CB|", _GEOM_SRC_O, "mm"),
        _p("L4", 0.15806, "m", "chassis pivot points distance |OC|", _GEOM_SRC_O, "mm"),
        _p("phi", -29.63210 * _DEG, "rad", "chassis pivot points angle", _GEOM_SRC_O, "deg"),
        _p("y0s", 0.37046, "m", "ground to swing-arm pivot O at ride height", _GEOM_SRC_O, "mm"),
        _p("yA", 0.3157, "m", "wheel centre height above ground (rolling radius)", "Table 5.4",
           "mm"),
    ]
}

# Anti-dive evaluation (sec. 5.3, appendix IV)
ANTIDIVE = {
    p.name: p
    for p in [
        _p("travel", 0.05, "m", "wheel travel half-range (+-)", "eq. 5.13 (y_n = 50 mm)", "mm"),
        _p("n_travel", 501, "1", "number of travel points", "appendix IV (res = 500)"),
        _p("BR_front", 0.623, "1", "front brake ratio for the design ADR curve",
           "appendix I: 1 - eps_id with eps_id = 0.377 (eq. 5.49, mu_t = 25/30, rounded); "
           "reproduces its f0 = 0.6470440 and final f = 0.2190205 (0.625 = 1 - eq. 5.52 does not)"),
    ]
}

# Optimisation (sec. 5.5, Table 5.7): initial guess, bounds and nonlinear constraint limits.
OPTIMISATION = {
    "initial": {"L1": 0.42, "L2": 0.15, "L3": 0.43, "L4": 0.15, "phi": 5.0 * _DEG, "y0s": 0.318},
    "lower": {"L1": 0.35, "L2": 0.15, "L3": 0.35, "L4": 0.10, "phi": -30.0 * _DEG, "y0s": 0.25},
    "upper": {"L1": 0.50, "L2": 0.20, "L3": 0.60, "L4": 0.35, "phi": 20.0 * _DEG, "y0s": 0.38},
    "ADR_min": 0.7,
    "ADR_max": 1.0,
    "gamma_max": 10.0 * _DEG,
    "dWT_x": 0.020,
    "dgamma_max": 5.0 * _DEG,
    # Table 5.7's L2 start (150 mm) lies on its lower bound; fmincon's interior-point method moved
    # it into the interior: appendix I's iteration 0 (f0 = 0.6470440, feasibility 0.7585) is
    # reproduced with L2 = 0.1725 m = lb + 0.45 (ub - lb) and BR_front = 0.623.
    "L2_start_fmincon": 0.1725,
    "BR_front": 0.623,
    "source": "Table 5.7; appendix I iteration 0",
}

# Half vehicle: rear corner of sec. 6.1 / Table 6.1 and what the thesis does not give,
# derived below and labelled. Wheels of Table 4.1 at the axles; the sprung CoG then is Table
# 4.2's "without wheels" (1432 / 595 mm, reproduced by half_vehicle.geometry).
_M, _XG, _B = VEHICLE["m"].value, VEHICLE["x_g"].value, VEHICLE["b"].value
_KT, _KWF, _CWF = QUARTER_CAR["k_t"].value, QUARTER_CAR["k_w"].value, QUARTER_CAR["c_w"].value
_MU = 20.0                                       # Table 4.1, each wheel
_RIDE = 0.170                                    # sec. 6.1.2: box bottom at ride height (Fig. 6.3)
_Z_S = 0.595                                     # Table 4.2, CoG without wheels


def _sprung_axle_loads(m, x_g, m_uf=_MU, m_ur=_MU, b=_B):
    """Static sprung mass on the front and rear axle, kg (lever rule on the sprung CoG)."""
    m_s = m - m_uf - m_ur
    l_f = (m * x_g - m_ur * b) / m_s
    return m_s * (b - l_f) / b, m_s * l_f / b


def _box_inertia(m_s, b=_B, r=0.318, h_s=_Z_S, bottom=_RIDE):
    """Pitch inertia of a uniform box between the wheels (ADAMS body, sec. 6.1.1): length b - 2r,
    height 2 (h_s - bottom) so that its centre is the sprung CoG, kg.m2."""
    L, H = b - 2.0 * r, 2.0 * (h_s - bottom)
    return m_s * (L * L + H * H) / 12.0


_MVF, _MVR = _sprung_axle_loads(_M, _XG)
_RRF = _KWF * _KT / (_KWF + _KT)
_RRR = _RRF * _MVR / _MVF                        # equal ride frequency front and rear
_KWR = _RRR * _KT / (_KT - _RRR)
_ZETA = _CWF / math.sqrt(4.0 * _KWF * _MVF)      # eq. 5.69 with the front's static sprung load
_CWR = _ZETA * math.sqrt(4.0 * _KWR * _MVR)
_F_RIDE = math.sqrt(_RRF / _MVF) / (2.0 * math.pi)

HALF_VEHICLE = {
    p.name: p
    for p in [
        _p("m_uf", _MU, "kg", "front unsprung mass (wheel with suspension share)", "Table 4.1"),
        _p("m_ur", _MU, "kg", "rear unsprung mass (wheel with swing-arm share)", "Table 4.1"),
        _p("I_y", _box_inertia(_M - 2 * _MU), "kg.m2",
           "pitch inertia of the sprung mass about its CoG",
           "derived: uniform box between the wheels (sec. 6.1.1), length b - 2 r = 1864 mm, "
           "height 2 (595 - 170) mm (Table 4.2 CoG, ride height of Fig. 6.3), CAD mass 276.5 kg"),
        _p("k_wf", _KWF, "N/m", "front wheel centre rate", "Table 5.10", "kN/m"),
        _p("c_wf", _CWF, "N.s/m", "front damping rate at the wheel centre", "Table 5.10"),
        _p("k_tf", _KT, "N/m", "front tyre vertical stiffness", "derived: Table 5.10 r_k = 12",
           "kN/m"),
        _p("k_wr", _KWR, "N/m", "rear wheel centre rate",
           f"derived: equal ride frequency front and rear ({_F_RIDE:.3f} Hz with the static "
           f"sprung loads {_MVF:.1f} / {_MVR:.1f} kg per axle)", "kN/m"),
        _p("c_wr", _CWR, "N.s/m", "rear damping rate at the wheel centre",
           f"derived: equal damping ratio front and rear (zeta = {_ZETA:.3f}, eq. 5.69)"),
        _p("k_tr", _KT, "N/m", "rear tyre vertical stiffness",
           "sec. 6.1.1: both ADAMS tyres have the analytical models' stiffness", "kN/m"),
        _p("z_wr", 0.318, "m", "rear wheel centre height above ground", "Table 6.1", "mm"),
        _p("x_Pr", 1.834, "m", "rear swing-arm front pivot (= rear IC), behind the front contact "
           "patch", "Table 6.1", "mm"),
        _p("z_Pr", 0.200, "m", "rear swing-arm front pivot height above ground", "Table 6.1",
           "mm"),
        _p("BR_rear", 1.0 - ANTIDIVE["BR_front"].value, "1",
           "rear brake ratio for the ALR of eq. 6.1 (reported only; the model uses the forces)",
           "eps_id = 0.377 (eq. 5.45/5.49, = 1 - BR_front); eq. 5.52 prints 0.375"),
    ]
}

# ADAMS vehicle (Table 7.1 standstill 1389 + 1770 N): heavier than Table 4.1 by 5.5 kg, put on
# the sprung mass (its box inertia scaled with it); everything else as the analytical set.
_G = VEHICLE["g"].value
_M_ADAMS = (1389.0 + 1770.0) / _G
_XG_ADAMS = _B * 1770.0 / (1389.0 + 1770.0)
HALF_VEHICLE_ADAMS = {
    "m": _p("m", _M_ADAMS, "kg", "vehicle mass with wheels, ADAMS model",
            "derived: Table 7.1 standstill loads (1389 + 1770 N) / g"),
    "x_g": _p("x_g", _XG_ADAMS, "m", "horizontal distance front contact patch to CoG, ADAMS",
              "derived: Table 7.1, b N_r / (N_f + N_r) = 2500 * 1770 / 3159 mm", "mm"),
    "I_y": _p("I_y", _box_inertia(_M_ADAMS - 2 * _MU), "kg.m2",
              "pitch inertia of the sprung mass about its CoG, ADAMS mass",
              "derived: the analytical set's box with the ADAMS sprung mass"),
}


class ParameterSet(Mapping[str, float]):
    """A named, read-only mapping ``name -> SI value`` that keeps each value's metadata.

    ``with_overrides`` returns a copy with some values replaced (metadata kept, source noted).
    """

    def __init__(self, name: str, params: Mapping[str, Parameter]):
        self.name = name
        self._params = dict(params)

    def __getitem__(self, key: str) -> float:
        try:
            return self._params[key].value
        except KeyError:
            raise KeyError(f"parameter set '{self.name}' has no parameter '{key}'; "
                           f"known: {', '.join(sorted(self._params))}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._params)

    def __len__(self) -> int:
        return len(self._params)

    def meta(self, key: str) -> Parameter:
        """The :class:`Parameter` entry (unit, description, source) of ``key``."""
        self[key]  # raises a clear KeyError
        return self._params[key]

    def parameters(self) -> list[Parameter]:
        return list(self._params.values())

    def with_overrides(self, **values: float) -> "ParameterSet":
        new = dict(self._params)
        for k, v in values.items():
            if k not in self._params:
                raise ParameterError(k, v, f"not a parameter of set '{self.name}' "
                                           f"(known: {', '.join(sorted(self._params))})")
            old = self._params[k]
            new[k] = Parameter(k, float(v), old.unit, old.description, "override", old.display)
        return ParameterSet(self.name + "+overrides", new)

    def __repr__(self) -> str:
        return f"ParameterSet({self.name!r}, {len(self)} parameters)"


def _merge(*groups: Mapping[str, Parameter]) -> dict[str, Parameter]:
    out: dict[str, Parameter] = {}
    for g in groups:
        out.update(g)
    return out


PARAMETER_SETS: dict[str, dict[str, Parameter]] = {
    "baseline": _merge(VEHICLE, BRAKING, QUARTER_CAR, GEOMETRY_OPTIMISED, ANTIDIVE),
    "optimised-geometry": _merge(VEHICLE, BRAKING, QUARTER_CAR, GEOMETRY_OPTIMISED, ANTIDIVE),
    "temporary-geometry": _merge(VEHICLE, BRAKING, QUARTER_CAR, GEOMETRY_TEMPORARY,
                                 {**ANTIDIVE, "BR_front": _p(
                                     "BR_front", 1.0, "1", "front brake ratio (all front braking)",
                                     "sec. 5.3.1 (Fig. 5.6 uses 1)")}),
    "half-vehicle": _merge(VEHICLE, BRAKING, QUARTER_CAR, GEOMETRY_OPTIMISED, ANTIDIVE,
                           HALF_VEHICLE),
    "half-vehicle-adams": _merge(VEHICLE, BRAKING, QUARTER_CAR, GEOMETRY_OPTIMISED, ANTIDIVE,
                                 HALF_VEHICLE, HALF_VEHICLE_ADAMS),
}


def parameter_set_names() -> list[str]:
    return sorted(PARAMETER_SETS)


def parameter_set(name: str = "baseline") -> ParameterSet:
    """Return the parameter set ``name`` (``baseline``, ``temporary-geometry``,
    ``optimised-geometry``)."""
    try:
        return ParameterSet(name, PARAMETER_SETS[name])
    except KeyError:
        raise KeyError(f"unknown parameter set '{name}'; "
                       f"known: {', '.join(parameter_set_names())}") from None
