"""The variable-step (and iterative-coupling) master; the method is in :mod:`.adaptive`.

All FMUs produce samples at the same macro points (a component with its own rate is sub-stepped
inside a macro step, which is then a whole multiple of every rate). ``Hist`` holds the newest
``k + 2`` samples of every Real read (row 0: the step being computed, written by fmi2GetReal
through ctypes views; rows 1..: the accepted ones, newest first) and ``th`` their times.
"""

import math

import numpy as np
from fmpy.fmi2 import fmi2Real

from . import controller as ctl
from .adaptive import (
    StepHistory,
    _Discarded,
    _floor,
    mean_weights,
    over_limit,
)
from .algorithms import read_variables
from .anderson import FixedPoint
from .bonds import PowerBonds, resolve_bonds
from .errors import FMUError, SimulationError
from .fmu_instance import vr_array
from .graph import gauss_seidel_order
from .observers import Layout

_EPS = ctl.END_SLACK


def _mix(w, lo, A):
    """``sum_r w[r] A[lo + r]``, summed from the first term in row order (numpy's dense product
    may sum in another order; the adaptive C kernel sums exactly so)."""
    acc = w[0] * A[lo]
    for r in range(1, len(w)):
        acc = acc + w[r] * A[lo + r]
    return acc


class _Slot:
    __slots__ = ("inst", "index", "name", "y_vr", "y_n", "y_off", "y_buf", "lo", "hi", "src",
                 "gain", "offset", "fresh", "fresh_at", "any_fresh", "u_vr", "u_buf", "nsub",
                 "rate", "zvars", "zlinks", "sources")


