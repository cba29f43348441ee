#!/usr/bin/env python
"""Build and validate the native (C99) twins of the Newt FMUs (FMI 2.0 and FMI 3.0 co-simulation).

Usage::

    python build_native.py [--out build] [--only NAME] [--force] [--skip-win64] [--fmi 2|3]

writes ``<out>/fmus-native/<Name>.fmu`` (FMI 2.0) and ``<out>/fmus-native-fmi3/<Name>.fmu``
(FMI 3.0) for every model with a ``fmus_native/models/<Name>.c``: one FMU per FMI version, as
the Modelica Reference FMUs ship their 2.0 and 3.0 sets separately. Both are compiled from the
same model, the same shared layer (``fmus_native/fmi``) and the same generated header; they
differ only in the entry-point file (``newt_fmi2.c`` or ``newt_fmi3.c``), share one build id and
GUID (the FMI 3.0 ``instantiationToken``) and their object files (each C file is compiled once
per platform, then linked twice; the files that do not see the model's header, the ``lib/``
numerics, once per platform for all models).
Each FMU is generated from the same declaration as its PythonFMU twin (``VARIABLES`` of the class
in ``fmus_src``, through ``build_fmus.dev_class``):

* ``model_interface.h`` (MODEL_IDENTIFIER, MODEL_GUID, NVARS, VR_<name>, NEWT_VARIABLE_TABLE,
  DEFAULT_STEP, DEFAULT_STOP) - the per-model half of ``fmus_native/fmi/newt_model.h``;
* ``modelDescription.xml`` by ``newt_fmu_xml.model_description`` (the PythonFMU twin's
  generator) with the native GUID ``fmu_guid(name, build_id, "native")``, needsExecutionTool
  false and the C files as SourceFiles; for FMI 3.0 its translation by
  ``fmi3_description.model_description`` and ``sources/buildDescription.xml``;
* ``binaries/linux64/<Name>.so`` (``cc``/``$CC``) and ``binaries/win64/<Name>.dll``
  (``x86_64-w64-mingw32-gcc``, static libgcc: only KERNEL32 and the C runtime are imported),
  for FMI 3.0 ``binaries/x86_64-linux`` and ``binaries/x86_64-windows``, all from ``sources/``
  exactly as shipped (``fmi/*`` but the other version's entry file, ``lib/*``,
  ``models/<Name>.c`` and the generated header, flat, so FMPy's
  ``fmpy.build.build_platform_binary`` compiles them);
* ``documentation/index.html`` and ``resources/`` (what the PythonFMU twin bundles besides its
  Python runtime, e.g. TorqueProfile's thesis_manoeuvre.csv).

The build id is the SHA-256 over the C sources, the generated header (without the GUID), the
declaration, the resources, this script, the modelDescription generator and the compilers'
versions; an FMU whose GUID matches is "up to date" and not rebuilt. Every FMU must pass
``fmpy.validation.validate_fmu`` without a message. Without the win64 cross-compiler the build
fails naming the package (Debian: gcc-mingw-w64-x86-64) unless win64 is skipped explicitly
(``--skip-win64`` / ``skip_win64=True``).

API: ``build_all(out_dir, only=None, force=False, skip_win64=False) -> {name: Path}`` (FMI 2.0),
``build_sets(out_dir, ..., versions=(2, 3)) -> {version: {name: Path}}``.
``add_arguments`` and ``build_from_args`` are the native part of the build command. This script
imports ``build_fmus`` (the declarations, the resources), never the other way round.
"""

from __future__ import annotations

import argparse
import atexit
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from xml.etree import ElementTree as ET

HERE = Path(__file__).resolve().parent
NATIVE = HERE / "fmus_native"
FMI_DIR = NATIVE / "fmi"
LIB_DIR = NATIVE / "lib"
MODELS_DIR = NATIVE / "models"

MINGW = "x86_64-w64-mingw32-gcc"
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-ffp-contract=off"]
# (compile, link) flags per platform
LINUX_FLAGS = (["-fPIC", "-fvisibility=hidden"],
               ["-shared", "-Wl,-Bsymbolic", "-Wl,--no-undefined"])
