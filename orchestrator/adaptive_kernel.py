"""Optional C kernel for the error-controlled macro steps (``_adaptive_kernel.c``).

:class:`~orchestrator.adaptive_master.AdaptiveMaster` steps in Python, a few tens of
microseconds a step on top of the FMUs; with native FMUs that is nearly all of a run. The
kernel runs its explicit loop (coupling 'explicit', a tolerance, rollback) operation for
operation in C, a chunk of steps per call (a progress tick, SIGINT/SIGTERM checked between
chunks), writing into the master's own buffers. Results: bitwise those of the Python loop,
which stays the reference and the fallback (tests/orchestrator/test_adaptive_kernel.py).

Left to the Python loop: iterative coupling, runs without rollback, components with their own
rate, Integer/Boolean connections, input manipulators, power bonds, extrapolation above 2; and
every run when the kernel cannot be built (no compiler, ``ORCHESTRATOR_STEP_KERNEL=python``).
The manifest says which (``adaptive.kernel``).
"""

import ctypes
import math
from ctypes import c_double, c_int64, c_void_p
from pathlib import Path

import numpy as np
from fmpy.fmi2 import fmi2FMUstate

from . import controller, step_kernel
from .adaptive import over_limit
from .errors import OrchestratorError, SimulationError

ABI = 3
SOURCE = Path(__file__).with_name("_adaptive_kernel.c")
K_DONE, K_CHUNK, K_FMI, K_NONFINITE, K_OVER_TOLERANCE = range(5)
CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2GetFMUstate", "fmi2SetFMUstate",
         "fmi2GetInteger", "fmi2GetBoolean")
NOTES = ("", "over tolerance at min step", "discard")
NOTE_MIN_STEP = 1
REC_CAP, ATT_CAP = 4096, 8192
MAX_SLOTS = 64

_P, _I, _D = c_void_p, c_int64, c_double


class _Slot(ctypes.Structure):
    _fields_ = [(n, _P) for n in ("c", "set_real", "get_real", "do_step", "get_integer",
                                  "get_boolean", "get_state", "set_state", "free_state")] + [
        ("y_off", _I), ("y_n", _I), ("y_vr", _P), ("u_lo", _I), ("u_hi", _I), ("u_vr", _P),
        ("n_fresh", _I), ("fresh", _P), ("zi_n", _I), ("zb_n", _I), ("z_off", _I),
        ("zi_vr", _P), ("zb_vr", _P)]


def _fields(spec):
    return [(n, t) for t, names in spec for n in names.split()]


class _Prog(ctypes.Structure):
    _fields_ = _fields([
        (_P, "slots"), (_I, "nslots"), (_P, "order Hist"), (_I, "ny k"), (_P, "U"), (_I, "nu"),
        (_P, "src gain offset feeds declared peak floor max_error max_error_time "
             "defect_integral limiting_steps rejections th"), (_I, "nth"), (_P, "states"),
        (_D, "tol min_step max_step t1 eps"),
        (_I, "over_limit"), (_D, "t H cap"),
        (_I, "over_run over_tolerance discard_retries n_done"), (_P, "rec_t rec_y rec_z"),
        (_I, "nz rec_cap n_rec"), (_P, "att_t att_H att_E att_acc att_lim att_note"),
        (_I, "att_cap n_att"), (_P, "tr_U tr_d d err work zbuf"),
        (_I, "f_slot f_call f_status f_conn"), (_D, "f_time f_E"), (_P, "stop")])


_STATE = {}


def load():
    """``(library, None)`` or ``(None, reason)`` (then the Python loop steps)."""
    if step_kernel.os.environ.get(step_kernel.ENV, "auto").strip().lower() == "python":
        return None, f"python ({step_kernel.ENV}=python)"
    if "lib" not in _STATE:
        lib, reason = step_kernel.build_library(SOURCE, "adaptive_kernel_abi", ABI,
                                                "adaptive kernel",
                                                prelude=controller.prelude())
        if lib is not None:
            lib.adaptive_kernel_run.argtypes = [ctypes.POINTER(_Prog), c_double]
            lib.adaptive_kernel_run.restype = c_int64
        _STATE["lib"], _STATE["reason"] = lib, reason
    return _STATE["lib"], _STATE["reason"]


def unsupported(m, q):
    """Why the kernel cannot step this master (None if it can)."""
    reason = step_kernel.no_c_entry_points(m.slots)
    if reason:
        return reason
    if m.a.tolerance is None or m.iterative:
        return "python (iterative coupling)" if m.iterative else "python (no tolerance)"
    if not m.rollback:
        return "python (not every FMU can roll back)"
    if q is not None or any(s.rate for s in m.slots):
        return "python (components with their own rate)"
    if any(s.zlinks or s.sources for s in m.slots):
        return "python (Integer/Boolean connections or input manipulators)"
    if m.bonds.bonds:
        return "python (power bonds)"
    if m.k > 2 or len(m.slots) > MAX_SLOTS:
        return "python (extrapolation above 2)" if m.k > 2 else "python (too many FMUs)"
    return None


