"""Our own master integrating a native twin through its Model Exchange interface.

The loader (``orchestrator.loader``) loads an FMU with both interfaces as co-simulation (the
exporter's solver): there is no switch in an SSD or a setting to choose Model Exchange. So this
test builds the master's Model Exchange component (``orchestrator.model_exchange``, CVode with
the FMU's events) directly on the native QuarterCar and steps it like any component, with the
default scenario's pothole inputs held over 1 ms steps, against the FMU's own co-simulation
interface under FMPy (``me_run``: the exact zero-order hold).
"""

from __future__ import annotations

import numpy as np
import pytest
from b2b import default_inputs
from fmpy import read_model_description
from me_run import held_signal, run_pair

from orchestrator.model_exchange import ModelExchangeInstance

NAME, T0, T1, DT = "QuarterCar", 14.60, 14.80, 1e-3  # lift-off at 14.72 s, touch-down 14.74 s


@pytest.mark.parametrize("fmi", [2, 3])
def test_master_me_component_agrees_with_cs(native_fmus, native_fmi3_fmus, python_fmus,
                                            tmp_path_factory, fmi):
    fmu = (native_fmus if fmi == 2 else native_fmi3_fmus)[NAME]
    sig = default_inputs(python_fmus, tmp_path_factory)
    t = sig["time"]
    m = (t >= T0 - 1e-9) & (t <= T1 + 1e-9)
    inputs = ("y_g", "F_v", "F_u")
    signal = held_signal(t[m], {n: sig[f"{NAME}.{n}"][m] for n in inputs})
    _, cs, outputs = run_pair(fmu, {"tyre_lift_off": True}, signal, float(t[m][-1]), DT)

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inst = ModelExchangeInstance("qc_me", fmu, md, tolerance=1e-10)
    try:
        inst.instantiate()
        inst.setup_experiment(float(t[m][0]))
        inst.set_boolean([vr["tyre_lift_off"]], [True])
        inst.enter_initialization_mode()
        inst.exit_initialization_mode()
        rows = []
        for k, tk in enumerate(t[m]):
            inst.set_real([vr[n] for n in inputs],
                          [float(sig[f"{NAME}.{n}"][m][k]) for n in inputs])
            rows.append(inst.get_real([vr[n] for n in outputs]))
            if k < int(m.sum()) - 1:
                inst.do_step(float(tk), DT)
        n_events = inst.n_events
    finally:
        inst.close()
    me = np.array(rows)
    worst = max(float(np.max(np.abs(me[:, j] - cs[n]))) / (float(np.ptp(cs[n])) or 1.0)
                for j, n in enumerate(outputs))
    print(f"\nour master's ME component, FMI {fmi}.0 {NAME}, pothole: worst {worst:.3g} of range, "
          f"{n_events} events")
    assert worst <= 1e-4
    assert n_events >= 2  # lift-off and touch-down
    assert me[:, outputs.index("N_t")].min() == pytest.approx(0.0, abs=1e-6)