WIN64_FLAGS = ([], ["-shared", "-static-libgcc", "-s", "-Wl,--no-undefined"])
# the FMI versions: entry-point file, output folder, binaries folders (linux, windows)
FMI_VERSIONS = (2, 3)
ENTRY = {2: "newt_fmi2.c", 3: "newt_fmi3.c"}
FMU_DIRS = {2: "fmus-native", 3: "fmus-native-fmi3"}
PLATFORMS = {2: ("linux64", "win64"), 3: ("x86_64-linux", "x86_64-windows")}
# compile jobs at once (the compilers are processes: threads suffice)
JOBS = max(1, os.cpu_count() or 1)
# the categories the layer knows (NL_CATEGORIES in newt_instance.c; a test keeps both equal)
LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status (always reported).",
    "logStatusDiscard": "Log messages with fmi2Discard status (always reported).",
    "logStatusError": "Log messages with fmi2Error status (always reported).",
    "logStatusFatal": "Log messages with fmi2Fatal status (never used).",
    "logAll": "Log all messages, also the trace of every FMI call (only when named in "
              "fmi2SetDebugLogging).",
    "logCalls": "Trace every FMI call and the state it finds (only when named in "
                "fmi2SetDebugLogging; loggingOn alone does not enable it).",
}


class BuildError(RuntimeError):
    """A native FMU could not be built or does not validate; the message says which and why."""


def models() -> list[str]:
    """Names of the models with a native implementation (fmus_native/models/<Name>.c)."""
    import build_fmus

    return [n for n in build_fmus.FMUS if (MODELS_DIR / f"{n}.c").is_file()]


