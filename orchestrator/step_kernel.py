"""Optional C step kernel: the master's per-phase plans executed in C, a chunk of steps per call.

With native FMUs the Python of :meth:`Master.step <orchestrator.algorithms.Master.step>` (the
ctypes calls, the dot product, the checks) costs several times the FMUs themselves. The kernel
(``_step_kernel.c``, plain C, no Python API) runs exactly the operations of ``Master.step`` and
of :meth:`Recorder.sample <orchestrator.observers.Recorder.sample>` for ``n0 <= n < n1``; the
caller keeps the chunks short (progress, SIGINT/SIGTERM between chunks). The Python loop stays
the reference and the fallback:

* a failed FMI call or a non-finite output stops the kernel at that operation; the error is
  then raised by the same Python code as in ``Master.step`` (same text, time, component), the
  steps before it recorded;
* when Hflat holds a non-finite value that numpy's dense product would spread to every input
  (at the start of a step, or mid-step under Gauss-Seidel), that step is run in Python;
* input manipulators (Python callables) are not run by the kernel: such runs use Python.

Results: bitwise those of the Python loop. An input of one term plus an offset (zero-order hold
with gain and offset, any algorithm or rate) is summed sparsely, which gives numpy's bits;
inputs of several terms (extrapolation) are computed by the BLAS call numpy itself makes for
``np.dot`` (:func:`numpy_blas`, checked against ``np.dot`` before use). Without it (numpy built
on another BLAS) the sparse sum in column order is used and may differ by ulps per step, which
the dynamics can amplify (1.8e-11 of the range of QuarterCar.y_g after the pothole); the
manifest then says so.

Build: compiled on first use with the C compiler (``$CC`` or ``cc``) into a per-user cache
(``$ORCHESTRATOR_CACHE_DIR``, else ``$XDG_CACHE_HOME/orchestrator``, else
``~/.cache/orchestrator``), named by the hash of source, flags and platform, so a changed
source is never run stale. No compiler, no writable cache or a failed build: the Python loop,
with the reason in the run manifest (``settings.step_kernel``).
``ORCHESTRATOR_STEP_KERNEL=python`` forces the Python loop.
"""

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from ctypes import c_double, c_int64, c_void_p
from pathlib import Path

import numpy as np

from .errors import OrchestratorError, SimulationError

ABI = 2
SOURCE = Path(__file__).with_name("_step_kernel.c")
CFLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math")
ENV = "ORCHESTRATOR_STEP_KERNEL"

(OP_END, OP_DOT, OP_SET_REAL, OP_SET_INT, OP_SET_BOOL, OP_DO_STEP, OP_GET_REAL, OP_GET_INT,
 OP_GET_BOOL, OP_POISON, OP_COPY, OP_CHECK) = range(12)
RUN_OK, RUN_FMI, RUN_NONFINITE, RUN_RESUME, RUN_DIRTY, RUN_BAD_PROGRAM = range(6)


class _Comp(ctypes.Structure):
    _fields_ = [(n, c_void_p) for n in ("c", "set_real", "get_real", "do_step", "set_integer",
                                        "get_integer", "set_boolean", "get_boolean")]


class _Program(ctypes.Structure):
    _fields_ = [("comps", c_void_p), ("code", c_void_p), ("phase_start", c_void_p),
                ("n0_phases", c_int64), ("period", c_int64), ("fconst", c_void_p),
                ("rowptr", c_void_p), ("gcol", c_void_p), ("gval", c_void_p),
                ("H", c_void_p), ("width", c_int64), ("Z", c_void_p),
                ("t0", c_double), ("h", c_double), ("R", c_int64), ("ny", c_int64),
                ("nz", c_int64), ("rec_y", c_void_p), ("rec_z", c_void_p),
                ("dgemv", c_void_p), ("ddot", c_void_p), ("blas_int64", c_int64)]


class _Result(ctypes.Structure):
    _fields_ = [("n_done", c_int64), ("code", c_int64), ("err", c_int64), ("status", c_int64)]


# --------------------------------------------------------------------------- build and load

