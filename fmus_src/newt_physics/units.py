"""SI units used by the Newt models: exponents of the base units per unit symbol.

One table for the FMUs' ``UnitDefinitions`` and the SSD's ``ssc:Units`` (FMI 2.0 / SSP 1.0
``BaseUnit`` attributes kg, m, s, rad). ``"1"`` is dimensionless.
"""

from __future__ import annotations

__all__ = ["UNITS", "NOMINALS"]

UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "m": {"m": 1},
    "m2": {"m": 2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s2": {"rad": 1, "s": -2},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "1/s": {"s": -1},
    "kg": {"kg": 1},
    "kg/m3": {"kg": 1, "m": -3},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "W": {"kg": 1, "m": 2, "s": -3},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
}

#: FMI ``nominal`` of a Real input or output by unit: the order of magnitude of the quantity at
#: Newt's front corner in the thesis manoeuvre, for a tool's absolute tolerances (FMI 2.0: "if
#: not defined ... nominal = 1 is assumed", 1 N or 1 N.m being far below these signals' scale).
#: A variable of another scale declares its own (``nominal=`` in its FMU declaration).
NOMINALS: dict[str, float] = {
    "N": 1000.0,      # wheel loads 1355 / 1750 N (Table 7.1), load transfer some 100 N
    "N.m": 300.0,     # wheel torques 249 / 373 N.m in acceleration, -509 N.m braking (Table 5.6)
    "m": 0.05,        # wheel travel +-50 mm (sec. 3.1), pothole depth 50 mm (sec. 6.2)
    "m/s": 1.0,       # vertical velocities of the sprung and unsprung masses
    "m/s2": 10.0,     # vertical accelerations, of the order of g
    "rad": 0.1,       # angles of the linkage and pitch: a few degrees
    "rad/s": 1.0,
    "W": 10000.0,     # wheel power at 100 kph
    "1": 1.0,         # ratios (ADR, adhesion utilisation, slope)
}