def fmi_headers() -> Path:
    """Folder with the FMI 2.0 and 3.0 headers (FMPy's copy; importers bring their own)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


# ---------------------------------------------------------------------------------- header
def _c_string(text: str) -> str:
    out = []
    for ch in text.encode("utf-8"):
        c = chr(ch)
        if c in '"\\':
            out.append("\\" + c)
        elif 32 <= ch < 127:
            out.append(c)
        else:
            out.append(f"\\{ch:03o}")
    return '"' + "".join(out) + '"'


def _c_double(value, what: str) -> str:
    v = float(value)
    if v != v or v in (float("inf"), float("-inf")):
        raise BuildError(f"{what} = {v!r}: not representable as a C literal")
    return repr(v)


_CAUSALITY = {"parameter": "NEWT_PARAMETER", "calculatedParameter": "NEWT_CALCULATED_PARAMETER",
              "input": "NEWT_INPUT", "output": "NEWT_OUTPUT"}
_TYPE = {"Real": "NEWT_REAL", "Integer": "NEWT_INTEGER", "Boolean": "NEWT_BOOLEAN",
         "String": "NEWT_STRING"}


def interface_header(cls, guid: str = "") -> str:
    """``model_interface.h`` of FMU class ``cls`` (MODEL_GUID empty: the hashed form)."""
    name = cls.__name__
    lines = [f"/* model_interface.h of {name}: generated by build_native.py from the FMU",
             f" * declaration {name}.VARIABLES (fmus_src); do not edit. */",
             "#ifndef MODEL_INTERFACE_H", "#define MODEL_INTERFACE_H", "",
             f"#define MODEL_IDENTIFIER {name}", f"#define MODEL_GUID {_c_string(guid)}",
             f"#define NVARS {len(cls.VARIABLES)}",
             f"#define DEFAULT_STEP {_c_double(cls.DEFAULT_STEP, 'DEFAULT_STEP')}",
             f"#define DEFAULT_STOP {_c_double(cls.DEFAULT_STOP, 'DEFAULT_STOP')}", ""]
    rows = []
    for vr, v in enumerate(cls.VARIABLES):
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", v.name):
            raise BuildError(f"{name}.{v.name}: not a C identifier (VR_ macro)")
        if v.type not in _TYPE or v.causality not in _CAUSALITY:
            raise BuildError(f"{name}.{v.name}: type {v.type} / causality {v.causality} unknown")
        lines.append(f"#define VR_{v.name} {vr}")
        what = f"{name}.{v.name}"
        if v.type == "String":
            start, start_s = "0.0", _c_string(str(v.start if v.start is not None else ""))
        else:
            start = _c_double(v.start if v.start is not None else 0.0, what + ".start")
            start_s = "NULL"
        lo = ("1", _c_double(v.min, what + ".min")) if v.min is not None else ("0", "0.0")
        hi = ("1", _c_double(v.max, what + ".max")) if v.max is not None else ("0", "0.0")
        rows.append(f"    {{{_c_string(v.name)}, {_TYPE[v.type]}, {_CAUSALITY[v.causality]}, "
                    f"{_c_string(v.unit if v.type == 'Real' else '')}, {start}, {start_s}, "
                    f"{lo[0]}, {lo[1]}, {hi[0]}, {hi[1]}}}")
    lines += ["", "#define NEWT_VARIABLE_TABLE \\", ", \\\n".join(rows), ""]
    lines += _me_lines(cls) + ["#endif", ""]
    return "\n".join(lines)


def _me_lines(cls) -> list[str]:
    """The Model Exchange part of ``model_interface.h``: MODEL_NX, MODEL_NZ and the value
    references and nominals of the continuous states and of their derivatives (STATES)."""
    from newt_fmu_vars import nominal_of

    name = cls.__name__
    by_name = {v.name: v for v in cls.VARIABLES}
    pairs = list(getattr(cls, "STATES", ()))
    for state, der in pairs:
        for n in (state, der):
            if n not in by_name or by_name[n].type != "Real" or by_name[n].causality != "output":
                raise BuildError(f"{name}.STATES: {n!r} is not a Real output")
    lines = [f"#define MODEL_EXCHANGE {int(bool(getattr(cls, 'MODEL_EXCHANGE', False)))}",
             f"#define MODEL_NX {len(pairs)}",
             f"#define MODEL_NZ {len(getattr(cls, 'EVENT_INDICATORS', ()))}"]
    if pairs:
        nominals = [_c_double(float(nominal_of(by_name[s]) or 1.0), f"{name}.{s}.nominal")
                    for s, _ in pairs]
        lines += ["#define NEWT_STATE_VRS " + ", ".join(f"VR_{s}" for s, _ in pairs),
                  "#define NEWT_DERIVATIVE_VRS " + ", ".join(f"VR_{d}" for _, d in pairs),
                  "#define NEWT_STATE_NOMINALS " + ", ".join(nominals)]
    return lines + [""]


# ---------------------------------------------------------------------------------- sources
def source_files(model_c: Path, fmi_version: int | None = 2) -> list[Path]:
    """C files and headers of the FMU of model file ``model_c`` (without the generated
    header): the layer (fmi/, with the entry-point file of ``fmi_version`` only; None: both),
    the shared numerics (lib/) and the model; flat names unique."""
    if fmi_version is not None and fmi_version not in ENTRY:
        raise BuildError(f"FMI version {fmi_version!r} unknown; known: "
                         f"{', '.join(map(str, ENTRY))}")
    others = {f for v, f in ENTRY.items() if fmi_version is not None and v != fmi_version}
    files = sorted(p for p in FMI_DIR.glob("*.[ch]") if p.name not in others) + \
        sorted(LIB_DIR.glob("*.[ch]")) + [Path(model_c)]
    seen = {}
    for p in files:
        if p.name in seen or p.name == "model_interface.h":
            raise BuildError(f"{Path(model_c).stem}: source name {p.name} twice "
                             f"({seen.get(p.name)}, {p})")
        seen[p.name] = p
    return files


def _resources(name: str, workdir: Path) -> list[Path]:
    """What the PythonFMU twin bundles besides its Python runtime (one source: build_fmus)."""
    import build_fmus

    generate = getattr(build_fmus, "_resources", None)
    if generate is None:
        raise BuildError("build_fmus._resources (resource generation) not found")
    return [p for p in generate(name, workdir) if p.name != "requirements.txt"]


def _declaration(cls) -> bytes:
    keys = ("VARIABLES", "DESCRIPTION", "EQUATIONS", "CONVENTIONS", "DEFAULT_STEP", "DEFAULT_STOP",
            "MODEL_VERSION", "author", "license", "copyright")
    return repr([(k, getattr(cls, k)) for k in keys]).encode()


def _compiler_version(cc: str) -> str:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=60)
        return out.stdout.splitlines()[0] if out.stdout else cc
    except OSError:
        return f"{cc} (missing)"


def build_id(model_c: Path, cls, header: str, resources: list[Path], compilers: list[str]) -> str:
    """SHA-256 over everything that goes into the native FMUs of ``cls``, both FMI versions
    (hex): one id, one GUID for the FMI 2.0 and the FMI 3.0 twin."""
    import fmi3_description
    import newt_fmu_vars
    import newt_fmu_xml

    h = hashlib.sha256()
    for p in source_files(model_c, None) + resources:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    for part in (header.encode(), _declaration(cls), Path(__file__).read_bytes(),
                 Path(newt_fmu_vars.__file__).read_bytes(),
                 Path(newt_fmu_xml.__file__).read_bytes(),
                 Path(fmi3_description.__file__).read_bytes()):
        h.update(part + b"\0")
    for cc in compilers:
        h.update(_compiler_version(cc).encode() + b"\0")
    return h.hexdigest()


# ---------------------------------------------------------------------------------- build
def _run(cmd: list[str], what: str) -> None:
    try:
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except OSError as exc:
        raise BuildError(f"{what}: compiler {cmd[0]} cannot run: {exc}") from exc
    if run.returncode != 0 or run.stderr.strip():
        raise BuildError(f"{what}: {cmd[0]} failed (warnings count as errors):\n"
                         f"{' '.join(cmd)}\n{run.stderr.strip()}")


# objects of the C files that do not see the model's header (lib/ numerics), compiled once per
# process for every model: {(compiler, flags, file name, SHA-256 of the file): object}
_SHARED: dict[tuple, Path] = {}
_SHARED_LOCK = threading.Lock()
_MODEL_HEADERS = {"newt_model.h", "model_interface.h"}


def _sees_model(src: Path, name: str, seen=None) -> bool:
    """True if C file or header ``name`` of ``src`` includes the model's header (directly or
    through another quoted include of ``src``)."""
    seen = set() if seen is None else seen
    if name in _MODEL_HEADERS:
        return True
    if name in seen or not (src / name).is_file():
        return False
    seen.add(name)
    includes = re.findall(r'^\s*#\s*include\s+"([^"]+)"', (src / name).read_text(), re.M)
    return any(_sees_model(src, inc, seen) for inc in includes)


def _shared_dir() -> Path:
    path = Path(tempfile.gettempdir()) / f"newt_native_objects_{os.getpid()}"
    if not path.is_dir():
        path.mkdir()
        atexit.register(shutil.rmtree, path, True)
    return path


def _compile(cc: str, flags: tuple, src: Path, objdir: Path, name: str) -> dict[str, Path]:
    """Every C file of ``src`` compiled once with ``cc`` into ``objdir``, JOBS at a time;
    ``{file name: object}``. A file that does not see the model's header is compiled once per
    process (same compiler, flags and content: the same object) and shared by every model."""
    objdir.mkdir(parents=True, exist_ok=True)

    def one(c: Path) -> tuple[str, Path]:
        cmd = [cc, *CFLAGS, *flags[0], f"-I{src}", f"-I{fmi_headers()}", "-c", str(c), "-o"]
        if _sees_model(src, c.name):
            _run(cmd + [str(objdir / (c.stem + ".o"))], name)
            return c.name, objdir / (c.stem + ".o")
        key = (cc, tuple(flags[0]), c.name, hashlib.sha256(c.read_bytes()).hexdigest())
        with _SHARED_LOCK:
            lock = _SHARED.setdefault(key + ("lock",), threading.Lock())
        with lock:  # one compile per key, the other models wait for it
            if key not in _SHARED:
                tag = hashlib.sha256(repr(key).encode()).hexdigest()[:16]
                obj = _shared_dir() / f"{c.stem}_{tag}.o"
                _run(cmd + [str(obj)], name)
                _SHARED[key] = obj
        return c.name, _SHARED[key]

    with ThreadPoolExecutor(JOBS) as pool:
        return dict(pool.map(one, sorted(src.glob("*.c"))))


def _link(cc: str, flags: tuple, objects: list[Path], out: Path) -> None:
    _run([cc, *flags[1], "-o", str(out), *map(str, objects), "-lm"], out.stem)


def _documentation(cls, fmi_version: int = 2) -> str:
    """The twin's documentation page, with what differs for the native build (and FMI 3.0)."""
    page = cls.documentation_html()
    runtime = re.compile(r"<p>FMI 2\.0 co-simulation FMU built with PythonFMU.*?</p>", re.S)
    status = re.compile(r"<h2>Status codes</h2><ul>.*?</ul>", re.S)
    if not runtime.search(page) or not status.search(page):
        raise BuildError(f"{cls.__name__}: documentation_html changed; update build_native")
    page = runtime.sub(
        "<p>FMI 2.0 co-simulation FMU, native C99 twin of the PythonFMU build (same declaration, "
        "same equations; back-to-back tested). Needs nothing on the importing machine: "
        "binaries for linux64 and win64, C sources in <code>sources/</code> for other "
        "platforms. Source of the physics: Lange, <i>Development of front suspension for an "
        "electric two-wheeled amphibious vehicle</i>, KTH 2015. All values SI.</p>", page, 1)
    if fmi_version == 3:
        page = page.replace("<p>FMI 2.0 co-simulation FMU, native", "<p>FMI 3.0 co-simulation "
                            "FMU, native", 1).replace("linux64 and win64", "x86_64-linux and "
                                                      "x86_64-windows", 1)
        return status.sub(
            "<h2>Status codes</h2><ul>"
            "<li>The FMI 3.0 co-simulation state machine is enforced (no event mode: "
            "fmi3ExitInitializationMode enters StepMode): a call in a state the standard does "
            "not allow, a NULL pointer, an invalid value reference or nValues other than "
            "nValueReferences is fmi3Error with a logged message, and the instance enters "
            "Terminated (then only getters, FMU state functions, fmi3Reset and "
            "fmi3FreeInstance are accepted).</li>"
            "<li>Invalid parameter: fmi3ExitInitializationMode returns fmi3Error and logs the "
            "parameter, value, unit and rule (the PythonFMU twin's message).</li>"
            "<li>A step that cannot be computed, or would give a non-finite output: fmi3DoStep "
            "returns fmi3Discard, state and outputs stay as before the step (the FMU stays in "
            "StepMode: repeat the step with other inputs or restore an FMU state). h &lt;= 0, "
            "NaN, Inf or a step past the stopTime: fmi3Error.</li>"
            "<li>No NaN or Inf ever leaves the FMU.</li></ul>", page, 1)
    return status.sub(
        "<h2>Status codes</h2><ul>"
        "<li>The FMI 2.0 co-simulation state machine is enforced: a call in a state the "
        "standard does not allow, a NULL pointer or an invalid value reference is fmi2Error "
        "with a logged message, and the instance enters the error state (then only getters, "
        "FMU state functions, fmi2Reset and fmi2FreeInstance are accepted).</li>"
        "<li>Invalid parameter: fmi2ExitInitializationMode returns fmi2Error and logs the "
        "parameter, value, unit and rule (the PythonFMU twin's message).</li>"
        "<li>A step that cannot be computed, or would give a non-finite output: fmi2DoStep "
        "returns fmi2Discard, state and outputs stay as before the step (stepFailed: restore "
        "an FMU state to continue). h &lt;= 0, NaN, Inf or a step past the stopTime: "
        "fmi2Error.</li><li>No NaN or Inf ever leaves the FMU.</li></ul>", page, 1)


