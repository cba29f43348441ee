"""FMPy's ``simulate_ssp`` on an SSP without our shims (``newt_cosim.bench.runners.fmpy_as_is``),
in a fresh process because the shims, once installed, cannot be removed; run by
``test_hosts_masters``::

    python fmpy_ssp_as_is.py SSP FOLDER STEP STOP

prints the ``fmpy_as_is`` result (a dict literal).
"""

from __future__ import annotations

import sys

from newt_cosim.bench import runners as bench_runners

if __name__ == "__main__":
    ssp, folder, step, stop = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    print(bench_runners.fmpy_as_is(ssp, folder, h=step, stop=stop))
