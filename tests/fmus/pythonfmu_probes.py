"""Calls into the Python FMUs' FMI layer that a looser layer would abort the process on, run by
``test_fmus_call_rules`` in a subprocess (an abort fails that test, not the session)::

    python pythonfmu_probes.py PROBE FMU_DIRS_JSON

``FMU_DIRS_JSON`` maps FMU names to their extracted folders. Each probe prints JSON lines (the
last one is its result) and ends with ``os._exit(0)``: the teardown at a normal exit is not
what is probed here.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import pathlib
import sys

from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Real

from fmu_helpers import FMICallException, Slave


def _emit(result: dict) -> None:
    print(json.dumps(result), flush=True)


def blank_instance_name(fmus: dict) -> None:
    """fmi2Instantiate with an empty and a blank instanceName, then a good instance that steps."""
    res = {}
    for name in ("", "   "):
        try:
            Slave(fmus["RoadProfile"], name)
            res[repr(name)] = "instantiated"
        except Exception as exc:
            res[repr(name)] = str(exc)
    s = Slave(fmus["RoadProfile"], "after").init()
    s.step(0.01)
    res["after"] = s.get("y_g")[0]
    _emit(res)


def null_instance_name(fmus: dict) -> None:
    """fmi2Instantiate with a NULL instanceName (PythonFMU 0.7's layer aborts the process)."""
    s = Slave(fmus["RoadProfile"], "first")  # loads the library, callbacks
    f = s.fmu
    _emit({"calling": True})
    uri = pathlib.Path(fmus["RoadProfile"], "resources").as_uri().encode()
    c = f.fmi2Instantiate(None, 1, f.guid.encode(), uri, ctypes.byref(s._callbacks), 0, 0)
    _emit({"returned": bool(c), "messages": [m[2] for m in s.messages]})


def layer_statuses(fmus: dict) -> None:
    """What the FMI layer answers whatever Python does: a ModelExchange instantiation, the exit
    status after a failed initialisation, fmi2LastSuccessfulTime before any step, a NULL FMU
    state."""
    res = {}
    s = Slave(fmus["QuarterCar"], "first")
    f = s.fmu
    uri = pathlib.Path(fmus["QuarterCar"], "resources").as_uri().encode()
    c = f.fmi2Instantiate(b"me", 0, f.guid.encode(), uri, ctypes.byref(s._callbacks), 0, 0)
    res["model_exchange_component"] = bool(c)
    res["model_exchange_message"] = s.messages[-1][2] if s.messages else None
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    s.set(m_v=-1.0)
    res["exit_status_after_failed_init"] = f.fmi2ExitInitializationMode(f.component)
    value = fmi2Real()
    res["last_time_status"] = f.fmi2GetRealStatus(f.component, fmi2LastSuccessfulTime,
                                                  ctypes.byref(value))
    res["last_time_is_nan"] = math.isnan(value.value)
    try:
        res["null_state_status"] = f.fmi2SetFMUstate(f.component, None)
    except FMICallException as exc:
        res["null_state_status"] = exc.status
    _emit(res)


PROBES = {f.__name__: f for f in (blank_instance_name, null_instance_name, layer_statuses)}

if __name__ == "__main__":
    PROBES[sys.argv[1]](json.loads(sys.argv[2]))
    os._exit(0)