def _write_xml(root, path: Path) -> None:
    tree = ET.ElementTree(root)
    ET.indent(tree)
    tree.write(path, encoding="UTF-8", xml_declaration=True)


def _check_win64_imports(dll: Path) -> None:
    objdump = "x86_64-w64-mingw32-objdump"
    if not shutil.which(objdump):
        return
    out = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True).stdout
    dlls = {m.lower() for m in re.findall(r"DLL Name: (\S+)", out)}
    extra = {d for d in dlls if d not in ("kernel32.dll", "msvcrt.dll")
             and not d.startswith("api-ms-win-crt-")}
    if extra:
        raise BuildError(f"{dll.name} imports {sorted(extra)} (only the system's C runtime and "
                         "KERNEL32 are allowed)")


def build_one(name: str, fmu_dir: Path, force: bool = False, skip_win64: bool = False,
              fmi_version: int = 2) -> Path:
    """Build native FMU ``name`` (FMI ``fmi_version``) into ``fmu_dir/<name>.fmu``, validated."""
    return build_twins(name, {fmi_version: Path(fmu_dir)}, force, skip_win64)[fmi_version]


def build_twins(name: str, fmu_dirs: dict, force: bool = False,
                skip_win64: bool = False) -> dict[int, Path]:
    """Native FMU ``name`` for every FMI version in ``fmu_dirs`` ({version: folder})."""
    import build_fmus

    if name not in models():
        raise BuildError(f"no native model '{name}' (fmus_native/models/{name}.c); "
                         f"available: {', '.join(models())}")
    cls = build_fmus.dev_class(name)  # also puts fmus_src on sys.path
    with tempfile.TemporaryDirectory(prefix=f"newt_native_{name}_") as tmp:
        try:
            resources = _resources(name, Path(tmp))
        except BuildError:
            raise
        except Exception as exc:
            raise BuildError(f"{name}: generating resources failed: {exc}") from exc
        return build_fmus_of(cls, MODELS_DIR / f"{name}.c", fmu_dirs, resources, force=force,
                             skip_win64=skip_win64)


