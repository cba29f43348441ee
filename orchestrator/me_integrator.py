"""The integrator of a Model Exchange component: SUNDIALS CVode (BDF, dense Newton) through the
ctypes bindings FMPy ships (``fmpy.sundials``, the solver of FMPy's own ``simulate_fmu``).

:class:`CVodeIntegrator` integrates ``x' = f(t, x)`` from a start point to a stop time that it
never passes (``CVodeSetStopTime``: the model is not evaluated beyond a communication point or
a time event), and locates the zero crossings of the event indicators ``z(t, x)`` on the way
(CVode's root finding on its interpolating polynomial, to within a few ulps of ``t``; no step
halving). It is restarted (:meth:`reset`) at every communication point and after every event:
the inputs of a component are held constant over a communication step and change at its ends,
so the right-hand side is only smooth between them, and a restart at order 1 is what a
discontinuity needs anyway. The integrator's state worth saving for a rollback is therefore
the model's (its continuous states, which the FMU state holds) and the last internal step size
(:attr:`h_last`, the next restart's first step), which the caller keeps with the FMU state.

The right-hand side and the root function are Python callables on raw pointers; an exception
inside them cannot cross the C solver, so it is kept and raised again when CVode returns.
"""

import ctypes
import math
from ctypes import POINTER, byref, c_double, c_int, c_long, c_void_p

import numpy as np

_LIB = {}


def _sundials():
    """The fmpy.sundials modules (imported on first use: they load the SUNDIALS libraries)."""
    if not _LIB:
        from fmpy import sundials as s
        from fmpy.sundials import cvode
        from fmpy.sundials.libraries import sundials_cvode

        extra = {}
        for name, args in (("CVodeSetStopTime", [c_void_p, c_double]),
                           ("CVodeSetInitStep", [c_void_p, c_double]),
                           ("CVodeGetLastStep", [c_void_p, POINTER(c_double)]),
                           ("CVodeGetNumSteps", [c_void_p, POINTER(c_long)])):
            f = getattr(sundials_cvode, name)
            f.argtypes, f.restype = args, c_int
            extra[name] = f
        _LIB.update(s=s, cv=cvode, **extra)
    return _LIB


class IntegratorError(RuntimeError):
    """CVode failed (message from its error handler), or a callback raised (``cause``)."""

    def __init__(self, message, cause=None):
        super().__init__(message)
        self.cause = cause