def cache_dir():
    env = os.environ.get("ORCHESTRATOR_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "orchestrator"


def _library_path(cc, source=SOURCE, abi=ABI):
    key = hashlib.sha256(source.read_bytes())
    key.update(repr((CFLAGS, cc, sys.platform, platform.machine(), abi)).encode())
    ext = ".dylib" if sys.platform == "darwin" else ".so"
    return cache_dir() / f"{source.stem.lstrip('_')}-{key.hexdigest()[:16]}{ext}"


def _with_prelude(source, prelude):
    """The file holding the generated C and then ``source`` (``#line`` keeps the compiler's
    messages on the source's own lines), in the cache, named by what it is made from.
    ``prelude``: ``(key, generate)``, the bytes the generated C is made from and the function
    that makes it (called only when the file is not in the cache yet)."""
    key, generate = prelude
    digest = hashlib.sha256(key + b"\0" + source.read_bytes()).hexdigest()[:16]
    path = cache_dir() / f"{source.stem}-{digest}.c"
    if not path.is_file():
        text = f"{generate()}\n#line 1 \"{source.name}\"\n{source.read_text(encoding='utf-8')}"
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.stem + "-", suffix=".c.tmp", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)       # atomic: a parallel first use sees all of it or none
    return path


def _compile(cc, target, source=SOURCE):
    """Compile ``source`` into ``target`` (atomic: parallel first uses cannot see half a
    file)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=target.stem + "-", suffix=target.suffix + ".tmp",
                               dir=target.parent)
    os.close(fd)
    try:
        out = subprocess.run([cc, *CFLAGS, "-o", tmp, str(source), "-lm"],
                             capture_output=True, text=True, timeout=120)
        if out.returncode:
            msg = (out.stderr or out.stdout).strip().splitlines()
            raise OSError(f"{cc} failed: {msg[0] if msg else out.returncode}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


_STATE = {}


def load():
    """``(library, None)``, or ``(None, reason)`` when the Python loop must be used."""
    if os.environ.get(ENV, "auto").strip().lower() == "python":
        return None, f"python ({ENV}=python)"
    if "lib" not in _STATE:
        _STATE["lib"], _STATE["reason"] = _load()
    return _STATE["lib"], _STATE["reason"]


def build_library(source, abi_symbol, abi, what="step kernel", prelude=None):
    """``(ctypes.CDLL, None)`` of ``source`` compiled into the cache (once per source, flags
    and platform), or ``(None, reason)``; the library's ``abi_symbol()`` must return ``abi``.
    ``prelude``: ``(key, generate)`` of generated C put in front of the source (the program
    compiled is written into the cache beside the library, see :func:`_with_prelude`)."""
    if sys.platform == "win32":
        return None, "python (no kernel build on Windows)"
    cc = os.environ.get("CC") or "cc"
    if not source.is_file():
        return None, f"python (kernel source {source.name} not installed)"
    try:
        if prelude is not None:
            source = _with_prelude(source, prelude)
        path = _library_path(cc, source, abi)
        if not path.is_file():
            if shutil.which(cc) is None:
                return None, f"python (no C compiler '{cc}' to build the {what})"
            _compile(cc, path, source)
        lib = ctypes.CDLL(str(path))     # CDLL: the GIL is released while a chunk runs
        if getattr(lib, abi_symbol)() != abi:
            return None, f"python ({what} {path} has another ABI)"
    except (OSError, subprocess.SubprocessError, AttributeError) as exc:
        return None, f"python ({what} unavailable: {exc})"
    return lib, None


def _load():
    lib, reason = build_library(SOURCE, "step_kernel_abi", ABI)
    if lib is None:
        return None, reason
    lib.step_kernel_run.argtypes = [ctypes.POINTER(_Program), c_int64, c_int64,
                                    ctypes.POINTER(_Result)]
    lib.step_kernel_run.restype = c_int64
    return lib, None


# --------------------------------------------------------------------------- numpy's BLAS

_BLAS_NAMES = (("scipy_cblas_dgemv64_", "scipy_cblas_ddot64_", True),
               ("cblas_dgemv64_", "cblas_ddot64_", True),
               ("scipy_cblas_dgemv", "scipy_cblas_ddot", False),
               ("cblas_dgemv", "cblas_ddot", False))


def numpy_blas():
    """``(dgemv, ddot, int64)`` addresses of the BLAS numpy's ``np.dot`` calls, or None.

    Looked for in the OpenBLAS bundled with numpy (wheels) and checked: the functions called
    as numpy calls them must reproduce ``np.dot`` bit for bit on random data, else None."""
    if "blas" not in _STATE:
        try:
            _STATE["blas"] = _find_blas()
        except (OSError, AttributeError, ValueError):
            _STATE["blas"] = None
    return _STATE["blas"]


def _find_blas():
    libs = Path(np.__file__).resolve().parent.parent / "numpy.libs"
    for path in sorted(libs.glob("*openblas*")) if libs.is_dir() else ():
        lib = ctypes.CDLL(str(path))
        for gemv_name, dot_name, i64 in _BLAS_NAMES:
            gemv, dot = getattr(lib, gemv_name, None), getattr(lib, dot_name, None)
            if gemv is not None and dot is not None and _same_as_numpy(gemv, dot, i64):
                return (ctypes.cast(gemv, c_void_p).value, ctypes.cast(dot, c_void_p).value,
                        i64)
    return None


def _scrambled(shape, seed):
    """Deterministic values in [-2, 2) with no pattern a summation order could hide, made
    without ``numpy.random`` (whose import would cost a short run more than this check)."""
    k = np.arange(1, int(np.prod(shape)) + 1, dtype=float).reshape(shape)
    return (np.sin(k * 12.9898 + seed * 78.233) * 43758.5453) % 1.0 * 4.0 - 2.0


def _same_as_numpy(gemv, dot, i64):
    blas_int = c_int64 if i64 else ctypes.c_int
    P = ctypes.POINTER(c_double)
    gemv.argtypes = [ctypes.c_int, ctypes.c_int, blas_int, blas_int, c_double, P, blas_int, P,
                     blas_int, c_double, P, blas_int]
    gemv.restype = None
    dot.argtypes = [blas_int, P, blas_int, P, blas_int]
    dot.restype = c_double
    def ptr(a):
        return a.ctypes.data_as(P)

    for m, n in ((9, 233), (4, 61), (3, 17), (1, 233), (2, 5)):
        G, x = _scrambled((m, n), 1.0), _scrambled(n, 2.0) * 1e3
        G[np.abs(G) < 1.0] = 0.0
        want, got = np.empty(m), np.empty(m)
        np.dot(G, x, out=want)
        if m == 1:
            got[0] = 0.0 + dot(n, ptr(G), 1, ptr(x), 1)
        else:
            gemv(101, 111, m, n, 1.0, ptr(G), n, ptr(x), 1, 0.0, ptr(got), 1)
        if want.tobytes() != got.tobytes():
            return False
    return True


# --------------------------------------------------------------------------- plan compiler

def _addr(obj):
    """Address of a ctypes array or a numpy array's data (0 for None)."""
    if obj is None:
        return 0
    if isinstance(obj, np.ndarray):
        return obj.ctypes.data
    return ctypes.addressof(obj)