def build_fmu(cls, model_c: Path, fmu_dir: Path, resources: list[Path] = (), force: bool = False,
              skip_win64: bool = False, fmi_version: int = 2) -> Path:
    """The native FMU (FMI ``fmi_version``) of declaration ``cls`` (a NewtFmuBase subclass)
    with equations ``model_c`` into ``fmu_dir/<cls.__name__>.fmu`` (also for test models)."""
    return build_fmus_of(cls, model_c, {fmi_version: Path(fmu_dir)}, resources, force,
                         skip_win64)[fmi_version]


def build_fmus_of(cls, model_c: Path, fmu_dirs: dict, resources: list[Path] = (),
                  force: bool = False, skip_win64: bool = False) -> dict[int, Path]:
    """The native FMUs of ``cls`` with equations ``model_c``, one per FMI version in
    ``fmu_dirs`` ({version: folder}): each C file compiled once per platform, linked per
    version; every FMU validated; up-to-date FMUs (same GUID, valid) are kept."""
    from newt_fmu_xml import fmu_guid

    name = cls.__name__
    resources = list(resources)
    cc = os.environ.get("CC", "cc")
    compilers = [cc] + ([] if skip_win64 else [MINGW])
    if not skip_win64 and not shutil.which(MINGW):
        raise BuildError(f"{MINGW} not found: install the win64 cross-compiler (Debian/Ubuntu: "
                         "apt-get install gcc-mingw-w64-x86-64) or build with --skip-win64")
    for v in fmu_dirs:
        source_files(model_c, v)  # an unknown version is refused here
    bid = build_id(model_c, cls, interface_header(cls), resources, compilers)
    guid = fmu_guid(name, bid, "native")
    dests = {v: Path(d) / f"{name}.fmu" for v, d in fmu_dirs.items()}
    todo = [v for v, dest in dests.items() if force or not _up_to_date(dest, guid)]
    if not todo:
        return dests
    with tempfile.TemporaryDirectory(prefix=f"newt_native_{name}_") as tmp:
        tmp = Path(tmp)
        src = tmp / "src"
        src.mkdir()
        for p in source_files(model_c, None):
            shutil.copy2(p, src / p.name)
        (src / "model_interface.h").write_text(interface_header(cls, guid))
        entries = {ENTRY[v] for v in ENTRY}
        binaries = {}  # (version, platform index) -> built library
        toolchains = [(cc, LINUX_FLAGS, ".so")]
        if not skip_win64:
            toolchains.append((MINGW, WIN64_FLAGS, ".dll"))
        for k, (ccx, flags, ext) in enumerate(toolchains):
            objs = _compile(ccx, flags, src, tmp / f"obj{k}", name)
            for v in todo:
                lib = tmp / f"lib{k}_{v}" / (name + ext)
                lib.parent.mkdir()
                _link(ccx, flags, [objs[c] for c in sorted(objs)
                                   if c not in entries or c == ENTRY[v]], lib)
                if ext == ".dll":
                    _check_win64_imports(lib)
                binaries[v, k] = lib
        for v in todo:
            _pack(cls, model_c, v, src, {PLATFORMS[v][k]: lib for (w, k), lib in binaries.items()
                                         if w == v}, resources, guid, bid, tmp, dests[v])
    return dests


