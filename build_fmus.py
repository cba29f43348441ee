#!/usr/bin/env python
"""Build, validate and document the Newt FMUs (FMI 2.0 co-simulation, PythonFMU).

Usage::

    python build_fmus.py [--out build] [--only NAME] [--force] [--docs docs/fmus.md] [--no-ssp]

writes ``<out>/fmus/<Name>.fmu`` for QuarterCar, RigidLongitudinal, FrontKinematics, RoadProfile,
TorqueProfile and GyroStabilizer (stand-in of the gyro slot), validates each with
``fmpy.validation.validate_fmu`` (any problem = failure), prints name/size/GUID/validation and
exits non-zero naming the reason on failure. Run as a script it builds everything: it hands the
command line to the application's ``newt_cosim.ssp.build.main`` (= ``newt-cosim build``), which
calls back into this module for the FMUs and packs ``<out>/ssp/*.ssp``. As a module it never
imports the application (``newt_cosim`` imports it, through ``newt_cosim.ssp.build``).

Unique module names (all pythonfmu FMUs in one process share one interpreter and module cache):
each FMU gets a *build id* = SHA-256 over its script, the shared FMU modules (``BASE_MODULES``:
``newt_fmu_base.py`` and its siblings), the whole ``newt_physics`` package, its bundled resources
and the PythonFMU version. Inside the FMU the script, the shared modules and the physics package
are named with the first 8 hex digits of it (``newt_fmu_quarter_car_<id>.py``,
``newt_fmu_base_<id>.py``, ``newt_fmu_vars_<id>.py``, ..., ``newt_physics_<id>/``); their import
lines are rewritten to match. Two FMUs, or two versions of one FMU, therefore
never share a module; two copies of the *same* build share it harmlessly (identical code). The id
is per FMU (not only per physics version) on purpose: a shared package would import a
submodule lazily from the extraction folder of whichever FMU came first, and FMPy deletes that
folder after a simulation. The GUID is derived from the build id, so a rebuild of unchanged
sources is skipped ("up to date") and keeps its GUID.

``build_all(out_dir)`` is the API for tests and the application; ``add_arguments`` and
``build_from_args`` are the FMU part of the build command. One import direction between the two
build scripts: ``build_native.py`` imports this module (declarations, resources), never the
other way round; the application calls each (``newt_cosim.ssp.build``).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
FMUS_SRC = HERE / "fmus_src"
PHYSICS = FMUS_SRC / "newt_physics"
# the modules every PythonFMU FMU bundles beside its script (the base class, the declaration
# vocabulary, the model description and documentation, the Real accessors)
BASE_MODULES = ("newt_fmu_base", "newt_fmu_vars", "newt_fmu_xml", "newt_fmu_access")
BASE_FILES = tuple(FMUS_SRC / f"{m}.py" for m in BASE_MODULES)
# the FMI 2.0 layer of every FMU's linux64 binary (the win64 one is PythonFMU's own)
PY_LAYER = FMUS_SRC / "fmi" / "newt_py_fmi2.c"

# model name (= class name = modelIdentifier) -> script in fmus_src
FMUS: dict[str, str] = {
    "QuarterCar": "newt_fmu_quarter_car.py",
    "RigidLongitudinal": "newt_fmu_rigid_longitudinal.py",
    "FrontKinematics": "newt_fmu_front_kinematics.py",
    "RoadProfile": "newt_fmu_road_profile.py",
    "TorqueProfile": "newt_fmu_torque_profile.py",
    "GyroStabilizer": "newt_fmu_gyro_stabilizer.py",
    "HalfVehicleBody": "newt_fmu_half_vehicle_body.py",
}

# pythonfmu deploy reads resources/requirements.txt
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"

DOCS_BEGIN = "<!-- BEGIN GENERATED VARIABLE TABLES (python build_fmus.py --docs docs/fmus.md) -->"
DOCS_END = "<!-- END GENERATED VARIABLE TABLES -->"


class BuildError(RuntimeError):
    """An FMU could not be built or does not validate; the message says which and why."""


@dataclass
class BuildResult:
    name: str
    path: Path
    guid: str
    size: int
    problems: list
    up_to_date: bool


# ---------------------------------------------------------------------------------- sources
def _physics_files() -> list[Path]:
    return sorted(p for p in PHYSICS.rglob("*.py") if "__pycache__" not in p.parts)


def _resources(name: str, workdir: Path) -> list[Path]:
    """Extra files bundled into ``resources/`` of FMU ``name`` (generated into workdir)."""
    files = []
    req = workdir / "requirements.txt"
    req.write_text(REQUIREMENTS)
    files.append(req)
    if name == "TorqueProfile":
        files.append(_thesis_manoeuvre_csv(workdir))
        files.append(_cruise_csv(workdir))
    return files


def _cruise_csv(workdir: Path) -> Path:
    """The steady 100 kph torques (TorqueProfile ``CRUISE_TABLE``; newt_physics.manoeuvre)."""
    from newt_physics.manoeuvre import cruise_table

    path = workdir / _src_module("newt_fmu_torque_profile").CRUISE_TABLE
    cruise_table().write_csv(path)
    return path


def _thesis_manoeuvre_csv(workdir: Path) -> Path:
    """The default TorqueProfile table, generated from newt_physics.manoeuvre (one source)."""
    from newt_physics.manoeuvre import thesis_manoeuvre

    path = workdir / _src_module("newt_fmu_torque_profile").DEFAULT_TABLE
    thesis_manoeuvre().table.write_csv(path)
    return path


def build_id(name: str, resources: list[Path]) -> str:
    """SHA-256 over everything that goes into FMU ``name`` (hex)."""
    import pythonfmu

    h = hashlib.sha256()
    h.update(f"pythonfmu {pythonfmu.__version__}\n".encode())
    h.update(f"{_layer_key()}\n".encode())
    for p in [FMUS_SRC / FMUS[name], *BASE_FILES] + _physics_files():
        h.update(p.relative_to(FMUS_SRC).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    for p in resources:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def guid_for(name: str, bid: str) -> str:
    """GUID written by newt_fmu_base.to_xml for this build id (its ``fmu_guid``: one formula)."""
    return _src_module("newt_fmu_base").fmu_guid(name, bid)


_BUNDLED = "|".join(("newt_physics",) + BASE_MODULES)
_IMPORT_RE = re.compile(rf"^(\s*(?:from|import)\s+)({_BUNDLED})\b", re.M)


def rewrite_imports(source: str, suffix: str) -> str:
    """Rename ``newt_physics`` and the ``BASE_MODULES`` in import statements to
    ``<name>_<suffix>``."""
    out = _IMPORT_RE.sub(lambda m: f"{m.group(1)}{m.group(2)}_{suffix}", source)
    if re.search(rf"^\s*(?:from|import)\s+({_BUNDLED})\b", out, re.M):
        raise BuildError("import rewrite incomplete")
    return out


def _stage(name: str, stage: Path, bid: str, resources: list[Path]) -> tuple[Path, list[Path]]:
    """Write the uniquely named copies; return (script, project files)."""
    suffix = bid[:8]
    script_src = FMUS_SRC / FMUS[name]
    text = script_src.read_text()
    if f"class {name}(" not in text:
        raise BuildError(f"{script_src.name}: no class {name}")
    text = rewrite_imports(text, suffix)
    text += f"\n\n# added by build_fmus.py: build id (GUID source)\n{name}.BUILD_ID = {bid!r}\n"
    script = stage / f"{script_src.stem}_{suffix}.py"
    script.write_text(text)
    bases = []
    for src in BASE_FILES:
        base = stage / f"{src.stem}_{suffix}.py"
        base.write_text(rewrite_imports(src.read_text(), suffix))
        bases.append(base)
    pkg = stage / f"newt_physics_{suffix}"
    shutil.copytree(PHYSICS, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    res = []
    for r in resources:
        dst = stage / r.name
        shutil.copy2(r, dst)
        res.append(dst)
    return script, [pkg, *bases] + res


def _purge_modules(suffix: str, stage: Path):
    """Forget the staged modules so a later in-process FMU load imports its own bundled copy."""
    for key in list(sys.modules):
        if key.endswith(f"_{suffix}") or f"_{suffix}." in key:
            del sys.modules[key]
    while str(stage) in sys.path:
        sys.path.remove(str(stage))
    importlib.invalidate_caches()


def _src_module(stem: str):
    """Module ``stem`` of fmus_src (this checkout's development copy, not a bundled one)."""
    if str(FMUS_SRC) not in sys.path:
        sys.path.insert(0, str(FMUS_SRC))
    return importlib.import_module(stem)


def dev_class(name: str):
    """The FMU class from fmus_src (development copy: its declaration documents and describes
    the FMU)."""
    return getattr(_src_module(Path(FMUS[name]).stem), name)


# ---------------------------------------------------------------------------------- build
def _installed_pythonfmu():
    """The installed ``pythonfmu`` package, the one with the FMI wrapper binaries.

    A PythonFMU FMU bundles a copy of the package (``resources/pythonfmu``, without the
    binaries), and running one in this process puts its resources first on ``sys.path``: if
    ``pythonfmu`` was not imported before, the FMU's copy is then ``sys.modules['pythonfmu']``,
    and its builder would write FMUs without ``binaries/``. So a copy without the binaries is
    dropped from ``sys.modules`` and the installed package imported in its place."""
    import pythonfmu

    def has_binaries(mod):
        return (Path(mod.__file__).parent / "resources" / "binaries").is_dir()

    if has_binaries(pythonfmu):
        return pythonfmu
    from importlib.metadata import PackageNotFoundError, distribution
    try:
        site = Path(distribution("pythonfmu").locate_file(""))
    except PackageNotFoundError:
        site = None
    shadow = Path(pythonfmu.__file__).parent
    if site is None or not (site / "pythonfmu" / "resources" / "binaries").is_dir():
        raise BuildError(f"pythonfmu imported from {shadow} has no binaries/ and no installed "
                         "pythonfmu with them was found (pip install pythonfmu)")
    for mod in [m for m in sys.modules if m == "pythonfmu" or m.startswith("pythonfmu.")]:
        del sys.modules[mod]
    sys.path.insert(0, str(site))
    try:
        pythonfmu = importlib.import_module("pythonfmu")
    finally:
        sys.path.remove(str(site))
    if not has_binaries(pythonfmu):
        raise BuildError(f"pythonfmu imported from {Path(pythonfmu.__file__).parent} has no "
                         "binaries/ (an FMU's bundled copy shadows the installed package)")
    return pythonfmu


def _layer_key() -> str:
    """What the linux64 binary is made of: the layer's source and the Python it is built for
    (its C API is that minor version's)."""
    return (hashlib.sha256(PY_LAYER.read_bytes()).hexdigest()[:16]
            + f"-py{sys.version_info[0]}.{sys.version_info[1]}")


def python_layer(out_dir: Path) -> Path:
    """The compiled FMI 2.0 layer (``out_dir/libnewt_py_fmi2-<key>.so``), built once per key
    with the C compiler ``CC`` (default ``cc``) against this interpreter's headers."""
    lib = Path(out_dir) / f"libnewt_py_fmi2-{_layer_key()}.so"
    if lib.is_file():
        return lib
    import fmpy

    cc = os.environ.get("CC", "cc")
    headers = Path(fmpy.__file__).parent / "c-code"
    tmp = lib.with_suffix(f".{os.getpid()}.tmp")
    cmd = [cc, "-O2", "-std=c11", "-shared", "-fPIC",
           f"-I{sysconfig.get_paths()['include']}", f"-I{headers}", str(PY_LAYER), "-o",
           str(tmp), "-lpthread"]
    lib.parent.mkdir(parents=True, exist_ok=True)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BuildError(f"compiling {PY_LAYER.name} with {cc!r} failed: {exc} "
                         "(install gcc, or set CC)") from None
    if proc.returncode:
        tmp.unlink(missing_ok=True)
        raise BuildError(f"compiling {PY_LAYER.name} failed:\n{proc.stderr.strip()}")
    tmp.replace(lib)
    return lib


def _with_layer(fmu: Path, name: str, lib: Path):
    """Put ``lib`` in ``fmu`` as its linux64 binary, in place of PythonFMU's."""
    member = f"binaries/linux64/{name}.so"
    out = fmu.with_suffix(".layer")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        if member not in zin.namelist():
            raise BuildError(f"{name}: pythonfmu wrote no {member}")
        for info in zin.infolist():
            zout.writestr(info, lib.read_bytes() if info.filename == member
                          else zin.read(info.filename))
    out.replace(fmu)


def build_one(name: str, fmu_dir: Path, force: bool = False) -> BuildResult:
    """Build FMU ``name`` into ``fmu_dir/<name>.fmu`` and validate it."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    FmuBuilder = _installed_pythonfmu().FmuBuilder
    if name not in FMUS:
        raise BuildError(f"unknown FMU '{name}'; known: {', '.join(FMUS)}")
    fmu_dir.mkdir(parents=True, exist_ok=True)
    dest = fmu_dir / f"{name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"newt_{name}_") as tmp:
        tmp = Path(tmp)
        work = tmp / "generated"
        work.mkdir()
        try:
            resources = _resources(name, work)
        except Exception as exc:
            raise BuildError(f"{name}: generating resources failed: {exc}") from exc
        bid = build_id(name, resources)
        guid = guid_for(name, bid)
        if dest.exists() and not force:
            try:
                if read_model_description(str(dest), validate=False).guid == guid:
                    problems = validate_fmu(str(dest))
                    if not problems:
                        return BuildResult(name, dest, guid, dest.stat().st_size, [], True)
            except Exception:
                pass  # unreadable old file: rebuild
        stage = tmp / "stage"
        stage.mkdir()
        doc = tmp / "documentation"
        doc.mkdir()
        try:
            (doc / "index.html").write_text(dev_class(name).documentation_html(), encoding="utf-8")
            script, project_files = _stage(name, stage, bid, resources)
            tmp_fmu = tmp / f"{name}.fmu"
            FmuBuilder.build_FMU(script, dest=tmp_fmu, project_files=project_files,
                                 documentation_folder=doc, canGetAndSetFMUstate=True,
                                 canSerializeFMUstate=True)
            _with_layer(tmp_fmu, name, python_layer(fmu_dir / ".layer"))
        except BuildError:
            raise
        except Exception as exc:
            raise BuildError(f"{name}: pythonfmu build failed: {type(exc).__name__}: "
                             f"{exc}") from exc
        finally:
            _purge_modules(bid[:8], stage)
        problems = validate_fmu(str(tmp_fmu))
        md = read_model_description(str(tmp_fmu), validate=False)
        if md.guid != guid:
            problems = problems + [f"GUID {md.guid} != expected {guid}"]
        if problems:
            raise BuildError(f"{name}: validation failed:\n  " + "\n  ".join(problems))
        shutil.move(str(tmp_fmu), dest)
    return BuildResult(name, dest, guid, dest.stat().st_size, [], False)


def build_all(out_dir, only=None, force: bool = False,
              results: list | None = None) -> dict[str, Path]:
    """Build (or reuse up-to-date) FMUs into ``out_dir/fmus``; return {name: path}.

    Parameters
    ----------
    out_dir : build root (``build``); FMUs go to ``out_dir/fmus``
    only : iterable of names to build (default all)
    force : rebuild even if up to date
    results : if a list is given, the :class:`BuildResult` of each FMU is appended

    Raises
    ------
    BuildError
        naming the FMU and the reason (build exception or validation problems).
    """
    names = list(FMUS) if not only else list(only)
    fmu_dir = Path(out_dir) / "fmus"
    paths = {}
    for name in names:
        r = build_one(name, fmu_dir, force=force)
        if results is not None:
            results.append(r)
        paths[name] = r.path
    return paths


# ---------------------------------------------------------------------------------- docs
def markdown_tables() -> str:
    """Variable tables of every FMU (generated from the FMU classes: one source)."""
    parts = []
    for name in FMUS:
        cls = dev_class(name)
        parts.append(f"### {name}\n\n{cls.DESCRIPTION}\n")
        parts.append("| vr | name | type | causality | unit | start | min | max | nominal "
                     "| depends on | description |")
        parts.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in cls.variable_rows():
            cells = {k: str(v).replace("|", "\\|") for k, v in r.items()}
            parts.append("| {vr} | `{name}` | {type} | {causality} | {unit} | {start} | {min} | "
                         "{max} | {nominal} | {depends} | {description} |".format(**cells))
        parts.append("")
    return "\n".join(parts)


def update_docs(path: Path) -> bool:
    """Replace the generated section of ``path``; return True if the file changed."""
    text = path.read_text()
    if DOCS_BEGIN not in text or DOCS_END not in text:
        raise BuildError(f"{path}: markers {DOCS_BEGIN!r} ... {DOCS_END!r} not found")
    head, rest = text.split(DOCS_BEGIN, 1)
    _, tail = rest.split(DOCS_END, 1)
    new = head + DOCS_BEGIN + "\n\n" + markdown_tables() + "\n" + DOCS_END + tail
    if new != text:
        path.write_text(new)
        return True
    return False


# ---------------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser):
    """The options of the FMU build (``--out``, ``--only``, ``--force``, ``--docs``); the native
    twins' own options come from ``build_native.add_arguments``."""
    parser.add_argument("--out", default=str(HERE / "build"),
                        help="build root (FMUs go to OUT/fmus)")
    parser.add_argument("--only", action="append", choices=list(FMUS), metavar="NAME",
                        help=f"build only NAME (repeatable): {', '.join(FMUS)}")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--docs", metavar="PATH",
                        help="also regenerate the variable tables in PATH")