class CVodeIntegrator:
    """CVode (BDF) for ``nx`` states (``nx = 0``: one dummy state, as FMPy does) and ``nz``
    event indicators.

    Parameters
    ----------
    nx, nz : int
    rhs : callable ``(t, x, dx)``
        Writes the derivatives; ``x``, ``dx`` are ctypes double pointers of length nx.
    roots : callable ``(t, x, z)``
        Writes the event indicators (length nz).
    rtol : float
        Relative tolerance.
    atol : sequence of float
        Absolute tolerance per state (the caller scales the states' nominals by ``rtol``).
    max_step : float
        Largest internal step (``inf``: none).
    max_steps : int
        Internal steps allowed per :meth:`advance` before CVode gives up.
    """

    def __init__(self, nx, nz, rhs, roots, rtol, atol, max_step=math.inf, max_steps=100000):
        L = _sundials()
        s, cv = L["s"], L["cv"]
        self._L = L
        self.dummy = nx == 0
        self.nx, self.nz = max(nx, 1), nz
        self.rtol = float(rtol)
        self._rhs_user, self._roots_user = rhs, roots
        self.error = None          # CVode's last error message
        self.cause = None          # an exception raised inside a callback
        self.h_last = 0.0          # last internal step taken (the next restart's first step)
        self.n_steps = 0           # internal steps, all advances together
        self.n_restarts = 0
        self.ctx = s.SUNContext()
        self._check(s.SUNContext_Create(s.SUN_COMM_NULL, byref(self.ctx)), "SUNContext_Create")
        self.y = s.N_VNew_Serial(self.nx, self.ctx)
        self.abstol = s.N_VNew_Serial(self.nx, self.ctx)
        self.py = s.NV_DATA_S(self.y)
        self.x = np.ctypeslib.as_array(self.py, (self.nx,))
        tol = np.ctypeslib.as_array(s.NV_DATA_S(self.abstol), (self.nx,))
        tol[:] = 1.0 * self.rtol if self.dummy else np.asarray(atol, dtype=float)
        self.x[:] = 0.0
        self.mem = cv.CVodeCreate(cv.CV_BDF, self.ctx)
        if not self.mem:
            raise IntegratorError("CVodeCreate failed")
        # keep the ctypes callbacks referenced as long as the solver lives
        self._f = cv.CVRhsFn(self._rhs)
        self._g = cv.CVRootFn(self._root)
        self._eh = s.SUNErrHandlerFn(self._on_error)
        self._check(cv.CVodeInit(self.mem, self._f, 0.0, self.y), "CVodeInit")
        self._check(cv.CVodeSVtolerances(self.mem, self.rtol, self.abstol), "CVodeSVtolerances")
        if nz:
            self._check(cv.CVodeRootInit(self.mem, nz, self._g), "CVodeRootInit")
            self._check(cv.CVodeSetNoInactiveRootWarn(self.mem), "CVodeSetNoInactiveRootWarn")
        self.A = s.SUNDenseMatrix(self.nx, self.nx, self.ctx)
        self.LS = s.SUNLinSol_Dense(self.y, self.A, self.ctx)
        self._check(s.CVodeSetLinearSolver(self.mem, self.LS, self.A), "CVodeSetLinearSolver")
        if math.isfinite(max_step):
            self._check(cv.CVodeSetMaxStep(self.mem, float(max_step)), "CVodeSetMaxStep")
        self._check(cv.CVodeSetMaxNumSteps(self.mem, int(max_steps)), "CVodeSetMaxNumSteps")
        # our handler alone: SUNDIALS' default one prints to stderr, and the master reports a
        # failure in one line (the message is in the FMUError)
        from fmpy.sundials.libraries import sundials_core as core
        core.SUNContext_ClearErrHandlers.argtypes = [c_void_p]
        self._check(core.SUNContext_ClearErrHandlers(self.ctx), "SUNContext_ClearErrHandlers")
        self._check(s.SUNContext_PushErrHandler(self.ctx, self._eh, None),
                    "SUNContext_PushErrHandler")
        self._roots_found = np.zeros(max(nz, 1), dtype=np.int32)
        self.t = 0.0
        self._steps_at_call = 0

    # ------------------------------------------------------------------ callbacks

    def _on_error(self, line, func, file, msg, code, data, ctx):
        self.error = f"{func.decode('utf-8', 'replace') if func else '?'}: " \
                     f"{msg.decode('utf-8', 'replace') if msg else code}"

    def _rhs(self, t, y, ydot, data):
        s = self._L["s"]
        if self.dummy:
            ctypes.memset(s.NV_DATA_S(ydot), 0, 8)
            return 0
        try:
            return self._rhs_user(t, s.NV_DATA_S(y), s.NV_DATA_S(ydot))
        except Exception as exc:        # cannot cross the C solver: kept, raised by advance
            self.cause = exc
            return -1

    def _root(self, t, y, gout, data):
        try:
            return self._roots_user(t, None if self.dummy else self._L["s"].NV_DATA_S(y), gout)
        except Exception as exc:
            self.cause = exc
            return -1

    def _check(self, flag, what):
        if flag < 0:
            raise IntegratorError(f"{what} failed ({self.error or f'flag {flag}'})")

    # ------------------------------------------------------------------ stepping

    def reset(self, t, x, h_first=0.0):
        """Restart at time ``t`` from the states ``x`` (sequence of nx floats), with the first
        internal step ``h_first`` (0: CVode estimates it)."""
        if not self.dummy:
            self.x[:] = x
        cv, L = self._L["cv"], self._L
        self._check(cv.CVodeReInit(self.mem, float(t), self.y), "CVodeReInit")
        self._check(L["CVodeSetInitStep"](self.mem, float(h_first)), "CVodeSetInitStep")
        self.t = float(t)
        self.n_restarts += 1
        self._steps_at_call = 0      # CVodeReInit zeroes the solver's step counter

    def advance(self, t_stop):
        """Integrate from the current time towards ``t_stop`` (never beyond it).

        Returns ``(t_reached, roots)``: ``roots`` is None, or (at a zero crossing before
        t_stop) an int array per event indicator, +1/-1 for the direction of a crossing,
        0 for none. The states at ``t_reached`` are :attr:`x`.
        """
        cv, L = self._L["cv"], self._L
        self.cause = self.error = None
        self._check(L["CVodeSetStopTime"](self.mem, float(t_stop)), "CVodeSetStopTime")
        tret = c_double(self.t)
        flag = cv.CVode(self.mem, float(t_stop), self.y, byref(tret), cv.CV_NORMAL)
        n = c_long()
        L["CVodeGetNumSteps"](self.mem, byref(n))
        self.n_steps += n.value - self._steps_at_call
        self._steps_at_call = n.value
        h = c_double()
        if L["CVodeGetLastStep"](self.mem, byref(h)) == 0 and h.value > 0:
            self.h_last = h.value
        if self.cause is not None:
            raise IntegratorError(str(self.cause), self.cause)
        if flag < 0:
            raise IntegratorError(self.error or f"CVode returned flag {flag}")
        self.t = tret.value
        if flag == cv.CV_ROOT_RETURN:
            self._check(cv.CVodeGetRootInfo(self.mem, self._roots_found.ctypes.data_as(
                POINTER(c_int))), "CVodeGetRootInfo")
            return self.t, self._roots_found[:self.nz].copy()
        return self.t, None

    def free(self):
        """Release the SUNDIALS objects (idempotent)."""
        if getattr(self, "mem", None):
            from fmpy.sundials.libraries import sundials_core as core
            self._L["cv"].CVodeFree(byref(c_void_p(self.mem)))
            self.mem = None
            for name, fn in (("LS", "SUNLinSolFree"), ("A", "SUNMatDestroy"),
                             ("y", "N_VDestroy"), ("abstol", "N_VDestroy")):
                obj = getattr(self, name, None)
                if obj is not None:
                    f = getattr(core, fn)
                    f.argtypes, f.restype = [c_void_p], None
                    f(obj)
                setattr(self, name, None)
            core.SUNContext_Free.argtypes = [c_void_p]
            core.SUNContext_Free(byref(self.ctx))

    def __del__(self):
        try:
            self.free()
        except Exception:                 # pragma: no cover - interpreter shutdown
            pass