def _up_to_date(dest: Path, guid: str) -> bool:
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    if not dest.exists():
        return False
    try:
        return read_model_description(str(dest), validate=False).guid == guid \
            and not validate_fmu(str(dest))
    except Exception:
        return False  # unreadable old file: rebuild


def _pack(cls, model_c: Path, fmi_version: int, src: Path, binaries: dict, resources, guid: str,
          bid: str, tmp: Path, dest: Path) -> None:
    """Zip, validate and move the FMI ``fmi_version`` FMU of ``cls`` to ``dest``."""
    from fmpy.validation import validate_fmu

    import fmi3_description
    from newt_fmu_xml import model_description

    name = cls.__name__
    root = tmp / f"fmu{fmi_version}"
    (root / "sources").mkdir(parents=True)
    for p in source_files(model_c, fmi_version):
        shutil.copy2(src / p.name, root / "sources" / p.name)
    shutil.copy2(src / "model_interface.h", root / "sources" / "model_interface.h")
    c_files = sorted(p.name for p in (root / "sources").glob("*.c"))
    categories = {k: text.replace("fmi2", f"fmi{fmi_version}")
                  for k, text in LOG_CATEGORIES.items()}
    md = model_description(
        cls, guid=guid, needs_execution_tool=False, log_categories=categories,
        generation_tool=f"Newt build_native.py (C99, fmus_native; build {bid[:12]})",
        source_files=c_files, model_exchange=cls.MODEL_EXCHANGE)
    if fmi_version == 3:
        md = fmi3_description.model_description(
            md, cls.EVENT_INDICATORS if cls.MODEL_EXCHANGE else ())
        _write_xml(fmi3_description.build_description(name, c_files, "-ffp-contract=off"),
                   root / "sources" / "buildDescription.xml")
    _write_xml(md, root / "modelDescription.xml")
    (root / "documentation").mkdir()
    (root / "documentation" / "index.html").write_text(_documentation(cls, fmi_version),
                                                      encoding="utf-8")
    if resources:
        (root / "resources").mkdir()
        for p in resources:
            shutil.copy2(p, root / "resources" / p.name)
    for platform, lib in binaries.items():
        (root / "binaries" / platform).mkdir(parents=True)
        shutil.copy2(lib, root / "binaries" / platform / lib.name)
    tmp_fmu = tmp / f"{name}-fmi{fmi_version}.fmu"
    with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(root.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(root).as_posix())
    problems = validate_fmu(str(tmp_fmu))
    if problems:
        raise BuildError(f"{name} (FMI {fmi_version}.0): validation failed:\n  " +
                         "\n  ".join(problems))
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(tmp_fmu), dest)


