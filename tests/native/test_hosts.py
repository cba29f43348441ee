"""The native FMUs in a plain C host: no Python in the process.

``hosts/c_host.c`` loads an FMU the way Simulink, Dymola, OMSimulator or a C++ master do
(dlopen/LoadLibrary, the standard's callbacks), steps it 1000 times with inputs, reads every
output, terminates, frees and unloads it, and fails if a libpython is mapped into the process.
Here: each native FMU in consecutive processes (bit-identical results every time, equal to
the same calls through FMPy), all of them in one process, under valgrind (no leak, no invalid
access), the win64 DLLs in the same host cross-compiled with mingw-w64 under wine, and memory
(RSS flat over instantiate/free cycles; bytes per instance). The default tier runs a few
processes per FMU, valgrind on one FMU and fewer cycles; the long tier (``-m long``) runs 200
processes per FMU, valgrind on every FMU, wine, and 10 000 cycles. The helpers here are also
used by the other ``test_hosts_*`` modules.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest

HOSTS = Path(__file__).resolve().parent / "hosts"
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2"]
MINGW = "x86_64-w64-mingw32-gcc"
STEPS, H = 1000, 1e-3
PROCESSES = 200            # consecutive C host processes per native FMU (long tier)
QUICK_PROCESSES = 3        # the same in the default tier
CYCLES = 10_000            # instantiate/free cycles per FMU in one process (long tier)
QUICK_CYCLES = 1_000       # the same in the default tier
VALGRIND_QUICK = "HalfVehicleBody"  # the default tier's valgrind run: the largest model
HELD = 1000                # instances held at once for the per-instance figure

# Inputs the host drives, BASE + AMP sin(2 pi t) (others stay at their start values): inside
# every model's valid range, large enough that each output moves.
INPUT_AMP = {"y_g": 0.01, "F_v": 200.0, "F_u": 50.0, "T_f": 300.0, "T_r": 150.0, "psi": 0.02,
             "wheel_travel": 0.03, "F_f": 800.0, "dN_f": 400.0, "x": 0.5,
             "v": 5.0, "a": 1.0, "y_v": 0.01, "z_v": 0.01, "M_dist": 10.0, "F_lat": 50.0,
             "y_gf": 0.01, "y_gr": 0.01, "F_D": 50.0, "F_r": 300.0, "F_link_f": 100.0}
INPUT_BASE = {"x": 1.0, "v": 10.0}


# the binaries folders of each FMI version (linux, windows)
PLATFORM_DIRS = {2: ("linux64", "win64"), 3: ("x86_64-linux", "x86_64-windows")}
# the FMI 2.0 type names the host's output options use, per FMPy type name
_HOST_TYPES = {"Float64": "Real", "Int32": "Integer"}


@dataclass
class HostFmu:
    """An extracted FMU and what the host sets and reads."""

    name: str
    root: Path
    guid: str
    inputs: list = field(default_factory=list)    # [(vr, base, amp)]
    outputs: dict = field(default_factory=dict)   # {"Real"|"Integer"|"Boolean"|"String": [vr]}
    fmi: int = 2                                  # FMI version (2: URI, 3: path to resources)

    def library(self, platform="linux64") -> Path:
        ext = ".dll" if platform == "win64" else ".so"
        folder = PLATFORM_DIRS[self.fmi][platform == "win64"]
        return self.root / "binaries" / folder / (self.name + ext)

    def uri(self, windows=False) -> str:
        res = (self.root / "resources").resolve()
        if self.fmi == 3:  # FMI 3.0 hands over the path, with a trailing separator
            return f"Z:{res.as_posix()}/" if windows else f"{res}/"
        return f"file:///Z:{res.as_posix()}" if windows else res.as_uri()

    def args(self, platform="linux64") -> list[str]:
        win = platform == "win64"
        lib = f"Z:{self.library(platform)}" if win else str(self.library(platform))
        out = [lib, self.guid, self.uri(win)]
        for vr, base, amp in self.inputs:
            out += ["-u", f"{vr}:{base!r}:{amp!r}"]
        for t, flag in (("Real", "-r"), ("Integer", "-i"), ("Boolean", "-b"), ("String", "-s")):
            for vr in self.outputs.get(t, ()):
                out += [flag, str(vr)]
        return out

    def extra(self, platform="linux64") -> str:
        """The ``-e LIBRARY,GUID,URI`` value of this FMU."""
        return f"{self.library(platform)},{self.guid},{self.uri()}"


def host_fmu(fmu: Path, dest: Path) -> HostFmu:
    """Extract ``fmu`` into ``dest`` and read what the host needs from its modelDescription."""
    from fmpy import read_model_description

    dest.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    md = read_model_description(str(dest))
    fmi = int(md.fmiVersion[0])
    spec = HostFmu(md.coSimulation.modelIdentifier, dest, md.guid, fmi=fmi)
    for v in md.modelVariables:
        vtype = _HOST_TYPES.get(v.type, v.type)
        if v.causality == "input" and vtype == "Real":
            base = INPUT_BASE.get(v.name, float(v.start or 0.0))
            spec.inputs.append((v.valueReference, base, INPUT_AMP.get(v.name, 0.0)))
        elif v.causality == "output":
            spec.outputs.setdefault(vtype, []).append(v.valueReference)
    return spec


def compile_host(cc: str, out: Path, extra: list[str] = (), fmi: int = 2) -> Path:
    """Compile hosts/c_host.c with ``cc`` (warnings are errors), as an FMI ``fmi`` host;
    return the executable."""
    import build_native

    cmd = [cc, *CFLAGS, *(["-DHOST_FMI3"] if fmi == 3 else []),
           f"-I{build_native.fmi_headers()}", str(HOSTS / "c_host.c"), "-o", str(out), *extra,
           "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr, f"{' '.join(cmd)}\n{proc.stderr}"
    return out


def parse_outputs(stdout: str) -> dict:
    """``{(type, vr): value}`` from the host's output lines (floats for Reals)."""
    values = {}
    for line in stdout.splitlines():
        parts = line.split(" ", 2)
        if len(parts) == 3 and parts[0] in ("real", "integer", "boolean", "string"):
            t, vr, text = parts
            values[(t, int(vr))] = float(text) if t == "real" else text
    return values


