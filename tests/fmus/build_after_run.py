"""Run a PythonFMU FMU in this interpreter (pythonfmu not imported before: the FMU's bundled
copy, without the wrapper binaries, becomes ``sys.modules['pythonfmu']``), then build an FMU
with ``build_fmus``, and print (JSON) where pythonfmu came from and the built FMU's binaries;
run by ``test_fmus_build.test_an_fmu_run_before_the_build_does_not_strip_its_binaries``::

    python build_after_run.py FMU OUT_DIR
"""

from __future__ import annotations

import json
import sys
import zipfile

from fmpy import simulate_fmu

if __name__ == "__main__":
    assert "pythonfmu" not in sys.modules
    simulate_fmu(sys.argv[1], stop_time=0.01, output_interval=0.01)
    shadowed = sys.modules["pythonfmu"].__file__
    import build_fmus
    path = build_fmus.build_all(sys.argv[2], only=["TorqueProfile"])["TorqueProfile"]
    with zipfile.ZipFile(path) as zf:
        binaries = sorted(n for n in zf.namelist() if n.startswith("binaries/"))
    print(json.dumps({"shadowed": shadowed, "binaries": binaries}))