def build_sets(out_dir, only=None, force: bool = False, skip_win64: bool = False,
               versions=FMI_VERSIONS) -> dict[int, dict[str, Path]]:
    """Build (or reuse up-to-date) native FMUs of every FMI version in ``versions`` into
    ``out_dir/fmus-native`` (2) and ``out_dir/fmus-native-fmi3`` (3); {version: {name: path}}.
    The models are built JOBS at a time. Raises :class:`BuildError` naming the FMU and why."""
    names = models() if not only else list(only)
    dirs = {v: Path(out_dir) / FMU_DIRS[v] for v in versions}
    with ThreadPoolExecutor(JOBS) as pool:
        built = dict(zip(names, pool.map(lambda n: build_twins(n, dirs, force, skip_win64),
                                         names), strict=True))
    return {v: {n: built[n][v] for n in names} for v in versions}


def build_all(out_dir, only=None, force: bool = False, skip_win64: bool = False) -> dict[str, Path]:
    """Build (or reuse up-to-date) FMI 2.0 native FMUs into ``out_dir/fmus-native``; {name: path}.

    ``only``: names to build (default: every model in fmus_native/models); ``skip_win64``:
    linux64 only (for machines without the cross-compiler; say so where it is used).
    Raises :class:`BuildError` naming the FMU and the reason.
    """
    return build_sets(out_dir, only, force, skip_win64, versions=(2,))[2]


