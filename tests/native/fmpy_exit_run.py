"""``fmpy.simulate_fmu`` on each FMU given, at 1 ms output interval, then a normal interpreter
exit (no ``os._exit``): the process of ``test_hosts_masters``'s exit test (1 s, the row count
checked) and of ``test_hosts_pythonfmu``'s valgrind run (``--stop 0.1``)::

    python fmpy_exit_run.py [--stop T] [--fmi-type ModelExchange] FMU...

prints ``simulated N``. ``--fmi-type ModelExchange``: through the FMUs' Model Exchange interface
(FMPy's CVode), else their co-simulation interface.
"""

from __future__ import annotations

import sys

import fmpy

if __name__ == "__main__":
    args = sys.argv[1:]
    stop, fmi_type = 1.0, "CoSimulation"
    if args[:1] == ["--stop"]:
        stop, args = float(args[1]), args[2:]
    if args[:1] == ["--fmi-type"]:
        fmi_type, args = args[1], args[2:]
    for path in args:
        result = fmpy.simulate_fmu(path, stop_time=stop, output_interval=1e-3, fmi_type=fmi_type)
        if stop == 1.0:
            assert len(result) == 1001, (path, len(result))
    print("simulated", len(args))