def run_host(host: Path, args: list[str], timeout=120, prefix=(), env=None):
    proc = subprocess.run([*prefix, str(host), *args], capture_output=True, text=True,
                          timeout=timeout, env=env)
    return proc


def fmpy_reference(spec: HostFmu) -> dict:
    """The host's calls through FMPy's FMU2Slave (FMU3Slave) in this process: final outputs,
    same format."""
    if spec.fmi == 3:
        from fmpy.fmi3 import FMU3Slave

        fmu = FMU3Slave(guid=spec.guid, unzipDirectory=str(spec.root),
                        modelIdentifier=spec.name, instanceName="host0")
        fmu.instantiate()
        setter, getters = fmu.setFloat64, (fmu.getFloat64, fmu.getInt32)
    else:
        from fmpy.fmi2 import FMU2Slave

        fmu = FMU2Slave(guid=spec.guid, unzipDirectory=str(spec.root),
                        modelIdentifier=spec.name, instanceName="host0")
        fmu.instantiate()
        setter, getters = fmu.setReal, (fmu.getReal, fmu.getInteger)
    try:
        if spec.fmi == 3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for n in range(STEPS):
            t = n * H
            for vr, base, amp in spec.inputs:
                setter([vr], [base + amp * math.sin(2.0 * 3.14159265358979323846 * t)])
            fmu.doStep(t, H)
        out = {}
        for t, getter in (("Real", getters[0]), ("Integer", getters[1]),
                          ("Boolean", fmu.getBoolean), ("String", fmu.getString)):
            vrs = spec.outputs.get(t, [])
            if vrs:
                for vr, value in zip(vrs, getter(vrs), strict=True):
                    key = (t.lower(), vr)
                    if t == "Real":
                        out[key] = float(value)
                    elif t == "Boolean":
                        out[key] = str(int(bool(value)))
                    elif t == "String":
                        out[key] = value.decode() if isinstance(value, bytes) else value
                    else:
                        out[key] = str(value)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return out


# --------------------------------------------------------------------------- fixtures