def build_all_fmi3(out_dir, only=None, force: bool = False,
                   skip_win64: bool = False) -> dict[str, Path]:
    """:func:`build_all` for the FMI 3.0 twins (``out_dir/fmus-native-fmi3``)."""
    return build_sets(out_dir, only, force, skip_win64, versions=(3,))[3]


# ---------------------------------------------------------------------------------- build command
def add_arguments(parser: argparse.ArgumentParser):
    """The native twins' options of the build command (``newt-cosim build`` = ``python
    build_fmus.py``), beside ``build_fmus.add_arguments`` (``--out``, ``--only``, ``--force``)."""
    parser.add_argument("--no-native", action="store_true",
                        help="do not build the native (C) twins into OUT/fmus-native and "
                             "OUT/fmus-native-fmi3")
    parser.add_argument("--skip-win64", action="store_true",
                        help="native twins without the win64 DLL (no mingw-w64 cross-compiler)")


def build_from_args(args) -> dict[int, dict[str, Path]] | None:
    """The native twins of both FMI versions (:func:`build_sets`) as ``args`` say:
    ``{2: {name: path}, 3: {name: path}}``, ``{}`` with ``--no-native`` or when ``--only`` names
    no model that has a twin; None after printing the failure."""
    names = [n for n in (args.only or models()) if n in models()]
    if args.no_native or not names:
        return {}
    cc = os.environ.get("CC", "cc")
    if not shutil.which(cc):  # the PythonFMU set and its SSPs do not need one: go on without
        print(f"build_native: skipped, no C compiler '{cc}' (Debian: apt-get install gcc); "
              "the native twins and NewtFrontSuspension-native.ssp are not built",
              file=sys.stderr)
        return {}
    skip_win64 = args.skip_win64
    if not skip_win64 and not shutil.which(MINGW):
        print(f"build_native: no {MINGW}: linux64 binaries only (Debian: apt-get "
              "install gcc-mingw-w64-x86-64 for the win64 DLLs)", file=sys.stderr)
        skip_win64 = True
    try:
        built = build_sets(args.out, only=names, force=args.force, skip_win64=skip_win64)
    except BuildError as exc:
        print(f"build_native: FAILED: {exc}", file=sys.stderr)
        return None
    for version, paths in built.items():
        for name, path in paths.items():
            label = f"{name} (native{', FMI 3.0' if version == 3 else ''})"
            print(f"{label:<36} {path.stat().st_size / 1024:>7.1f}kB  {path}")
    return built


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(HERE / "build"),
                        help="build root (FMUs go to OUT/fmus-native)")
    parser.add_argument("--only", action="append", metavar="NAME", help="build only NAME")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--skip-win64", action="store_true",
                        help="no win64 binary (when the mingw-w64 cross-compiler is missing)")
    parser.add_argument("--fmi", action="append", type=int, choices=FMI_VERSIONS,
                        help="FMI version to build (repeatable; default both)")
    args = parser.parse_args(argv)
    try:
        sets = build_sets(args.out, only=args.only, force=args.force, skip_win64=args.skip_win64,
                          versions=tuple(args.fmi or FMI_VERSIONS))
    except BuildError as exc:
        print(f"build_native: FAILED: {exc}", file=sys.stderr)
        return 1
    for v, paths in sets.items():
        for name, path in paths.items():
            print(f"{name:<18} FMI {v}.0 {path.stat().st_size / 1024:>7.1f}kB  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
