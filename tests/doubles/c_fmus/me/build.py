"""Build the Model Exchange test doubles (FMI 2.0 and 3.0, linux) from one source per model.

``build_me_fmu(name, fmi, out_dir) -> Path`` writes ``out_dir/<name>_fmi<2|3>.fmu``: the
modelDescription.xml and ``model_vars.h`` generated from the model's declaration
(:mod:`c_fmus.me.models`), its equations ``<source>.c``, ``core.c`` and the FMI layer
``fmi2_me.c`` or ``fmi3_me.c``, compiled with gcc against the FMI headers FMPy ships. For FMI 3.0
the functions the layer does not implement are generated from ``fmi3FunctionTypes.h`` as stubs
that log "not supported" and return fmi3Error (FMPy loads every FMI 3.0 function).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy

from ..build import CBuildError, defined_functions, fmi2_headers, fmi3_stubs
from .models import MODELS, c_header, model_description

HERE = Path(__file__).resolve().parent
FMIS = ("2.0", "3.0")
def build_me_fmu(name: str, fmi: str, out_dir) -> Path:
    """Compile the ME double ``name`` for FMI ``fmi`` into ``out_dir``; returns the .fmu."""
    model = MODELS[name]
    fmi3 = fmi == "3.0"
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise CBuildError("no C compiler (gcc/cc) on PATH")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / f"{name}_fmi{fmi[0]}.fmu"
    layer = HERE / ("fmi3_me.c" if fmi3 else "fmi2_me.c")
    with tempfile.TemporaryDirectory(prefix=f"mefmu_{name}_") as tmp:
        tmp = Path(tmp)
        (tmp / "model_vars.h").write_text(c_header(model))
        (tmp / "modelDescription.xml").write_text(model_description(model, fmi))
        sources = [HERE / "core.c", layer, HERE / f"{model.source}.c"]
        flags = ["-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror",
                 f"-I{tmp}", f"-I{HERE}", f"-I{fmi2_headers()}"]
        if fmi3:
            defined = defined_functions(gcc, flags, sources, tmp, f"{name} (FMI {fmi})")
            (tmp / "fmi3_unsupported.c").write_text(fmi3_stubs(defined, "me_unsupported"))
            sources.append(tmp / "fmi3_unsupported.c")
        so = tmp / f"{name}.so"
        cmd = [gcc, "-shared", *flags, "-o", str(so), *map(str, sources), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise CBuildError(f"{name} (FMI {fmi}): gcc failed ({res.returncode}):\n{res.stderr}")
        platform = fmpy.platform_tuple if fmi3 else fmpy.platform
        tmp_fmu = tmp / fmu.name
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(tmp / "modelDescription.xml", "modelDescription.xml")
            zf.write(so, f"binaries/{platform}/{name}.so")
            for s in [*sources, tmp / "model_vars.h", HERE / "model.h", HERE / "core.h"]:
                zf.write(s, f"sources/{s.name}")
        shutil.move(str(tmp_fmu), fmu)
    return fmu


def build_all(out_dir) -> dict:
    """Every ME double in both FMI versions: ``{(name, fmi): path}``."""
    return {(n, f): build_me_fmu(n, f, out_dir) for n in MODELS for f in FMIS}
