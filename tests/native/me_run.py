"""Model Exchange against co-simulation, both under FMPy: one native FMU driven by the same
held inputs through its ``ModelExchange`` interface (integrated by FMPy's CVode) and through
its ``CoSimulation`` interface (the exact zero-order-hold step), every Real output compared.

``held_signal``  FMPy's input array of inputs held over each interval of a time grid (every
                 change a discontinuity: duplicated time rows), so both interfaces see the
                 same piecewise-constant inputs and the ZOH step is exact for them
``run_pair``     both interfaces over one signal; ``worst`` the largest |ME - CS| per output,
                 relative to the CS signal's range
"""

from __future__ import annotations

import numpy as np
from fmpy import read_model_description, simulate_fmu


def held_signal(t: np.ndarray, inputs: dict[str, np.ndarray]) -> np.ndarray:
    """Inputs ``{name: values at t}`` held over ``[t[k], t[k+1])``: the value of t[k] is
    repeated at t[k+1] before the next one (a discontinuity wherever it changes)."""
    names = list(inputs)
    rows = [(float(t[0]), *(float(inputs[n][0]) for n in names))]
    for k in range(1, len(t)):
        prev = tuple(float(inputs[n][k - 1]) for n in names)
        now = tuple(float(inputs[n][k]) for n in names)
        if now != prev:
            rows.append((float(t[k]), *prev))
            rows.append((float(t[k]), *now))
    if rows[-1][0] < t[-1]:
        rows.append((float(t[-1]), *rows[-1][1:]))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


def real_outputs(fmu) -> list[str]:
    md = read_model_description(str(fmu))
    return [v.name for v in md.modelVariables
            if v.causality == "output" and v.type in ("Real", "Float64")]


def _cs_after_inputs(fmu, params: dict, signal: np.ndarray, stop: float, dt: float,
                     outputs: list[str]) -> np.ndarray:
    """The co-simulation interface stepped by ``dt``; at each step's start the outputs are read
    after its held inputs are set (the state at t, the inputs of [t, t + dt)): the same
    right-hand limit FMPy's ME result shows at an input change."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu))
    fmi3 = md.fmiVersion.startswith("3")
    by_name = {v.name: v for v in md.modelVariables}
    unzipdir = extract(str(fmu))
    slave = (FMU3Slave if fmi3 else FMU2Slave)(
        guid=md.guid, unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="cs")
    set_real = slave.setFloat64 if fmi3 else slave.setReal
    get_real = slave.getFloat64 if fmi3 else slave.getReal
    names = [n for n in signal.dtype.names if n != "time"]
    in_vrs = [by_name[n].valueReference for n in names]
    out_vrs = [by_name[n].valueReference for n in outputs]
    t0 = float(signal["time"][0])
    n = int(round((stop - t0) / dt))
    rows = []
    slave.instantiate()
    try:
        if not fmi3:
            slave.setupExperiment(startTime=t0)
        for name, value in params.items():
            v = by_name[name]
            if v.type == "Boolean":
                slave.setBoolean([v.valueReference], [bool(value)])
            elif v.type == "String":
                slave.setString([v.valueReference], [str(value)])
            else:
                set_real([v.valueReference], [float(value)])
        if fmi3:
            slave.enterInitializationMode(startTime=t0)
        else:
            slave.enterInitializationMode()
        slave.exitInitializationMode()
        for k in range(n + 1):
            t = t0 + k * dt
            if names:  # the value after any change at t (the last row at or before t)
                i = int(np.searchsorted(signal["time"], t + 1e-9, side="right")) - 1
                set_real(in_vrs, [float(signal[c][i]) for c in names])
            rows.append((t, *get_real(out_vrs)))
            if k < n:
                slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        slave.terminate()
    finally:
        slave.freeInstance()
    return np.array(rows, dtype=[("time", float)] + [(o, float) for o in outputs])


def run_pair(fmu, params: dict, signal: np.ndarray, stop: float, dt: float,
             rtol: float = 1e-10) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(ME result, CS result, the Real outputs) of ``fmu`` over ``[signal start, stop]``, both
    on the grid of ``dt`` with the inputs after any change at a grid time."""
    outputs = real_outputs(fmu)
    start = float(signal["time"][0])
    me = simulate_fmu(str(fmu), fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=rtol, start_time=start, stop_time=stop,
                      start_values=params, input=signal, output=outputs, output_interval=dt,
                      validate=True)
    cs = _cs_after_inputs(fmu, params, signal, stop, dt, outputs)
    # at an event FMPy records the time twice: the last row is the one after the event. An
    # input change's time (the signal's grid) and FMPy's output time (start + n dt) may differ
    # in the last bits: rows within 1e-9 s are one time.
    key = np.round(me["time"], 9)
    last = np.r_[np.nonzero(np.diff(key))[0], len(key) - 1]
    return me[last], cs, outputs


def worst(me: np.ndarray, cs: np.ndarray, outputs: list[str]) -> dict[str, float]:
    """max |ME - CS| / range(CS) per output on the CS time grid (range 0: absolute)."""
    out = {}
    for n in outputs:
        b = cs[n].astype(float)
        a = np.interp(cs["time"], me["time"], me[n].astype(float))
        span = float(np.ptp(b))
        out[n] = float(np.max(np.abs(a - b))) / (span if span > 0.0 else 1.0)
    return out