def build_c_host(tmp_path_factory) -> Path:
    """The linux host compiled with $CC / cc / gcc into a temp dir (skip if there is none)."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler (cc/gcc) found: the C host test needs one")
    return compile_host(cc, tmp_path_factory.mktemp("c_host") / "c_host", ["-ldl"])


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    return build_c_host(tmp_path_factory)


@pytest.fixture(scope="session")
def host_fmus(native_fmus, tmp_path_factory) -> dict[str, HostFmu]:
    root = tmp_path_factory.mktemp("host_fmus")
    return {name: host_fmu(path, root / name) for name, path in native_fmus.items()}


@pytest.fixture(scope="session")
def host_results(c_host, host_fmus) -> dict:
    """One C host process per native FMU: {name: outputs}."""
    results = {}
    for name, spec in host_fmus.items():
        proc = run_host(c_host, spec.args())
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{proc.stderr}"
        assert proc.stdout.endswith("ok\n"), proc.stdout
        results[name] = parse_outputs(proc.stdout)
    return results


# --------------------------------------------------------------------------- (a) the C host

def test_every_native_fmu_steps_in_the_c_host_as_in_fmpy(host_fmus, host_results):
    """1000 steps with inputs, every output read each step, no libpython mapped (the host
    checks /proc/self/maps); the final outputs equal the same calls through FMPy bit for bit."""
    for name, spec in host_fmus.items():
        got = host_results[name]
        expected = fmpy_reference(spec)
        assert set(got) == set(expected) and got, name
        assert got == expected, name


def test_the_c_host_refuses_a_process_with_python(c_host, host_fmus, tmp_path):
    """The libpython check is real: with libpython preloaded the same run exits 3."""
    import sysconfig

    lib = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    if not lib.is_file() or not lib.name.endswith(".so"):
        pytest.skip(f"no shared libpython at {lib} (static interpreter)")
    spec = next(iter(host_fmus.values()))
    proc = run_host(c_host, spec.args(), env={**os.environ, "LD_PRELOAD": str(lib)})
    assert proc.returncode == 3, proc.stderr
    assert "libpython is mapped" in proc.stderr


@pytest.mark.parametrize("processes", [
    QUICK_PROCESSES, pytest.param(PROCESSES, marks=pytest.mark.long)])
def test_consecutive_processes_per_fmu_without_a_crash(c_host, host_fmus, host_results,
                                                       processes):
    """``processes`` processes per FMU one after the other, each 1000 steps: exit 0 every time
    and bit-identical outputs (an uninitialised read or a stale global would show)."""
    crashes = {}
    for name, spec in host_fmus.items():
        args = spec.args()
        bad = []
        for _ in range(processes):
            proc = run_host(c_host, args)
            if proc.returncode != 0 or parse_outputs(proc.stdout) != host_results[name]:
                bad.append((proc.returncode, proc.stderr[-300:]))
        crashes[name] = len(bad)
        assert not bad, (name, bad[:3])
    print(f"C host, {processes} processes per FMU, failures:", crashes)


def test_all_native_fmus_in_one_c_process(c_host, host_fmus, host_results):
    """Every native FMU loaded into one process (own library each), two instances of the
    first side by side, all stepped together; the first's results are unchanged."""
    names = sorted(host_fmus)
    first = host_fmus[names[0]]
    args = first.args() + ["-k", "2"]
    for name in names[1:]:
        args += ["-e", host_fmus[name].extra()]
    proc = run_host(c_host, args)
    assert proc.returncode == 0, proc.stderr
    assert parse_outputs(proc.stdout) == host_results[names[0]]


VALGRIND = ["valgrind", "--leak-check=full", "--show-leak-kinds=definite,indirect,possible",
            "--errors-for-leak-kinds=definite,indirect,possible", "--error-exitcode=99",
            "--track-fds=no", "-q"]


@pytest.mark.parametrize("which", ["one", pytest.param("all", marks=pytest.mark.long)])
def test_valgrind_no_leak_no_invalid_access(c_host, host_fmus, host_results, which):
    """One process per FMU under memcheck (two instances, 1000 steps, freed, unloaded):
    no definite/indirect/possible leak, no invalid read/write, results unchanged. The default
    tier checks VALGRIND_QUICK, the long tier every FMU."""
    if not shutil.which("valgrind"):
        pytest.skip("valgrind not installed (apt-get install valgrind)")
    quick = VALGRIND_QUICK if VALGRIND_QUICK in host_fmus else sorted(host_fmus)[0]
    names = [quick] if which == "one" else sorted(host_fmus)
    for name in names:
        spec = host_fmus[name]
        proc = run_host(c_host, spec.args() + ["-k", "2"], timeout=600, prefix=VALGRIND)
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        assert "Invalid" not in proc.stderr and "lost" not in proc.stderr, proc.stderr[-3000:]
        assert parse_outputs(proc.stdout) == host_results[name], name