class AdaptiveMaster:
    """Steps a system with variable macro steps (``settings.tolerance``) and/or iterative
    coupling; ``run`` returns when the stop time is reached, raising on failure (the recorded
    rows stay available through :meth:`data`).

    An explicit run with a tolerance and rollback is stepped by the C kernel of
    :mod:`orchestrator.adaptive_kernel` when it can be built (same bits); the loop here is the
    reference and runs everything else."""

    EPS = _EPS

    def __init__(self, system, instances, algorithm, extrapolation, recorded, sources,
                 adaptive, rates, rollback):
        self.system, self.instances, self.a = system, instances, adaptive
        self.iterative = adaptive.coupling == "iterative"
        self.jacobi = algorithm == "jacobi" or self.iterative
        self.k = k = int(extrapolation)
        comps = system.components
        self.order = list(range(len(comps))) if self.jacobi else gauss_seidel_order(system)[0]
        pos = {c: p for p, c in enumerate(self.order)}
        yvars, ivars, bvars = read_variables(system, recorded)
        start, off = [], 0
        for ci in range(len(comps)):
            start.append(off)
            off += len(yvars[ci])
        self.ny = off
        self.ypos = {(ci, v.name): start[ci] + j for ci in range(len(comps))
                     for j, v in enumerate(yvars[ci])}
        self.Hist = np.zeros((k + 2, max(self.ny, 1)))
        self.links = [lk for ci in range(len(comps)) for lk in system.links
                      if lk.type == "Real" and lk.dst == ci]
        L = self.links
        self.nu = len(L)
        self.U = np.zeros(max(self.nu, 1))
        self.src = np.array([self.ypos[(lk.src, lk.src_var.name)] for lk in L], dtype=int)
        self.gain = np.array([lk.gain for lk in L])
        self.offset = np.array([lk.offset for lk in L])
        self.fresh = np.array([(not self.jacobi) and pos[lk.src] < pos[lk.dst] for lk in L],
                              dtype=bool)
        self.labels = [lk.label.replace(",", ";") for lk in L]
        # inputs some output depends on directly: their error within the step reaches the
        # outputs as it is (first order, whatever k), not only through its mean
        comps_ = system.components
        self.feeds = np.array([any(lk.dst_var.name in deps
                                   for deps in comps_[lk.dst].feedthrough.values())
                               for lk in L], dtype=bool)
        fl = [_floor(lk.dst_var, 1.0) or _floor(lk.src_var, abs(lk.gain)) for lk in L]
        # FMI 2.0: "If not defined ... nominal = 1 is assumed"
        self.declared = np.array([f if f is not None else 1.0 for f in fl])
        self.declared_from = ["declared" if f is not None else "default nominal 1" for f in fl]
        self.peak = np.zeros(self.nu)
        self.floor = self.declared.copy()        # max(declared scale, running peak)
        self.tol = adaptive.tolerance or 1.0
        self._wcache, self._d = {}, np.zeros(self.nu)
        self.slots, lo = [], 0
        for ci, comp in enumerate(comps):
            s = _Slot()
            s.inst, s.index, s.name = instances[ci], ci, comp.name
            s.y_n = len(yvars[ci])
            s.y_off = start[ci]
            s.y_vr = vr_array([v.valueReference for v in yvars[ci]])
            s.y_buf = ((fmi2Real * s.y_n).from_buffer(self.Hist[0], 8 * start[ci])
                       if s.y_n else None)
            mine = [i for i, lk in enumerate(L) if lk.dst == ci]
            s.lo, s.hi = lo, lo + len(mine)
            lo = s.hi
            s.src, s.gain, s.offset = self.src[s.lo:s.hi], self.gain[s.lo:s.hi], \
                self.offset[s.lo:s.hi]
            s.fresh = self.fresh[s.lo:s.hi]
            s.fresh_at = np.flatnonzero(s.fresh)
            s.any_fresh = bool(s.fresh_at.size)
            s.u_vr = vr_array([L[i].dst_var.valueReference for i in mine])
            s.u_buf = ((fmi2Real * len(mine)).from_buffer(self.U, 8 * s.lo) if mine else None)
            s.rate = rates.get(ci)
            s.nsub = 1
            s.zvars = ivars[ci] + bvars[ci]
            s.zlinks = [lk for lk in system.links if lk.dst == ci and lk.type != "Real"]
            s.sources = [src for src in sources if src.component == ci]
            self.slots.append(s)
        self.zval = {}
        # the Integer/Boolean values in one row, each component's Integers then its Booleans
        # (the adaptive kernel's layout)
        self.zpos, zoff = {}, 0
        for ci, s in enumerate(self.slots):
            zi = [v for v in s.zvars if v.type != "Boolean"]
            zb = [v for v in s.zvars if v.type == "Boolean"]
            for j, v in enumerate(zi + zb):
                self.zpos[(ci, v.name)] = zoff + j
            zoff += len(zi) + len(zb)
        self.nz = zoff
        self.Zrow = np.zeros(max(zoff, 1))
        self.recorded = recorded
        self.observer = None       # what the accepted points and the rollbacks are told
        self.rollback = rollback
        self.history = StepHistory()
        self.bonds = PowerBonds(resolve_bonds(system, adaptive.power_bonds, L, self.ypos))
        self.conn = {"max_error": np.zeros(self.nu), "max_error_time": np.zeros(self.nu),
                     "limiting_steps": np.zeros(self.nu, dtype=int),
                     "rejections": np.zeros(self.nu, dtype=int),
                     "defect_integral": np.zeros(self.nu)}
        self.th = []
        self.n_done = 0
        self.t = None
        self.iterations = []
        self.discard_retries = 0
        self.over_tolerance = 0
        self._states = None
        self._trace = [] if adaptive.trace else None
        self.kernel = None

    # ------------------------------------------------------------------ values

    def read_outputs(self, t0):
        """Outputs after initialisation: the first sample (all history rows)."""
        for s in self.slots:
            if s.y_n:
                st = s.inst.c_get_real(s.inst.component, s.y_vr, s.y_n, s.y_buf)
                if st > 1:
                    s.inst.raise_status("fmi2GetReal", st, t0)
        self._read_z()
        self.Hist[1:] = self.Hist[0]
        self.th = [t0]
        self.t = t0
        self.peak = np.abs(self.Hist[0, self.src] * self.gain + self.offset)
        self.floor = np.maximum(self.declared, self.peak)
        self._record(t0)

    def _read_z(self):
        for s in self.slots:
            if s.zvars:
                for var, val in zip(s.zvars, s.inst.get_values(s.zvars), strict=True):
                    self.zval[(s.index, var.name)] = val
                    self.Zrow[self.zpos[(s.index, var.name)]] = val

    def layout(self):
        """Where the recorded variables are in the rows reported to the observer."""
        return Layout.of(self.system, self.recorded, self.ypos, self.zpos,
                         self.Hist.shape[1], self.nz)

    def _record(self, t):
        """The accepted point at t (Hist row 1: the newest accepted sample) to the
        observer."""
        self.observer.samples(np.array([t]), self.Hist[1:2], self.Zrow[None, :])

    # ------------------------------------------------------------------ states

    def _save(self, t):
        new = [s.inst.get_state(t) for s in self.slots]
        self._free()
        self._states = new

    def _restore(self, t):
        for s, st in zip(self.slots, self._states, strict=True):
            s.inst.set_state(st, t)

    def _free(self):
        if self._states:
            for s, st in zip(self.slots, self._states, strict=True):
                try:
                    s.inst.free_state(st)
                except Exception:      # freeing must not mask the run's own result
                    pass
        self._states = None

    def close(self):
        if all(s.inst.failed_status is None for s in self.slots):
            self._free()

    # ------------------------------------------------------------------ one attempt

    def _weights(self, H):
        """(w_old, w_fresh, w_true, m): the step-mean weights of the Hist rows 1..m, 0..mf and
        0..m (mf = min(k, samples)) for a step of H, cached on the exact nodes."""
        k, n = self.k, len(self.th)
        old = [tj - self.t for tj in self.th]              # 0, -h1, ...
        key = (H, *old)
        hit = self._wcache.get(key)
        if hit is not None:
            return hit
        m, mf = min(k + 1, n), min(k, n)
        out = (mean_weights(old[:m], H), mean_weights([H] + old[:mf], H),
               mean_weights([H] + old[:m], H), m)
        if len(self._wcache) > 4096:
            self._wcache.clear()
        self._wcache[key] = out
        return out

    def _step_all(self, t, H, w_old=None, w_fresh=None):
        """Step every FMU over [t, t + H]; inputs from the weights (explicit) or from U."""
        Hist = self.Hist
        if w_old is not None and self.nu:
            # every input from the accepted samples at once (a small product per FMU cost
            # more than the FMU's step); inputs from FMUs already stepped are redone below
            self.U[:self.nu] = _mix(w_old, 1, Hist[:, self.src]) * self.gain + self.offset
        for ci in self.order:
            s = self.slots[ci]
            inst, c = s.inst, s.inst.component
            if s.hi > s.lo:
                if w_old is not None and s.any_fresh:
                    f = s.fresh_at
                    self.U[s.lo + f] = _mix(w_fresh, 0, Hist[:, s.src[f]]) * s.gain[f] \
                        + s.offset[f]
                st = inst.c_set_real(c, s.u_vr, s.hi - s.lo, s.u_buf)
                if st > 1:
                    inst.raise_status("fmi2SetReal", st, t)
            if s.zlinks or s.sources:
                self._set_other(s, t)
            hc = H / s.nsub
            for j in range(s.nsub):
                st = inst.c_do_step(c, t + j * hc, hc, 1)
                if st == 2:
                    raise _Discarded(inst, t + j * hc, st)
                if st > 2:
                    inst.raise_status("fmi2DoStep", st, t + j * hc)
            if s.y_n:
                st = inst.c_get_real(c, s.y_vr, s.y_n, s.y_buf)
                if st > 1:
                    inst.raise_status("fmi2GetReal", st, t + H)
        row = Hist[0]
        if not row.dot(row) < math.inf:
            self._nonfinite(t + H)

    def _set_other(self, s, t):
        if s.zlinks:
            s.inst.set_values([lk.dst_var for lk in s.zlinks],
                              [self.zval[(lk.src, lk.src_var.name)] for lk in s.zlinks])
        for src in s.sources:
            v = float(src.value(t))
            if not math.isfinite(v):
                raise SimulationError(f"input manipulator for '{s.name}' returned {v} at "
                                      f"t={t:.6g}", component=s.name, time=t)
            s.inst.set_real([src.variable.valueReference], [v])

    def _nonfinite(self, t):
        row = self.Hist[0]
        for (ci, name), j in self.ypos.items():
            if not math.isfinite(row[j]):
                comp = self.system.components[ci].name
                raise SimulationError(f"component '{comp}' produced a non-finite value "
                                      f"{row[j]} in '{comp}.{name}' at t={t:.6g}",
                                      component=comp, variable=f"{comp}.{name}", time=t)

    def _estimate(self, u_used, w_true):
        """(scaled defect per input, E, limiting index) of the step just computed; the
        absolute defects stay in ``self._d``."""
        if not self.nu:
            self._d = np.zeros(0)
            return self._d, 0.0, -1
        A = self.Hist[:, self.src]
        u_true = _mix(w_true, 0, A) * self.gain + self.offset     # the better step mean
        end = A[0] * self.gain + self.offset                       # the sources' samples
        start = A[1] * self.gain + self.offset
        d = np.abs(u_used - u_true)
        hold = np.maximum(np.maximum(d, np.abs(u_used - end)), np.abs(u_used - start))
        d = np.where(self.feeds, hold, d)
        floor = np.maximum(self.floor, np.abs(end))
        err = d / np.maximum(self.tol * np.maximum(np.abs(u_true), floor), 1e-300)
        i = int(err.argmax())
        self._d = d
        return err, float(err[i]), i

    def _explicit(self, t, H):
        w_old, w_fresh, w_true, order = self._weights(H)
        self._step_all(t, H, w_old, w_fresh)
        err, E, i = self._estimate(self.U[:self.nu].copy(), w_true)
        return err, E, i, ctl.error_order(i >= 0 and self.feeds[i], order), 0

    def _iterate(self, t, H):
        """Repeat the step from the saved state until the inputs converge (IQN-ILS)."""
        w_old, _, w_true, order = self._weights(H)
        A = self.Hist[:, self.src]
        x = _mix(w_old, 1, A) * self.gain + self.offset    # explicit predictor
        scale = np.maximum(np.maximum(np.abs(x), self.peak), self.declared)
        scale = np.maximum(self.a.coupling_tolerance * scale, 1e-300)
        fp = FixedPoint(scale, self.a.acceleration)
        worst = (0.0, -1)
        for it in range(1, self.a.max_iterations + 1):
            if it > 1:
                self._restore(t)
            self.U[:self.nu] = x
            self._step_all(t, H)
            # converged inputs: the step mean of the line through the start and end values
            # (trapezoidal, 2nd order; holding the end value alone was unstable on the stiff
            # test)
            A = self.Hist[:, self.src]
            fx = (0.5 * A[0] + 0.5 * A[1]) * self.gain + self.offset
            r = np.abs(fx - x) / scale
            j = int(np.argmax(r)) if self.nu else -1
            worst = (float(r[j]) if self.nu else 0.0, j)
            if worst[0] <= 1.0:
                err, E, i = self._estimate(x, w_true)
                return err, E, i, ctl.error_order(i >= 0 and self.feeds[i], order), it
            x = fp.update(x, fx)
            if not np.all(np.isfinite(x)):
                break
        j = worst[1]
        name = self.labels[j] if j >= 0 else "?"
        raise SimulationError(
            f"iterative coupling did not converge at t={t:.6g} in {it} iterations "
            f"(step {H:g} s): worst connection '{name}', residual {worst[0] * scale[j]:.3g} "
            f"= {worst[0]:.3g} x its tolerance", time=t,
            variable=self.links[j].dst_var.name if j >= 0 else None)

    # ------------------------------------------------------------------ the run

    def _fit(self, t, H, t1, q):
        """The step actually taken from t (:func:`orchestrator.controller.fit_step`)."""
        return ctl.fit_step(t, H, t1, self.a.min_step, self.a.max_step, q or 0.0)

    def run(self, t0, t1, q, stop, tick=None):
        """Step from t0 to t1; ``stop.check(t)`` between steps, ``tick(fraction)``."""
        from . import adaptive_kernel

        kernel, self.kernel = adaptive_kernel.runner(self, q)
        if kernel is not None:
            return kernel.run(t0, t1, stop, tick)
        a = self.a
        control = a.tolerance is not None
        for s in self.slots:
            if s.rate:
                s.nsub = 1     # set per step below
        H = a.initial_step
        t = t0
        next_tick = 0.01
        over_run = 0
        cap = 0.0          # none; after a discard the steps grow back slowly
        span = t1 - t0
        qc = q or 0.0
        while t < t1 - _EPS * max(1.0, abs(t1)):
            stop.check(t)
            H = self._fit(t, H, t1, q)
            if self.rollback:
                self._save(t)
            while True:
                for s in self.slots:
                    if s.rate:
                        s.nsub = max(1, round(H / s.rate))
                try:
                    if self.iterative:
                        err, E, i, order, its = self._iterate(t, H)
                    else:
                        err, E, i, order, its = self._explicit(t, H)
                except _Discarded as d:
                    if not self.rollback:
                        if d.inst.requested_termination() is not None:   # it ends the run
                            d.inst.raise_status("fmi2DoStep", d.status, d.t)
                        raise FMUError(f"component '{d.inst.name}': fmi2DoStep returned "
                                       f"discard at t={d.t:.6g} (not retried: not every FMU "
                                       "can get and set its state)", component=d.inst.name,
                                       time=d.t, status="discard") from None
                    if ctl.at_min_step(H, a.min_step, qc):
                        d.inst.raise_status("fmi2DoStep", d.status, d.t)
                    self.history.add(t, H, math.nan, False, d.inst.name, 0, "discard")
                    self.discard_retries += 1
                    self._restore(t)
                    self.observer.rolled_back(t, H, "discard")
                    H = self._fit(t, ctl.discard_retry(H), t1, q)
                    cap = H
                    continue
                fac = ctl.step_factor(control, E, order)
                at_min = ctl.at_min_step(H, a.min_step, qc)
                if ctl.rejects(control, E, at_min, self.rollback):
                    self.history.add(t, H, E, False, self.labels[i], its, "")
                    self.conn["rejections"][i] += 1
                    self._restore(t)
                    self.observer.rolled_back(t, H, self.labels[i])
                    H = self._fit(t, H * fac, t1, q)
                    continue
                break
            note = ""
            over_run = ctl.over_tolerance_run(over_run, control, E, at_min)
            if control and E > 1:
                if at_min:
                    note = "over tolerance at min step"
                    self.over_tolerance += 1
                    # a jump in a source cannot be resolved by any step (the defect is half
                    # the jump); it echoes for k steps and one per component it passes
                    # through by direct feedthrough: only a longer run of them is a failure
                    if over_run > over_limit(a, self.k, len(self.slots), q):
                        self.history.add(t, H, E, False, self.labels[i], its, note)
                        raise SimulationError(
                            f"tolerance {a.tolerance:g} cannot be met at the minimum step "
                            f"{max(a.min_step, q or 0.0):g} s at t={t:.6g}: connection "
                            f"'{self.links[i].label}' has an estimated error of {E:.3g} x "
                            f"its tolerance "
                            f"({over_run} steps in a row)", time=t,
                            variable=self.links[i].dst_var.name)
                else:
                    note = "over tolerance (no rollback)"
            self._accept(t, H, err, E, i, its, note)
            t = t1 if abs(t + H - t1) <= _EPS * max(1.0, abs(t1)) else t + H
            self.t = t
            H = ctl.next_step(H, fac, cap)
            cap = ctl.next_cap(cap)
            if tick is not None and (t - t0) / span >= next_tick:
                next_tick += 0.01
                tick((t - t0) / span)
        self._free()

    def _accept(self, t, H, err, E, i, its, note):
        Hist = self.Hist
        if self.bonds.bonds:
            self.bonds.add(Hist[1], Hist[0], self.U[:self.nu], H)
        self.history.add(t, H, E, True, self.labels[i] if i >= 0 else "", its, note)
        if self.iterative:
            self.iterations.append(its)
        if self.nu:
            c = self.conn
            better = err > c["max_error"]
            c["max_error"] = np.where(better, err, c["max_error"])
            c["max_error_time"] = np.where(better, t, c["max_error_time"])
            c["limiting_steps"][i] += 1
            c["defect_integral"] += self._d * H
            self.peak = np.maximum(self.peak, np.abs(Hist[0, self.src] * self.gain
                                                     + self.offset))
            self.floor = np.maximum(self.declared, self.peak)
        if self._trace is not None:
            self._trace.append((t, H, self.U[:self.nu].copy(), self._d.copy()))
        Hist[1:] = Hist[:-1].copy()
        self.th.insert(0, t + H)
        del self.th[self.k + 1:]
        self.t = t + H
        if any(s.zvars for s in self.slots):
            self._read_z()
        self._record(t + H)
        self.n_done += 1

    def coupling_trace(self):
        """The held inputs and defects of the accepted steps (``trace`` runs), or None."""
        if self._trace is None:
            return None
        n = len(self._trace)
        tr = list(zip(*self._trace, strict=True)) if n else [[], [], [], []]
        shape = (n, self.nu)
        return {"labels": [lk.label for lk in self.links], "gain": self.gain.copy(),
                "offset": self.offset.copy(), "feedthrough": self.feeds.copy(),
                "time": np.array(tr[0], dtype=float),
                "step": np.array(tr[1], dtype=float),
                "given": np.array(tr[2]).reshape(shape), "defect": np.array(tr[3]).reshape(shape)}

    def report(self):
        """The manifest's ``adaptive`` section (step statistics, per connection, bonds)."""
        rows = self.history.rows
        acc = [r for r in rows if r[3]]
        steps = [r[1] for r in acc]
        out = {"tolerance": self.a.tolerance, "min_step": self.a.min_step,
               "max_step": self.a.max_step, "initial_step": self.a.initial_step,
               "coupling": self.a.coupling, "rollback": self.rollback,
               "steps_accepted": len(acc), "steps_rejected": len(rows) - len(acc),
               "discard_retries": self.discard_retries,
               "over_tolerance_steps": self.over_tolerance,
               "smallest_step": min(steps) if steps else None,
               "largest_step": max(steps) if steps else None,
               "step_history": "steps.csv", "kernel": self.kernel}
        if self.iterative:
            its = self.iterations or [0]
            out.update({"coupling_tolerance": self.a.coupling_tolerance,
                        "max_iterations": self.a.max_iterations,
                        "acceleration": self.a.acceleration,
                        "iterations_total": int(sum(its)), "iterations_max": int(max(its)),
                        "iterations_mean": float(np.mean(its))})
        c = self.conn
        out["connections"] = {
            lk.label: {"max_error": float(c["max_error"][j]),
                       "max_error_time": float(c["max_error_time"][j]),
                       "limiting_steps": int(c["limiting_steps"][j]),
                       "rejections": int(c["rejections"][j]),
                       "defect_integral": float(c["defect_integral"][j])}
            for j, lk in enumerate(self.links)}
        if self.bonds.bonds:
            out["power_bonds"] = self.bonds.report()
        return out