def _fn(f):
    return ctypes.cast(f, c_void_p).value


def _addr(a):
    return a.ctypes.data if isinstance(a, np.ndarray) else ctypes.addressof(a)


class KernelRun:
    """One run of an :class:`~orchestrator.adaptive_master.AdaptiveMaster` in the kernel:
    :meth:`run` has the effect of the master's own ``run`` (same steps, history, records,
    report and failures)."""

    def __init__(self, lib, m):
        self.lib, self.m = lib, m
        keep = self._keep = []

        def arr(values, dtype):
            a = np.ascontiguousarray(values, dtype=dtype)
            keep.append(a)
            return a

        n = len(m.slots)
        self.slots = (_Slot * n)()
        z_off = 0
        for ci, s in enumerate(m.slots):
            inst = s.inst
            zi = [v for v in s.zvars if v.type != "Boolean"]
            zb = [v for v in s.zvars if v.type == "Boolean"]
            assert all(m.zpos[(ci, v.name)] == z_off + j for j, v in enumerate(zi + zb))
            zi_vr = arr([v.valueReference for v in zi], np.uint32)
            zb_vr = arr([v.valueReference for v in zb], np.uint32)
            fresh = arr(s.lo + s.fresh_at, np.int64)
            self.slots[ci] = _Slot(
                inst.component, *(_fn(g) for g in (
                    inst.c_set_real, inst.c_get_real, inst.c_do_step, inst.c_get_integer,
                    inst.c_get_boolean, inst.c_get_state, inst.c_set_state,
                    inst.c_free_state)),
                s.y_off, s.y_n, _addr(s.y_vr) if s.y_n else 0, s.lo, s.hi,
                _addr(s.u_vr) if s.hi > s.lo else 0, len(fresh), fresh.ctypes.data,
                len(zi), len(zb), z_off, zi_vr.ctypes.data, zb_vr.ctypes.data)
            z_off += len(zi) + len(zb)
        self.nz = z_off
        nu, ny = m.nu, m.Hist.shape[1]
        c = m.conn
        for key in ("max_error", "max_error_time", "defect_integral", "limiting_steps",
                    "rejections"):
            assert c[key].flags.c_contiguous
        self.th = np.zeros(m.k + 1)
        self.states = (c_void_p * n)()
        self.rec_t, self.rec_y = np.zeros(REC_CAP), np.zeros((REC_CAP, ny))
        self.rec_z = np.zeros((REC_CAP, max(self.nz, 1)))
        self.att = {k: np.zeros(ATT_CAP, dtype=t) for k, t in (
            ("t", float), ("H", float), ("E", float), ("acc", np.int64), ("lim", np.int64),
            ("note", np.int64))}
        trace = m._trace is not None
        self.tr = (np.zeros((REC_CAP, max(nu, 1))), np.zeros((REC_CAP, max(nu, 1)))) \
            if trace else (None, None)
        self.work = [np.zeros(max(nu, 1)) for _ in range(3)]
        self.zbuf = (ctypes.c_int * max(1, max((len(s.zvars) for s in m.slots), default=1)))()
        a = m.a
        self.feeds = arr(m.feeds, np.int64)
        self.order = arr(m.order, np.int64)
        self.src = arr(m.src, np.int64)
        self.prog = _Prog(
            ctypes.addressof(self.slots), n, self.order.ctypes.data, m.Hist.ctypes.data,
            ny, m.k, m.U.ctypes.data, nu, self.src.ctypes.data, arr(m.gain, float).ctypes.data,
            arr(m.offset, float).ctypes.data, self.feeds.ctypes.data,
            arr(m.declared, float).ctypes.data, m.peak.ctypes.data, m.floor.ctypes.data,
            *(c[k].ctypes.data for k in ("max_error", "max_error_time", "defect_integral",
                                         "limiting_steps", "rejections")),
            self.th.ctypes.data, 0, ctypes.addressof(self.states),
            a.tolerance, a.min_step, a.max_step, 0.0, m.EPS,
            over_limit(a, m.k, n), 0.0, a.initial_step, 0.0, 0, 0, 0, m.n_done,
            self.rec_t.ctypes.data, self.rec_y.ctypes.data, self.rec_z.ctypes.data,
            self.nz, REC_CAP, 0, *(self.att[k].ctypes.data for k in (
                "t", "H", "E", "acc", "lim", "note")), ATT_CAP, 0,
            *(x.ctypes.data if x is not None else 0 for x in self.tr),
            *(w.ctypes.data for w in self.work), ctypes.addressof(self.zbuf),
            0, 0, 0, 0, 0.0, 0.0)
        for arrname in ("Hist", "U", "peak", "floor"):
            a_ = getattr(m, arrname)
            assert a_.flags.c_contiguous and a_.dtype == np.float64, arrname

    def run(self, t0, t1, stop, tick=None):
        m, p = self.m, self.prog
        p.t, p.t1 = m.t, t1
        th = m.th[:m.k + 1]
        self.th[:len(th)] = th
        p.nth = len(th)
        span = t1 - t0
        next_tick = 0.01
        flag = getattr(stop, "flag", None)       # set by the signal handler: the kernel
        p.stop = ctypes.addressof(flag) if flag is not None else None   # ends its chunk
        try:
            while True:
                stop.check(p.t)
                code = self.lib.adaptive_kernel_run(ctypes.byref(p), t0 + next_tick * span)
                self._collect()
                if code == K_CHUNK:
                    if tick is not None and (p.t - t0) / span >= next_tick:
                        tick((p.t - t0) / span)
                    while t0 + next_tick * span <= p.t:
                        next_tick += 0.01
                    continue
                if code == K_DONE:
                    break
                self._raise(code)
        finally:
            m._states = [fmi2FMUstate(x) if x else None for x in self.states] \
                if any(self.states) else None
        m._free()

    def _collect(self):
        """The chunk's accepted points and rollbacks to the master's observer (in the order
        they happened), its attempts and trace into the master's lists."""
        m, p = self.m, self.prog
        n, na = p.n_rec, p.n_att
        a = self.att
        names = [s.inst.name for s in m.slots]
        acc_rows = []
        r0 = 0          # the chunk's accepted points reported so far
        for j in range(na):
            lim = int(a["lim"][j])
            label = m.labels[lim] if lim >= 0 else "" if lim == -1 else names[-2 - lim]
            accepted = bool(a["acc"][j])
            m.history.rows.append((float(a["t"][j]), float(a["H"][j]), float(a["E"][j]),
                                   accepted, label, 0, NOTES[int(a["note"][j])]))
            if accepted:
                acc_rows.append(j)
            elif a["note"][j] != NOTE_MIN_STEP:     # rejected or discarded: rolled back
                r1 = len(acc_rows)
                if r1 > r0:
                    self._report(r0, r1)
                r0 = r1
                m.observer.rolled_back(float(a["t"][j]), float(a["H"][j]),
                                       label if lim >= -1 else "discard")
        if n > r0:
            self._report(r0, n)
        if m._trace is not None:
            U, d = self.tr
            for r, j in enumerate(acc_rows):
                m._trace.append((float(a["t"][j]), float(a["H"][j]), U[r, :m.nu].copy(),
                                 d[r, :m.nu].copy()))
        m.n_done = p.n_done
        m.t = p.t
        m.th = self.th[:p.nth].tolist()
        m.discard_retries, m.over_tolerance = p.discard_retries, p.over_tolerance
        if n and self.nz:
            last = self.rec_z[n - 1]
            for (ci, name), j in m.zpos.items():
                m.zval[(ci, name)] = last[j]
            m.Zrow[:self.nz] = last[:self.nz]

    def _report(self, r0, r1):
        """The chunk's accepted points r0..r1 to the master's observer."""
        self.m.observer.samples(self.rec_t[r0:r1], self.rec_y[r0:r1], self.rec_z[r0:r1])

    def _raise(self, code):
        m, p = self.m, self.prog
        if code == K_FMI:
            m.slots[p.f_slot].inst.raise_status(CALLS[p.f_call], p.f_status, p.f_time)
        if code == K_NONFINITE:
            m._nonfinite(p.f_time)
            raise SimulationError(f"non-finite value at t={p.f_time:.6g} (adaptive kernel)",
                                  time=p.f_time)
        if code == K_OVER_TOLERANCE:
            a, i = m.a, p.f_conn
            raise SimulationError(
                f"tolerance {a.tolerance:g} cannot be met at the minimum step "
                f"{a.min_step:g} s at t={p.f_time:.6g}: connection "
                f"'{m.links[i].label}' has an estimated error of {p.f_E:.3g} x "
                f"its tolerance ({p.over_run} steps in a row)", time=p.f_time,
                variable=m.links[i].dst_var.name)
        raise OrchestratorError(f"adaptive kernel: unexpected result {code}", time=p.t)


def runner(m, q):
    """``(KernelRun, 'c')`` or ``(None, reason)``."""
    lib, reason = load()
    reason = reason or unsupported(m, q)
    if reason:
        return None, reason
    if not math.isfinite(m.a.tolerance):
        return None, "python (tolerance not finite)"
    return KernelRun(lib, m), "c"