def _fn(f):
    return ctypes.cast(f, c_void_p).value


class _Compiler:
    """Master._phases -> one int64 program, sparse gains and the error table."""

    def __init__(self, master, blas):
        self.m, self.blas = master, blas
        self.code, self.fconst, self.errors = [], [], []
        self.rowptr, self.gcol, self.gval = [], [], []
        self.keep = []          # arrays the program points into
        self.inexact = False    # a 3+ term input summed sparsely (no BLAS found)

    def err(self, *entry):
        self.errors.append(entry)
        return len(self.errors) - 1

    def const(self, x):
        self.fconst.append(float(x))
        return len(self.fconst) - 1

    def gains(self, G):
        """CSR of one phase's dense gain matrix; returns the rowptr offset of its row 0."""
        off, base = len(self.rowptr), len(self.gcol)
        rows, cols = np.nonzero(G)           # row-major: each row's columns ascending
        counts = np.bincount(rows, minlength=G.shape[0])
        self.rowptr.extend((base + np.concatenate([[0], np.cumsum(counts)])).tolist())
        self.gcol.extend(cols.tolist())
        self.gval.extend(G[rows, cols].tolist())
        return off

    def dense(self, G, lo, n):
        """Address of rows lo..lo+n of G for a BLAS product, 0 for the sparse sum. The sparse
        sum gives numpy's bits when every row is one term plus the offset (last column, times
        1.0): round(round(g x) + offset) in any order. Two general terms do not: numpy's BLAS
        may fuse them into one fma."""
        if n == 0 or np.count_nonzero(G[lo:lo + n, :-1], axis=1).max() <= 1:
            return 0
        if not self.blas:
            self.inexact = True
            return 0
        assert G.flags.c_contiguous and G.dtype == np.float64
        return G.ctypes.data + 8 * lo * G.shape[1]

    def index_array(self, values):
        a = np.asarray(values, dtype=np.int64)
        self.keep.append(a)
        return a.ctypes.data

    def phase(self, G, plan, copies, zget, checks, yget=()):
        m, code = self.m, self.code
        start = len(code)
        rp = self.gains(G)
        if m.jacobi and m.nu:
            code += [OP_DOT, rp, m.nu, m.U.ctypes.data, self.dense(G, 0, m.nu)]
        later_dot = [any(e[6] for e in plan[i + 1:]) for i in range(len(plan))]
        for i, e in enumerate(plan):
            u_vr, u_n, u_buf, y_vr, y_n, ybuf, hc, z_now, s = \
                e[5], e[6], e[7], e[10], e[11], e[12], e[13], e[15], e[16]
            ci = s.index
            if u_n:
                if not m.jacobi:
                    code += [OP_DOT, rp + s.uoff, u_n, _addr(u_buf),
                             self.dense(G, s.uoff, u_n)]
                code += [OP_SET_REAL, ci, _addr(u_vr), u_n, _addr(u_buf),
                         self.err("fmi", ci, "fmi2SetReal", None)]
            if s.iu_n:
                code += [OP_SET_INT, ci, _addr(s.iu_vr), s.iu_n, _addr(s.iu_buf),
                         self.index_array(s.int_links[0]),
                         self.err("fmi", ci, "fmi2SetInteger", None)]
            if s.bu_n:
                code += [OP_SET_BOOL, ci, _addr(s.bu_vr), s.bu_n, _addr(s.bu_buf),
                         self.index_array(s.int_links[1]),
                         self.err("fmi", ci, "fmi2SetBoolean", None)]
            code += [OP_DO_STEP, ci, self.const(hc), self.err("fmi", ci, "fmi2DoStep", None)]
            if y_n:
                code += [OP_GET_REAL, ci, _addr(y_vr), y_n, _addr(ybuf),
                         self.err("fmi", ci, "fmi2GetReal", hc)]
                if not m.jacobi and later_dot[i]:
                    code += [OP_POISON, _addr(ybuf), y_n, self.err("resume", i + 1)]
            if z_now:
                self.get_z(s, hc)
        for _, _, _, y_vr, y_n, ybuf, hc, s in yget:     # outputs of steps posted first
            code += [OP_GET_REAL, s.index, _addr(y_vr), y_n, _addr(ybuf),
                     self.err("fmi", s.index, "fmi2GetReal", hc)]
        for dst, src in copies:
            code += [OP_COPY, _addr(dst), _addr(src), len(dst)]
        for s in zget:
            self.get_z(s, m._h)
        for row, dt in checks:
            code += [OP_CHECK, _addr(row), len(row), self.err("check", row, dt)]
        code.append(OP_END)
        return start

    def get_z(self, s, dt):
        if s.ig_n:
            self.code += [OP_GET_INT, s.index, _addr(s.ig_vr), s.ig_n, _addr(s.ig_buf),
                          self.err("fmi", s.index, "fmi2GetInteger", dt)]
        if s.bg_n:
            self.code += [OP_GET_BOOL, s.index, _addr(s.bg_vr), s.bg_n, _addr(s.bg_buf),
                          self.err("fmi", s.index, "fmi2GetBoolean", dt)]


