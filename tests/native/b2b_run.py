"""Back-to-back runs of one FMU's two twins with every output: Real, Boolean and Integer outputs
each step, calculated parameters after initialisation, and the native FMU-state round trip.

Built on ``b2b.Twin``; used by the QuarterCar, RigidLongitudinal, HalfVehicleBody and
GyroStabilizer tests.
"""

from __future__ import annotations

import numpy as np
from b2b import Twin


class FullTwin(Twin):
    """A ``Twin`` whose rows hold every output (after the Reals the Booleans as 0.0/1.0, then
    the Integers as floats) and which reads the calculated parameters."""

    def __init__(self, unzipdir, instance_name: str = "b2b"):
        super().__init__(unzipdir, instance_name)
        md = self.slave.md.modelVariables
        self.booleans = [v.name for v in md if v.causality == "output" and v.type == "Boolean"]
        self.cparams = [v.name for v in md if v.causality == "calculatedParameter"]
        self.integers = [v.name for v in md if v.causality == "output" and v.type == "Integer"]
        self.names = self.outputs + self.booleans + self.integers
        self._bvrs = self.slave.real_vrs(self.booleans)
        self._ivrs = self.slave.real_vrs(self.integers)

    def values(self) -> list[float]:
        fmu = self.slave.fmu
        b = [float(bool(x)) for x in fmu.getBoolean(self._bvrs)] if self._bvrs else []
        i = [float(x) for x in fmu.getInteger(self._ivrs)] if self._ivrs else []
        return list(fmu.getReal(self._vrs)) + b + i

    def calculated(self) -> list[float]:
        return [float(x) for x in self.slave.get(*self.cparams)]


def run_both(dirs, params: dict, steps):
    """Native (``dirs[0]``) and Python (``dirs[1]``) twin from ``params`` through ``steps``
    [(h, {input: value})]. Returns a dict: names, rows_py, rows_nat (the outputs after
    initialisation, then after each step), cp_names, cp_py, cp_nat and error (the common model
    message of a failed initialisation or step, asserted equal between the twins, else None)."""
    nat, py = FullTwin(dirs[0]), FullTwin(dirs[1])
    out = {"names": py.names, "cp_names": py.cparams, "rows_py": [], "rows_nat": [],
           "cp_py": [], "cp_nat": [], "error": None}
    try:
        e_nat, e_py = nat.init(**params), py.init(**params)
        assert e_nat == e_py, f"initialisation: native {e_nat!r} != python {e_py!r} ({params})"
        out["error"] = e_py
        if e_py is not None:
            return out
        out["cp_py"], out["cp_nat"] = py.calculated(), nat.calculated()
        out["rows_py"].append(py.values())
        out["rows_nat"].append(nat.values())
        for h, inputs in steps:
            r_nat, r_py = nat.step(h, **inputs), py.step(h, **inputs)
            if isinstance(r_py, str) or isinstance(r_nat, str):
                assert r_nat == r_py, f"step {h} {inputs}: native {r_nat!r} != python {r_py!r}"
                out["error"] = r_py
                return out
            out["rows_py"].append(r_py)
            out["rows_nat"].append(r_nat)
        return out
    finally:
        nat.close()
        py.close()


def compare(agree, run) -> dict[str, float]:
    """Add a run's outputs and calculated parameters to ``agree`` (b2b.Agreement): ratios."""
    ratios = {}
    if run["rows_py"]:
        ratios.update(agree.compare(run["names"], run["rows_py"], run["rows_nat"]))
    if run["cp_py"]:
        ratios.update(agree.compare(run["cp_names"], [run["cp_py"]], [run["cp_nat"]]))
    return ratios


def _bits(rows) -> np.ndarray:
    return np.asarray(rows, dtype=float).view(np.uint64)


def state_round_trip(unzipdir, params: dict, before, after) -> None:
    """Native twin: steps ``before``, get (and serialise) the FMU state, steps ``after``;
    restore the state and repeat ``after``; deserialise and repeat again: every output of the
    three continuations bitwise identical."""
    tw = FullTwin(unzipdir)
    try:
        assert tw.init(**params) is None
        for h, inputs in before:
            assert not isinstance(tw.step(h, **inputs), str)
        fmu = tw.slave.fmu
        state = fmu.getFMUstate()
        blob = fmu.serializeFMUstate(state)
        at_save, t_save = tw.values(), tw.slave.t

        def cont():
            tw.slave.t = t_save  # the communication point of the saved state
            rows = [tw.values()]
            for h, inputs in after:
                r = tw.step(h, **inputs)
                assert not isinstance(r, str), r
                rows.append(r)
            return rows

        first = cont()
        assert not np.array_equal(_bits(first[-1]), _bits(at_save)), "the continuation moved"
        fmu.setFMUstate(state)
        assert np.array_equal(_bits(tw.values()), _bits(at_save))
        second = cont()
        restored = fmu.deSerializeFMUstate(blob)
        fmu.setFMUstate(restored)
        third = cont()
        fmu.freeFMUstate(restored)
        fmu.freeFMUstate(state)
        assert np.array_equal(_bits(first), _bits(second)), "setFMUstate: not bitwise identical"
        assert np.array_equal(_bits(first), _bits(third)), "deSerializeFMUstate: not bitwise"
    finally:
        tw.close()