# --------------------------------------------------------------------------- (b) win64 + wine

def _wine() -> str | None:
    return shutil.which("wine") or shutil.which("wine64")


@pytest.fixture(scope="session")
def wine_host(tmp_path_factory):
    """(c_host.exe, environment) or a skip naming what is missing."""
    if not shutil.which(MINGW):
        pytest.skip(f"{MINGW} not installed (apt-get install gcc-mingw-w64-x86-64): "
                    "no win64 host")
    wine = _wine()
    if not wine:
        pytest.skip("wine not installed (.ci/run tries apt-get install wine wine64; it needs "
                    "root and the Debian archive)")
    root = tmp_path_factory.mktemp("wine")
    exe = compile_host(MINGW, root / "c_host.exe")
    env = {**os.environ, "WINEPREFIX": str(root / "prefix"), "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml="}  # no Mono/Gecko install dialogs
    env.pop("DISPLAY", None)
    return wine, exe, env


@pytest.mark.long
def test_win64_dlls_step_in_the_c_host_under_wine(wine_host, host_fmus, host_results):
    """The win64 DLL of every native FMU in the mingw-w64 build of the same host, run by
    Debian's wine: exit 0, and the outputs agree with the linux64 build to 1e-12 (relative to
    max(1, |value|): a different C library's libm may round differently)."""
    wine, exe, env = wine_host
    worst = {}
    for name, spec in host_fmus.items():
        if not spec.library("win64").is_file():
            pytest.fail(f"{name}: no binaries/win64/{name}.dll in the native FMU")
        proc = run_host(exe, spec.args("win64"), timeout=300, prefix=[wine], env=env)
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{proc.stderr[-2000:]}"
        got, linux = parse_outputs(proc.stdout), host_results[name]
        assert set(got) == set(linux), name
        worst[name] = 0.0
        for key, value in linux.items():
            if key[0] == "real":
                diff = abs(got[key] - value) / max(1.0, abs(value))
                worst[name] = max(worst[name], diff)
                assert diff <= 1e-12, (name, key, got[key], value)
            else:
                assert got[key] == value, (name, key)
    print("win64 under wine vs linux64, worst relative difference:", worst)


# --------------------------------------------------------------------------- (f) memory

def _fields(stdout: str, key: str) -> list[float]:
    line = next(ln for ln in stdout.splitlines() if ln.startswith(key + " "))
    return [float(x) for x in line.split()[2::2]]


@pytest.mark.parametrize("cycles", [QUICK_CYCLES, pytest.param(CYCLES, marks=pytest.mark.long)])
def test_rss_flat_over_instantiate_free_cycles(c_host, host_fmus, cycles):
    """``cycles`` x (instantiate, initialise, 10 steps, terminate, free) per FMU in one
    process: the heap in use is back where it was after the first tenth (not a byte more), the
    RSS grows by less than 1 MiB (allocator noise); bytes per held instance are reported."""
    figures = {}
    for name, spec in host_fmus.items():
        proc = run_host(c_host, spec.args() + ["-c", str(cycles)], timeout=600)
        assert proc.returncode == 0, f"{name}\n{proc.stderr[-2000:]}"
        rss0, rss1 = _fields(proc.stdout, "rss_kb")
        heap0, heap1 = _fields(proc.stdout, "heap_bytes")
        held = run_host(c_host, spec.args() + ["-m", str(HELD)], timeout=600)
        assert held.returncode == 0, f"{name}\n{held.stderr[-2000:]}"
        per_rss, per_heap = _fields(held.stdout, "per_instance_bytes")
        figures[name] = dict(rss_kb=(rss0, rss1), heap=(heap0, heap1),
                             per_instance_rss=per_rss, per_instance_heap=per_heap)
        assert heap1 <= heap0, (name, heap0, heap1)
        assert rss1 - rss0 < 1024, (name, rss0, rss1)
        assert 0 < per_heap < 1 << 20, (name, per_heap)
    print("memory per FMU:", figures)
