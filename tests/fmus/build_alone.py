"""Build, validate and document an FMU with ``build_fmus`` alone, in a fresh interpreter, and
print (JSON) which application and native-build modules that loaded; run by
``test_fmus_build.test_build_fmus_does_not_import_the_application``::

    python build_alone.py OUT_DIR
"""

from __future__ import annotations

import json
import sys

import build_fmus

if __name__ == "__main__":
    build_fmus.markdown_tables()
    build_fmus.build_all(sys.argv[1], only=["RoadProfile"])
    print(json.dumps({
        "newt_cosim": sorted(m for m in sys.modules if m.split(".")[0] == "newt_cosim"),
        "build_native": "build_native" in sys.modules}))
