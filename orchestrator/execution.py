"""The execution of a run (libcosim's ``execution``): it owns the algorithm
(:mod:`orchestrator.algorithm`) and the observers (:mod:`orchestrator.observers`), loads and
instantiates the components, has the algorithm initialise and step them in a supervised worker
thread (:mod:`orchestrator.supervisor`), frees every FMU whatever happened, and turns what the
results' recorder holds into the :class:`~orchestrator.simulation.SimulationResult` and the run
folder (written while the run goes on; docs/orchestrator.md). Input manipulators
(:mod:`orchestrator.sources`) are given to the algorithm, which sets them each step.
"""

import logging
import time as _time
from pathlib import Path

import numpy as np

from . import algorithm as algorithms
from .breadcrumbs import Breadcrumbs
from .errors import (
    ComponentTerminated,
    OrchestratorError,
    OutputError,
    SimulationInterrupted,
)
from .loader import instantiate
from .observers import Observers, Recorder
from .reuse import give_back, take_instance
from .supervisor import Abandoned, Flusher, RunState, abandon, supervise

log = logging.getLogger("orchestrator")


class Execution:
    """One run of a resolved :class:`~orchestrator.simulation.RunPlan` over a loaded system."""

    def __init__(self, system, pkg, manifest, recorded, sources, plan, wall0):
        self.system, self.pkg, self.manifest = system, pkg, manifest
        self.recorded, self.sources, self.plan, self.wall0 = recorded, sources, plan, wall0
        self.recorder = Recorder()
        extra = list(plan.observers or ())
        self.observer = Observers([self.recorder] + extra) if extra else self.recorder

    def run(self):
        """Step the system; the result (also after a failure: results up to the last good
        step), or raise its error with ``.result`` attached (``raise_on_failure``)."""
        plan, manifest = self.plan, self.manifest
        out_dir = plan.out_dir
        run = RunState(Breadcrumbs(plan.breadcrumbs))
        flusher = Flusher(out_dir, run, manifest)
        try:
            supervise(lambda: self._execute(run), run.stop, flusher)
        except Abandoned:
            abandon(run, plan.start_time)
        rec, algo, error, n_done = self.recorder, run.algorithm, run.error, run.n_done
        if rec.layout is None:
            t, data, names = np.zeros(0), np.zeros((0, len(self.recorded))), []
        elif run.abandoned:
            t, data = rec.data(0, rec.completed())
            names = rec.names
        else:
            t, data = rec.data()
            names = rec.names
        report = algo.report() if algo is not None and not run.abandoned else None
        if report is not None:
            n_done = algo.steps_done()
            manifest["adaptive"].update(report)
        logs, ended, early = run.logs, run.ended, run.early
        manifest["steps_completed"] = n_done
        manifest["wall_time_s"] = round(_time.perf_counter() - self.wall0, 6)
        manifest["fmu_log"] = {k: v for k, v in logs.items() if v}
        if early:   # doSteps that returned before the communication point and were continued
            manifest["early_returns"] = early
        if error is None:
            manifest["status"] = "ok"
            if ended is not None:
                manifest["ended_by"] = {
                    "component": ended.component, "time": ended.time,
                    "end_time": float(t[-1]) if len(t) else None,
                    "message": ended.message}
                log.info("%s; results up to t=%s", ended.message,
                         manifest["ended_by"]["end_time"])
        else:
            self.pkg.relocate(error)   # name archive members, not the temporary folder
            manifest["status"] = ("interrupted" if isinstance(error, SimulationInterrupted)
                                  else "failed")
            failure = error.to_dict()
            if error.component and error.component in logs:
                failure["fmu_log"] = logs[error.component][-20:]
            manifest["failure"] = failure
            manifest["last_good_time"] = float(t[-1]) if len(t) else None
        history = algo.step_history() if algo is not None and not run.abandoned else None
        steps = None
        if history is not None:
            steps = history.columns()
            if plan.adaptive.trace:
                steps["coupling"] = algo.coupling_trace()
        from .simulation import SimulationResult
        result = SimulationResult(t, names, data, manifest, out_dir, steps)
        if not run.abandoned:
            run.crumbs.close()
        if out_dir is not None:
            try:
                if history is not None:
                    history.write_csv(Path(out_dir) / "steps.csv")
                flusher.writer().finish(t, names, data, manifest)
            except OSError as exc:
                out_err = OutputError(f"cannot write the run folder: {exc.strerror or exc}",
                                      file=out_dir)
                if error is None:
                    raise out_err from None
                log.error("%s (the run itself %s: %s)", out_err, manifest["status"], error)
        if error is not None:
            # the exception (or the returned status) is the report; the CLI prints it once
            log.info("run %s: %s", manifest["status"], error)
            if plan.raise_on_failure:
                error.result = result
                raise error
        return result

    def _execute(self, run):
        """The run itself, in the worker thread: load, instantiate, initialise, step; every
        FMU freed at the end. The outcome goes into ``run`` (the error, steps done, FMU
        logs)."""
        plan, manifest, system = self.plan, self.manifest, self.system
        t0 = plan.start_time
        instances, stop, crumbs = run.instances, run.stop, run.crumbs
        error, algo = None, None
        try:
            manifest["settings"]["isolated"] = plan.isolate or {}
            for c in system.components:
                crumbs.mark("loading", c.name)
                inst = take_instance(c, plan.cache, plan.isolate, plan.integrator_tolerance,
                                     load=instantiate)
                inst.breadcrumbs = crumbs
                instances.append(inst)
                stop.check(t0)
            for inst in instances:
                if not inst.instantiated:   # a kept instance (orchestrator.reuse) already is
                    crumbs.mark("instantiating", inst.name, "fmi2Instantiate")
                    inst.instantiate()
            stop.check(t0)
            algo = run.algorithm = algorithms.make(plan, crumbs, manifest["settings"])
            algo.setup(system, instances, self.recorded, self.sources)
            crumbs.mark("initialising")
            manifest["initialisation"] = algo.initialise(self.recorder, self.observer)
            run.rec = self.recorder
            stop.check(t0)
            algo.run(stop)
        except ComponentTerminated as exc:      # an FMU asked to end: the run is complete
            run.ended = exc
        except OrchestratorError as exc:
            error = exc
        except KeyboardInterrupt:
            error = SimulationInterrupted("interrupted by SIGINT", time=_now(algo, t0))
        except Exception as exc:   # a bug must not lose the steps already computed either
            log.debug("internal error during the run", exc_info=True)
            error = OrchestratorError(f"internal error: {type(exc).__name__}: {exc}",
                                      time=_now(algo, t0))
        finally:
            n_done = algo.steps_done() if algo is not None else 0
            if algo is not None:
                algo.close()
            self.observer.finish()
            logs = {inst.name: list(inst.log_lines) for inst in instances}
            me = {inst.name: inst.report() for inst in instances if hasattr(inst, "report")}
            if me:
                manifest["model_exchange"] = me
            run.early = {inst.name: inst.early_returns for inst in instances
                         if getattr(inst, "early_returns", 0)}
            clean = error is None and run.ended is None and not run.abandoned
            for inst in instances:
                crumbs.mark("freeing", inst.name)
                give_back(inst, plan.cache, clean, failed=error is not None)
            crumbs.mark("finished")
            if not run.abandoned:
                run.error, run.n_done, run.logs = error, n_done, logs


def _now(algo, t0):
    return algo.now() if algo is not None else t0
