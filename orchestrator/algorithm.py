"""The algorithm interface (libcosim's ``algorithm``): how the components of a system are
stepped from the start to the stop time, behind one protocol that the execution
(:mod:`orchestrator.execution`) drives and that feeds the run's observers
(:mod:`orchestrator.observers`).

Three algorithms over the same components (:mod:`orchestrator.component`):

- :class:`FixedStep`: Jacobi or Gauss-Seidel at a fixed macro step, multi-rate components
  sub-stepped (:mod:`orchestrator.algorithms`, the C kernel of :mod:`orchestrator.step_kernel`);
- :class:`ErrorControlled`: variable macro steps from the estimated coupling error, rejected
  steps redone after a rollback (:mod:`orchestrator.adaptive`, :mod:`.adaptive_master`,
  :mod:`.adaptive_kernel`);
- :class:`IterativeCoupling`: every macro step repeated from saved states until the inputs
  converge (the same master, fixed or error-controlled step).

The execution calls :meth:`~Algorithm.setup` with the instantiated components,
:meth:`~Algorithm.initialise` (the components' initialisation and the first observed point),
:meth:`~Algorithm.run`, and :meth:`~Algorithm.close` whatever happened; in between, the
algorithm reports every accepted point and every rollback to its observer. An algorithm never
asks the FMI version of a component, only its capabilities.
"""

import logging
import time as _time

import numpy as np

from . import step_kernel
from .algorithms import Master
from .graph import algebraic_loops
from .initialisation import initialise
from .observers import Layout
from .progress import fixed_step_ticks, fraction_tick
from .reuse import kept_master, plan_key

log = logging.getLogger("orchestrator")

CHUNK_S = 0.1   # s of wall time a call of the stepper may last (signals are seen between)


class Algorithm:
    """The protocol. ``plan``: the run's resolved :class:`~orchestrator.simulation.RunPlan`;
    ``crumbs``: its :class:`~orchestrator.breadcrumbs.Breadcrumbs`; ``described``: the
    manifest's settings section, where the algorithm says how it steps."""

    def __init__(self, plan, crumbs, described):
        self.plan, self.crumbs, self.described = plan, crumbs, described

    def setup(self, system, instances, recorded, sources):
        """Bind to the instantiated components (and describe itself in ``described``)."""
        raise NotImplementedError

    def initialise(self, recorder, observer):
        """Initialise the components, read their outputs and report the first point to
        ``observer`` (``recorder``, the results' :class:`~orchestrator.observers.Recorder`,
        is among the observers it feeds); return the initialisation report."""
        raise NotImplementedError

    def run(self, stop):
        """Step to the stop time, ``stop.check(t)`` between steps; raise on failure (every
        point before it reported)."""
        raise NotImplementedError

    def steps_done(self):
        """Macro steps completed (accepted) so far."""
        raise NotImplementedError

    def now(self):
        """The time of the last completed step (the start time before the first)."""
        raise NotImplementedError

    def report(self):
        """What goes into the manifest's ``adaptive`` section (None: nothing)."""
        return None

    def step_history(self):
        """The attempted steps (:class:`~orchestrator.adaptive.StepHistory`), or None."""
        return None

    def coupling_trace(self):
        return None

    def close(self):
        """Release what the algorithm holds (saved states, the progress bar)."""