def no_c_entry_points(slots):
    """The reason the C kernels cannot call these components directly, or None."""
    kinds = {s.inst.name: s.inst.capabilities.kind for s in slots
             if not s.inst.capabilities.c_entry_points}
    if kinds:
        return (f"python ({', '.join(f'{n} ({k})' for n, k in kinds.items())}: no C entry "
                "points with the FMI 2.0 signatures)")
    return None


def unsupported(master):
    """Why the kernel cannot run this master's plans (None if it can)."""
    reason = no_c_entry_points(master.slots)
    if reason:
        return reason
    if any(s.src_n for s in master.slots):
        return "python (input manipulators are Python callables)"
    return None


def _compile_program(master, blas):
    """``(errors, comps, arrays, keep, inexact)``: the program of the master's plans (built
    for the step in ``master._h``), its component table and the arrays it points into; none of
    it depends on the run's start time, recorder or breadcrumbs, so a kept master reuses it."""
    comp = _Compiler(master, blas)
    starts = [comp.phase(*ph) for ph in master._phases]
    comps = (_Comp * len(master.slots))()
    for k, s in enumerate(master.slots):
        inst = s.inst
        comps[k] = _Comp(inst.component, *(_fn(f) for f in (
            inst.c_set_real, inst.c_get_real, inst.c_do_step, inst.c_set_integer,
            inst.c_get_integer, inst.c_set_boolean, inst.c_get_boolean)))
    arrays = dict(code=(comp.code, np.int64), phase_start=(starts, np.int64),
                  fconst=(comp.fconst, np.float64), rowptr=(comp.rowptr, np.int64),
                  gcol=(comp.gcol, np.int64), gval=(comp.gval, np.float64))
    arrays = {k: np.ascontiguousarray(v, dtype=t) for k, (v, t) in arrays.items()}
    return comp.errors, comps, arrays, comp.keep, comp.inexact


