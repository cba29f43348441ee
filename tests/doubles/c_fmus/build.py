"""Build the C test-double FMUs of tests/doubles/c_fmus (FMI 2.0 or 3.0, Linux) with gcc.

``build_c_fmu(src_dir, out_dir) -> Path`` compiles the C sources of ``src_dir`` against the FMI
headers that FMPy ships (``fmpy/c-code``) into ``binaries/linux64/<modelIdentifier>.so`` (FMI 3.0:
``binaries/x86_64-linux/``) and zips it with the hand-written ``src_dir/modelDescription.xml``
(and the sources) into ``out_dir/<src_dir name>.fmu``.

FMI 3.0: FMPy binds every function of ``fmi3FunctionTypes.h``, so each one a double does not
define is generated from that header (:func:`fmi3_stubs`): it returns ``fmi3Error`` (NULL for
the instantiate functions), never reached by the co-simulation calls the tests make.

Sources: every ``*.c`` in ``src_dir`` plus the ``sources`` listed in an optional ``build.json``
(paths relative to ``src_dir``; lets the deliberately wrong candidates reuse the good double's C
file with another modelDescription). Defines passed to the compiler: ``MODEL_GUID`` (the guid of
the modelDescription), ``FIXED_STEP`` (its DefaultExperiment stepSize, if any) and the
``defines`` of ``build.json``.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET  # our own hand-written files, not untrusted input

import fmpy

__all__ = ["CBuildError", "fmi2_headers", "build_c_fmu", "fmi3_stubs", "defined_functions",
           "C_FMU_DIR"]

C_FMU_DIR = Path(__file__).resolve().parent


class CBuildError(RuntimeError):
    """A test-double FMU could not be built; names the folder and the compiler output."""


def fmi2_headers() -> Path:
    """Folder with fmi2Functions.h shipped by FMPy."""
    inc = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (inc / "fmi2Functions.h").is_file():
        raise CBuildError(f"FMI 2 headers not found in {inc} (FMPy installation incomplete?)")
    return inc


def build_c_fmu(src_dir, out_dir) -> Path:
    """Compile ``src_dir`` into ``out_dir/<src_dir.name>.fmu`` and return its path."""
    src_dir = Path(src_dir).resolve()
    out_dir = Path(out_dir)
    md_path = src_dir / "modelDescription.xml"
    if not md_path.is_file():
        raise CBuildError(f"{src_dir}: no modelDescription.xml")
    root = ET.parse(md_path).getroot()
    iface = root.find("CoSimulation")
    if iface is None:
        iface = root.find("ModelExchange")
    if iface is None or not iface.get("modelIdentifier"):
        raise CBuildError(f"{md_path}: no CoSimulation/ModelExchange modelIdentifier")
    mid = iface.get("modelIdentifier")
    cfg = {}
    if (src_dir / "build.json").is_file():
        cfg = json.loads((src_dir / "build.json").read_text())
    sources = (sorted(src_dir.glob("*.c"))
               + [(src_dir / s).resolve() for s in cfg.get("sources", [])])
    if not sources:
        raise CBuildError(f"{src_dir}: no C sources")
    fmi3 = root.get("fmiVersion") == "3.0"
    token = root.get("instantiationToken" if fmi3 else "guid", "")
    defines = {"MODEL_GUID": '"' + token + '"'}
    de = root.find("DefaultExperiment")
    if de is not None and de.get("stepSize"):
        defines["FIXED_STEP"] = de.get("stepSize")
    defines.update(cfg.get("defines", {}))
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise CBuildError("no C compiler (gcc/cc) on PATH")
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / f"{src_dir.name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"cfmu_{src_dir.name}_") as tmp:
        so = Path(tmp) / f"{mid}.so"
        compiled = list(sources)
        flags = ["-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror",
                 f"-I{fmi2_headers()}", f"-I{C_FMU_DIR}",
                 *[f"-D{k}={v}" for k, v in defines.items()]]
        if fmi3:
            stub = Path(tmp) / "fmi3_stubs.c"
            stub.write_text(fmi3_stubs(defined_functions(gcc, flags, sources, tmp, src_dir.name)))
            compiled.append(stub)
        cmd = [gcc, "-shared", *flags, "-o", str(so), *map(str, compiled), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise CBuildError(f"{src_dir.name}: gcc failed ({res.returncode}):\n{res.stderr}")
        tmp_fmu = Path(tmp) / fmu.name
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(md_path, "modelDescription.xml")
            zf.write(so, f"binaries/{'x86_64-linux' if fmi3 else 'linux64'}/{mid}.so")
            for s in sources:
                zf.write(s, f"sources/{s.name}")
        shutil.move(str(tmp_fmu), fmu)
    return fmu


def defined_functions(gcc, flags, sources, tmp, name) -> set:
    """The global functions ``sources`` define (compiled to objects, read with ``nm``)."""
    names = set()
    for k, src in enumerate(sources):
        obj = Path(tmp) / f"defined{k}.o"
        res = subprocess.run([gcc, "-c", *flags, "-o", str(obj), str(src)], capture_output=True,
                             text=True)
        if res.returncode != 0:
            raise CBuildError(f"{name}: gcc failed ({res.returncode}):\n{res.stderr}")
        nm = subprocess.run(["nm", "--defined-only", "-g", str(obj)], capture_output=True,
                            text=True, check=True)
        names |= {line.split()[-1] for line in nm.stdout.splitlines() if line.strip()}
    return names


_FMI3_TYPEDEF = re.compile(r"typedef\s+([\w\s\*]+?)\s*\b(fmi3\w+)TYPE\s*\(([^;]*?)\)\s*;", re.S)


def fmi3_stubs(defined, unsupported: str | None = None) -> str:
    """C source defining every function of fmi3FunctionTypes.h not in ``defined``.

    A stub returns NULL (the ``fmi3Instantiate*`` functions) or nothing (void ones); an
    ``fmi3Status`` one returns ``fmi3Error``, or, given ``unsupported`` (the name of a C function
    ``fmi3Status unsupported(fmi3Instance, const char *what)`` the double defines), what that
    returns after logging, called with the instance (NULL if the function takes none) and the
    function's name.
    """
    header = (fmi2_headers() / "fmi3FunctionTypes.h").read_text()
    out = ["/* generated from fmi3FunctionTypes.h by tests/doubles/c_fmus/build.py */",
           '#include "fmi3Functions.h"']
    if unsupported:
        out.append(f"fmi3Status {unsupported}(fmi3Instance instance, const char *what);")
    for ret, name, params in _FMI3_TYPEDEF.findall(header):
        if name in defined:
            continue
        params = " ".join(params.split())
        names = [re.sub(r"\[\s*\]", "", p).replace("*", " ").split()[-1]
                 for p in params.split(",") if p.strip() != "void"]
        body = " ".join(f"(void){n};" for n in names)
        ret = " ".join(ret.split())
        if ret == "fmi3Status":
            first = names[0] if names and "fmi3Instance" in params.split(",")[0] else "NULL"
            body += (f' return {unsupported}({first}, "{name}");' if unsupported
                     else " return fmi3Error;")
        elif ret == "fmi3Instance":
            body += " return NULL;"
        elif ret != "void":
            raise CBuildError(f"fmi3FunctionTypes.h: no stub for {ret} {name}")
        out.append(f"{ret} {name}({params}) {{ {body} }}")
    return "\n".join(out) + "\n"