class FixedStep(Algorithm):
    """Jacobi or Gauss-Seidel at the fixed macro step ``plan.step`` (multi-rate: components
    with their own step sub-stepped), stepped by the C step kernel when it can run the
    master, else by the Python loop; both write the recorder's rows, and the points go on to
    the other observers a chunk at a time."""

    def __init__(self, plan, crumbs, described):
        super().__init__(plan, crumbs, described)
        self.rec, self.others, self.bar, self.sent, self.n_done = None, None, None, 0, 0

    def setup(self, system, instances, recorded, sources):
        p = self.plan
        self.system, self.instances, self.recorded = system, instances, recorded
        key = plan_key(system, recorded, sources, p.algorithm, p.extrapolation,
                       p.step_multiples)
        self.master = kept_master(p.cache, key, instances, lambda: Master(
            system, instances, p.algorithm, p.extrapolation, recorded, sources,
            p.step_multiples))
        if self.master.loops:
            log.warning("algebraic loop(s): %s", "; ".join(" -> ".join(lp)
                                                          for lp in self.master.loops))
        self.described.update(self.master.describe())

    def initialise(self, recorder, observer):
        p, m = self.plan, self.master
        t0 = p.start_time
        report = initialise(self.system, self.instances, t0, p.stop_time, p.init_tolerance,
                            p.init_max_iterations)
        self.crumbs.mark("reading the outputs after initialisation", time=t0)
        m.read_outputs()
        layout = Layout.of(self.system, self.recorded, m.ypos, m.zpos, m.ny, m.nz)
        observer.start(layout, t0, p.n_steps + 1, grid=(t0, p.step))
        self.rec = recorder
        # the C kernel and the Python loop write the recorder; the others get its rows
        others = [o for o in getattr(observer, "all", [observer]) if o is not recorder]
        self.others = others or None
        recorder.sample(t0, m.current_row(0), m.Z)
        self.sent = 0
        self._forward()
        return report

    def _forward(self):
        """The recorder's rows not yet sent, to the other observers."""
        lo, hi = self.sent, self.rec.rows
        if self.others is not None and hi > lo:
            p = self.plan
            times = p.start_time + p.step * np.arange(lo, hi)
            dy, dz = self.rec.buffers()
            for o in self.others:
                o.samples(times, dy[lo:hi], dz[lo:hi])
        self.sent = hi

    def _stepper(self):
        """``run(n0, n1)``: steps n0 <= n < n1, each recorded, by the C step kernel when it
        can run this master, else by the Python loop; returns n1. On a failure the steps
        before it are done and recorded (``rec.rows``)."""
        p, m, rec = self.plan, self.master, self.rec
        t0, h = p.start_time, p.step
        kernel, self.described["step_kernel"] = step_kernel.runner(m, rec, t0, h, self.crumbs)
        if kernel is not None:
            return kernel.run
        step, sample, row, Z = m.step, rec.sample, m.current_row, m.Z

        def run(n0, n1):
            for n in range(n0, n1):
                step(n, t0 + n * h, h)
                sample(None, row(n + 1), Z)
            return n1
        return run

    def run(self, stop):
        from .errors import SimulationInterrupted
        p = self.plan
        t0, h, n_steps = p.start_time, p.step, p.n_steps
        self.bar, tick, every = fixed_step_ticks(p.progress, n_steps)
        self.crumbs.mark("stepping", time=t0)
        run_steps = self._stepper()
        # chunks of at most `every` steps and about CHUNK_S of wall time (a signal is seen
        # between two), a progress tick every `every` steps
        chunk, next_tick = min(every, 16), every
        n_done = 0
        try:
            while n_done < n_steps:
                n1 = min(n_done + chunk, next_tick, n_steps)
                wall = _time.perf_counter()
                n_done = run_steps(n_done, n1)
                wall = _time.perf_counter() - wall
                self.n_done = n_done
                self._forward()
                if stop.signal:
                    raise SimulationInterrupted(f"interrupted by {stop.signal}",
                                                time=t0 + n_done * h)
                if n_done == next_tick:
                    if tick:
                        tick(n_done)
                    next_tick += every
                if wall > CHUNK_S:
                    chunk = max(1, int(chunk * CHUNK_S / wall))
                elif wall < CHUNK_S / 4:
                    chunk = min(every, 2 * chunk)
            if stop.signal:
                raise SimulationInterrupted(f"interrupted by {stop.signal}",
                                            time=t0 + n_done * h)
        finally:
            self._forward()     # also the steps of a failed chunk done before it

    def steps_done(self):
        rec = self.rec
        return max(rec.rows - 1, 0) if rec is not None else self.n_done

    def now(self):
        return self.plan.start_time + self.steps_done() * self.plan.step

    def close(self):
        if self.bar is not None:
            self.bar.close()


class VariableStep(Algorithm):
    """The variable-step master (:class:`~orchestrator.adaptive_master.AdaptiveMaster`):
    error control, iterative coupling or both; it reports accepted points and rollbacks to
    the observer itself."""

    master = None

    def setup(self, system, instances, recorded, sources):
        from .adaptive_master import AdaptiveMaster
        p = self.plan
        self.system, self.instances = system, instances
        self.master = AdaptiveMaster(system, instances, p.algorithm, p.extrapolation,
                                     recorded, sources, p.adaptive, p.rates, p.rollback)
        self.described.update({
            "algorithm": p.algorithm, "extrapolation": p.extrapolation,
            "order": [system.components[i].name for i in self.master.order],
            "algebraic_loops": algebraic_loops(system)})

    def initialise(self, recorder, observer):
        p, m = self.plan, self.master
        report = initialise(self.system, self.instances, p.start_time, p.stop_time,
                            p.init_tolerance, p.init_max_iterations)
        observer.start(m.layout(), p.start_time)
        m.observer = observer
        m.read_outputs(p.start_time)
        return report

    def run(self, stop):
        p = self.plan
        self.crumbs.mark("stepping")
        self.master.run(p.start_time, p.stop_time, p.quantum, stop, fraction_tick(p.progress))

    def steps_done(self):
        return self.master.n_done if self.master is not None else 0

    def now(self):
        t = self.master.t if self.master is not None else None
        return t if t is not None else self.plan.start_time

    def report(self):
        return self.master.report() if self.master is not None else None

    def step_history(self):
        return self.master.history if self.master is not None else None

    def coupling_trace(self):
        return self.master.coupling_trace()

    def close(self):
        if self.master is not None:
            self.master.close()


class ErrorControlled(VariableStep):
    """Explicit coupling with variable macro steps from the estimated coupling error."""


class IterativeCoupling(VariableStep):
    """Every macro step repeated until the inputs converge (fixed or error-controlled step)."""


def make(plan, crumbs, described):
    """The algorithm of a resolved run plan (a fixed-step run that measures power bonds is
    stepped by the variable-step master at its fixed step)."""
    if plan.adaptive is None:
        return FixedStep(plan, crumbs, described)
    if plan.adaptive.coupling == "iterative":
        return IterativeCoupling(plan, crumbs, described)
    return ErrorControlled(plan, crumbs, described)