class KernelRunner:
    """Runs steps of a :class:`~orchestrator.algorithms.Master` in the C kernel and records
    them into a :class:`~orchestrator.observers.Recorder` (both fully set up, the outputs after
    initialisation read and recorded as row 0).

    :meth:`run` has the effect of ``master.step(n, t0 + n * h, h)`` followed by
    ``recorder.sample(t, master.current_row(n + 1), master.Z)`` for each step: same failures
    (raised by the master's own Python code), same recorded rows.
    """

    def __init__(self, lib, master, recorder, t0, h, crumbs=None):
        if master._h != h:
            master._build_plans(h)
        self.lib, self.master, self.rec, self.t0, self.h = lib, master, recorder, t0, h
        blas = numpy_blas()
        compiled = master.compiled
        if compiled is not None and compiled[0] == (h, blas) and compiled[1] is master._phases:
            master.program_reuses += 1      # a kept master (orchestrator.reuse), same plans
        else:
            compiled = master.compiled = ((h, blas), master._phases, *_compile_program(
                master, blas))
        self.errors, self.comps, self._arrays, self._keep, inexact = compiled[2:]
        a = self._arrays
        dy, dz = recorder.buffers()
        assert master.Hflat.flags.c_contiguous and master.Z.dtype == np.int32
        self.prog = _Program(
            ctypes.addressof(self.comps), a["code"].ctypes.data, a["phase_start"].ctypes.data,
            master.N0, master.P, a["fconst"].ctypes.data, a["rowptr"].ctypes.data,
            a["gcol"].ctypes.data, a["gval"].ctypes.data, master.Hflat.ctypes.data,
            master.Hflat.size, master.Z.ctypes.data, t0, h, master.R, master.ny,
            dz.shape[1], dy.ctypes.data, dz.ctypes.data, *(blas or (None, None, False)))
        self.label = "c" if not inexact else \
            "c (sparse sums: numpy's BLAS not found; multi-term inputs may differ by ulps)"
        # the result record, in the run's breadcrumbs when it has them: the kernel marks every
        # FMI call in it, so a call that never returns (or kills the process) can be named
        self.res = _Result() if crumbs is None else crumbs.kernel(
            _Result, [s.inst.name for s in master.slots],
            [(e[1], e[2], e[3] or 0.0) if e[0] == "fmi" else None for e in self.errors], t0, h)
        recorder.live = self.res
        self._run = lib.step_kernel_run
        self._pprog, self._pres = ctypes.byref(self.prog), ctypes.byref(self.res)

    def run(self, n0, n1):
        """Steps ``n0 <= n < n1``; returns n1 or raises the step's error (the steps before it
        done and recorded, ``master.n_steps_done`` and ``recorder.rows`` up to date)."""
        m, rec, res, t0, h = self.master, self.rec, self.res, self.t0, self.h
        n = n0
        while n < n1:
            code = self._run(self._pprog, n, n1, self._pres)
            n = res.n_done
            m.n_steps_done, rec.rows = n, n + 1
            if code == RUN_OK:
                break
            t = t0 + n * h
            if code in (RUN_DIRTY, RUN_RESUME):
                first = self.errors[res.err][1] if code == RUN_RESUME else 0
                m.step(n, t, h, first=first)     # numpy's dense product spreads the NaN
                rec.sample(None, m.current_row(n + 1), m.Z)
                n += 1
                continue
            self._raise(code, t)
        return n1

    def _raise(self, code, t):
        res = self.res
        if code == RUN_FMI:
            _, ci, fname, dt = self.errors[res.err]
            self.master.slots[ci].inst.raise_status(fname, res.status,
                                                    t if dt is None else t + dt)
        elif code == RUN_NONFINITE:
            _, row, dt = self.errors[res.err]
            self.master._check_finite(row, t + dt)
            raise SimulationError(f"non-finite value at t={t + dt:.6g} (step kernel)",
                                  time=t + dt)
        raise OrchestratorError(f"step kernel: unexpected result {code} (operation "
                                f"{res.err})", time=t)


def runner(master, recorder, t0, h, crumbs=None):
    """``(KernelRunner, 'c')`` or ``(None, reason)`` (then step with the Python loop).
    ``crumbs``: the run's :class:`~orchestrator.breadcrumbs.Breadcrumbs`."""
    lib, reason = load()
    reason = reason or unsupported(master)
    if reason:
        return None, reason
    kernel = KernelRunner(lib, master, recorder, t0, h, crumbs)
    return kernel, kernel.label
