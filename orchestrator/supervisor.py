"""A run's supervisor: the run in a worker thread, signals and incremental results here.

Python runs signal handlers in the main thread only, between bytecodes; an FMU call that
never returns would hold them hostage. So :func:`supervise` runs the run's body (load,
instantiate, initialise, step, free) in one worker thread, which makes every FMI call of the
run (FMI allows any thread, one at a time), while the calling thread:

* handles SIGINT/SIGTERM (when it is the main thread): the flag is set at once, the body stops
  at its next check (a progress tick, at most 1 % of the run); if it has not finished
  ``GRACE`` seconds later (an FMU call that does not return), the run is *abandoned*: the
  caller gets the rows completed so far and writes them, and the worker thread (a daemon) is
  left in the FMU, which is not freed; the command line then ends the process (``os._exit``);
* every ``FLUSH_INTERVAL`` seconds of wall time calls ``on_wait`` (the run folder's writer
  appends the rows completed since the last flush, :class:`orchestrator.observers.
  ResultsWriter`), so a process that dies keeps its results up to the last flush.

Why a worker thread rather than a watchdog beside a stepping main thread: a watchdog cannot
end a call in the main thread either, so it would have to write the results and end the
process from under the caller (``os._exit`` inside a library function), and Python's own
handlers would still wait. With the body in a worker, the caller keeps control: it returns
or raises as usual, and only the command line decides to end the process. The stepping
itself is unchanged: ctypes releases the GIL during every FMI call and step-kernel chunk, and
the supervisor wakes ``POLL`` times a second at most, taking the GIL for microseconds.
"""

import ctypes
import logging
import signal
import threading
import time as _time

from .breadcrumbs import describe
from .errors import SimulationInterrupted
from .observers import ResultsWriter

log = logging.getLogger("orchestrator")

POLL = 0.05            # s between two looks at the worker, the signal flag and the clock
FLUSH_INTERVAL = 0.5   # s of wall time between two flushes of the results
GRACE = 0.5            # s a signalled run has to stop by itself before it is abandoned


class Stop:
    """Signal flag set by SIGINT/SIGTERM during a run (checked between phases and steps);
    ``flag``: the same as a C word, which a stepping kernel reads between macro steps."""

    def __init__(self):
        self.signal = None
        self.flag = ctypes.c_int64(0)

    def __call__(self, signum, frame):
        self.signal = signal.Signals(signum).name
        self.flag.value = 1

    def check(self, t):
        if self.signal:
            raise SimulationInterrupted(f"interrupted by {self.signal}", time=t)


class Abandoned(Exception):
    """The worker did not stop within ``GRACE`` seconds of a signal (it is in an FMU call)."""


def supervise(body, stop, on_wait=None, grace=GRACE):
    """Run ``body()`` in a worker thread and return its value (or raise its exception).

    Raises :class:`Abandoned` when ``stop`` was signalled and the body did not end within
    ``grace`` seconds; the worker thread is then left running. ``on_wait(now)`` is called
    every ``POLL`` seconds while the body runs (``now``: ``time.monotonic()``).
    """
    box = {}

    def target():
        try:
            box["value"] = body()
        except BaseException as exc:   # handed to the caller, whatever it is
            box["error"] = exc

    old = {}
    if threading.current_thread() is threading.main_thread():
        # installed for the whole run: an interrupt while loading or initialising also ends
        # with every FMU freed and the run folder written
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, stop)
    worker = threading.Thread(target=target, name="orchestrator-run", daemon=True)
    try:
        worker.start()
        deadline = None
        while True:
            worker.join(POLL)
            if not worker.is_alive():
                break
            now = _time.monotonic()
            if stop.signal and deadline is None:
                deadline = now + grace
            if deadline is not None and now >= deadline:
                raise Abandoned()
            if on_wait is not None:
                on_wait(now)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if "error" in box:
        raise box["error"]
    return box.get("value")


class RunState:
    """What the worker thread of a run has built so far, read by the supervising thread:
    the FMU instances, the algorithm, the results' recorder (once it records), the outcome."""

    def __init__(self, crumbs):
        self.crumbs = crumbs
        self.stop = Stop()
        self.instances = []
        self.rec = None            # the results' Recorder, once the first point is in
        self.algorithm = None
        self.error = None
        self.ended = None          # the ComponentTerminated of an FMU that ended the run
        self.early = {}            # {component: doSteps that returned early}
        self.n_done = 0
        self.logs = {}
        self.abandoned = False


class Flusher:
    """The supervising thread's view of the run folder: from the moment stepping starts,
    manifest.json says 'incomplete' and results.csv gets the rows completed so far, every
    ``FLUSH_INTERVAL`` seconds (:class:`~orchestrator.observers.ResultsWriter`)."""

    def __init__(self, out_dir, run, manifest):
        self.out_dir, self.run, self.manifest = out_dir, run, manifest
        self._writer = None
        self.next = 0.0

    def writer(self):
        if self._writer is None:
            self._writer = ResultsWriter(self.out_dir, self.manifest)
        return self._writer

    def __call__(self, now):
        rec = self.run.rec
        if self.out_dir is None or rec is None or (self._writer is not None and now < self.next):
            return
        self.next = now + FLUSH_INTERVAL
        try:
            w = self.writer()
            n = rec.completed()
            if n > w.rows:
                w.flush(rec.names, rec.data(w.rows, n))
                w.write_manifest(self.manifest)
        except (OSError, RuntimeError, ValueError) as exc:
            # the run goes on; the final write reports a folder that cannot be written
            log.debug("flushing the results failed: %s", exc)


def abandon(run, start_time):
    """The worker did not stop after a signal: the outcome from what it has completed."""
    run.abandoned = True
    info = run.crumbs.where()
    rec = run.rec
    rows = rec.completed() if rec is not None else 0
    t_last = start_time if rec is None or rows == 0 else \
        float(rec.data(rows - 1, rows)[0][0])
    run.n_done = max(rows - 1, 0)
    run.error = SimulationInterrupted(
        f"interrupted by {run.stop.signal}; the run did not stop within {GRACE:g} s: "
        f"{describe(info)} had not returned (that FMU was not freed)",
        component=info.get("component"), time=t_last)
    run.logs = {inst.name: list(inst.log_lines) for inst in list(run.instances)}
