"""Calls into the LayerProbe FMU that could crash the process, run by ``test_layer_calls`` in a
fresh interpreter (``layer_util.run_isolated``: a crash fails that test, not the session)::

    python layer_isolated.py CASE FMU_DIR

prints ``RESULT=<json>`` with the case's result.
"""

from __future__ import annotations

import ctypes as C
import json
import sys
from pathlib import Path

from fmpy.fmi2 import FMU2Slave
from layer_util import Raw


def instantiate_without_callbacks_or_guid(raw: Raw) -> list:
    """fmi2Instantiate without callbacks, with a NULL GUID, and as it should be."""
    return [bool(raw.fmi2Instantiate(b"p", 1, raw.guid.encode(), None, None, 0, 0)),
            bool(raw.fmi2Instantiate(b"p", 1, None, None, C.byref(raw.callbacks), 0, 0)),
            bool(raw.fmi2Instantiate(b"p", 1, raw.guid.encode(), None, C.byref(raw.callbacks),
                                     0, 0))]


def null_pointers_and_instances(raw: Raw) -> list:
    """Every pointer argument NULL in turn, a NULL instance, a NULL string; the statuses."""
    i = raw.instance("p")
    i.init()
    vr = (C.c_uint * 1)(0)
    d = (C.c_double * 1)()
    r = raw
    result = [
        r.fmi2GetReal(i.c, None, 1, d), r.fmi2GetReal(i.c, vr, 1, None),
        r.fmi2GetReal(None, vr, 1, d), r.fmi2DoStep(None, 0.0, 0.1, 0),
        r.fmi2GetFMUstate(i.c, None), r.fmi2SerializedFMUstateSize(i.c, None, None),
        r.fmi2DeSerializeFMUstate(i.c, None, 10, None), r.fmi2SetFMUstate(i.c, None),
        r.fmi2FreeFMUstate(i.c, None), r.fmi2GetRealStatus(i.c, 2, None),
        r.fmi2SetDebugLogging(i.c, 1, 1, None), r.fmi2SetString(i.c, vr, 1, None),
    ]
    r.fmi2FreeInstance(None)
    j = raw.instance("q")
    s = (C.c_char_p * 1)(None)
    tag = (C.c_uint * 1)(raw.vr["tag"])
    result.append(r.fmi2SetString(j.c, tag, 1, s))
    result.append(r.fmi2GetReal(i.c, vr, 0, None))  # nothing asked: fine
    i.free()
    j.free()
    return result


def percent_signs_with_fmpys_logger(raw: Raw) -> str:
    """An instance name and a message with printf directives through FMPy's logger proxy."""
    fmu = FMU2Slave(guid=raw.guid, unzipDirectory=str(raw.dir), modelIdentifier="LayerProbe",
                    instanceName="a%s%n%x")
    fmu.instantiate()
    fmu.enterInitializationMode()
    try:
        fmu.setString([raw.vr["label"]], ["bad"])
        fmu.exitInitializationMode()
        result = "no error"
    except Exception as exc:
        result = type(exc).__name__
    fmu.freeInstance()
    return result


CASES = {f.__name__: f for f in (instantiate_without_callbacks_or_guid,
                                 null_pointers_and_instances, percent_signs_with_fmpys_logger)}

if __name__ == "__main__":
    print("RESULT=" + json.dumps(CASES[sys.argv[1]](Raw(Path(sys.argv[2])))))
