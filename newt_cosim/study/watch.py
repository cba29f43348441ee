"""A watch on the Dask cluster of a running study: a cluster left without workers.

A worker that dies (an FMU's segfault) is restarted by its nanny. When that restart fails (on
a loaded machine the new worker process may not start in time, and the nanny then gives up
without a word), the scheduler keeps the remaining runs queued for a worker that never comes,
and the study would wait forever. :class:`WorkerWatch` looks at the scheduler's worker count
once a second while runs are pending. After :data:`GRACE` seconds without any worker and
without any run finishing (a worker that a segfault ends soon after its nanny restarted it may
come and go between two looks; its finished runs show that the cluster still works) it starts
our own LocalCluster's workers anew (``scale(0)``, then ``scale(n)``), up to
:data:`RESTARTS` times; on a cluster that is not ours, or after that, it cancels the pending
runs and says why in :attr:`WorkerWatch.lost`: the dispatcher then ends the study with a
:class:`~.errors.ClusterError`, every finished run kept in the journal for a resume.
"""

from __future__ import annotations

import logging
import threading
import time

log = logging.getLogger("newt_cosim.study")

#: seconds without any worker, while runs are pending, before the watch acts
GRACE = 20.0
#: how often our own LocalCluster's workers are started anew in one study before it gives up
RESTARTS = 3


class WorkerWatch:
    """Watch ``client``'s worker count in a thread while ``pending()`` (the futures not yet
    done) is not empty. ``cluster``: our own LocalCluster of ``n_workers``, restarted when it
    has lost every worker (None: a cluster we cannot restart)."""

    def __init__(self, client, pending, cluster=None, n_workers: int = 0,
                 grace: float | None = None, restarts: int | None = None, poll: float = 1.0):
        self.client, self.pending, self.cluster = client, pending, cluster
        self.n_workers, self.poll = n_workers, poll
        self.grace = GRACE if grace is None else grace
        self.restarts = RESTARTS if restarts is None else restarts
        self.restarted = 0
        self.lost: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="study-worker-watch",
                                        daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=10)

    def _workers(self) -> int:
        try:
            return len(self.client.scheduler_info().get("workers", {}))
        except Exception:  # noqa: BLE001 - a scheduler that does not answer has no workers
            return 0

    def _loop(self):
        since = seen = None
        while not self._stop.wait(self.poll):
            pending = self.pending()
            keys = frozenset(f.key for f in pending)
            progressed, seen = keys != seen, keys
            if progressed or not pending or self._workers():
                since = None
                continue
            since = since if since is not None else time.monotonic()
            if time.monotonic() - since < self.grace:
                continue
            if self.cluster is not None and self.restarted < self.restarts:
                self.restarted += 1
                log.warning("the Dask cluster has had no worker for %g s: starting its %d "
                            "workers anew (%d of %d)", self.grace, self.n_workers,
                            self.restarted, self.restarts)
                self._restart()
                since = None
                continue
            tried = (f", after starting its workers anew {self.restarted} times"
                     if self.restarted else "")
            self.lost = f"the Dask cluster has had no worker for {self.grace:g} s{tried}"
            log.error("%s: the pending runs are cancelled", self.lost)
            try:
                self.client.cancel(list(self.pending()))
            except Exception:  # noqa: BLE001 - the loop ends the study either way
                log.debug("cancelling the pending runs failed", exc_info=True)
            return

    def _restart(self):
        try:
            self.cluster.scale(0)
            deadline = time.monotonic() + 30
            while self.cluster.workers and time.monotonic() < deadline:
                time.sleep(0.2)
            self.cluster.scale(self.n_workers)
            # new worker processes take a while on a loaded machine: the grace starts anew
            # only once one has joined (or after a minute)
            self.client.wait_for_workers(1, timeout=60)
        except Exception:  # noqa: BLE001 - counted as a restart; the next grace decides
            log.warning("starting the workers anew failed", exc_info=True)