def build_from_args(args) -> dict[str, Path] | None:
    """Build as ``args`` (:func:`add_arguments`) say, print the result table and update the docs;
    return ``{name: path}``, or None after printing the failure on stderr."""
    results: list[BuildResult] = []
    try:
        paths = build_all(args.out, only=args.only, force=args.force, results=results)
    except BuildError as exc:
        _print_table(results)
        print(f"build_fmus: FAILED: {exc}", file=sys.stderr)
        return None
    _print_table(results)
    if args.docs:
        changed = update_docs(Path(args.docs))
        print(f"{args.docs}: {'updated' if changed else 'up to date'}")
    return paths


def _print_table(results: list[BuildResult]):
    if not results:
        return
    print(f"{'FMU':<18} {'size':>9}  {'GUID':<38}  validation")
    for r in results:
        state = "ok (up to date)" if r.up_to_date else "ok"
        print(f"{r.name:<18} {r.size / 1024:>7.1f}kB  {r.guid:<38}  {state}")


if __name__ == "__main__":
    # The README's build command builds everything: the application owns the SSP packing and
    # calls back into this module (loaded as build_fmus) for the FMUs, with this checkout as
    # its root.
    os.environ["NEWT_ROOT"] = str(HERE)
    from newt_cosim.ssp.build import main as build_everything

    sys.exit(build_everything())
