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


def run_pair(fmu, params: dict, signal: np.ndarray, stop: float, dt: float,
             rtol: float = 1e-10) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(ME result at the left limits of its output grid, CS result, the Real outputs) of
    ``fmu`` over ``[signal start, stop]``: CS steps of ``dt``, ME output every ``dt``."""
    outputs = real_outputs(fmu)
    start = float(signal["time"][0])
    common = dict(start_time=start, stop_time=stop, start_values=params, input=signal,
                  output=outputs, output_interval=dt, validate=True)
    me = simulate_fmu(str(fmu), fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=rtol, **common)
    cs = simulate_fmu(str(fmu), fmi_type="CoSimulation", step_size=dt, **common)
    # at an event FMPy records the time twice (before, after): the left limit is what a
    # step that ends there reports (its inputs were held up to it)
    _, first = np.unique(me["time"], return_index=True)
    return me[first], cs, outputs


def worst(me: np.ndarray, cs: np.ndarray, outputs: list[str]) -> dict[str, float]:
    """max |ME - CS| / range(CS) per output on the CS time grid (range 0: absolute)."""
    out = {}
    for n in outputs:
        b = cs[n].astype(float)
        a = np.interp(cs["time"], me["time"], me[n].astype(float))
        span = float(np.ptp(b))
        out[n] = float(np.max(np.abs(a - b))) / (span if span > 0.0 else 1.0)
    return out
